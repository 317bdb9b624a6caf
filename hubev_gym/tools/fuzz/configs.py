"""Fuzzed ``gym.make`` configurations drawn from the parameter dataclasses' metadata
(:mod:`hubev_gym.tools.fuzz`)."""

from __future__ import annotations

import dataclasses
import math
import re
import time
import typing
import warnings
from typing import Any

import numpy as np

from hubev_gym.tools.fuzz.actions import step_problem
from hubev_gym.tools.fuzz.common import LONG, MAX_MESSAGE_CHARS, VALUE_CLASSES, Tally


# ------------------------------------------------------------------------------------ configs
@dataclasses.dataclass(frozen=True)
class Leaf:
    """One field a user can set: where (``target`` and ``path``), its type and metadata."""

    target: str            # kwarg | scenario | vehicle | controller | reward | cost | randomize
    path: tuple[str, ...]
    tp: Any
    meta: dict
    ref: Any = None        # a reference value (None: the scenario's, looked up per id)


def _leaves(cls: type, target: str, prefix: tuple[str, ...] = ()) -> list[Leaf]:
    out = []
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if f.name.startswith("_"):
            continue
        tp = hints[f.name]
        inner = _unwrap_optional(tp)
        if dataclasses.is_dataclass(inner):
            out += _leaves(inner, target, prefix + (f.name,))
        else:
            default = f.default if f.default is not dataclasses.MISSING else None
            out.append(Leaf(target, prefix + (f.name,), tp, dict(f.metadata), default))
    return out


def _unwrap_optional(tp: Any) -> Any:
    import types

    if typing.get_origin(tp) in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        return args[0] if len(args) == 1 else tp
    return tp


def config_leaves() -> dict[str, list[Leaf]]:
    from hubev_gym.config import (
        ChassisParams,
        ControllerParams,
        RoadParams,
        ScenarioParams,
        SpeedProfileParams,
        VehicleParams,
    )
    from hubev_gym.envs.options import EnvOptions
    from hubev_gym.envs.randomization import Randomization
    from hubev_gym.envs.reward import CostBounds, RewardWeights

    meta = {f.name: dict(f.metadata) for f in dataclasses.fields(EnvOptions)}

    def fmeta(cls: type, name: str) -> dict:
        return dict(next(f for f in dataclasses.fields(cls) if f.name == name).metadata)

    kw = [
        Leaf("kwarg", ("mu",), float, fmeta(RoadParams, "mu"), 0.5),
        Leaf("kwarg", ("mu_hat_scale",), float, fmeta(RoadParams, "estimate_scale"), 1.0),
        Leaf("kwarg", ("speed_kmh",), float, fmeta(SpeedProfileParams, "initial_kmh"), 60.0),
        Leaf("kwarg", ("target_speed_kmh",), float, fmeta(SpeedProfileParams, "target_kmh"), 60.0),
        Leaf("kwarg", ("mass_kg",), float, fmeta(ChassisParams, "mass_kg"), 1580.0),
        Leaf("kwarg", ("idle_loss",), str, meta["idle_loss"], "pm"),
        Leaf("kwarg", ("fault_detection_delay_s",), float, meta["fault_detection_delay_s"], 0.15),
        Leaf("kwarg", ("fault_features",), bool, meta["fault_features"], True),
        Leaf("kwarg", ("upper_layer",), str, meta["upper_layer"], "mpc"),
        Leaf("kwarg", ("action_mode",), str, meta["action_mode"], "residual"),
        Leaf("kwarg", ("residual_range",), float, meta["residual_range"], 0.25),
        Leaf("kwarg", ("nullspace_range",), float, meta["nullspace_range"], 0.5),
        Leaf("kwarg", ("residual_deadband",), float, meta["residual_deadband"], 0.05),
        Leaf("kwarg", ("safety_layer",), str, meta["safety_layer"], "asr"),
        Leaf("kwarg", ("end_on_boundary",), bool, meta["end_on_boundary"], False),
        Leaf("kwarg", ("initial_speed_noise_kmh",), float, meta["initial_speed_noise_kmh"], 2.0),
        Leaf("kwarg", ("record_history",), bool, meta["record_history"], True),
        Leaf("kwarg", ("scenario",), "scenario", {}, "dlc_high_mu"),
        Leaf("kwarg", ("residual_base",), "residual_base", {}, "uniform"),
        Leaf("kwarg", ("randomize",), "randomize", {}, True),
        Leaf("kwarg", ("unknown",), "unknown", {}, None),
    ]
    optional = {f.name for f in dataclasses.fields(EnvOptions) if f.default is None}
    kw = [dataclasses.replace(leaf, tp=leaf.tp | None)  # None is the option's default: the scenario's
          if leaf.path[0] in optional and isinstance(leaf.tp, type) else leaf for leaf in kw]
    return {
        "kwarg": kw,
        "scenario": _leaves(ScenarioParams, "scenario"),
        "vehicle": _leaves(VehicleParams, "vehicle"),
        "controller": _leaves(ControllerParams, "controller"),
        "reward": _leaves(RewardWeights, "reward"),
        "cost": _leaves(CostBounds, "cost"),
        "randomize": _leaves(Randomization, "randomize"),
    }


