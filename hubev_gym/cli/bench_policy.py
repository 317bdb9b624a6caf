"""``hubev-bench-policy``: per-step compute of saved policies (:mod:`agents.bench`)."""

from __future__ import annotations

import sys
from pathlib import Path

from agents import pretrained_dir
from agents.bench import bench_policy
from agents.extras import require_rl
from hubev_gym.cli import CliParser, cli


@cli("hubev-bench-policy")
def main(argv: list[str] | None = None) -> int:
    ap = CliParser(
        prog="hubev-bench-policy",
        description="Per-step compute of saved SB3 policies: microseconds per act(obs) (normaliser "
                    "included) through SB3's predict on one torch thread and through the compiled path "
                    "(agents/fast_mlp.py), interleaved call by call on the observations of one env run; "
                    "and the largest action difference between the two.")
    ap.add_argument("--models", nargs="+", metavar="ZIP",
                    help=f"model files (default: every model.zip under {pretrained_dir()})")
    ap.add_argument("--steps", type=int, default=2000, metavar="N",
                    help="timed calls per path (default 2000)")
    ap.add_argument("--env", default="HubEV-Random-v0", help="env id of the run (default: HubEV-Random-v0)")
    args = ap.parse_args(argv)
    require_rl("timing SB3 policies")
    models = args.models or [str(p) for p in sorted(pretrained_dir().glob("**/model.zip"))]
    if not models:
        raise ValueError(f"no model.zip under {pretrained_dir()}: pass --models")
    print(f"{'model':<28} {'algo':<4} {'layers':<16} {'torch us':>8} {'p95':>6} {'numpy us':>8} {'p95':>6} "
          f"{'speed-up':>8} {'max |da|':>9}")
    for model in models:
        r = bench_policy(model, args.steps, args.env)
        name = f"{Path(model).parent.name}/{Path(model).stem}"
        layers = "-".join(map(str, r["layers"])) or "(torch only)"
        print(f"{name:<28} {r['algorithm']:<4} {layers:<16} {r['torch_median_us']:>8.1f} "
              f"{r['torch_p95_us']:>6.1f} {r['numpy_median_us']:>8.1f} {r['numpy_p95_us']:>6.1f} "
              f"{r['speedup']:>7.1f}x {r['max_abs_diff']:>9.1e}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
