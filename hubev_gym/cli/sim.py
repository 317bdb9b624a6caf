"""``hubev-sim``: one closed-loop episode of a scenario with a named allocation
(:mod:`hubev_gym.tools.sim`)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

from hubev_gym.cli import CliParser, add_overwrite, cli, command_line
from hubev_gym.config import config_dir, config_names, load_scenario
from hubev_gym.registry import make_torque_policy
from hubev_gym.simulation import ClosedLoop
from hubev_gym.tools.outputs import OutputSet, check_output_dir
from hubev_gym.tools.sim import allocation_names, format_metrics


@cli("hubev-sim")
def main(argv: list[str] | None = None) -> int:
    scenarios = config_names("scenarios")
    ap = CliParser(
        prog="hubev-sim",
        description="Run one closed-loop episode of a scenario with a named torque allocation; print "
                    "the episode metrics, optionally write history.csv and metrics.json.",
        epilog=f"scenarios in {config_dir() / 'scenarios'}: {', '.join(scenarios)}")
    ap.add_argument("--scenario", default="dlc_low_mu",
                    help="scenario name (listed below) or a YAML path (default dlc_low_mu)")
    ap.add_argument("--allocation", default="uniform", metavar="NAME",
                    help=f"a registered torque policy ({', '.join(allocation_names())}; default uniform, "
                         "the paper's even split)")
    ap.add_argument("--no-mpc", action="store_true", help="no upper-layer yaw moment (ΔM_z = 0)")
    ap.add_argument("--out", type=Path, default=None, metavar="DIR",
                    help="directory for history.csv, metrics.json and manifest.json (default: none "
                         "written); checked before the run, refused if not empty")
    add_overwrite(ap, "the files of the run there")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    setup = load_scenario(args.scenario)
    loop = ClosedLoop(setup, upper_layer="none" if args.no_mpc else "mpc", record=args.out is not None)
    policy = make_torque_policy(args.allocation, loop, role="allocation")
    if args.out is not None:
        check_output_dir(args.out, overwrite=args.overwrite)
    metrics = loop.run(policy, progress=not args.no_progress)
    print(f"scenario {setup.scenario.name}, allocation {args.allocation}, "
          f"upper layer {'none' if args.no_mpc else 'mpc'}")
    print(format_metrics(metrics))
    if args.out is not None:
        with OutputSet(args.out, command=command_line("hubev-sim", argv)) as staged:
            loop.write_csv(staged.dir / "history.csv")
            (staged.dir / "metrics.json").write_text(json.dumps(metrics, indent=2))
            staged.commit()
        print(f"wrote {args.out / 'history.csv'} and {args.out / 'metrics.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