_SETUPS: dict[str, Any] = {}


def _reference(env_id: str, leaf: Leaf) -> Any:
    """The value the id's files give ``leaf`` (None where the section is absent)."""
    if leaf.target not in ("scenario", "vehicle", "controller"):
        return leaf.ref
    import gymnasium as gym

    from hubev_gym.config import load_scenario

    scenario = gym.spec(env_id).kwargs["scenario"]
    if scenario not in _SETUPS:
        _SETUPS[scenario] = load_scenario(scenario)
    obj: Any = getattr(_SETUPS[scenario], leaf.target)
    for name in leaf.path:
        obj = getattr(obj, name, None)
        if obj is None:
            return None
    return obj


def _first(meta: dict, *keys: str) -> Any:
    """The first bound of ``keys`` that is set (metadata holds every key, unset ones as None)."""
    return next((meta[k] for k in keys if meta.get(k) is not None), None)


def _satisfies(value: float, meta: dict) -> bool:
    """Whether ``value`` meets the declared bounds (exact comparisons: a 10**400 int is fine)."""
    import operator

    if isinstance(value, float) and not math.isfinite(value):
        return False
    checks = {"gt": operator.gt, "ge": operator.ge, "lt": operator.lt, "le": operator.le}
    return all(meta.get(k) is None or op(value, meta[k]) for k, op in checks.items())


