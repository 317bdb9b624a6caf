"""``hubev-bench-train``: training throughput and the env's share of it (:mod:`agents.bench`)."""

from __future__ import annotations

import cProfile
import io
import pstats
import sys

from agents.bench import bench_ppo_vectorisations, bench_training, format_ppo, scaling_vectorisations
from agents.config import ALGOS
from agents.extras import TRAINING_MODULES, require_rl
from hubev_gym.cli import CliParser, cli
from hubev_gym.config import config_dir
from hubev_gym.tools.bench_scaling import (
    add_scaling_arguments,
    bench_scaling,
    check_scaling_arguments,
    format_scaling,
)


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
