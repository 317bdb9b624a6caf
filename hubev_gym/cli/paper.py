"""``hubev-paper``: the paper's experiments, claim check and figures (:mod:`hubev_gym.tools.paper`)."""

from __future__ import annotations

import sys
from pathlib import Path

from hubev_gym.cli import CliParser, add_overwrite, cli, command_line
from hubev_gym.text_tables import plain_text
from hubev_gym.tools.outputs import check_output_dir
from hubev_gym.tools.paper import (
    BETTER,
    ablation,
    accel_sweep,
    check_claims,
    idle_model_table,
    markdown,
    run_scenarios,
    write_outputs,
)


@cli("hubev-paper")
def main(argv: list[str] | None = None) -> int:
    ap = CliParser(prog="hubev-paper",
                   description="Run the paper's two experiments and write a table next to "
                               "the paper's numbers, the claim check and the figures.")
    ap.add_argument("--out", type=Path, default=Path("runs/paper"),
                    help="output directory (default runs/paper); checked before the first run, refused "
                         "if not empty")
    add_overwrite(ap, "the outputs there")
    ap.add_argument("--no-figures", action="store_true", help="tables only")
    ap.add_argument("--no-sweep", action="store_true",
                    help="skip the acceleration sweep, the ablation and the idle-loss-model table")
    args = ap.parse_args(argv)
    check_output_dir(args.out, overwrite=args.overwrite)
    results = run_scenarios(progress=True)
    sweep = [] if args.no_sweep else accel_sweep(progress=True)
    rows = [] if args.no_sweep else ablation(progress=True)
    idle_rows = [] if args.no_sweep else idle_model_table(progress=True)
    claims = check_claims(results)
    write_outputs(results, claims, sweep, args.out, figures=not args.no_figures, ablation_rows=rows,
                  idle_rows=idle_rows, command=command_line("hubev-paper", argv))
    print(plain_text(markdown(results, claims, sweep, rows, idle_rows), better=BETTER))
    print(f"wrote {args.out / 'paper.md'}, {args.out / 'paper.json'} and the figures under {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