def _number(cls: str, ref: float | None, meta: dict, u: float, k: int, integer: bool) -> tuple[Any, bool]:
    """(value, invalid by the declared metadata) of value class ``cls`` for a numeric field."""
    lo = _first(meta, "ge", "gt")
    hi = _first(meta, "le", "lt")
    if ref is None or not _satisfies(ref, meta) or not math.isfinite(ref):
        ref = (lo + hi) / 2 if lo is not None and hi is not None else (
            (lo + 1.0) if lo is not None else (hi - 1.0 if hi is not None else 1.0))
    if cls == "in_range":
        if lo is not None and hi is not None:
            v = lo + (hi - lo) * (0.05 + 0.9 * u)
        else:
            v = ref * (0.7 + 0.6 * u) if ref != 0 else u
        v = round(v) if integer else v
        return (v, not _satisfies(v, meta)) if _satisfies(v, meta) else (ref, False)
    if cls == "at_bound":
        bounds = [(b, key) for key in ("gt", "ge", "lt", "le") if (b := meta.get(key)) is not None]
        if not bounds:
            return _number("huge", ref, meta, u, k, integer)
        b, key = bounds[k % len(bounds)]
        if integer:
            v = int(b) + (1 if key == "gt" else -1 if key == "lt" else 0) * (k // len(bounds) % 2)
        elif k // len(bounds) % 2:  # the next float inside
            v = math.nextafter(float(b), math.inf if key in ("gt", "ge") else -math.inf)
        else:
            v = float(b)
        return v, not _satisfies(v, meta)
    if cls == "out_of_range":
        sides = [(b, -1) for b in (meta.get("ge"), meta.get("gt")) if b is not None] + \
                [(b, 1) for b in (meta.get("le"), meta.get("lt")) if b is not None]
        if not sides:
            return _number("huge", ref, meta, u, k, integer)
        b, sign = sides[k % len(sides)]
        span = max(abs(float(b)), 1.0)
        v = float(b) + sign * span * (10 ** (-6 + 8 * u))
        v = int(math.floor(v) if sign < 0 else math.ceil(v)) if integer else v
        if _satisfies(v, meta):
            v = float(b) + sign * span
        return v, not _satisfies(v, meta)
    if cls == "nonfinite":
        return (math.nan, math.inf, -math.inf)[k % 3], True
    if cls == "huge":
        if integer:
            v = (10**6, 10**18, 10**400, -(10**400))[k % 4]
        else:
            v = (ref * 1e12, 1e300, -1e300, 1e308)[k % 4]
        return v, not _satisfies(v, meta)
    if cls == "tiny":  # e.g. plant_dt_s = 1e-12: valid by a bare "> 0", 10^10 sub-steps
        v = (1 if integer else (ref * 1e-12, 5e-324, -ref * 1e-12)[k % 3]) if ref else 5e-324
        return v, not _satisfies(v, meta)
    raise ValueError(cls)


def value_for(env_id: str, leaf: Leaf, cls: str, u: float, k: int) -> tuple[Any, bool]:
    """(value, must be refused) for ``leaf`` on ``env_id`` in value class ``cls``."""
    tp, meta = leaf.tp, leaf.meta
    inner = _unwrap_optional(tp)
    ref = _reference(env_id, leaf)
    if (inner in (bool, str) or isinstance(tp, str)) and cls in ("nonfinite", "huge", "tiny"):
        return (math.nan if cls == "nonfinite" else 1e300), True
    if cls == "wrong_type":
        return _wrong_type(tp, inner, k), True
    if cls == "long":
        if inner is str and not k % 2:  # a long string: declared-valid only for free text
            return "x" * LONG, bool(meta.get("choices")) or leaf.path[-1] not in ("name", "description")
        return (["x"] * LONG if inner is str else [0.5] * LONG), True
    named = _named_value(tp, cls, k)
    if named is not None:
        return named
    if inner is bool:
        return bool(k % 2), False
    if inner is str:
        return _string_value(leaf, cls, k, ref)
    if typing.get_origin(inner) is tuple:
        return _tuple_value(leaf, inner, cls, u, k, ref)
    if inner in (float, int):
        return _number(cls, ref if isinstance(ref, (int, float)) else None, meta, u, k, inner is int)
    return ref, False  # Any / dict: the shipped value


def _wrong_type(tp: Any, inner: Any, k: int) -> Any:
    """The ``k``-th value of a type the field ``tp`` (``inner`` without ``| None``) does not take."""
    options = ["1.0", [1.0], {"x": 1.0}, b"1", 1j] + ([True] if inner is not bool else ["yes", 1]) + (
        [2.5] if inner is int else [])
    if inner is not str:
        options.append(None if typing.get_origin(tp) is None and tp in (float, int, bool) else "text")
    v = options[k % len(options)]
    if inner is str and isinstance(v, str):
        v = 3.0
    return v


def _named_value(tp: Any, cls: str, k: int) -> tuple[Any, bool] | None:
    """(value, must be refused) of a leaf whose type is a name (``scenario``, ``residual_base``,
    ``randomize``, ``unknown``); None for any other leaf."""
    if tp == "scenario":
        return ({"in_range": "dlc_high_mu", "out_of_range": "no_such_scenario",
                 "at_bound": "/nonexistent/x.yaml"}.get(cls, "../../etc/passwd"), cls != "in_range")
    if tp == "residual_base":
        return ({"in_range": ("uniform", "qp")[k % 2], "out_of_range": ("no_such_policy", "os:system")[k % 2]
                 }.get(cls, "builtins:print"), cls != "in_range")
    if tp == "randomize":
        return (True, False) if cls == "in_range" else ("yes", True)
    if tp == "unknown":
        return 1.0, True
    return None


def _string_value(leaf: Leaf, cls: str, k: int, ref: Any) -> tuple[Any, bool]:
    """(value, must be refused) of a string leaf: one of its choices in range, else a renamed,
    bogus or empty name."""
    meta = leaf.meta
    choices = meta.get("choices")
    if cls == "in_range":
        if choices:
            return choices[k % len(choices)], False
        return ref if isinstance(ref, str) else "x", False
    renamed = list(meta.get("renamed", {}))
    bad = (renamed + ["bogus", "", "PM"])[k % (len(renamed) + 3)]
    return bad, bool(choices) or leaf.path[-1] in ("vehicle", "controller", "map_file")


def _tuple_value(leaf: Leaf, inner: Any, cls: str, u: float, k: int, ref: Any) -> tuple[Any, bool]:
    """(value, must be refused) of a tuple leaf: the shipped list with one item of class ``cls``
    (a randomisation range at its bounds; a list of choices)."""
    meta = leaf.meta
    args = typing.get_args(inner)
    item_tp = args[0]
    fixed = not (len(args) == 2 and args[1] is Ellipsis)
    base = list(ref) if isinstance(ref, (tuple, list)) and ref else (
        [1.0] * (len(args) if fixed else 4))
    if item_tp is str:
        choices = meta.get("choices") or ("x",)
        if cls == "in_range":
            return list(choices[: 1 + k % len(choices)]), False
        return ["bogus"], True
    if cls == "in_range":
        return base, False
    if fixed and leaf.target == "randomize" and cls == "at_bound":
        lo = _first(meta, "ge", "gt")
        hi = _first(meta, "le", "lt")
        v = [lo if lo is not None else base[0], hi if hi is not None else base[1]]
        return v, not all(_satisfies(x, meta) for x in v)
    i = k % len(base)
    item, bad = _number(cls, float(base[i]), meta, u, k // len(base), False)
    v = list(base)
    v[i] = item
    if leaf.path[-1] == "wheel_weights" and not (item > 0):  # its check needs > 0
        bad = True
    if fixed and leaf.target == "randomize" and v[0] > v[1]:
        bad = True
    return v, bad


def _nest(path: tuple[str, ...], value: Any) -> dict:
    out: Any = value
    for name in reversed(path):
        out = {name: out}
    return out


def _deep_merge(a: dict, b: dict) -> dict:
    out = dict(a)
    for key, value in b.items():
        out[key] = _deep_merge(out[key], value) if isinstance(value, dict) and isinstance(
            out.get(key), dict) else value
    return out


def build_config_case(env_id: str, picks: list[tuple[Leaf, str, float, int]]) -> dict:
    """The ``gym.make`` kwargs of one case, its category, what must be named, and whether any
    value breaks its field's declared bounds or type."""
    kwargs: dict[str, Any] = {}
    names, invalid = [], False
    target_kw = {"scenario": "scenario_overrides", "vehicle": "vehicle_overrides",
                 "controller": "controller_overrides", "reward": "reward", "cost": "cost",
                 "randomize": "randomize"}
    seen: set = set()
    for leaf, cls, u, k in picks:
        if (leaf.target, leaf.path) in seen:  # a second value would replace the first
            continue
        name = ("mass" if leaf.path == ("unknown",) else leaf.path[0]) if leaf.target == "kwarg" \
            else target_kw[leaf.target]
        if name in kwargs and (leaf.target == "kwarg" or not isinstance(kwargs[name], dict)):
            continue  # the keyword is taken (e.g. randomize=True after a randomize mapping field)
        seen.add((leaf.target, leaf.path))
        value, bad = value_for(env_id, leaf, cls, u, k)
        invalid |= bad
        if leaf.target == "kwarg":
            kwargs[name] = value
            names.append({"word": name})
        else:
            key = name
            current = kwargs.get(key)
            if not isinstance(current, dict):
                current = {}
            kwargs[key] = _deep_merge(current, _nest(leaf.path, value))
            names.append({"dotted": ".".join(leaf.path), "word": leaf.path[-1]})
    cls = picks[0][1] if len(picks) == 1 else "combined"
    return {"id": env_id, "kwargs": kwargs, "category": f"configs.{cls}", "names": names,
            "invalid": invalid}


def draw_config_cases(env_ids: list[str], n: int, seed: int) -> list[dict]:
    """``n`` cases, stratified: every (field, value class) pair of :func:`config_leaves` x
    :data:`VALUE_CLASSES` once per pass in a seeded order (ids drawn at random), every fifth case
    combining two or three random pairs."""
    import gymnasium as gym

    rs = np.random.default_rng(seed)
    leaves = config_leaves()
    pool = [lf for target in sorted(leaves) for lf in leaves[target]]
    esc = [i for i in env_ids if gym.spec(i).kwargs["scenario"] == "esc_sine_with_dwell"]
    if not esc:
        pool = [lf for lf in pool if not (lf.target == "scenario" and lf.path[0] == "steering")]
    pairs = [(lf, cls) for lf in pool for cls in VALUE_CLASSES]
    order: list[int] = []
    passes = -1
    cases = []
    for j in range(n):
        if j % 5 == 4:
            chosen = [int(rs.integers(len(pairs))) for _ in range(int(rs.integers(2, 4)))]
            ks = [int(rs.integers(10**6)) for _ in chosen]
        else:
            if not order:
                order = list(rs.permutation(len(pairs)))
                passes += 1
            chosen = [order.pop()]
            ks = [passes]  # pass p takes every pair's variant p (0: the first bound, 1e-12 x, ...)
        steering = any(pairs[c][0].target == "scenario" and pairs[c][0].path[0] == "steering"
                       for c in chosen)
        ids = esc if steering else env_ids
        env_id = ids[int(rs.integers(len(ids)))]
        picks = [(pairs[c][0], pairs[c][1], float(rs.random()), k) for c, k in zip(chosen, ks, strict=True)]
        cases.append(build_config_case(env_id, picks))
    return cases


def _names_argument(message: str, names: list[dict]) -> bool:
    for n in names:
        if "dotted" in n and n["dotted"] in message:
            return True
        if re.search(rf"(?<![A-Za-z0-9_]){re.escape(n['word'])}(?![A-Za-z0-9_])", message):
            return True
    return False


def _pyrepr(value: Any) -> str:
    """A compact Python expression for ``value`` (long runs as ``[x] * n``, ``'x' * n``)."""
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k!r}: {_pyrepr(v)}" for k, v in value.items()) + "}"
    if isinstance(value, (list, tuple)):
        if len(value) > 20 and all(v == value[0] for v in value):
            return f"[{_pyrepr(value[0])}] * {len(value)}"
        body = ", ".join(_pyrepr(v) for v in value)
        return f"[{body}]" if isinstance(value, list) else f"({body}{',' if len(value) == 1 else ''})"
    if isinstance(value, str) and len(value) > 40 and len(set(value)) == 1:
        return f"{value[0]!r} * {len(value)}"
    if isinstance(value, float) and not math.isfinite(value):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, int) and not isinstance(value, bool) and abs(value) > 10**20:
        return f"{'-' if value < 0 else ''}10**{len(str(abs(value))) - 1}"
    return repr(value)


