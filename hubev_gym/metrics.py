"""Episode metrics shared by every evaluation (docs/design.md §9), under stable names.

==============================  =====================================================================
name                            meaning
==============================  =====================================================================
motor_loss_kj                   motor loss: ∫ Σ P_loss dt of the energised motors (motor + inverter,
                                from the map) + the idle drag of the switched-off ones [kJ]
idle_drag_kj                    ∫ Σ T_drag ω dt of the switched-off motors (0 under ``ideal-off``):
                                taken from the vehicle's kinetic energy, paid back by the others [kJ]
battery_energy_kj               ∫ Σ (T ω + P_loss) dt of the energised motors, net battery energy [kJ];
                                ``battery: pack``: the pack's energy ∫ V_oc I dt (that + I²R)
battery_wh_per_km               battery energy per distance along the path [Wh/km]
tire_slip_work_kj               ∫ Σ tire slip power dt, longitudinal and lateral (≥ 0) [kJ]
mechanical_energy_kj            ∫ Σ T ω dt, shaft work (an off motor's drag counts negative) [kJ]
max_abs_yaw_rate_error          max |γ − γ_d| [rad/s]
rms_yaw_rate_error              RMS of γ − γ_d [rad/s]
max_abs_sideslip_deg            max |β| [deg]
max_slip_ratio                  "max slip" (:data:`MAX_SLIP_NAME`): max over wheels and time of the
                                driving slip max(κ_i, 0) of the plant's true slip ratio [-] (a
                                braking wheel's negative slip does not count)
max_slip_ratio_<wheel>          the same per wheel (fl, fr, rl, rr)
max_lateral_deviation_m         max |lateral error| from the reference path [m]
boundary_violations             control steps with the car body outside the lane / cone corridor
completed                       True if the path end was reached without spin or road departure
termination_reason              "completed", "spin_out", "off_road", "boundary" (lane / cones left,
                                when the loop ends on it), "time_limit" or "running"
max_allocation_residual         max |F_x part of B_d u − v_d| of the torque commands (before the
                                motors' envelope and lag) [N]; max_allocation_residual_mz_nm the
                                ΔM_z part [N·m]
torque_smoothness_nm_per_s      RMS of the torque-command rate over wheels and time [N·m/s]
controller_ms_per_step          mean wall time of the upper layer + allocation per control step [ms]
                                (evaluations warm up with one untimed step: no JIT compile in it)
duration_s, distance_m          simulated time and distance along the path
==============================  =====================================================================
"""

from __future__ import annotations

import math

import numba
import numpy as np

from hubev_gym._numba import compiled_entry
from hubev_gym.plant.vehicle import WHEELS, EnergyTotals
from hubev_gym.status import TerminationReason

MAX_SLIP_NAME = "max slip"
"""The one name of ``max_slip_ratio`` in tables and figure titles (the driving slip, module table)."""

ACCUMULATOR = np.dtype([
    ("steps", "f8"), ("sum_sq_yaw_err", "f8"), ("max_yaw_err", "f8"), ("max_beta", "f8"),
    ("max_slip", "f8", (4,)), ("max_lat_err", "f8"), ("violations", "f8"), ("max_res_fx", "f8"),
    ("max_res_mz", "f8"), ("sum_sq_cmd_rate", "f8"), ("controller_s", "f8"), ("has_prev", "f8"),
    ("prev_cmd", "f8", (4,)),
])
"""The running sums and maxima of one episode (a structured record: the fields are the layout)."""


@numba.njit(cache=True)
def update_accumulator(accumulator: np.ndarray, yaw_err: float, beta: float, slip: np.ndarray,
                       lat_err: float, violation: bool, res_fx: float, res_mz: float, cmd: np.ndarray,
                       dt: float, controller_s: float) -> None:
    """Add one control step to ``accumulator`` (an :data:`ACCUMULATOR` record array of shape (1,)):
    yaw-rate error [rad/s], β [rad], true slip (4,), lateral error [m], a corridor violation, the
    allocation residual [N, N·m], the commands (4,) [N·m], the control step [s] and the controller
    time [s] of the step."""
    acc = accumulator[0]
    acc["steps"] += 1.0
    acc["sum_sq_yaw_err"] += yaw_err * yaw_err
    acc["max_yaw_err"] = max(acc["max_yaw_err"], abs(yaw_err))
    acc["max_beta"] = max(acc["max_beta"], abs(beta))
    for i in range(4):
        acc["max_slip"][i] = max(acc["max_slip"][i], slip[i])
    acc["max_lat_err"] = max(acc["max_lat_err"], abs(lat_err))
    acc["violations"] += 1.0 if violation else 0.0
    acc["max_res_fx"] = max(acc["max_res_fx"], abs(res_fx))
    acc["max_res_mz"] = max(acc["max_res_mz"], abs(res_mz))
    if acc["has_prev"] > 0.0:
        sq = 0.0
        for i in range(4):
            r = (cmd[i] - acc["prev_cmd"][i]) / dt
            sq += r * r
        acc["sum_sq_cmd_rate"] += 0.25 * sq
    for i in range(4):
        acc["prev_cmd"][i] = cmd[i]
    acc["has_prev"] = 1.0
    acc["controller_s"] += controller_s


