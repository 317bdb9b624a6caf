"""An independent straight-line reference of the plant, for tests only.

Written from the model's description (docs/physics.md), not from ``hubev_gym.plant``: it reads
only the vehicle YAML and imports no project code. Four wheels on a straight road, pure
longitudinal Magic Formula, quasi-static longitudinal load transfer with its lag, rolling
resistance as a wheel moment, drag, first-order motor lag clipped to the Eq. 10 envelope — the
same ODE the plant discretises — integrated by SciPy's stiff Radau solver at rtol 1e-9, i.e. the
"truth" that a 1 ms scheme must approximate. (Cross-checked against LSODA: 4e-7 μg apart.)
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import yaml
from scipy.integrate import solve_ivp

G = 9.81
EPS_V = 0.1


class StraightLine:
    """State y = [v, ω_fl..ω_rr, T_fl..T_rr, a_x,filtered]."""

    def __init__(self, vehicle_yaml: Path):
        p = yaml.safe_load(vehicle_yaml.read_text())
        ch, rs, ty, mo = p["chassis"], p["resistance"], p["tire"], p["motor"]
        self.m, self.R, self.J = ch["mass_kg"], ch["wheel_radius_m"], ch["wheel_inertia_kgm2"]
        self.a, self.b, self.h = ch["cg_to_front_axle_m"], ch["cg_to_rear_axle_m"], ch["cg_height_m"]
        self.tau_load = ch["load_transfer_time_constant_s"]
        self.drag = 0.5 * rs["air_density_kgpm3"] * rs["drag_coefficient"] * rs["frontal_area_m2"]
        self.f_r = rs["rolling_resistance_coeff"]
        self.fz0, self.pd2 = ty["nominal_load_n"], ty["friction_load_sensitivity"]
        self.k_per_load = ty["long_stiffness_per_load"]
        self.c, self.e = ty["long_shape_c"], ty["long_curvature_e"]
        self.t_peak, self.p_max = mo["peak_torque_nm"], mo["max_power_w"]
        self.w_n = mo["rated_speed_rpm"] * np.pi / 30
        self.w_max = mo["max_speed_rpm"] * np.pi / 30
        self.w_taper = (mo["max_speed_rpm"] - mo["overspeed_taper_rpm"]) * np.pi / 30
        self.tau_m = mo["torque_time_constant_s"]

    def envelope(self, w: np.ndarray) -> np.ndarray:
        w = np.abs(w)
        t = np.where(w <= self.w_n, self.t_peak, self.p_max / np.maximum(w, 1e-9))
        taper = (self.p_max / self.w_taper) * (self.w_max - w) / (self.w_max - self.w_taper)
        t = np.where(w > self.w_taper, np.maximum(taper, 0.0), t)
        return t

    def loads(self, axf: float) -> np.ndarray:
        L = self.a + self.b
        d = self.m * axf * self.h / (2 * L)
        front = self.m * G * self.b / (2 * L) - d
        rear = self.m * G * self.a / (2 * L) + d
        return np.maximum(np.array([front, front, rear, rear]), 0.0)

    def tire(self, v: float, w: np.ndarray, fz: np.ndarray, mu: float):
        """(κ, F_x, D) per wheel."""
        kappa = (self.R * w - v) / np.maximum(np.maximum(np.abs(self.R * w), abs(v)), EPS_V)
        d = mu * np.maximum(0.1, 1 + self.pd2 * (fz - self.fz0) / self.fz0) * fz
        b = self.k_per_load * fz / (self.c * np.maximum(d, 1e-9))
        bk = b * kappa
        return kappa, d * np.sin(self.c * np.arctan(bk - self.e * (bk - np.arctan(bk)))), d

    def rhs(self, t: float, y: np.ndarray, mu: float, cmd: np.ndarray) -> np.ndarray:
        v, w, torque, axf = y[0], y[1:5], y[5:9], y[9]
        lim = self.envelope(w)
        clipped = np.clip(torque, -lim, lim)     # the envelope bounds the torque itself
        fz = self.loads(axf)
        _, fx, _ = self.tire(v, w, fz, mu)
        dv = (fx.sum() - self.drag * v * abs(v)) / self.m
        dw = (clipped - self.R * fx - self.f_r * fz * self.R * np.tanh(w / 0.5)) / self.J
        # first-order lag towards the clipped command; a torque the shrinking envelope cuts is
        # pulled onto it within ~0.1 ms (the lag's state is the actual, bounded torque)
        d_torque = (np.clip(cmd, -lim, lim) - torque) / self.tau_m - 1e4 * (torque - clipped)
        return np.concatenate(([dv], dw, d_torque, [(dv - axf) / self.tau_load]))

    def simulate(self, mu: float, segments: list[tuple[float, float]], v0: float,
                 dt_out: float = 1e-3) -> dict[str, np.ndarray]:
        """Free rolling at ``v0``, then (duration [s], torque command on all wheels [N·m]) segments.
        Returns t, v, omega (n, 4), torque (n, 4), filtered a_x (n,) sampled every ``dt_out``."""
        y = np.zeros(10)
        y[0], y[1:5] = v0, v0 / self.R
        atol = np.array([1e-10] + [1e-9] * 4 + [1e-7] * 4 + [1e-9])
        t0, ts, ys = 0.0, [np.array([0.0])], [y[None, :]]
        for duration, cmd in segments:
            t1 = t0 + duration
            te = np.linspace(t0, t1, int(round(duration / dt_out)) + 1)
            sol = solve_ivp(self.rhs, (t0, t1), y, method="Radau", rtol=1e-9, atol=atol, t_eval=te,
                            args=(mu, np.full(4, float(cmd))))
            assert sol.success, sol.message
            ts.append(sol.t[1:])
            ys.append(sol.y[:, 1:].T)
            y, t0 = sol.y[:, -1].copy(), t1
        big_y = np.vstack(ys)
        return {"t": np.concatenate(ts), "v": big_y[:, 0], "omega": big_y[:, 1:5], "torque": big_y[:, 5:9],
                "axf": big_y[:, 9]}