def config_repro(case: dict) -> str:
    args = ", ".join(f"{k}={_pyrepr(v)}" for k, v in case["kwargs"].items())
    return f"gym.make({case['id']!r}, {args})"


def task_config(payload: dict) -> dict:
    """The worker task ``"config"``: make the env of the config case ``payload["case"]``
    (:func:`draw_config_cases`) and run ``payload["steps"]`` random steps from
    ``reset(seed=payload["seed"])``; a refusal must be a short error naming the argument, an
    invalid value must be refused. Returns the :class:`Tally` as a dict."""
    case = payload["case"]
    tally = Tally()
    cat = case["category"]
    repro = config_repro(case)
    t0 = time.perf_counter()
    env = _made(case, tally, repro)
    if env is None or not _ran(env, payload, tally, repro):
        return tally.as_dict()
    if case["invalid"]:
        tally.fail(cat, "invalid_value_accepted", "accepted at make (and ran) though a value breaks its "
                   "field's declared bounds or type", repro)
        return tally.as_dict()
    tally.ok(cat)
    if cat in ("configs.huge", "configs.tiny", "configs.combined"):
        tally.notes.append({"accepted_and_ran": repro, "seconds": round(time.perf_counter() - t0, 3)})
    return tally.as_dict()


def _made(case: dict, tally: Tally, repro: str) -> Any:
    """The env of ``case``, or None when ``gym.make`` refused it; a refusal is tallied (it must be a
    short error that names the user's argument)."""
    import gymnasium as gym

    from hubev_gym.config import ConfigError

    cat = case["category"]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return gym.make(case["id"], **case["kwargs"])
    except (ConfigError, ValueError) as exc:
        msg = str(exc)
        if len(msg) > MAX_MESSAGE_CHARS:
            tally.fail(cat, "message_too_long", f"{type(exc).__name__} of {len(msg)} characters: "
                       f"{msg[:300]}...", repro)
        elif not _names_argument(msg, case["names"]):
            want = ", ".join(n.get("dotted", n["word"]) for n in case["names"])
            tally.fail(cat, "error_does_not_name_argument", f"{type(exc).__name__}: {msg[:500]} "
                       f"(the user passed {want})", repro)
        else:
            tally.ok(cat)
    except Exception as exc:  # noqa: BLE001
        tally.fail(cat, f"make_raised_{type(exc).__name__}", f"{exc!r}"[:800], repro)
    return None


