"""``hubev-paper``: the paper's two experiments (section 5), side by side with its numbers.

    hubev-paper --out runs/paper

* scenario 1 (``HubEV-DLC-HighMu-v0``, μ 0.8, 100 km/h): uniform / stability-only / reference;
* scenario 2 (``HubEV-DLC-LowMu-v0``, μ 0.2, 40 → 60 km/h): no-control / MPC + uniform / reference;
* a sweep of scenario 2's acceleration (the paper does not state it; ours is 2.9 m/s²), showing
  where each scheme of scenario 2 completes;
* an ablation on scenario 2: the reference without anti-slip, with μ̂ overestimated twofold, and
  with the paper's anti-slip target s_opt = 0.1;
* scenario 1 under every motor idle-loss model (``ideal-off``, the paper's reading and the
  scenarios' default, ``induction``, ``pm``, ``spinning``): the saving in motor loss (idle drag
  included) and in battery energy, i.e. which motor technology the paper's 42 % holds for.

Runs are driven to the end of the maneuver or to spin-out (``end_on_boundary=False``: leaving the
lane is counted, not an end), so the figures show the whole failure. Writes ``DIR/paper.md`` and
``DIR/paper.json`` (metrics, the paper's values, the check of every claim), the paper-style figures
``DIR/scenario{1,2}/*.png`` and each run's time history ``DIR/scenario{1,2}/<policy>.csv``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

from tqdm import tqdm

from hubev_gym.config import IDLE_LOSS_MODELS
from hubev_gym.simulation import write_columns_csv
from hubev_gym.tools.evaluation import evaluate
from hubev_gym.tools.outputs import OutputSet

SCENARIOS = {
    "scenario1": ("HubEV-DLC-HighMu-v0", ("uniform", "stability_only", "reference")),
    "scenario2": ("HubEV-DLC-LowMu-v0", ("no_control", "mpc_uniform", "reference")),
}
PAPER_ENV_KWARGS = {"end_on_boundary": False}
ACCEL_SWEEP_MPS2 = (1.0, 1.3, 1.4, 1.6, 2.0, 2.9)
PAPER_ASR = {"anti_slip": {"slip_target": 0.1, "slip_on": 0.12, "slip_off": 0.08}}
# what each stage of the reference does on scenario 2: (label, policy, env options)
ABLATION = (
    ("reference, μ̂ = μ", "reference", {}),
    ("reference without anti-slip, μ̂ = μ", "reference_no_asr", {}),
    ("reference, μ̂ = 2μ", "reference", {"mu_hat_scale": 2.0}),
    ("reference without anti-slip, μ̂ = 2μ", "reference_no_asr", {"mu_hat_scale": 2.0}),
    ("reference with the paper's s_opt = 0.1, μ̂ = 2μ", "reference",
     {"mu_hat_scale": 2.0, "controller_overrides": PAPER_ASR}),
)

# the paper's figures (section 5.1.5, 5.2.1-5.2.5); None = not given
PAPER = {
    "scenario1": {
        "uniform": {"motor_loss_kj": 45.27},
        "stability_only": {"motor_loss_kj": 46.22},
        "reference": {"motor_loss_kj": 26.1},
    },
    "scenario2": {
        "no_control": {"completed": False, "max_abs_sideslip_deg": "> 12", "max_slip_ratio": "> 0.3"},
        "mpc_uniform": {"completed": True, "max_abs_sideslip_deg": "<= 9", "max_slip_ratio": "excessive"},
        "reference": {"completed": True, "max_abs_sideslip_deg": "<= 8", "max_slip_ratio": "<= 0.11",
                      "max_abs_yaw_rate_error": "<= 0.01", "max_lateral_deviation_m": "<= 0.5"},
    },
}
COLUMNS = (("termination_reason", "result", "{}", 0), ("motor_loss_kj", "motor loss kJ", "{:.2f}", -1),
           ("idle_drag_kj", "of it idle drag kJ", "{:.2f}", -1),
           ("battery_energy_kj", "battery kJ", "{:.1f}", -1),
           ("battery_wh_per_km", "battery Wh/km", "{:.1f}", -1),
           ("max_abs_yaw_rate_error", "max \\|γ−γ_d\\| rad/s", "{:.4f}", -1),
           ("max_abs_sideslip_deg", "max \\|β\\| °", "{:.2f}", -1),
           ("max_slip_ratio", "max slip", "{:.3f}", -1),
           ("max_lateral_deviation_m", "max lat. dev. m", "{:.2f}", -1),
           ("boundary_violations", "lane violations", "{:.0f}", -1),
           ("controller_ms_per_step", "ctrl ms/step", "{:.3f}", -1))
"""The scenario tables' columns: metric key, header (label and units), fixed number format, which
way is better (1 higher, −1 lower, 0 neither; the terminal's arrows, :data:`BETTER`)."""
BETTER = {h.replace("\\|", "|"): b for _, h, _, b in COLUMNS if b}
"""Printed header → which way is better, for :func:`hubev_gym.text_tables.plain_text`."""
PAPER_LABELS = {"completed": "completed {}", "motor_loss_kj": "motor loss {} kJ",
                "max_abs_sideslip_deg": "max \\|β\\| {}°", "max_slip_ratio": "max slip {}",
                "max_abs_yaw_rate_error": "max \\|γ−γ_d\\| {} rad/s",
                "max_lateral_deviation_m": "max lat. dev. {} m"}
"""The "paper" column's wording of a :data:`PAPER` figure, by metric key (``max |β| > 12°``)."""


def run_scenarios(episodes_kwargs: dict | None = None, progress: bool = False) -> dict[str, dict[str, Any]]:
    """{scenario: {policy: (metrics, history)}} of the paper's six runs (one episode each, seed 0)."""
    out: dict[str, dict[str, Any]] = {}
    jobs = [(s, env_id, p) for s, (env_id, pols) in SCENARIOS.items() for p in pols]
    for scenario, env_id, policy in tqdm(jobs, desc="paper runs", disable=not progress, leave=False):
        kwargs = {**PAPER_ENV_KWARGS, **(episodes_kwargs or {})}
        _, episodes = evaluate(env_id, policy, episodes=1, seed=0, env_kwargs=kwargs)
        out.setdefault(scenario, {})[policy] = (episodes[0].metrics, episodes[0].history)
    return out


def accel_sweep(accels=ACCEL_SWEEP_MPS2, progress: bool = False) -> list[dict]:
    """Scenario 2's three schemes at other ramp accelerations: which complete."""
    rows = []
    env_id, policies = SCENARIOS["scenario2"]
    for accel in tqdm(accels, desc="acceleration sweep", disable=not progress, leave=False):
        kwargs = {**PAPER_ENV_KWARGS, "scenario_overrides": {"speed": {"accel_mps2": accel}}}
        row: dict[str, Any] = {"accel_mps2": accel}
        for policy in policies:
            _, eps = evaluate(env_id, policy, env_kwargs=kwargs, record=False)
            m = eps[0].metrics
            row[policy] = {k: m[k] for k in ("termination_reason", "max_slip_ratio", "max_abs_sideslip_deg",
                                            "max_abs_yaw_rate_error", "motor_loss_kj")}
        rows.append(row)
    return rows


def ablation(progress: bool = False) -> list[dict]:
    """Scenario 2 with the reference's stages switched off and μ̂ overestimated (:data:`ABLATION`)."""
    env_id = SCENARIOS["scenario2"][0]
    rows = []
    for label, policy, kwargs in tqdm(ABLATION, desc="ablation", disable=not progress, leave=False):
        _, eps = evaluate(env_id, policy, env_kwargs={**PAPER_ENV_KWARGS, **kwargs}, record=False)
        m = eps[0].metrics
        rows.append({"case": label, "policy": policy, "env_kwargs": kwargs,
                     **{k: m[k] for k in ("termination_reason", "max_slip_ratio", "max_abs_sideslip_deg",
                                          "max_abs_yaw_rate_error", "max_lateral_deviation_m")}})
    return rows


IDLE_METRICS = ("termination_reason", "motor_loss_kj", "idle_drag_kj", "battery_energy_kj",
                "battery_wh_per_km", "tire_slip_work_kj", "max_abs_yaw_rate_error")


def idle_model_table(progress: bool = False) -> list[dict]:
    """Scenario 1's three policies under every idle-loss model: their metrics and the reference's
    saving against each, in motor loss (idle drag included) and in battery energy."""
    env_id, policies = SCENARIOS["scenario1"]
    rows = []
    for idle in tqdm(IDLE_LOSS_MODELS, desc="idle-loss models", disable=not progress, leave=False):
        runs = {}
        for policy in policies:
            _, eps = evaluate(env_id, policy, env_kwargs={**PAPER_ENV_KWARGS, "idle_loss": idle},
                              record=False)
            runs[policy] = {k: eps[0].metrics[k] for k in IDLE_METRICS}
        ref = runs["reference"]
        saving = {other: {"motor_loss": 1.0 - ref["motor_loss_kj"] / runs[other]["motor_loss_kj"],
                          "battery": 1.0 - ref["battery_energy_kj"] / runs[other]["battery_energy_kj"]}
                  for other in ("uniform", "stability_only")}
        rows.append({"idle_loss": idle, "runs": runs, "saving": saving})
    return rows


def check_claims(results: dict[str, dict[str, Any]]) -> list[dict]:
    """The paper's claims for its two scenarios (what its Section 5 reports), each checked on
    ``results`` (metrics only)."""
    s1 = {p: m for p, (m, _) in results["scenario1"].items()}
    s2 = {p: m for p, (m, _) in results["scenario2"].items()}
    ref1, ref2 = s1["reference"], s2["reference"]
    claims = []

    def claim(text: str, ok: bool, detail: str) -> None:
        claims.append({"claim": text, "holds": bool(ok), "measured": detail})

    for other in ("uniform", "stability_only"):
        saving = 1.0 - ref1["motor_loss_kj"] / s1[other]["motor_loss_kj"]
        claim(f"S1 (ideal-off): reference saves >= 30 % motor energy against {other}", saving >= 0.30,
              f"{saving:.1%} ({ref1['motor_loss_kj']:.2f} vs {s1[other]['motor_loss_kj']:.2f} kJ)")
        ratio = ref1["max_abs_yaw_rate_error"] / s1[other]["max_abs_yaw_rate_error"]
        claim(f"S1: reference yaw tracking within 10 % of {other}", ratio <= 1.10,
              f"max \\|γ−γ_d\\| {ref1['max_abs_yaw_rate_error']:.4f} vs "
              f"{s1[other]['max_abs_yaw_rate_error']:.4f} rad/s")
    nc, mu = s2["no_control"], s2["mpc_uniform"]
    claim("S2: no-control fails (spin-out or lane departure)",
          not nc["completed"] or nc["boundary_violations"] > 0,
          f"{nc['termination_reason']}, {nc['boundary_violations']} lane-violation steps")
    claim("S2: MPC + uniform completes", mu["completed"],
          f"{mu['termination_reason']} at {mu['duration_s']:.1f} s")
    claim("S2: MPC + uniform does worse than the reference",
          (not mu["completed"]) or mu["max_slip_ratio"] > ref2["max_slip_ratio"],
          f"max slip {mu['max_slip_ratio']:.3f} vs {ref2['max_slip_ratio']:.3f}")
    claim("S2: reference completes", ref2["completed"], ref2["termination_reason"])
    claim("S2: reference peak slip <= 0.12", ref2["max_slip_ratio"] <= 0.12, f"{ref2['max_slip_ratio']:.3f}")
    claim("S2: reference \\|β\\| <= 8°", ref2["max_abs_sideslip_deg"] <= 8.0,
          f"{ref2['max_abs_sideslip_deg']:.2f}°")
    claim("S2: reference yaw error <= 0.01 rad/s", ref2["max_abs_yaw_rate_error"] <= 0.01,
          f"{ref2['max_abs_yaw_rate_error']:.4f} rad/s")
    claim("S2: reference lateral deviation <= 0.5 m", ref2["max_lateral_deviation_m"] <= 0.5,
          f"{ref2['max_lateral_deviation_m']:.2f} m")
    return claims


def _fmt(value: Any, fmt: str = "{}") -> str:
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float | int):
        return fmt.format(value) if math.isfinite(value) else str(value)
    return str(value)


