"""``hubev-dataset``: expert datasets for behaviour cloning (:mod:`agents.dataset`)."""

from __future__ import annotations

import sys
from pathlib import Path

from agents.dataset import write_dataset
from hubev_gym.actions import ACTION_MODES
from hubev_gym.cli import CliParser, add_overwrite, cli, command_line
from hubev_gym.tools.evaluation import add_trust_pickle_argument, parse_env_kwargs


@cli("hubev-dataset")
def main(argv: list[str] | None = None) -> int:
    import hubev_gym  # noqa: F401  (registers the envs)
    from hubev_gym.registry import policy_names

    ap = CliParser(
        prog="hubev-dataset",
        description="Write rollouts of a policy as a Minari dataset (observations, the actions the env "
                    "was stepped with in the chosen action mode, rewards, terminations, costs, seeds), "
                    "for behaviour cloning and warm starts (hubev-train --init-from). With "
                    "safety_layer=asr the expert's own anti-slip stage is switched off: the env applies it.")
    ap.add_argument("--policy", required=True,
                    help=f"baseline name ({', '.join(policy_names())}) or a saved SB3 model (.zip)")
    ap.add_argument("--env", default="HubEV-Random-v0", help="env id (default HubEV-Random-v0)")
    ap.add_argument("--action-mode", choices=ACTION_MODES, default=None,
                    help="the env's action mode, the actions stored (default: the env's, or the model's)")
    ap.add_argument("--env-kwarg", action="append", default=[], metavar="KEY=VALUE",
                    help="env option, repeatable (e.g. safety_layer=asr)")
    ap.add_argument("--policy-kwarg", action="append", default=[], metavar="KEY=VALUE",
                    help="policy constructor option, repeatable (e.g. anti_slip=true, hysteresis_w=50)")
    ap.add_argument("--episodes", type=int, default=30, metavar="N", help="episodes (default 30)")
    ap.add_argument("--seed", type=int, default=0,
                    help="episode k is reset with SEED + k; training seeds only (default 0)")
    ap.add_argument("--out", type=Path, required=True, metavar="DIR",
                    help="the dataset directory (DIR/data is Minari's; MINARI_DATASETS_PATH is not used)")
    ap.add_argument("--dataset-id", default=None, metavar="ID",
                    help="Minari dataset id (default hubev/<policy>-<action mode>[-asr]-v0)")
    add_overwrite(ap, "the dataset there")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_trust_pickle_argument(ap)
    args = ap.parse_args(argv)
    env_kwargs = parse_env_kwargs(args.env_kwarg)
    if args.action_mode is not None:
        env_kwargs["action_mode"] = args.action_mode
    summary = write_dataset(args.out, args.policy, args.env, args.episodes, args.seed, env_kwargs,
                            parse_env_kwargs(args.policy_kwarg, "--policy-kwarg"), args.dataset_id,
                            args.overwrite, args.trust_pickle, not args.no_progress,
                            command_line("hubev-dataset", argv))
    print(f"wrote {summary['dataset_id']} to {summary['path']}: {summary['episodes']} episodes, "
          f"{summary['steps']} steps in {summary['wall_time_s']:.0f} s; completed "
          f"{summary['completed']:.0%}, mean motor loss {summary['motor_loss_kj']:.2f} kJ"
          + (f"; policy options {summary['policy_kwargs']}" if summary["policy_kwargs"] else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