def _ran(env: Any, payload: dict, tally: Tally, repro: str) -> bool:
    """Whether an accepted env resets and runs ``payload["steps"]`` random steps with finite,
    in-space outputs; a failure is tallied."""
    case, steps = payload["case"], payload["steps"]
    cat = case["category"]
    rs = np.random.default_rng(payload["seed"])
    phase = "reset"
    note = " (and a value breaks its field's declared bounds or type)" if case["invalid"] else ""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            obs, info = env.reset(seed=payload["seed"])
            obs = np.asarray(obs)
            if not np.all(np.isfinite(obs)) or not env.observation_space.contains(obs):
                raise AssertionError(f"reset observation not finite or outside the space: {obs.tolist()}")
            for i in range(steps):
                phase = f"step {i}"
                out = env.step(rs.uniform(-1, 1, env.action_space.shape).astype(np.float32))
                problem = step_problem(env, out)
                if problem:
                    raise AssertionError(problem)
                if out[2] or out[3]:
                    env.reset()
    except AssertionError as exc:
        tally.fail(cat, "nonfinite_or_out_of_space", f"accepted at make, then {phase}: {exc}{note}"[:800],
                   repro)
        return False
    except Exception as exc:  # noqa: BLE001
        tally.fail(cat, f"{'reset' if phase == 'reset' else 'step'}_raised_{type(exc).__name__}",
                   f"accepted at make, then {phase}: {exc!r}{note}"[:800], repro)
        return False
    return True


