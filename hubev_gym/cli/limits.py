"""``hubev-limits``: limits found by search and the families' discriminating power.

**Limits** (:func:`find_limit`): a family's severity swept by bisection for the largest value a
policy passes, assuming pass/fail is monotone in it over the range (checked only at the ends: a
policy that fails the mildest value or passes the harshest is reported so). Each evaluation is
one deterministic episode (:func:`hubev_gym.tools.evaluation.evaluate`, seed 0). The severities
(:data:`SEVERITIES`):

==================  ==============================  ===========================================
severity            what is varied                  pass criterion
==================  ==============================  ===========================================
``esc_amplitude``   ``steering.amplitude_factor``   ``esc_pass`` (FMVSS 126 S5.2), left first
                    of the sine with dwell [× A]
``esc_amplitude_``  the same on μ = 0.5             ``esc_pass``
``mu05``
``near_limit``      the lane change's peak demand   ``near_limit_pass`` (completed, body in lane)
                    d [μ g] (road μ = a / (d g))
``split_mu``        the μ contrast Δμ = 0.8 − μ_low ``split_mu_pass`` (target speed, body in
                    of the launch [-]               lane)
``entry_speed``     the lane change's constant      ``near_limit_pass``
                    speed [km/h] on μ = 0.414
==================  ==============================  ===========================================

The result states the bracket [largest passed, smallest failed] and the search's resolution
(the bracket's width is at most it).

**Discriminating power** (:func:`discrimination`): each family's graded score
(``<prefix>score``, :func:`hubev_gym.criteria.family_score`) for each policy over ``seeds``
episodes, with the episode's initial speed drawn around the file's (env option
``initial_speed_noise_kmh``, 1 km/h; FMVSS 126 S7.9.2 allows 80 ± 2 km/h for the ESC test):
mean and a 95 % t-interval of the mean; a pair of policies separates when the intervals do not
overlap.
"""

from __future__ import annotations

import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hubev_gym.cli import CliParser, cli

ESC_ID = "HubEV-ESC-SineWithDwell-v0"
NEAR_LIMIT_ID = "HubEV-DLC-NearLimit-100-v0"
SPLIT_MU_ID = "HubEV-SplitMu-Launch-v0"
SPEED_NOISE_KMH = 1.0
T95 = {2: 12.706, 3: 4.303, 4: 3.182, 5: 2.776, 6: 2.571, 7: 2.447, 8: 2.365, 9: 2.306, 10: 2.262}
"""Two-sided 95 % Student-t quantiles by sample size n (n − 1 degrees of freedom)."""


def _esc(mu: float | None) -> Callable[[float], dict]:
    def kwargs(k: float) -> dict:
        out = {"scenario_overrides": {"steering": {"amplitude_factor": float(k), "direction": "left"}}}
        return out if mu is None else {**out, "mu": mu}

    return kwargs


def _near_limit(d: float) -> dict:
    from hubev_gym.families.near_limit import near_limit_overrides

    return {"scenario_overrides": near_limit_overrides(d)}


def _split_mu(contrast: float) -> dict:
    return {"scenario_overrides": {"road": {"mu_left": round(0.8 - contrast, 6), "mu_right": 0.8}}}


ENTRY_SPEED_MU = 0.414  # NearLimit-100's road: a peak demand of 1.0 μ g at 100 km/h


def _entry_speed(kmh: float) -> dict:
    """The near-limit lane change (259 m) at ``kmh`` on μ 0.414; the time limit covers the path
    at that speed (+ 3 s)."""
    return {"scenario_overrides": {
        "road": {"mu": ENTRY_SPEED_MU}, "speed": {"initial_kmh": float(kmh), "target_kmh": float(kmh)},
        "simulation": {"max_duration_s": round(259.0 / (kmh / 3.6) + 3.0, 3)}}}


@dataclass(frozen=True)
class Severity:
    """One searchable severity: ``env_kwargs(value)`` on ``env_id``, passed when ``pass_key``."""

    env_id: str
    env_kwargs: Callable[[float], dict]
    pass_key: str
    low: float
    high: float
    resolution: float
    unit: str
    doc: str


SEVERITIES = {
    "esc_amplitude": Severity(ESC_ID, _esc(None), "esc_pass", 1.5, 13.5678, 0.25, "× A",
                              "sine-with-dwell amplitude, dry road"),
    "esc_amplitude_mu05": Severity(ESC_ID, _esc(0.5), "esc_pass", 1.5, 13.5678, 0.25, "× A",
                                   "sine-with-dwell amplitude, μ 0.5"),
    "near_limit": Severity(NEAR_LIMIT_ID, _near_limit, "near_limit_pass", 0.85, 2.0, 0.02, "μ g",
                           "double lane change peak demand"),
    "split_mu": Severity(SPLIT_MU_ID, _split_mu, "split_mu_pass", 0.0, 0.75, 0.025, "Δμ",
                         "split-μ launch contrast (high side 0.8)"),
    "entry_speed": Severity(NEAR_LIMIT_ID, _entry_speed, "near_limit_pass", 70.0, 140.0, 1.0, "km/h",
                            "double lane change speed on μ 0.414"),
}


def _passes(policy: str, sev: Severity, value: float) -> bool:
    from hubev_gym.tools.evaluation import evaluate

    summary, _ = evaluate(sev.env_id, policy, 1, 0, sev.env_kwargs(value), record=False)
    return bool(summary["episodes"][0][sev.pass_key])


