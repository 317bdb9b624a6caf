"""``hubev-fuzz``: the fault campaign (:mod:`hubev_gym.tools.fuzz`)."""

from __future__ import annotations

import sys

from hubev_gym.cli import CliParser, cli
from hubev_gym.tools.fuzz import (
    CASE_TIMEOUT_S,
    DEFAULT_ARTEFACT_BOUNDS,
    DEFAULT_ARTEFACTS,
    SOAK_GROWTH_LIMIT_MB,
    format_report,
    replay,
    run_campaign,
    soak,
)
from hubev_gym.tools.outputs import atomic_write_json


@cli("hubev-fuzz")
def main(argv: list[str] | None = None) -> int:
    ap = CliParser(
        prog="hubev-fuzz",
        description="The permanent fault campaign: fuzzed actions on every env id x action mode "
        "(random, bang-bang, edge, huge, NaN/inf, wrong shapes and dtypes), fuzzed gym.make "
        "configurations (each in a worker killed at --timeout), determinism comparisons, and "
        "hostile or careless-user files (datasets, run folders, model zips, YAML, values at and "
        "past every bound, a full disk) given to the real commands as subprocesses. "
        "Prints the counts tried, passed and failed per category and the first failures with a "
        "reproducer; exit status 1 if any case failed. The invariants are listed in the module "
        "docstring of hubev_gym/tools/fuzz/.")
    ap.add_argument("--steps", type=int, default=2000, help="action steps, over every id x action mode")
    ap.add_argument("--configs", type=int, default=60, help="generated gym.make configurations")
    ap.add_argument("--seed", type=int, default=0, help="seed of the draws (same seed -> same cases)")
    ap.add_argument("--ids", nargs="+", default=None, help="env ids (default: every HubEV id)")
    ap.add_argument("--modes", nargs="+", default=None, help="action modes (default: all)")
    ap.add_argument("--determinism", type=int, default=12, help="determinism comparisons")
    ap.add_argument("--config-steps", type=int, default=20, help="steps per accepted config")
    ap.add_argument("--timeout", type=float, default=30.0, help="wall time per config [s] (a hang)")
    _add_artefact_arguments(ap)
    ap.add_argument("--workers", type=int, default=None, help="worker processes (default: CPUs, <= 4)")
    ap.add_argument("--soak", type=int, default=0, metavar="STEPS",
                    help=f"also a memory soak of STEPS random steps on HubEV-Random-v0 (fails above "
                         f"{SOAK_GROWTH_LIMIT_MB:g} MB of growth after the first 10 %%)")
    ap.add_argument("--show", type=int, default=12, help="failures printed (one per kind)")
    ap.add_argument("--json", default=None, help="write the whole report to this JSON file")
    ap.add_argument("--replay", default=None, help="rerun one action program (JSON, as printed)")
    args = ap.parse_args(argv)
    if args.replay:
        return replay(args.replay)
    for name in ("steps", "configs", "determinism", "config_steps", "soak", "artefacts", "artefact_bounds",
                 "artefact_steps"):
        if getattr(args, name) < 0:
            ap.error(f"--{name.replace('_', '-')} must be >= 0")
    for name in ("timeout", "artefact_timeout"):
        if getattr(args, name) <= 0:
            ap.error(f"--{name.replace('_', '-')} must be > 0")
    report = run_campaign(args.steps, args.configs, args.seed, args.ids, args.modes, args.determinism,
                          args.config_steps, args.timeout, args.workers, progress=True,
                          artefacts=args.artefacts, artefact_bounds=args.artefact_bounds,
                          artefact_steps=args.artefact_steps, artefact_timeout=args.artefact_timeout,
                          artefact_cases=args.artefact_case)
    print(format_report(report, args.show))
    failed = sum(report["failed"].values()) > 0
    if args.soak:
        report["soak"] = soak(args.soak, args.seed)
        r = report["soak"]
        print(f"soak: {r['steps']} steps, {r['episodes']} episodes on HubEV-Random-v0, resident memory "
              f"{r['rss_mb_at_10pct']:.1f} MB after 10 % -> {r['rss_mb_end']:.1f} MB at the end "
              f"({r['growth_mb']:+.1f} MB): {'passed' if r['passed'] else 'FAILED'}")
        failed = failed or not r["passed"]
    if args.json:
        atomic_write_json(args.json, report, default=repr)
    return 1 if failed else 0


def _add_artefact_arguments(ap: CliParser) -> None:
    ap.add_argument("--artefacts", type=int, default=DEFAULT_ARTEFACTS, metavar="N",
                    help="artefact cases, each a command run on a hostile file (every kind once, then "
                         "more variants; 0: none, and no genuine artefacts are made)")
    ap.add_argument("--artefact-bounds", type=int, default=DEFAULT_ARTEFACT_BOUNDS, metavar="K",
                    help="fields of the bounds sweep, a seeded sample (all of them if K is large; 0: none)")
    ap.add_argument("--artefact-steps", type=int, default=20, metavar="N",
                    help="reference-policy steps per value of the bounds sweep")
    ap.add_argument("--artefact-case", action="append", default=None, metavar="NAME",
                    help="run only the artefact cases whose name starts with NAME (repeatable; the names "
                         "are printed with each failure)")
    ap.add_argument("--artefact-timeout", type=float, default=CASE_TIMEOUT_S, metavar="S",
                    help="wall time per artefact command [s] (a hang: its process group is killed)")


if __name__ == "__main__":
    sys.exit(main())
