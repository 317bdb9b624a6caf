"""Agents' benchmarks: ``hubev-bench-train`` (training throughput) and ``hubev-bench-policy``
(per-step compute of a saved policy).

    hubev-bench-train --algos sac ppo --timesteps 10000
    hubev-bench-policy                      # every shipped model: torch predict vs the compiled path

Trains each algorithm with its shipped hyper-parameters (``configs/agents/<algo>.yaml``) on
``HubEV-Random-v0`` for ``--timesteps`` env steps, without validation or periodic checkpoints, and
prints env steps per second of training and the share of the trainer's wall time spent inside the env
(``step`` + ``reset``, timed by :class:`agents.train.EnvTimer`; in-process envs). Off-policy
warm-up (``learning_starts``) is cut to ``--learning-starts`` so the figure is the steady state.
``--profile`` runs the first algorithm under cProfile once and prints where the time goes.

``--scaling`` prints, in one run, ``hubev-bench --scaling``'s table (env steps/s against the
number of envs: the batched env, Gymnasium sync and async) with SB3's ``DummyVecEnv`` added, then
PPO's training throughput and env share of wall time at the shipped config with each ``vec_env``
(``dummy``, ``subproc``, ``batched``) for ``--ppo-timesteps`` steps.

``hubev-bench-policy`` times one ``act(obs)`` of a saved model (:class:`agents.sb3_policy.SB3Policy`,
normaliser included) on the observations of one env run, through SB3's ``predict`` on one torch
thread and through the compiled path (:mod:`agents.fast_mlp`, one thread, no BLAS), interleaved
call by call so machine load hits both alike.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from agents.config import VEC_ENVS
from agents.train import train
from hubev_gym.config import ConfigError
from hubev_gym.tools.bench_scaling import (
    Vectorisation,
    gym_vectorisations,
)


def bench_training(algo: str, timesteps: int, env_id: str = "HubEV-Random-v0", learning_starts: int = 500,
                   threads: int = 1, vec_env: str | None = None) -> dict:
    """One short training run (``vec_env``: override the config's); returns ``training.json``'s
    summary."""
    overrides: dict = {"eval_freq": 0, "save_freq": 0}
    if vec_env is not None:
        overrides["vec_env"] = vec_env
    if algo in ("sac", "td3"):
        overrides["learning_starts"] = learning_starts
    with tempfile.TemporaryDirectory() as tmp:
        return train(algo, env_id, timesteps=timesteps, out=Path(tmp) / algo, progress=False,
                     threads=threads, overrides=overrides, eta=False).summary


def _dummy_vec_env(env_id: str, n: int, seed: int):
    """SB3's ``make_vec_env`` with ``DummyVecEnv`` (each env in Monitor, as SB3 users get it), reset."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv

    venv = make_vec_env(env_id, n_envs=n, seed=seed, vec_env_cls=DummyVecEnv)
    venv.reset()
    return venv.step, venv.close


def scaling_vectorisations(env_id: str, async_max: int) -> list[Vectorisation]:
    """hubev-bench's rows with SB3's DummyVecEnv after the batched env."""
    rows = gym_vectorisations(env_id, async_max)
    return [rows[0], Vectorisation("SB3 DummyVecEnv", _dummy_vec_env), *rows[1:]]


def bench_ppo_vectorisations(timesteps: int, env_id: str, threads: int = 1) -> dict[str, dict | str]:
    """PPO at the shipped config (``configs/agents/ppo.yaml``) for ``timesteps`` env steps with
    each ``vec_env``: its summary, or why it cannot run (the batched env not registered)."""
    out: dict[str, dict | str] = {}
    for vec_env in VEC_ENVS:
        try:
            out[vec_env] = bench_training("ppo", timesteps, env_id, threads=threads, vec_env=vec_env)
        except ConfigError as exc:
            out[vec_env] = f"n/a ({exc})"
    return out


def format_ppo(results: dict[str, dict | str]) -> str:
    lines = [f"{'PPO (shipped config), vec_env':<30} {'n_envs':>6} {'env steps':>9} {'wall s':>7} "
             f"{'steps/s':>8} {'env share':>9}"]
    for vec_env, s in results.items():
        if isinstance(s, str):
            lines.append(f"{vec_env:<30} {'n/a (not registered)' if 'no batched' in s else s}")
            continue
        share = s["env_share_of_wall_time"]
        lines.append(f"{vec_env:<30} {s['n_envs']:>6d} {s['timesteps']:>9d} {s['wall_time_s']:>7.1f} "
                     f"{s['env_steps_per_s']:>8.0f} {'-' if share is None else f'{share:.1%}':>9}")
    return "\n".join(lines)


def bench_policy(model: str | Path, steps: int = 2000, env_id: str = "HubEV-Random-v0",
                 seed: int = 0) -> dict:
    """Wall time of one ``act(obs)`` of the saved ``model`` through SB3's torch ``predict``
    (``inference="torch"``) and through the compiled path, on the ``steps`` observations of a run of
    ``env_id`` (the NumPy policy acting, reset at each episode end) after 50 untimed calls each.

    Returns ``{"model", "algorithm", "layers"`` (widths, input first), ``"inference"`` (the path
    the default policy takes), ``"torch_median_us"``, ``"torch_p95_us"``, ``"numpy_median_us"``,
    ``"numpy_p95_us"``, ``"speedup"`` (torch / NumPy medians), ``"max_abs_diff"`` (largest
    action difference between the paths)}``; the NumPy figures are NaN for a network that stays
    on torch.
    """
    import gymnasium as gym

    import hubev_gym  # noqa: F401  (registers the ids)
    from agents.sb3_policy import SB3Policy
    from hubev_gym.tools.evaluation import policy_env_kwargs

    if steps < 1:
        raise ValueError(f"steps = {steps}: must be >= 1")
    env = gym.make(env_id, **policy_env_kwargs(str(model)))
    fast, slow = SB3Policy(model, env), SB3Policy(model, env, inference="torch")
    actor = fast if fast.inference == "numpy" else slow
    observations = []
    obs, _ = env.reset(seed=seed)
    while len(observations) < steps:
        observations.append(obs)
        obs, _, term, trunc, _ = env.step(actor.act(obs))
        if term or trunc:
            obs, _ = env.reset()
    for o in observations[:50]:  # warm-up: lazy imports, allocator, caches
        slow.act(o), fast.act(o)
    perf = time.perf_counter_ns
    t_torch, t_numpy, diff = np.empty(steps), np.empty(steps), 0.0
    for i, o in enumerate(observations):
        t0 = perf()
        a_torch = slow.act(o)
        t1 = perf()
        a_numpy = fast.act(o)
        t2 = perf()
        t_torch[i], t_numpy[i] = t1 - t0, t2 - t1
        diff = max(diff, float(np.max(np.abs(a_numpy - a_torch))))
    layers = fast.numpy_actor.layer_widths if fast.inference == "numpy" else []
    nan = float("nan")
    out = {"model": str(model), "algorithm": fast.algorithm, "layers": layers, "inference": fast.inference,
           "torch_median_us": float(np.median(t_torch)) * 1e-3,
           "torch_p95_us": float(np.percentile(t_torch, 95)) * 1e-3,
           "numpy_median_us": nan, "numpy_p95_us": nan, "speedup": nan, "max_abs_diff": nan}
    if fast.inference == "numpy":
        out.update(numpy_median_us=float(np.median(t_numpy)) * 1e-3,
                   numpy_p95_us=float(np.percentile(t_numpy, 95)) * 1e-3, max_abs_diff=diff)
        out["speedup"] = out["torch_median_us"] / out["numpy_median_us"]
    return out
