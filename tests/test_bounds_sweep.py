"""Every numeric field at each of its bounds makes an env that steps (issue 26).

Each numeric field of the vehicle, controller and scenario files, and of the env options, reward
and cost, is set on its own to its lower and to its upper bound (for an open bound ``gt`` / ``lt``
the next representable value inside), through the env's override options on
``HubEV-DLC-LowMu-v0``; the ``reference`` policy then drives 3 s. Each case ends in one of
two ways: a one-line ConfigError (a check between fields refuses the combination), or finite
observations and rewards. Never another exception, never a NaN: a value the loader accepts is one
the simulation can run.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Iterator
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import baselines  # noqa: F401  (registers the policies)
import hubev_gym  # noqa: F401  (registers the ids)
from hubev_gym.config import (
    ConfigError,
    ControllerParams,
    ScenarioParams,
    SteeringParams,
    VehicleParams,
    merge,
    type_hints,
)
from hubev_gym.envs.options import EnvOptions
from hubev_gym.envs.reward import CostBounds, RewardWeights
from hubev_gym.registry import make_policy

pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")  # an overflow is a failure too

ENV = "HubEV-DLC-LowMu-v0"
STEPS = 300   # 3 s of driving: 0.03 s of work a case (a full episode at every bound runs too)
NOT_SWEPT = ("residual_base", "randomize")   # EnvOptions' Any fields, checked where they are used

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


def _inner(tp: Any) -> Any:
    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        (tp,) = [a for a in typing.get_args(tp) if a is not type(None)]
    return tp


def numeric_fields(cls: type, prefix: str = "") -> Iterator[tuple[str, Any, dict]]:
    """(dotted path, type, bounds) of every numeric field of ``cls`` and its nested dataclasses
    (optional sections too: the steering program)."""
    hints = type_hints(cls)
    for f in dataclasses.fields(cls):
        tp = _inner(hints[f.name])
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


def _nested(path: str, value: Any) -> dict:
    head, _, rest = path.partition(".")
    return {head: _nested(rest, value) if rest else value}


def _cases() -> list[tuple[str, str, Any]]:
    groups = [("vehicle_overrides.", VehicleParams), ("controller_overrides.", ControllerParams),
              ("scenario_overrides.", ScenarioParams), ("reward.", RewardWeights), ("cost.", CostBounds)]
    found = [(p + path, tp, meta) for p, cls in groups for path, tp, meta in numeric_fields(cls)]
    found += [(path, tp, meta) for path, tp, meta in numeric_fields(EnvOptions) if path not in NOT_SWEPT]
    cases = []
    for path, tp, meta in found:
        for end, value in bound_values(tp, meta):
            if typing.get_origin(tp) is tuple:  # wheel weights: all four; a road segment: one
                value = [value] * (4 if path.endswith("wheel_weights") else 1)
            cases.append((path, end, value))
    return cases


CASES = _cases()


def test_the_sweep_covers_every_file_field():
    swept = {path for path, _, _ in CASES}
    assert "controller_overrides.mpc.yaw_moment_increment_max_nm" in swept
    assert "scenario_overrides.steering.hold_angle_deg" in swept
    for cls, prefix in ((VehicleParams, "vehicle_overrides."), (ControllerParams, "controller_overrides."),
                        (ScenarioParams, "scenario_overrides.")):
        for path, tp, meta in numeric_fields(cls):
            assert len(bound_values(tp, meta)) == 2, f"{prefix}{path} needs both bounds"
    assert len(CASES) > 250
    assert SteeringParams in {_inner(h) for h in type_hints(ScenarioParams).values()}


def run_case(path: str, value: Any, steps: int = STEPS) -> str:
    """``ok`` (finite observations and rewards over ``steps`` reference steps or to the episode's
    end) or ``refused: <message>`` (a one-line ConfigError); anything else raises."""
    kwargs = merge(CONTEXT.get(path, {}), _nested(path, value))
    try:
        env = gym.make(ENV, **kwargs)
        policy = make_policy("reference", env)
    except ConfigError as exc:
        message = str(exc)
        assert "\n" not in message and len(message) < 600, message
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


@pytest.mark.parametrize(("path", "end", "value"), CASES, ids=[f"{p}-{e}" for p, e, _ in CASES])
def test_a_field_at_its_bound_steps_or_is_refused_in_one_line(path, end, value):
    run_case(path, value)


def test_the_defaults_are_inside_the_bounds():
    """The shipped scenario runs with every default (none of them moved by the bounds)."""
    assert run_case("reward.alive", 1.0) == "ok"