def _paper_cell(figures: dict) -> str:
    """The paper's figures of one run in words (:data:`PAPER_LABELS`), or ``—``."""
    return ", ".join(PAPER_LABELS[k].format(_fmt(v)) for k, v in figures.items()) or "—"


def idle_markdown(rows: list[dict]) -> list[str]:
    """The scenario-1-by-idle-model table (Markdown lines)."""
    lines = ["", "## Scenario 1 under every motor idle-loss model", "",
             "Motor loss includes the idle drag of switched-off motors; savings are the reference's "
             "against each baseline.", "",
             "| idle model | uniform: loss / battery kJ | stability_only: loss / battery kJ | "
             "reference: loss (idle drag) / battery kJ | saving vs uniform: loss / battery | "
             "saving vs stability_only: loss / battery |",
             "|---|---|---|---|---|---|"]
    for r in rows:
        u, s, ref = (r["runs"][p] for p in ("uniform", "stability_only", "reference"))
        su, ss = r["saving"]["uniform"], r["saving"]["stability_only"]
        lines.append(
            f"| {r['idle_loss']} | {u['motor_loss_kj']:.2f} / {u['battery_energy_kj']:.1f} | "
            f"{s['motor_loss_kj']:.2f} / {s['battery_energy_kj']:.1f} | {ref['motor_loss_kj']:.2f} "
            f"({ref['idle_drag_kj']:.2f}) / {ref['battery_energy_kj']:.1f} | "
            f"{su['motor_loss']:.1%} / {su['battery']:.1%} | {ss['motor_loss']:.1%} / {ss['battery']:.1%} |")
    return lines