def find_limit(policy: str, severity: str, resolution: float | None = None,
               passes: Callable[[str, Severity, float], bool] = _passes) -> dict:
    """The largest value of ``severity`` that ``policy`` passes, by bisection (module docstring):
    ``largest_passed`` (None: fails the mildest), ``smallest_failed`` (None: passes the harshest),
    the ``resolution`` and the number of ``runs``. ``passes`` is the seam a test feeds a known
    pass region through."""
    sev = SEVERITIES[severity]
    res = sev.resolution if resolution is None else float(resolution)
    if not res > 0:
        raise ValueError(f"resolution = {resolution!r}: must be > 0")
    out = {"policy": policy, "severity": severity, "unit": sev.unit, "resolution": res,
           "largest_passed": None, "smallest_failed": None, "runs": 2}
    lo_ok, hi_ok = passes(policy, sev, sev.low), passes(policy, sev, sev.high)
    if not lo_ok:
        out.update(smallest_failed=sev.low, runs=1 if not hi_ok else 2)
        return out
    if hi_ok:
        out.update(largest_passed=sev.high)
        return out
    lo, hi = sev.low, sev.high
    while hi - lo > res:
        mid = 0.5 * (lo + hi)
        out["runs"] += 1
        lo, hi = (mid, hi) if passes(policy, sev, mid) else (lo, mid)
    out.update(largest_passed=lo, smallest_failed=hi)
    return out


def mean_interval(values: Sequence[float]) -> tuple[float, float, float]:
    """(mean, low, high) of a 95 % t-interval of the mean (a single value: a zero-width interval)."""
    x = np.asarray(values, float)
    m = float(x.mean())
    if x.size < 2:
        return m, m, m
    half = T95.get(x.size, 1.96) * float(x.std(ddof=1)) / math.sqrt(x.size)
    return m, m - half, m + half


CASES = {
    "sine_with_dwell 6.5A dry": (ESC_ID, _esc(None)(6.5)),
    "sine_with_dwell 5A μ 0.5": (ESC_ID, _esc(0.5)(5.0)),
    "near_limit d 1.2": ("HubEV-DLC-NearLimit-120-v0", {}),
    "split_mu_launch": (SPLIT_MU_ID, {}),
}
"""The discrimination table's rows: label → (env id, env options)."""


def discrimination(policies: Sequence[str], seeds: int = 4, cases: dict | None = None) -> list[dict]:
    """One row per (case, policy): the family score's mean and interval over ``seeds`` episodes
    (module docstring), and ``separates``: the other policies whose interval it does not overlap."""
    from hubev_gym.criteria import family_score
    from hubev_gym.envs.specs import SPECS
    from hubev_gym.tools.evaluation import evaluate

    rows = []
    for label, (env_id, kwargs) in (cases or CASES).items():
        key = family_score(SPECS[env_id].family)
        block = []
        for policy in policies:
            kw = {**kwargs, "initial_speed_noise_kmh": SPEED_NOISE_KMH}
            summary, _ = evaluate(env_id, policy, seeds, 0, kw, record=False)
            values = [float(e[key]) for e in summary["episodes"]]
            m, lo, hi = mean_interval(values)
            block.append({"case": label, "score": key, "policy": policy, "mean": m, "low": lo, "high": hi,
                          "values": values})
        for r in block:
            r["separates"] = [o["policy"] for o in block if o is not r and (o["high"] < r["low"]
                                                                            or o["low"] > r["high"])]
        rows += block
    return rows


def discrimination_table(rows: list[dict]) -> str:
    """Markdown table of :func:`discrimination` rows."""
    lines = ["| case | score | policy | mean | 95 % interval | separates from |", "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['case']} | `{r['score']}` | {r['policy']} | {r['mean']:.3f} | "
                     f"{r['low']:.3f} – {r['high']:.3f} | {', '.join(r['separates']) or '—'} |")
    return "\n".join(lines)


def limits_table(results: list[dict]) -> str:
    """Markdown table of :func:`find_limit` results."""
    lines = ["| severity | policy | largest passed | smallest failed | resolution | runs |",
             "|---|---|---|---|---|---|"]

    def cell(v: float | None, unit: str) -> str:
        return "—" if v is None else f"{v:.3f} {unit}"

    for r in results:
        u = r["unit"]
        lines.append(f"| {r['severity']} | {r['policy']} | {cell(r['largest_passed'], u)} | "
                     f"{cell(r['smallest_failed'], u)} | {r['resolution']:g} {u} | {r['runs']} |")
    return "\n".join(lines)


@cli("hubev-limits")
def main(argv: list[str] | None = None) -> int:
    import json

    import hubev_gym  # noqa: F401  (registers the envs)

    ap = CliParser(prog="hubev-limits", description=__doc__.split("\n")[0].split(": ", 1)[1])
    sub = ap.add_subparsers(dest="mode", required=True)
    s = sub.add_parser("search", help="bisect severities for the largest value each policy passes")
    s.add_argument("--severities", nargs="+", default=list(SEVERITIES), choices=list(SEVERITIES))
    s.add_argument("--resolution", type=float, default=None, help="bracket width (default: per severity)")
    t = sub.add_parser("table", help="each family's score per policy with 95 %% intervals over seeds")
    t.add_argument("--seeds", type=int, default=4, help="episodes per (case, policy), 2-10 (default 4)")
    for p in (s, t):
        p.add_argument("--policies", nargs="+",
                       default=["reference", "stability_only", "uniform", "exact_loss", "no_control"])
        p.add_argument("--json", type=Path, default=None, metavar="FILE", help="also write the rows as JSON")
    args = ap.parse_args(argv)
    if args.mode == "search":
        rows = [find_limit(p, sv, args.resolution) for sv in args.severities for p in args.policies]
        text = limits_table(rows)
    else:
        if not 2 <= args.seeds <= 10:
            ap.error(f"--seeds {args.seeds}: must be 2 .. 10")
        rows = discrimination(args.policies, args.seeds)
        text = discrimination_table(rows)
    print(text)
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