class EpisodeMetrics:
    """Running accumulation of the episode metrics, one ``update`` per control step (compiled)."""

    def __init__(self) -> None:
        self.acc = np.zeros(1, ACCUMULATOR)
        z = np.zeros(4)
        self._update = compiled_entry(update_accumulator, np.zeros(1, ACCUMULATOR), 0.0, 0.0, z, 0.0, False,
                                      0.0, 0.0, z, 0.01, 0.0)

    def __getstate__(self) -> dict:
        return {"acc": self.acc.copy()}

    def __setstate__(self, state: dict) -> None:
        self.__init__()
        self.acc[:] = state["acc"]

    def kernel_state(self) -> np.ndarray:
        """The accumulator record (:data:`ACCUMULATOR`, shape (1,); the loop's kernels add to it)."""
        return self.acc

    def reset(self) -> None:
        self.acc[:] = 0.0

    def update(self, yaw_err: float, beta: float, slip: np.ndarray, lat_err: float, violation: bool,
               res_fx: float, res_mz: float, torque_cmd: np.ndarray, dt: float,
               controller_s: float) -> None:
        """Add one control step; ``slip`` is the plant's κ per wheel (its maximum over time is
        the driving-slip metric), ``torque_cmd`` the four commands [N·m]."""
        self._update(self.acc, float(yaw_err), float(beta), slip, float(lat_err), bool(violation),
                     float(res_fx), float(res_mz), torque_cmd, float(dt), float(controller_s))

    def result(self, energy: EnergyTotals, termination_reason: TerminationReason | str,
               duration_s: float, distance_m: float) -> dict:
        """The metrics dict; ``energy`` from :meth:`~hubev_gym.plant.vehicle.Plant.energy_totals`."""
        a = self.acc[0]
        n = max(a["steps"], 1.0)
        max_slip = np.maximum(a["max_slip"], 0.0)
        idle_j = float(energy.idle_drag_j.sum())
        battery_j = float(energy.battery_j.sum()) if energy.pack_j is None else energy.pack_j
        termination_reason = TerminationReason(termination_reason)
        out = {
            "motor_loss_kj": float(energy.motor_loss_j.sum()) / 1e3,
            "idle_drag_kj": idle_j / 1e3,
            "battery_energy_kj": battery_j / 1e3,
            # per km of path; 1 m floor so that a run stopped at its start stays finite
            "battery_wh_per_km": battery_j / 3.6 / max(float(distance_m), 1.0),
            "tire_slip_work_kj": energy.slip_work_j / 1e3,
            "mechanical_energy_kj": float(energy.mechanical_j.sum()) / 1e3,
            "max_abs_yaw_rate_error": float(a["max_yaw_err"]),
            "rms_yaw_rate_error": math.sqrt(a["sum_sq_yaw_err"] / n),
            "max_abs_sideslip_deg": math.degrees(a["max_beta"]),
            "max_slip_ratio": float(max_slip.max()),
        }
        out.update({f"max_slip_ratio_{w}": float(s) for w, s in zip(WHEELS, max_slip, strict=True)})
        out.update({
            "max_lateral_deviation_m": float(a["max_lat_err"]),
            "boundary_violations": int(a["violations"]),
            "completed": termination_reason == TerminationReason.COMPLETED,
            "termination_reason": termination_reason,
            "max_allocation_residual": float(a["max_res_fx"]),
            "max_allocation_residual_mz_nm": float(a["max_res_mz"]),
            "torque_smoothness_nm_per_s": math.sqrt(a["sum_sq_cmd_rate"] / max(a["steps"] - 1.0, 1.0)),
            "controller_ms_per_step": 1e3 * float(a["controller_s"]) / n,
            "duration_s": float(duration_s),
            "distance_m": float(distance_m),
        })
        return out
