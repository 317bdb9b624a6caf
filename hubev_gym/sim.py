"""``hubev-sim``: run one closed-loop episode of a scenario with a named allocation.

    hubev-sim --scenario dlc_low_mu --allocation uniform [--no-mpc] [--out DIR]

The allocation is any registered torque policy (:mod:`hubev_gym.registry`: ``uniform``,
``reference``, ... and what plugins add), run on the bare closed loop without an env.

Prints the episode metrics (:mod:`hubev_gym.metrics`) and writes ``DIR/history.csv`` (one row per
control step) and ``DIR/metrics.json``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from hubev_gym.params import ConfigError, config_dir, config_names, load_scenario
from hubev_gym.policy import is_torque_policy
from hubev_gym.registry import make_torque_policy, policy_names, policy_registry
from hubev_gym.simulation import ClosedLoop
from hubev_gym.text_tables import HelpFormatter


def allocation_names() -> tuple[str, ...]:
    """Registered policies that run on a bare closed loop (their class has ``allocate``)."""
    out = []
    for name in policy_names():
        try:
            factory = policy_registry[name].load()
        except ConfigError:
            continue
        if not isinstance(factory, type) or is_torque_policy(factory):
            out.append(name)
    return tuple(out)


def format_metrics(metrics: dict) -> str:
    width = max(len(k) for k in metrics)
    lines = []
    for k, v in metrics.items():
        text = f"{v:.4g}" if isinstance(v, float) and math.isfinite(v) else str(v)
        lines.append(f"{k:<{width}}  {text}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    scenarios = config_names("scenarios")
    ap = argparse.ArgumentParser(formatter_class=HelpFormatter,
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
                    help="directory for history.csv and metrics.json (default: none written)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    try:
        setup = load_scenario(args.scenario)
        loop = ClosedLoop(setup, upper_layer="none" if args.no_mpc else "mpc", record=args.out is not None)
        policy = make_torque_policy(args.allocation, loop, role="allocation")
    except ConfigError as exc:
        print(f"hubev-sim: {exc}", file=sys.stderr)
        return 2
    metrics = loop.run(policy, progress=not args.no_progress)
    print(f"scenario {setup.scenario.name}, allocation {args.allocation}, "
          f"upper layer {'none' if args.no_mpc else 'mpc'}")
    print(format_metrics(metrics))
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        csv = loop.write_csv(args.out / "history.csv")
        (args.out / "metrics.json").write_text(json.dumps(metrics, indent=2))
        print(f"wrote {csv} and {args.out / 'metrics.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
