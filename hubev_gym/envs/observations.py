"""Observation of the HubEV environments: the allocation context, normalised, flat float32.

Each entry is ``value / scale`` clipped to ±``OBS_CLIP`` (the Box bounds); names, scales and units
are listed by :data:`SCALAR_FEATURES` and :data:`WHEEL_FEATURES` (wheel features repeat for
fl, fr, rl, rr, named ``<feature>_<wheel>``). Scales are fixed per environment (from the vehicle
and controller parameters), never fitted to data, so an observation means the same thing in every
episode and on every road.

=====  ===============================  ========  ============================================
index  name                             unit      scale
=====  ===============================  ========  ============================================
0      speed_mps                        m/s       30
1      sideslip_rad                     rad       0.1
2      yaw_rate_radps                   rad/s     0.5
3      sideslip_rate_radps              rad/s     0.5
4      yaw_rate_ref_radps (γ_d)         rad/s     0.5
5      yaw_rate_error_radps (γ − γ_d)   rad/s     0.1
6      lateral_error_m                  m         1
7      heading_error_rad                rad       0.2
8      delta_rad (δ_f)                  rad       0.1
9      fx_demand_n                      N         driver.fx_max_n (8000)
10     yaw_moment_demand_nm (ΔM_z)      N·m       mpc.yaw_moment_max_nm (4000)
11-14  omega_<wheel>                    rad/s     motor top speed (167.6)
15-18  slip_ratio_<wheel> (Eq. 55-56)   -         0.1
19-22  wheel_load_<wheel>               N         m g / 4 (3875)
23-26  adhesion_torque_<wheel> μ̂ R F_z  N·m       motor peak torque (1250)
27-30  torque_limit_<wheel> (Eq. 10)    N·m       motor peak torque
31-34  loss_coefficient_<wheel> (g_i)   W/(N·m)   allocation.loss_coefficient_max_w_per_nm (200)
35-38  prev_torque_cmd_<wheel>          N·m       motor peak torque
39-42  idle_loss_<wheel>                W         energised no-load loss at top speed (1716)
=====  ===============================  ========  ============================================

Where a motor can fail (the ``motor_fault`` ids, and ``HubEV-Random-v0`` when its randomisation
draws faults; ``fault_features``), 8 entries follow, the announced torque bounds
(``AllocationContext.torque_min_nm`` / ``torque_max_nm``, docs/design.md §14):

=====  ===============================  ========  ============================================
43-46  torque_min_<wheel> (announced)   N·m       motor peak torque
47-50  torque_max_<wheel> (announced)   N·m       motor peak torque
=====  ===============================  ========  ============================================

Healthy they are ∓ the torque limit (entries 27-30); a failed motor, once announced, shows 0 and 0
(``open``), ∓ the scaled limit (``derated``) or twice its held torque (``stuck``). Every other id
keeps its 43 entries, so the shipped agents still fit them.

``idle_loss`` is what a zero command would cost that motor at its present speed under the env's
idle-loss model (``AllocationContext.idle_loss_w``: 0 under ``ideal-off``, an off motor's drag
power, or the no-load loss where the motor cannot be off): it tells a policy which model is
active.

(Scales in brackets: the default vehicle and controller.)
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from hubev_gym._numba import compiled_entry
from hubev_gym.config import GRAVITY_MPS2, Setup
from hubev_gym.context import AllocationContext
from hubev_gym.plant.motor import physical_loss_w
from hubev_gym.plant.vehicle import WHEELS

OBS_CLIP = 10.0

# name, unit, scale (a number, or the name of a scale derived from the parameters)
SCALAR_FEATURES: tuple[tuple[str, str, float | str], ...] = (
    ("speed_mps", "m/s", 30.0),
    ("sideslip_rad", "rad", 0.1),
    ("yaw_rate_radps", "rad/s", 0.5),
    ("sideslip_rate_radps", "rad/s", 0.5),
    ("yaw_rate_ref_radps", "rad/s", 0.5),
    ("yaw_rate_error_radps", "rad/s", 0.1),      # γ − γ_d
    ("lateral_error_m", "m", 1.0),
    ("heading_error_rad", "rad", 0.2),
    ("delta_rad", "rad", 0.1),
    ("fx_demand_n", "N", "fx_max"),               # the driver's force range
    ("yaw_moment_demand_nm", "N·m", "mz_max"),    # the MPC's |ΔM_z| bound (Eq. 31)
)
WHEEL_FEATURES: tuple[tuple[str, str, float | str], ...] = (
    ("omega", "rad/s", "omega_max"),              # motor top speed
    ("slip_ratio", "-", 0.1),                     # measured, Eq. 55-56
    ("wheel_load", "N", "fz_static"),             # m g / 4
    ("adhesion_torque", "N·m", "t_peak"),          # μ̂ R F_z (Eq. 44)
    ("torque_limit", "N·m", "t_peak"),             # Eq. 10 at the wheel's speed
    ("loss_coefficient", "W/(N·m)", "g_max"),      # g_i of Eq. 9
    ("prev_torque_cmd", "N·m", "t_peak"),
    ("idle_loss", "W", "p_idle_max"),               # what a zero command costs at this speed
)
FAULT_FEATURES: tuple[tuple[str, str, float | str], ...] = (
    ("torque_min", "N·m", "t_peak"),               # announced bound (healthy: −Eq. 10)
    ("torque_max", "N·m", "t_peak"),               # announced bound (healthy: +Eq. 10)
)


def observation_names(fault_features: bool = False) -> list[str]:
    groups = WHEEL_FEATURES + (FAULT_FEATURES if fault_features else ())
    return [n for n, _, _ in SCALAR_FEATURES] + [f"{n}_{w}" for n, _, _ in groups for w in WHEELS]


def observation_scales(setup: Setup, fault_features: bool = False) -> np.ndarray:
    """Scale of every entry of the observation (same order as :func:`observation_names`)."""
    veh, ctl, sc = setup.vehicle, setup.controller, setup.scenario
    named = {
        "fx_max": max(abs(sc.driver.fx_max_n), abs(sc.driver.fx_min_n)),
        "mz_max": ctl.mpc.yaw_moment_max_nm,
        "omega_max": veh.motor.max_speed_radps,
        "fz_static": veh.chassis.mass_kg * GRAVITY_MPS2 / 4.0,
        "t_peak": veh.motor.peak_torque_nm,
        "g_max": ctl.allocation.loss_coefficient_max_w_per_nm,
        "p_idle_max": float(physical_loss_w(0.0, veh.motor.max_speed_radps, veh.motor)),
    }
    scalars = [named[s] if isinstance(s, str) else s for _, _, s in SCALAR_FEATURES]
    groups = WHEEL_FEATURES + (FAULT_FEATURES if fault_features else ())
    wheels = [named[s] if isinstance(s, str) else s for _, _, s in groups for _ in WHEELS]
    return np.array(scalars + wheels, dtype=float)


@numba.njit(cache=True)
def fill_observation(out: np.ndarray, inv: np.ndarray, clip: float, speed: float, beta: float, gamma: float,
          beta_dot: float, gamma_ref: float, lat: float, heading: float, delta: float, fx: float,
          mz: float, omega: np.ndarray, slip: np.ndarray, load: np.ndarray, mu_hat: np.ndarray,
          t_lim: np.ndarray, g: np.ndarray, prev: np.ndarray, idle: np.ndarray, radius: float) -> None:
    """Normalised, clipped observation into ``out`` (float32), order of :func:`observation_names`."""
    head = (speed, beta, gamma, beta_dot, gamma_ref, gamma - gamma_ref, lat, heading, delta, fx, mz)
    for k in range(11):
        out[k] = min(max(head[k] * inv[k], -clip), clip)
    for i in range(4):
        rows = (omega[i], slip[i], load[i], mu_hat[i] * radius * load[i], t_lim[i], g[i], prev[i],
                idle[i])
        for r in range(8):
            k = 11 + 4 * r + i
            out[k] = min(max(rows[r] * inv[k], -clip), clip)


@numba.njit(cache=True)
def fill_fault_bounds(out: np.ndarray, inv: np.ndarray, clip: float, t_min: np.ndarray,
                      t_max: np.ndarray) -> None:
    """The announced torque bounds into entries 43-50 of ``out``."""
    for i in range(4):
        for r, v in ((0, t_min[i]), (1, t_max[i])):
            k = 43 + 4 * r + i
            out[k] = min(max(v * inv[k], -clip), clip)


class ObservationConstants(NamedTuple):
    """What the compiled observation (:func:`fill_observation`, :func:`fill_fault_bounds`) reads of
    one env."""

    inv_scales: np.ndarray   # 1 / :func:`observation_scales` (n_obs,)
    radius_m: float          # wheel radius R (μ̂ R F_z)
    fault_features: bool     # entries 43-50 (the announced torque bounds) present


class ObservationBuilder:
    """Context → normalised float32 observation; one per environment. ``fault_features`` adds
    the announced torque bounds (entries 43-50; the env sets it where a motor can fail)."""

    def __init__(self, setup: Setup, fault_features: bool = False):
        self._setup = setup
        self.fault_features = bool(fault_features)
        self.names = observation_names(self.fault_features)
        self.scales = observation_scales(setup, self.fault_features)
        self._inv = 1.0 / self.scales
        self._radius = setup.vehicle.chassis.wheel_radius_m
        z, out = np.zeros(4), np.zeros(len(self.names), np.float32)
        self._fill = compiled_entry(fill_observation, out, self._inv, OBS_CLIP, *([0.0] * 10), *([z] * 8),
                                    1.0)
        self._fill_fault = (compiled_entry(fill_fault_bounds, out, self._inv, OBS_CLIP, z, z)
                            if self.fault_features else None)

    @property
    def size(self) -> int:
        return len(self.names)

    def kernel_constants(self) -> ObservationConstants:
        """The scales (inverted), wheel radius and layout the compiled observation reads."""
        return ObservationConstants(self._inv, self._radius, self.fault_features)

    def __call__(self, ctx: AllocationContext) -> np.ndarray:
        out = np.empty(len(self.names), np.float32)
        self._fill(out, self._inv, OBS_CLIP, ctx.speed_mps, ctx.sideslip_rad, ctx.yaw_rate_radps,
                   ctx.sideslip_rate_radps, ctx.yaw_rate_ref_radps, ctx.lateral_error_m,
                   ctx.heading_error_rad, ctx.delta_rad, ctx.fx_demand_n, ctx.yaw_moment_demand_nm,
                   ctx.omega_radps, ctx.slip_ratio,
                   ctx.wheel_load_n, ctx.mu_hat, ctx.torque_limit_nm, ctx.loss_coefficient,
                   ctx.prev_torque_cmd_nm, ctx.idle_loss_w, self._radius)
        if self._fill_fault is not None:
            self._fill_fault(out, self._inv, OBS_CLIP, ctx.torque_min_nm, ctx.torque_max_nm)
        return out

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_fill"] = state["_fill_fault"] = None  # native entry points: rebound on load
        return state

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["_setup"], state.get("fault_features", False))
