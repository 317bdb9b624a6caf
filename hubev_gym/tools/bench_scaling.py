"""``hubev-bench --scaling``: env steps per second against the number of envs N, per vectorisation.

A *vectorisation* builds N copies of an env id behind one batched ``step``: the id's batched
vector env (``gym.make_vec(..., vectorization_mode="vector_entry_point")``, "n/a (not
registered)" while the id has none), Gymnasium's ``SyncVectorEnv`` (in-process, one env after the
other) and ``AsyncVectorEnv`` (a worker process per env, capped at ``async_max`` envs: each worker
imports hubev_gym and loads its kernels, and on C cores more workers than cores add only start-up
time and context switches). ``hubev-bench-train --scaling`` adds SB3's ``DummyVecEnv`` and PPO's
training throughput (:mod:`agents.bench`), through :func:`bench_scaling` with its own rows.

Each cell: build and reset the N envs, take ``WARMUP_BATCHES`` batched steps untimed (kernels
already compiled by an in-process warm-up env, workers loading theirs from the cache), then time
``max(ceil(env_steps / N), MIN_BATCHES)`` batched steps with a zero action (every motor off) or
with uniform random actions; env steps/s = N × batches / wall time. Episode ends reset inside the
timed steps, as in training.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

NS = (1, 4, 16, 64, 256)
ASYNC_MAX = 16
WARMUP_BATCHES = 3
MIN_BATCHES = 10
ACTIONS = ("zero", "random")


@dataclass(frozen=True)
class Vectorisation:
    """One way to batch N envs. ``make(env_id, n, seed)`` returns ``(step, close)``: ``step(actions)``
    takes actions shaped ``(n, *single_action_shape)``, the envs already reset (with seeds ``seed +
    i``). ``unavailable`` says why there is no row (then ``make`` is never called); ``max_n`` caps N."""

    name: str
    make: Callable[[str, int, int], tuple[Callable[[np.ndarray], Any], Callable[[], None]]]
    max_n: int | None = None
    unavailable: str | None = None


def _gym_vector(mode: str) -> Callable:
    def make(env_id: str, n: int, seed: int):
        import gymnasium as gym

        venv = gym.make_vec(env_id, num_envs=n, vectorization_mode=mode)
        venv.reset(seed=seed)
        return venv.step, venv.close

    return make


def gym_vectorisations(env_id: str, async_max: int = ASYNC_MAX) -> list[Vectorisation]:
    """The batched env (or why not), Gymnasium's SyncVectorEnv and AsyncVectorEnv (N <= ``async_max``)."""
    import gymnasium as gym

    import hubev_gym  # noqa: F401  (registers the ids)

    batched = None if gym.spec(env_id).vector_entry_point is not None else "n/a (not registered)"
    return [Vectorisation("batched (vector_entry_point)", _gym_vector("vector_entry_point"),
                          unavailable=batched),
            Vectorisation("gymnasium SyncVectorEnv", _gym_vector("sync")),
            Vectorisation("gymnasium AsyncVectorEnv", _gym_vector("async"), max_n=async_max)]


def warm_up(env_id: str) -> None:
    """Compile (or load) every kernel in this process: one env, reset, a few steps."""
    import gymnasium as gym

    import hubev_gym  # noqa: F401

    env = gym.make(env_id)
    env.reset(seed=0)
    for _ in range(WARMUP_BATCHES):
        env.step(env.action_space.sample())
    env.close()


def _time_cell(step: Callable[[np.ndarray], Any], n: int, low: np.ndarray, high: np.ndarray,
               action: str, env_steps: int, seed: int) -> float:
    """Env steps per second of ``step`` over N envs (module docstring)."""
    rng = np.random.default_rng(seed)
    zero = np.zeros((n, *low.shape), np.float32)

    def act() -> np.ndarray:
        return zero if action == "zero" else rng.uniform(low, high, zero.shape).astype(np.float32)

    for _ in range(WARMUP_BATCHES):
        step(act())
    batches = max(math.ceil(env_steps / n), MIN_BATCHES)
    t0 = time.perf_counter()
    for _ in range(batches):
        step(act())
    return n * batches / (time.perf_counter() - t0)


