"""The plant's accuracy as a function of its sub-step, against the independent stiff reference.

    python tests/substep_study.py [dt_ms ...]        (default 1 2 2.5 5)

Per sub-step and straight-line case of tests/test_plant_bounds.py (full-scale torque steps on
μ 0.2 and 0.8; the plant with the ``ideal-off`` idle model, which the reference has): the largest
error of the body speed [m/s] and of the wheel speeds [rad/s] against the Radau solution of the
same ODE (tests/straight_line_reference.py, rtol 1e-9) at every sub-step; the mechanical energy
Σ∫T ω dt, the drag work ∫F_d v dt and the tire slip work, each as |plant − reference| / the
case's |Σ∫T ω dt|; the largest |F_x| / D (friction use, must stay <= 1) over all sub-steps.
Tolerances (:data:`TOL`): 0.01 m/s body speed, 2 rad/s wheel speed (the reference test's, ~2 %
of a wheel at 90 rad/s), 0.5 % energy, friction use <= 1 + 1e-9.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from straight_line_reference import StraightLine  # noqa: E402

from hubev_gym.config import config_file, load_vehicle  # noqa: E402
from hubev_gym.plant.vehicle import E_DRAG, E_MECH, E_SLIP, S_OMEGA, S_VX, W_DMAX, W_FX, Plant  # noqa: E402

CASES = [
    ("brake_on_ice", 0.2, [(1.0, -1000.0)]),
    ("spin_up_on_ice", 0.2, [(1.0, 1250.0)]),
    ("brake_then_release_ice", 0.2, [(0.5, -1000.0), (0.5, 1250.0)]),
    ("brake_then_release_dry", 0.8, [(0.5, -1000.0), (0.5, 1250.0)]),
]
TOL = {"v_mps": 0.01, "omega_radps": 2.0, "energy_rel": 0.005, "friction_use": 1.0 + 1e-9}
V0 = 11.1


def reference_energies(ref: StraightLine, mu: float, segments) -> dict:
    """The reference's energy integrals (trapezoid on a 0.1 ms grid) [J]."""
    fine = ref.simulate(mu, segments, v0=V0, dt_out=1e-4)
    t, v, w, torque, axf = fine["t"], fine["v"], fine["omega"], fine["torque"], fine["axf"]
    p_mech = (np.clip(torque, -ref.envelope(w), ref.envelope(w)) * w).sum(axis=1)
    p_drag = ref.drag * np.abs(v) ** 3
    p_slip = np.empty(len(t))
    for k in range(len(t)):
        _, fx, _ = ref.tire(v[k], w[k], ref.loads(axf[k]), mu)
        p_slip[k] = (fx * (ref.R * w[k] - v[k])).sum()

    def integral(p):
        return float(np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(t)))

    return {"mech": integral(p_mech), "drag": integral(p_drag), "slip": integral(p_slip)}


def run_plant(vehicle, mu: float, segments, dt: float) -> dict:
    ideal_off = dataclasses.replace(vehicle.motor, idle_loss="ideal-off")  # the reference has no motor drag
    plant = Plant(dataclasses.replace(vehicle, motor=ideal_off), dt=dt)
    plant.reset(V0)
    v, omega, use = [plant.state[S_VX]], [plant.state[S_OMEGA:S_OMEGA + 4].copy()], 0.0
    for duration, cmd in segments:
        for _ in range(int(round(duration / dt))):
            plant.step(np.full(4, cmd), 0.0, np.full(4, mu), 1)
            v.append(plant.state[S_VX])
            omega.append(plant.state[S_OMEGA:S_OMEGA + 4].copy())
            use = max(use, float(np.max(np.abs(plant.wheel[W_FX]) / plant.wheel[W_DMAX])))
    e = plant.energy
    return {"v": np.array(v), "omega": np.array(omega), "mech": float(e[E_MECH:E_MECH + 4].sum()),
            "drag": float(e[E_DRAG]), "slip": float(e[E_SLIP]), "friction_use": use}


def study(dts_s=(1e-3, 2e-3, 2.5e-3, 5e-3)) -> list[dict]:
    """One row per (sub-step, case): the errors of the module docstring."""
    vehicle = load_vehicle("default")
    ref = StraightLine(config_file("vehicles", "default"))
    rows = []
    for name, mu, segments in CASES:
        energies = reference_energies(ref, mu, segments)
        for dt in dts_s:
            r, p = ref.simulate(mu, segments, v0=V0, dt_out=dt), run_plant(vehicle, mu, segments, dt)
            n = min(len(r["v"]), len(p["v"]))
            scale = abs(energies["mech"])
            rows.append({"dt_ms": dt * 1e3, "case": name,
                         "v_mps": float(np.max(np.abs(p["v"][:n] - r["v"][:n]))),
                         "omega_radps": float(np.max(np.abs(p["omega"][:n] - r["omega"][:n]))),
                         **{f"{k}_rel": abs(p[k] - energies[k]) / scale for k in ("mech", "drag", "slip")},
                         "friction_use": p["friction_use"]})
    return sorted(rows, key=lambda row: row["dt_ms"])


def within(row: dict) -> bool:
    return (row["v_mps"] <= TOL["v_mps"] and row["omega_radps"] <= TOL["omega_radps"]
            and max(row["mech_rel"], row["drag_rel"], row["slip_rel"]) <= TOL["energy_rel"]
            and row["friction_use"] <= TOL["friction_use"])


if __name__ == "__main__":
    dts = tuple(float(a) * 1e-3 for a in sys.argv[1:]) or (1e-3, 2e-3, 2.5e-3, 5e-3)
    print(f"{'dt ms':>5}  {'case':<24} {'|dv| m/s':>9} {'|dω| rad/s':>10} {'mech':>8} {'drag':>8} "
          f"{'slip':>8} {'F/D':>7}  ok")
    for row in study(dts):
        print(f"{row['dt_ms']:5.1f}  {row['case']:<24} {row['v_mps']:9.4f} {row['omega_radps']:10.3f} "
              f"{row['mech_rel']:8.2e} {row['drag_rel']:8.2e} {row['slip_rel']:8.2e} "
              f"{row['friction_use']:7.4f}  {'yes' if within(row) else 'NO'}")