def markdown(results: dict, claims: list[dict], sweep: list[dict], ablation_rows: list[dict] = (),
             idle_rows: list[dict] = ()) -> str:
    lines = ["# The paper's experiments, reproduced", ""]
    for scenario, runs in results.items():
        env_id = SCENARIOS[scenario][0]
        lines += [f"## {scenario} (`{env_id}`)", "",
                  "| policy | " + " | ".join(t for _, t, _, _ in COLUMNS) + " | paper |",
                  "|---|" + "---|" * (len(COLUMNS) + 1)]
        for policy, (m, _) in runs.items():
            paper = _paper_cell(PAPER[scenario].get(policy, {}))
            cells = [_fmt(m[k], f) for k, _, f, _ in COLUMNS]
            lines.append(f"| {policy} | " + " | ".join(cells) + f" | {paper} |")
        lines.append("")
    lines += ["## Claims", "", "| claim | holds | measured |", "|---|---|---|"]
    lines += [f"| {c['claim']} | {'yes' if c['holds'] else '**no**'} | {c['measured']} |" for c in claims]
    if sweep:
        pols = SCENARIOS["scenario2"][1]
        lines += ["", "## Scenario 2 at other ramp accelerations (result, max slip)", "",
                  "| accel m/s² | " + " | ".join(pols) + " |", "|---|" + "---|" * len(pols)]
        for row in sweep:
            cells = [f"{row[p]['termination_reason']}, {row[p]['max_slip_ratio']:.3f}" for p in pols]
            lines.append(f"| {row['accel_mps2']:g} | " + " | ".join(cells) + " |")
    if ablation_rows:
        lines += ["", "## Scenario 2: what each stage of the reference does", "",
                  "| case | result | max slip | max \\|β\\| ° | max \\|γ−γ_d\\| rad/s |",
                  "|---|---|---|---|---|"]
        lines += [f"| {r['case']} | {r['termination_reason']} | {r['max_slip_ratio']:.3f} | "
                  f"{r['max_abs_sideslip_deg']:.2f} | {r['max_abs_yaw_rate_error']:.4f} |"
                  for r in ablation_rows]
    if idle_rows:
        lines += idle_markdown(idle_rows)
    return "\n".join(lines) + "\n"


