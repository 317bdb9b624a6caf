"""Fuzzed actions: the state fingerprint, the invariants of a step, the action programs
(:mod:`hubev_gym.tools.fuzz`)."""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import warnings
from typing import Any

import numpy as np

from hubev_gym.tools.fuzz.common import BAD_DTYPES, BAD_SHAPES, EDGE_VALUES, HUGE_VALUES, VALID_DTYPES, Tally


# ------------------------------------------------------------------------------- fingerprints
def _walk(obj: Any, h: Any, depth: int, seen: set) -> None:
    if isinstance(obj, np.ndarray):
        h.update(str(obj.dtype).encode() + str(obj.shape).encode())
        h.update(np.ascontiguousarray(obj).tobytes())
        return
    if isinstance(obj, (bool, int, float, str, bytes, np.generic)) or obj is None:
        h.update(repr(obj).encode())
        return
    if id(obj) in seen or depth <= 0 or callable(obj) and not hasattr(obj, "__dict__"):
        return
    seen.add(id(obj))
    if isinstance(obj, (list, tuple)):
        for item in obj:
            _walk(item, h, depth - 1, seen)
        return
    if isinstance(obj, dict):
        for key in sorted(obj, key=repr):
            h.update(repr(key).encode())
            _walk(obj[key], h, depth - 1, seen)
        return
    if isinstance(obj, np.random.Generator):
        h.update(repr(obj.bit_generator.state).encode())
        return
    fields = getattr(obj, "__dict__", None)
    if fields is None and hasattr(obj, "_fields"):  # named tuples
        fields = obj._asdict()
    if fields is None and dataclasses.is_dataclass(obj):
        fields = {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}
    if isinstance(fields, dict):
        for key in sorted(fields):
            if key in ("_renderer", "spec", "observation_space", "action_space"):
                continue
            h.update(key.encode())
            _walk(fields[key], h, depth - 1, seen)


def state_fingerprint(env: Any) -> str:
    """A hash of every array and number the env (and its wrappers) holds, with the RNG state."""
    h = hashlib.sha256()
    e = env
    while hasattr(e, "env"):  # wrappers: their counters (TimeLimit's elapsed steps; not the
        # passive checker's checked_* flags, which flip on the first call whatever it does)
        for key, value in sorted(vars(e).items()):
            if isinstance(value, (bool, int, float)) and not key.startswith("checked_"):
                h.update(f"{type(e).__name__}.{key}={value!r}".encode())
        e = e.env
    _walk(e, h, 6, set())
    if getattr(e, "_np_random", None) is not None:
        h.update(repr(e.np_random.bit_generator.state).encode())
    return h.hexdigest()


def step_problem(env: Any, out: tuple) -> str | None:
    """What is wrong with ``out``, the ``(obs, reward, terminated, truncated, info)`` of one
    ``env.step``: an observation not finite or outside ``env.observation_space``, a reward or
    ``info["cost"]`` not finite, flags not bool; None when nothing is."""
    obs, reward, terminated, truncated, info = out
    obs = np.asarray(obs)
    if not np.all(np.isfinite(obs)):
        return f"observation not finite: {obs.tolist()}"
    if not env.observation_space.contains(obs):
        return (f"observation outside observation_space (dtype {obs.dtype}, shape {obs.shape}, "
                f"min {obs.min()}, max {obs.max()})")
    if not isinstance(reward, (float, int, np.floating)) or not math.isfinite(float(reward)):
        return f"reward not finite: {reward!r}"
    cost = info.get("cost")
    if cost is None or not math.isfinite(float(cost)):
        return f"info['cost'] not finite: {cost!r}"
    if not isinstance(terminated, bool) or not isinstance(truncated, bool):
        return f"terminated/truncated not bool: {terminated!r}, {truncated!r}"
    return None


