"""``hubev-sim``: run one closed-loop episode of a scenario with a named allocation.

    hubev-sim --scenario dlc_low_mu --allocation uniform [--no-mpc] [--out DIR]

Prints the episode metrics (:mod:`hubev_gym.metrics`) and writes ``DIR/history.csv`` (one row per
control step) and ``DIR/metrics.json``.
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from tqdm import tqdm

from hubev_gym.params import CONFIG_DIR, ConfigError, load_scenario
from hubev_gym.simulation import AllocationContext, ClosedLoop
from hubev_gym.text_tables import HelpFormatter

# allocation name -> "module:function"; named as strings so hubev_gym never imports baselines
ALLOCATIONS = {"uniform": "baselines.uniform:uniform_torques"}


def resolve_allocation(name: str) -> Callable[[AllocationContext], np.ndarray]:
    """Import the allocation function registered under ``name``."""
    if name not in ALLOCATIONS:
        raise ValueError(f"unknown allocation {name!r} (known: {', '.join(ALLOCATIONS)})")
    module, func = ALLOCATIONS[name].split(":")
    return getattr(importlib.import_module(module), func)


def run_episode(loop: ClosedLoop, allocate: Callable[[AllocationContext], np.ndarray],
                progress: bool = False) -> dict:
    """Run ``loop`` from reset to termination with ``allocate``; return the episode metrics."""
    ctx = loop.reset()
    bar = tqdm(total=loop.max_steps, unit="step", disable=not progress, leave=False)
    while not loop.done:
        t0 = time.perf_counter()
        torques = allocate(ctx)
        ctx = loop.step(torques, allocation_time_s=time.perf_counter() - t0)
        bar.update(1)
    bar.close()
    return loop.episode_metrics()


def format_metrics(metrics: dict) -> str:
    width = max(len(k) for k in metrics)
    lines = []
    for k, v in metrics.items():
        text = f"{v:.4g}" if isinstance(v, float) and math.isfinite(v) else str(v)
        lines.append(f"{k:<{width}}  {text}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    scenarios = sorted(p.stem for p in (CONFIG_DIR / "scenarios").glob("*.yaml"))
    ap = argparse.ArgumentParser(formatter_class=HelpFormatter,
        prog="hubev-sim",
        description="Run one closed-loop episode of a scenario with a named torque allocation; print "
                    "the episode metrics, optionally write history.csv and metrics.json.",
        epilog=f"scenarios in {CONFIG_DIR / 'scenarios'}: {', '.join(scenarios)}")
    ap.add_argument("--scenario", default="dlc_low_mu",
                    help="scenario name in configs/scenarios or a YAML path (default dlc_low_mu)")
    ap.add_argument("--allocation", default="uniform", choices=sorted(ALLOCATIONS),
                    help="torque allocation (default: uniform, the paper's even split)")
    ap.add_argument("--no-mpc", action="store_true", help="no upper-layer yaw moment (ΔM_z = 0)")
    ap.add_argument("--out", type=Path, default=None, metavar="DIR",
                    help="directory for history.csv and metrics.json (default: none written)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    args = ap.parse_args(argv)
    try:
        setup = load_scenario(args.scenario)
    except ConfigError as exc:
        print(f"hubev-sim: {exc}", file=sys.stderr)
        return 2
    loop = ClosedLoop(setup, upper_layer="none" if args.no_mpc else "mpc", record=args.out is not None)
    metrics = run_episode(loop, resolve_allocation(args.allocation), progress=not args.no_progress)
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