PAPER_FILES = ("paper.md", "paper.json", *(f"{s}/*.{ext}" for s in SCENARIOS for ext in ("csv", "png")))
"""What ``hubev-paper --out`` writes (glob patterns): ``--overwrite`` replaces all of them."""


def write_outputs(results: dict, claims: list[dict], sweep: list[dict], out: Path,
                  figures: bool = True, ablation_rows: list[dict] = (),
                  idle_rows: list[dict] = (), command: str | None = None) -> list[Path]:
    """``paper.md``, ``paper.json`` and per scenario the CSVs and figures, written into ``out``
    as one set (:class:`~hubev_gym.tools.outputs.OutputSet`: staged, renamed, ``manifest.json`` last)."""
    with OutputSet(out, command=command, replaces=PAPER_FILES) as staged:
        for scenario, runs in results.items():
            d = staged.dir / scenario
            d.mkdir()
            for policy, (_, hist) in runs.items():
                write_columns_csv(hist, d / f"{policy}.csv")
            if figures:
                _figures(scenario, runs, d)
        doc = {"results": {s: {p: m for p, (m, _) in r.items()} for s, r in results.items()},
               "paper": PAPER, "claims": claims, "accel_sweep": sweep, "ablation": list(ablation_rows),
               "idle_loss_models": list(idle_rows)}
        (staged.dir / "paper.json").write_text(json.dumps(doc, indent=2))
        (staged.dir / "paper.md").write_text(markdown(results, claims, sweep, ablation_rows, idle_rows))
        return staged.commit()


def _figures(scenario: str, runs: dict, out: Path) -> list[Path]:
    from hubev_gym.tools.report import scenario_figures

    env_id = SCENARIOS[scenario][0]
    name = {"scenario1": "dlc_high_mu", "scenario2": "dlc_low_mu"}[scenario]
    label = {p: p.replace("_", "-") for p in runs}
    return scenario_figures(env_id, {label[p]: h for p, (_, h) in runs.items()}, out,
                            title=f"{scenario} ({name})",
                            outcomes={label[p]: m["termination_reason"] for p, (m, _) in runs.items()})
