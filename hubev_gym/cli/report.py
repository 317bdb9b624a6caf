"""``hubev-report``: the paper-style figures for any env and policies (:mod:`hubev_gym.tools.report`)."""

from __future__ import annotations

import sys
from pathlib import Path

from hubev_gym.cli import CliParser, add_overwrite, cli, command_line
from hubev_gym.registry import policy_names
from hubev_gym.tools.evaluation import add_trust_pickle_argument, parse_env_kwargs
from hubev_gym.tools.report import report


@cli("hubev-report")
def main(argv: list[str] | None = None) -> int:
    import hubev_gym  # noqa: F401  (registers the envs)

    ap = CliParser(
        prog="hubev-report",
        description="Paper-style figures (trajectory, yaw rate, sideslip, phase plane with kappa_c, wheel "
                    "torques, slip ratios, power loss and energy) for one env and any policies, one episode "
                    "each. Model files are loaded without unpickling anything (one that needs unpickling "
                    "is refused unless --trust-pickle).")
    ap.add_argument("--env", default="HubEV-DLC-LowMu-v0", help="env id (default HubEV-DLC-LowMu-v0)")
    ap.add_argument("--policies", nargs="+", default=["reference", "stability_only", "uniform", "no_control"],
                    help=f"baseline names ({', '.join(policy_names())}) and/or SB3 model paths "
                         "(.zip; they need the rl extra)")
    ap.add_argument("--seed", type=int, default=0, help="seed of the episode (default 0)")
    ap.add_argument("--env-kwarg", action="append", default=[], metavar="KEY=VALUE",
                    help="env option for every policy, repeatable")
    ap.add_argument("--out", type=Path, default=Path("runs/report"), metavar="DIR",
                    help="output directory (default runs/report); checked before the first episode, "
                         "refused if not empty")
    add_overwrite(ap, "the report there")
    add_trust_pickle_argument(ap)
    args = ap.parse_args(argv)
    paths = report(args.env, args.policies, args.out, args.seed, parse_env_kwargs(args.env_kwarg),
                   overwrite=args.overwrite, command=command_line("hubev-report", argv),
                   trust_pickle=args.trust_pickle)
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


if __name__ == "__main__":
    sys.exit(main())