def bench_scaling(env_id: str, vectorisations: Sequence[Vectorisation], ns: Sequence[int] = NS,
                  env_steps: int = 4096, seed: int = 0) -> dict[str, dict[str, dict[int, float | str]]]:
    """``{vectorisation: {action: {N: env steps/s, or why not (str)}}}`` for ``action`` in
    :data:`ACTIONS`. In-process kernels are warmed up first; each N is built once for both actions."""
    import gymnasium as gym

    warm_up(env_id)
    space = gym.make(env_id).action_space
    low, high = space.low.astype(np.float32), space.high.astype(np.float32)
    out: dict[str, dict[str, dict[int, float | str]]] = {}
    for vec in vectorisations:
        rows = out.setdefault(vec.name, {a: {} for a in ACTIONS})
        for n in ns:
            if vec.unavailable or (vec.max_n is not None and n > vec.max_n):
                for a in ACTIONS:
                    rows[a][n] = vec.unavailable or f"- (N > {vec.max_n})"
                continue
            step, close = vec.make(env_id, n, seed)
            try:
                for a in ACTIONS:
                    rows[a][n] = _time_cell(step, n, low, high, a, env_steps, seed)
            finally:
                close()
    return out


def format_scaling(table: dict[str, dict[str, dict[int, float | str]]], env_id: str) -> str:
    """The table as text: a row per vectorisation and action, a column per N (env steps/s)."""
    ns = sorted({n for rows in table.values() for cells in rows.values() for n in cells})
    names = [f"{name}, {a} action" for name, rows in table.items() for a in rows]
    width = max(len(s) for s in [*names, "vectorisation"])
    head = f"{'env steps/s on ' + env_id:<{width}}" + "".join(f"  {'N=' + str(n):>20}" for n in ns)
    lines = [head]
    for name, rows in table.items():
        for a, cells in rows.items():
            text = [f"{v:,.0f}" if isinstance(v, float) else v for v in (cells[n] for n in ns)]
            lines.append(f"{name + ', ' + a + ' action':<{width}}" + "".join(f"  {t:>20}" for t in text))
    return "\n".join(lines)


def add_scaling_arguments(ap: Any) -> None:
    """The ``--scaling`` options shared by ``hubev-bench`` and ``hubev-bench-train``."""
    ap.add_argument("--scaling", action="store_true",
                    help="env steps/s against the number of envs N per vectorisation (zero and random "
                         "actions), instead of the other figures")
    ap.add_argument("--ns", type=int, nargs="+", default=list(NS), metavar="N",
                    help=f"numbers of envs for --scaling (default {' '.join(map(str, NS))})")
    ap.add_argument("--env-steps", type=int, default=4096, metavar="N",
                    help=f"env steps timed per cell of --scaling (at least {MIN_BATCHES} batched steps; "
                         "default 4096)")
    ap.add_argument("--async-max", type=int, default=ASYNC_MAX, metavar="N",
                    help=f"largest N for AsyncVectorEnv (default {ASYNC_MAX}: a process per env, each "
                         "loading hubev_gym; beyond the core count only start-up time grows)")
    ap.add_argument("--scaling-env", default="HubEV-Random-v0", metavar="ID",
                    help="env id of --scaling (default HubEV-Random-v0, the training distribution)")


def check_scaling_arguments(args: Any) -> None:
    """ValueError naming the option for N or budgets below 1."""
    for name in ("env_steps", "async_max"):
        if getattr(args, name) < 1:
            raise ValueError(f"--{name.replace('_', '-')} {getattr(args, name)}: must be >= 1")
    if any(n < 1 for n in args.ns):
        raise ValueError(f"--ns {' '.join(map(str, args.ns))}: every N must be >= 1")