# ------------------------------------------------------------------------------------ actions
def action_program_strategy():
    """The hypothesis strategy of action programs (:func:`run_action_program`): ``{"seed": int,
    "segments": [1-8 segments]}``, a segment a dict of ``"kind"`` (``uniform``, ``bang``,
    ``bounds``, ``outside``, ``huge``, ``nonfinite``: actions of 4 entries; ``shape``, ``dtype``:
    malformed actions, :data:`BAD_SHAPES`, :data:`BAD_DTYPES`) and its parameters."""
    from hypothesis import strategies as st

    n = st.integers(1, 40)
    rng = st.integers(0, 2**32 - 1)
    finite = st.floats(allow_nan=False, allow_infinity=False)
    huge = st.lists(st.one_of(st.sampled_from(HUGE_VALUES), finite), min_size=4, max_size=4).flatmap(
        lambda v: st.tuples(st.just(v), st.integers(0, 3), st.sampled_from(HUGE_VALUES))).map(
        lambda t: {"kind": "huge", "values": [t[2] if i == t[1] else x for i, x in enumerate(t[0])]})
    nonfinite = st.tuples(st.lists(st.floats(allow_nan=True, allow_infinity=True), min_size=4, max_size=4),
                          st.integers(0, 3), st.sampled_from((math.nan, math.inf, -math.inf))).map(
        lambda t: {"kind": "nonfinite", "values": [t[2] if i == t[1] else x for i, x in enumerate(t[0])]})
    segment = st.one_of(
        st.fixed_dictionaries({"kind": st.just("uniform"), "n": n, "rng": rng,
                               "dtype": st.sampled_from(VALID_DTYPES)}),
        st.fixed_dictionaries({"kind": st.just("bang"), "n": n, "rng": rng}),
        st.fixed_dictionaries({"kind": st.just("bounds"), "n": n, "values": st.lists(
            st.one_of(st.sampled_from(EDGE_VALUES), st.floats(-1.0, 1.0)), min_size=4, max_size=4)}),
        st.fixed_dictionaries({"kind": st.just("outside"), "n": n, "rng": rng}),
        huge, nonfinite,
        st.fixed_dictionaries({"kind": st.just("shape"), "variant": st.sampled_from(BAD_SHAPES)}),
        st.fixed_dictionaries({"kind": st.just("dtype"), "variant": st.sampled_from(BAD_DTYPES),
                               "rng": rng}),
    )
    return st.fixed_dictionaries({"seed": st.integers(0, 2**31 - 1),
                                  "segments": st.lists(segment, min_size=1, max_size=8)})


def _bad_action(kind: str, variant: str, d: int, rs: np.random.Generator) -> Any:
    a = rs.uniform(-1.0, 1.0, d)
    if kind == "shape":
        return {"short": lambda: a[:-1], "long": lambda: np.append(a, 0.0),
                "scalar": lambda: np.float64(a[0]),
                "column": lambda: a.reshape(d, 1), "row": lambda: a.reshape(1, d),
                "empty": lambda: np.zeros(0), "ragged": lambda: [list(a[:1]), list(a[1:])]}[variant]()
    return {"complex_zero_imag": lambda: a.astype(complex), "complex": lambda: a + 0.5j,
            "str_numeric": lambda: np.array([str(x) for x in a]), "str_text": lambda: ["abc"] * d,
            "bytes": lambda: b"\x00" * d, "object_float": lambda: np.array(list(a), dtype=object),
            "object_none": lambda: np.array([None] * d, dtype=object), "dict": lambda: dict(enumerate(a)),
            }[variant]()


def _valid_action(seg: dict, d: int, rs: np.random.Generator) -> Any:
    kind = seg["kind"]
    if kind == "uniform":
        dt = seg["dtype"]
        if dt == "int":
            return rs.integers(-1, 2, d)
        a = rs.uniform(-1.0, 1.0, d)
        if dt == "list":
            return [float(x) for x in a]
        if dt == "tuple":
            return tuple(float(x) for x in a)
        return a.astype(dt)
    if kind == "bang":
        return rs.choice([-1.0, 1.0], d).astype(np.float32)
    if kind == "outside":
        return rs.uniform(-1e3, 1e3, d)
    return np.array(seg["values"][:d])  # bounds, huge


def _short(a: Any) -> str:
    if isinstance(a, np.ndarray):
        return f"np.array({a.tolist()!r}, dtype={a.dtype.name!r})"
    return repr(a)[:300]


def run_action_program(env_id: str, mode: str, program: dict, budget: int, tally: Tally,
                       env: Any = None) -> int:
    """Run one program on ``gym.make(env_id, action_mode=mode)``; returns the steps used."""
    import gymnasium as gym

    env = env if env is not None else gym.make(env_id, action_mode=mode)
    d = env.action_space.shape[0]
    run = _Program(env, env_id, mode, program, tally)
    env.reset(seed=run.seed)
    used = 0
    for seg in program["segments"]:
        rs = np.random.default_rng(seg.get("rng", 0))
        kind = seg["kind"]
        for _ in range(seg.get("n", 1)):
            if used >= budget:
                return used
            used += 1
            if kind in ("nonfinite", "shape", "dtype"):
                run.bad_step(seg, kind, d, rs)
            else:
                run.valid_step(seg, kind, d, rs)
    return used


