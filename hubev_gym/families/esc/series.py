"""A policy over the sine-with-dwell amplitude series (FMVSS No. 126 S7.9.4), one row per run.

    python -m hubev_gym.families.esc.series --policies reference reference_kappa_floor no_control \\
        --directions left right --out runs/esc_series

Each run is one :func:`hubev_gym.tools.evaluation.evaluate` episode (the code path of ``hubev-eval``)
of ``HubEV-ESC-SineWithDwell-v0`` with ``scenario_overrides={"steering": {"amplitude_factor": k,
"direction": d}}``; the amplitudes are :func:`~hubev_gym.maneuvers.steering.amplitude_series` of
the env's A. Each row: amplitude, the ``esc_*`` criteria, battery energy, motor loss, and the
largest κ_c of the run (the policy's ``diagnostics["kappa_c"]``, recorded in the history by
:func:`~hubev_gym.tools.evaluation.run_episode`; empty for policies without one). Writes
``series.json`` and ``series.md`` (one table per policy and direction).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

ENV_ID = "HubEV-ESC-SineWithDwell-v0"
COLUMNS = (("esc_amplitude_deg", "amplitude °", "{:.1f}"), ("esc_amplitude_factor", "×A", "{:.2f}"),
           ("max_kappa_c", "max κ_c", "{:.3f}"), ("esc_yaw_ratio_1s", "ψ̇(COS+1)/ψ̇p", "{:.3f}"),
           ("esc_yaw_ratio_1_75s", "ψ̇(COS+1.75)/ψ̇p", "{:.3f}"),
           ("esc_lateral_displacement_m", "lat. disp. m", "{:.2f}"), ("esc_pass", "pass", "{}"),
           ("esc_score", "score", "{:.3f}"),
           ("termination_reason", "end", "{}"), ("battery_energy_kj", "battery kJ", "{:.1f}"),
           ("motor_loss_kj", "motor loss kJ", "{:.2f}"))


def reference_angle_deg(env_kwargs: dict | None = None) -> float:
    """A [deg] of the env (the SIS on its vehicle, or the scenario's ``reference_angle_deg``)."""
    import gymnasium as gym

    env = gym.make(ENV_ID, **(env_kwargs or {}))
    a = math.degrees(env.unwrapped.loop.steering.reference_angle_rad)
    env.close()
    return a


def run_series(policy: str, direction: str = "left", env_kwargs: dict | None = None,
               factors: tuple[float, ...] | None = None) -> list[dict]:
    """One row per amplitude of the series (or of ``factors``) for ``policy`` steering ``direction`` first."""
    import hubev_gym  # noqa: F401  (registers the envs)
    from hubev_gym.config import merge
    from hubev_gym.maneuvers.steering import amplitude_series
    from hubev_gym.tools.evaluation import evaluate

    kwargs = dict(env_kwargs or {})
    if factors is None:
        factors = amplitude_series(reference_angle_deg(kwargs))[0]
    rows = []
    for k in factors:
        run_kwargs = merge(kwargs, {"scenario_overrides": {"steering": {"amplitude_factor": float(k),
                                                                        "direction": direction}}})
        _, episodes = evaluate(ENV_ID, policy, 1, 0, run_kwargs, record=True)
        ep = episodes[0]
        kappa = ep.history.get("kappa_c") if ep.history is not None else None
        row = {"policy": policy, "direction": direction, **ep.metrics}
        row["max_kappa_c"] = float(np.nanmax(kappa)) if kappa is not None else None
        rows.append(row)
    return rows


def table(rows: list[dict]) -> str:
    """Markdown table of :func:`run_series` rows."""
    lines = ["| " + " | ".join(t for _, t, _ in COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    for r in rows:
        cells = ["" if r.get(k) is None else f.format(r[k]) for k, _, f in COLUMNS]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    from hubev_gym.tools.evaluation import parse_env_kwargs

    ap = argparse.ArgumentParser(prog="python -m hubev_gym.families.esc.series",
                                 description=__doc__.split("\n")[0])
    ap.add_argument("--policies", nargs="+", default=["reference", "reference_kappa_floor", "no_control"])
    ap.add_argument("--directions", nargs="+", default=["left"], choices=["left", "right"])
    ap.add_argument("--factors", nargs="+", type=float, default=None, help="amplitudes in units of A "
                    "(default: the standard's series)")
    ap.add_argument("--env-kwarg", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--out", type=Path, default=None, metavar="DIR")
    args = ap.parse_args(argv)
    kwargs = parse_env_kwargs(args.env_kwarg)
    a = reference_angle_deg(kwargs)
    out, text = [], [f"A = {a:.1f} deg ({ENV_ID}, {kwargs or 'default options'})"]
    for policy in args.policies:
        for d in args.directions:
            rows = run_series(policy, d, kwargs, None if args.factors is None else tuple(args.factors))
            out += rows
            text += ["", f"### {policy}, {d} first", "", table(rows)]
    print("\n".join(text))
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        (args.out / "series.json").write_text(json.dumps({"A_deg": a, "env_kwargs": kwargs, "rows": out},
                                                         indent=1, default=float))
        (args.out / "series.md").write_text("\n".join(text) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
