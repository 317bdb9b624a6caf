"""Training throughput benchmark: ``hubev-bench-train``.

    hubev-bench-train --algos sac ppo --timesteps 10000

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
"""

from __future__ import annotations

import cProfile
import io
import pstats
import sys
import tempfile
from pathlib import Path

from agents.config import ALGOS, VEC_ENVS
from agents.extras import TRAINING_MODULES, require_rl
from agents.train import train
from hubev_gym.bench_scaling import (
    Vectorisation,
    add_scaling_arguments,
    bench_scaling,
    check_scaling_arguments,
    format_scaling,
    gym_vectorisations,
)
from hubev_gym.cli import CliParser, cli
from hubev_gym.params import ConfigError, config_dir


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


@cli("hubev-bench-train")
def main(argv: list[str] | None = None) -> int:
    ap = CliParser(
        prog="hubev-bench-train",
        description="Training throughput: train each algorithm with its shipped hyper-parameters "
                    f"({config_dir() / 'agents'}/<algo>.yaml) for --timesteps env steps, without "
                    "validation or periodic checkpoints, and print env steps per second and the share of the "
                    "trainer's wall time spent inside the env (step + reset, in-process envs). The "
                    "off-policy warm-up (learning_starts) is cut to --learning-starts so the figure is "
                    "the steady state.")
    ap.add_argument("--algos", nargs="+", choices=ALGOS, default=["sac", "ppo"],
                    help="algorithms, one run each (default: sac ppo)")
    ap.add_argument("--timesteps", type=int, default=10_000, metavar="N",
                    help="env steps per run (default 10000; PPO rounds up to whole rollouts)")
    ap.add_argument("--env", default="HubEV-Random-v0", help="env id (default: HubEV-Random-v0)")
    ap.add_argument("--learning-starts", type=int, default=500, metavar="N",
                    help="off-policy warm-up steps without gradient steps (default 500)")
    ap.add_argument("--threads", type=int, default=1, metavar="N", help="torch threads (default 1)")
    ap.add_argument("--profile", action="store_true",
                    help="run the first algorithm under cProfile and print where the time goes")
    add_scaling_arguments(ap)
    ap.add_argument("--ppo-timesteps", type=int, default=8192, metavar="N",
                    help="--scaling: env steps of each PPO run (default 8192, two rollouts of 8 × 512)")
    args = ap.parse_args(argv)
    require_rl("training", TRAINING_MODULES)
    if args.scaling:
        check_scaling_arguments(args)
        if args.ppo_timesteps < 1:
            raise ValueError(f"--ppo-timesteps {args.ppo_timesteps}: must be >= 1")
        env_id = args.scaling_env
        table = bench_scaling(env_id, scaling_vectorisations(env_id, args.async_max), args.ns, args.env_steps)
        print(format_scaling(table, env_id))
        print()
        print(format_ppo(bench_ppo_vectorisations(args.ppo_timesteps, env_id, args.threads)))
        return 0
    print(f"{'algo':<5} {'env steps':>9} {'wall s':>7} {'steps/s':>8} {'env share':>9}")
    for i, algo in enumerate(args.algos):
        prof = cProfile.Profile() if args.profile and i == 0 else None
        if prof is not None:
            prof.enable()
        s = bench_training(algo, args.timesteps, args.env, args.learning_starts, args.threads)
        if prof is not None:
            prof.disable()
        print(f"{algo:<5} {s['timesteps']:>9d} {s['wall_time_s']:>7.1f} {s['env_steps_per_s']:>8.0f} "
              f"{s['env_share_of_wall_time']:>9.1%}")
        if prof is not None:
            buf = io.StringIO()
            pstats.Stats(prof, stream=buf).sort_stats("cumulative").print_stats(18)
            print(buf.getvalue())
    return 0


if __name__ == "__main__":
    sys.exit(main())