class _Program:
    """One action program on one env: the episode and step it is at (for the messages), the
    tally, and the command that replays it."""

    def __init__(self, env: Any, env_id: str, mode: str, program: dict, tally: Tally):
        self.env, self.env_id, self.mode, self.tally = env, env_id, mode, tally
        self.seed = program["seed"]
        self.episode = self.step = 0
        spec = json.dumps({"id": env_id, "mode": mode, "program": program})
        self.repro = f"hubev-fuzz --replay '{spec}'"

    def where(self, action: Any) -> str:
        seed = self.seed + self.episode
        return (f"gym.make({self.env_id!r}, action_mode={self.mode!r}); reset(seed={seed}) "
                f"(episode {self.episode} of the program); step {self.step}: action {_short(action)}")

    def advance(self, done: bool) -> None:
        self.step += 1
        if done:
            self.episode += 1
            self.step = 0
            self.env.reset(seed=self.seed + self.episode)

    def bad_step(self, seg: dict, kind: str, d: int, rs: np.random.Generator) -> None:
        """A non-finite, wrong-shape or wrong-dtype action: it must be refused, leaving the state."""
        env, tally, repro = self.env, self.tally, self.repro
        if kind == "nonfinite":
            action = np.array(seg["values"][:d])
            if np.all(np.isfinite(action)):  # the bad entry fell beyond d
                action[0] = math.nan
            category, want = "actions.nonfinite", (ValueError,)
        else:
            action = _bad_action(kind, seg["variant"], d, rs)
            category = "actions.wrong_shape" if kind == "shape" else "actions.wrong_dtype"
            want = (ValueError, TypeError)
        before = state_fingerprint(env)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                out = env.step(action)
        except want as exc:
            msg = str(exc)
            if state_fingerprint(env) != before:
                tally.fail(category, "state_changed_by_refused_action", f"{self.where(action)}: "
                           f"{type(exc).__name__}({msg[:200]}) but the env state changed", repro)
            elif kind != "nonfinite" and "action" not in msg.lower():
                tally.fail(category, "unclear_error", f"{self.where(action)}: {type(exc).__name__}: "
                           f"{msg[:300]} (does not say it is the action)", repro)
            else:
                tally.ok(category)
            return
        except Exception as exc:  # noqa: BLE001 - the campaign counts it
            tally.fail(category, f"raised_{type(exc).__name__}", f"{self.where(action)}: {exc!r}"[:1000],
                       repro)
            return
        label = seg.get("variant", kind)
        tally.fail(category, f"accepted_{label}", f"{self.where(action)}: accepted (expected "
                   f"{' or '.join(w.__name__ for w in want)})", repro)
        self.advance(isinstance(out, tuple) and len(out) == 5 and bool(out[2] or out[3]))

    def valid_step(self, seg: dict, kind: str, d: int, rs: np.random.Generator) -> None:
        """A finite action of the right shape (maybe outside [-1, 1]): the step's invariants."""
        action = _valid_action(seg, d, rs)
        arr = np.asarray(action, dtype=float)
        outside = bool(np.any(np.abs(arr) > 1.0))
        category = {"huge": "actions.huge_finite", "outside": "actions.clipped"}.get(
            kind, "actions.clipped" if outside else "actions.valid")
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                out = self.env.step(action)
        except Exception as exc:  # noqa: BLE001
            kind_ = "huge_finite_rejected" if kind == "huge" else f"raised_{type(exc).__name__}"
            self.tally.fail(category, kind_, f"{self.where(action)}: {type(exc).__name__}: "
                            f"{str(exc)[:300]}", self.repro)
            return
        problem = step_problem(self.env, out)
        if problem is None and outside and not out[4].get("action_clipped", False):
            problem = "an entry outside [-1, 1] but info['action_clipped'] is not True"
        if problem is not None:
            self.tally.fail(category, "invariant", f"{self.where(action)}: {problem}", self.repro)
        else:
            self.tally.ok(category)
        self.advance(bool(out[2] or out[3]))


def task_actions(payload: dict) -> dict:
    """The worker task ``"actions"``: the action programs ``payload["programs"]`` run in turn (reseeded
    once all ran) on ``gym.make(payload["id"], action_mode=payload["mode"])`` until
    ``payload["budget"]`` steps are used; returns the :class:`Tally` as a dict."""
    import gymnasium as gym

    tally = Tally()
    env_id, mode, budget = payload["id"], payload["mode"], payload["budget"]
    try:
        env = gym.make(env_id, action_mode=mode)
    except Exception as exc:  # noqa: BLE001
        tally.fail("actions.valid", "make_failed", f"gym.make({env_id!r}, action_mode={mode!r}): {exc!r}",
                   f"gym.make({env_id!r}, action_mode={mode!r})")
        return tally.as_dict()
    used, k = 0, 0
    programs = payload["programs"]
    while used < budget and programs:
        program = dict(programs[k % len(programs)])
        if k >= len(programs):
            program["seed"] = (program["seed"] + 7919 * k) % 2**31
        used += run_action_program(env_id, mode, program, budget - used, tally, env)
        k += 1
    env.close()
    return tally.as_dict()


