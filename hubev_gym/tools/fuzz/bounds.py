"""The bounds sweep (:mod:`hubev_gym.tools.fuzz`, category ``artefacts.bounds``; the whole sweep
is tests/test_bounds_sweep.py): every numeric field of the vehicle, controller and scenario files
and of the env options, reward and cost, at each of its bounds and just outside each.

A field is set on its own, through the env's override options on :data:`ENV`, to its lower and to
its upper bound (for an open bound ``gt`` / ``lt`` the next representable value inside), merged
over the :data:`CONTEXT` it needs to matter; the ``reference`` policy then drives. At a bound a
case ends in one of two ways: a one-line ``ConfigError`` (a check between fields refuses the
combination), or finite observations and rewards (a ``RuntimeWarning``, an overflow, is a
failure too). Just outside a bound (the bound itself for an open one, the next value past a
closed one: ``nextafter`` for a float, ±1 for an integer) the value must be refused by a
one-line ``ConfigError`` naming the field.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
import warnings
from collections.abc import Iterator
from typing import Any

import numpy as np

ENV = "HubEV-DLC-LowMu-v0"
"""The env every value is tried on (the fields that need more get their :data:`CONTEXT`)."""
NOT_SWEPT = ("residual_base", "randomize")   # EnvOptions' Any fields, checked where they are used
MAX_REFUSAL_CHARS = 600

# The context a field needs to matter (merged under the swept value): a split or segmented road for
# its fields, a straight path for its length, a steering program, a failing motor, an action mode.
STRAIGHT = {"scenario": "split_mu_launch"}
SPLIT = {"scenario_overrides": {"road": {"kind": "split", "mu_left": 0.3, "mu_right": 0.6}}}
SEGMENTS = {"scenario_overrides": {"road": {"kind": "segments", "segment_starts_m": [0.0],
                                            "segment_mu": [0.3]}}}
SINE = {"scenario_overrides": {"steering": {"kind": "sine_with_dwell", "amplitude_factor": 1.5,
                                            "start_time_s": 0.0, "reference_angle_deg": 20.0}}}
RAMP = {"scenario_overrides": {"steering": {"kind": "ramp", "start_time_s": 0.0}}}
CONTEXT: dict[str, dict] = {
    "scenario_overrides.road.mu_left": SPLIT, "scenario_overrides.road.mu_right": SPLIT,
    "scenario_overrides.road.split_line_y_m": SPLIT,
    "scenario_overrides.road.segment_starts_m": SEGMENTS, "scenario_overrides.road.segment_mu": SEGMENTS,
    "scenario_overrides.path.length_m": STRAIGHT,
    **{f"scenario_overrides.steering.{name}": SINE for name in (
        "start_time_s", "frequency_hz", "dwell_s", "amplitude_factor", "reference_angle_deg",
        "run_after_completion_s", "steering_ratio")},
    "scenario_overrides.steering.ramp_rate_deg_per_s": RAMP,
    "scenario_overrides.steering.hold_angle_deg": RAMP,
    **{f"scenario_overrides.fault.{name}": {"scenario_overrides": {"fault": {"mode": "derated"}}}
       for name in ("time_s", "derate_factor", "detection_delay_s")},
    "residual_range": {"action_mode": "residual"}, "residual_deadband": {"action_mode": "residual"},
    "nullspace_range": {"action_mode": "nullspace"},
    "fault_detection_delay_s": {"scenario_overrides": {"fault": {"mode": "open"}}},
}


def inner_type(tp: Any) -> Any:
    """``X`` of ``X | None``; any other type as it is."""
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        (tp,) = [a for a in typing.get_args(tp) if a is not type(None)]
    return tp


def numeric_fields(cls: type, prefix: str = "") -> Iterator[tuple[str, Any, dict]]:
    """(dotted path, type, bounds) of every numeric field of ``cls`` and its nested dataclasses
    (optional sections too: the steering program)."""
    from hubev_gym.config import type_hints

    hints = type_hints(cls)
    for f in dataclasses.fields(cls):
        tp = inner_type(hints[f.name])
        path = f"{prefix}{f.name}"
        if dataclasses.is_dataclass(tp):
            yield from numeric_fields(tp, f"{path}.")
        elif tp in (int, float) or typing.get_origin(tp) is tuple and typing.get_args(tp)[0] is float:
            yield path, tp, f.metadata


def bound_values(tp: Any, meta: dict) -> list[tuple[str, Any]]:
    """The lower and upper bound of a field, an open one moved to the next representable value
    inside (a float field; an integer field's bounds are integers)."""
    out = []
    for closed, open_, toward, end in (("ge", "gt", math.inf, "low"), ("le", "lt", -math.inf, "high")):
        if meta.get(closed) is not None:
            out.append((end, meta[closed]))
        elif meta.get(open_) is not None:
            out.append((end, math.nextafter(float(meta[open_]), toward)))
    return [(end, int(v) if tp is int else float(v)) for end, v in out]


def outside_values(tp: Any, meta: dict) -> list[tuple[str, Any]]:
    """The first value past each bound: an open bound itself, past a closed one the next float
    (an integer field: the next integer)."""
    out = []
    for closed, open_, away, end in (("ge", "gt", -1, "below"), ("le", "lt", 1, "above")):
        if meta.get(open_) is not None:
            out.append((end, int(meta[open_]) if tp is int else float(meta[open_])))
        elif meta.get(closed) is not None:
            b = meta[closed]
            out.append((end, int(b) + away if tp is int else math.nextafter(float(b), away * math.inf)))
    return out


def nested(path: str, value: Any) -> dict:
    """``a.b.c`` = v as ``{"a": {"b": {"c": v}}}``."""
    head, _, rest = path.partition(".")
    return {head: nested(rest, value) if rest else value}


def swept_fields() -> list[tuple[str, Any, dict]]:
    """(path as the env's options take it, type, bounds) of every swept field."""
    from hubev_gym.config import ControllerParams, ScenarioParams, VehicleParams
    from hubev_gym.envs.options import EnvOptions
    from hubev_gym.envs.reward import CostBounds, RewardWeights

    groups = [("vehicle_overrides.", VehicleParams), ("controller_overrides.", ControllerParams),
              ("scenario_overrides.", ScenarioParams), ("reward.", RewardWeights), ("cost.", CostBounds)]
    found = [(p + path, tp, meta) for p, cls in groups for path, tp, meta in numeric_fields(cls)]
    found += [(path, tp, meta) for path, tp, meta in numeric_fields(EnvOptions) if path not in NOT_SWEPT]
    return found


def as_given(path: str, tp: Any, value: Any) -> Any:
    """The value as a user writes it: a tuple field as a list (wheel weights: all four; a road
    segment: one)."""
    if typing.get_origin(tp) is tuple:
        return [value] * (4 if path.endswith("wheel_weights") else 1)
    return value


def bound_cases() -> list[tuple[str, str, Any]]:
    """(path, end, value) of every field at each of its bounds."""
    return [(path, end, as_given(path, tp, value)) for path, tp, meta in swept_fields()
            for end, value in bound_values(tp, meta)]


def run_case(path: str, value: Any, steps: int, env_id: str = ENV) -> str:
    """``ok`` (finite observations and rewards over ``steps`` reference steps or to the episode's
    end) or ``refused: <message>`` (a one-line ConfigError); anything else raises (a non-finite
    output as an ``AssertionError``)."""
    import gymnasium as gym

    import baselines  # noqa: F401  (registers the policies, also in a checkout used uninstalled)
    from hubev_gym.config import ConfigError, merge
    from hubev_gym.registry import make_policy

    kwargs = merge(CONTEXT.get(path, {}), nested(path, value))
    try:
        env = gym.make(env_id, **kwargs)
        policy = make_policy("reference", env)
    except ConfigError as exc:
        message = str(exc)
        assert "\n" not in message and len(message) < MAX_REFUSAL_CHARS, message
        return f"refused: {message}"
    obs, info = env.reset(seed=0)
    policy.reset()
    assert np.isfinite(obs).all(), (path, value, obs)
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(policy.act(obs, info))
        assert np.isfinite(obs).all() and math.isfinite(reward), (path, value, obs, reward)
        if terminated or truncated:
            break
    env.close()
    return "ok"


def sample_fields(k: int, seed: int) -> list[str]:
    """A seeded sample of ``k`` swept fields (all of them if ``k`` is at least their number)."""
    paths = [path for path, _, _ in swept_fields()]
    if k >= len(paths):
        return paths
    rs = np.random.default_rng(seed)
    return [paths[i] for i in sorted(rs.choice(len(paths), size=k, replace=False))]


def task_bounds(payload: dict) -> dict:
    """The worker task ``"bounds"``: the field ``payload["path"]`` at each bound (``ok`` or a
    refusal in one line) and just past each (refused in one line naming the field), with
    ``payload["steps"]`` reference steps. Returns the :class:`Tally` as a dict."""
    from hubev_gym.tools.fuzz.common import Tally

    tally = Tally()
    path = payload["path"]
    tp, meta = next((tp, meta) for p, tp, meta in swept_fields() if p == path)
    cases = [("at", end, v) for end, v in bound_values(tp, meta)] + \
            [("past", end, v) for end, v in outside_values(tp, meta)]
    for where, end, value in cases:
        given = as_given(path, tp, value)
        repro = f"gym.make({ENV!r}, **merge(CONTEXT.get(p, {{}}), nested(p := {path!r}, {given!r})))"
        problem = _bound_problem(where, path, given, payload["steps"])
        if problem:
            tally.fail("artefacts.bounds", problem[0], f"{path} {where} its {end} bound = {given!r}: "
                       f"{problem[1]}"[:800], repro)
        else:
            tally.ok("artefacts.bounds")
    return tally.as_dict()


def _bound_problem(where: str, path: str, value: Any, steps: int) -> tuple[str, str] | None:
    """None, or (kind, detail) of what went wrong with one value."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            warnings.simplefilter("error", RuntimeWarning)   # an overflow is a failure too
            outcome = run_case(path, value, steps)
    except AssertionError as exc:
        return f"{where}_bound_nonfinite_or_not_one_line", f"{exc}"
    except Exception as exc:  # noqa: BLE001
        return f"{where}_bound_raised_{type(exc).__name__}", f"{exc!r}"
    if where == "at":
        return None
    if outcome == "ok":
        return "past_bound_accepted", "accepted and ran"
    if path not in outcome:
        return "past_bound_refusal_does_not_name_field", outcome
    return None
