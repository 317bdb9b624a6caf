"""Driver model: preview (pure-pursuit) steering with understeer compensation + PI speed control.

Steering, every control step:

1. project the CG on the path (hinted local search, :meth:`Path.project`): station s, lateral error
   e (left positive), heading error ψ − ψ_p;
2. preview point P = path(s + L_p) with L_p = max(min_preview_m, preview_time_s · v);
3. pure pursuit from the CG along the *course* (velocity direction χ = ψ + β): the circular arc
   tangent to the velocity through P has curvature κ_cmd = 2 y_P / l², with y_P the lateral
   coordinate of P in the course frame and l = |P − CG|. Measuring along the course, not the
   heading, removes the steady-state bias β/l of a heading-based chord (β ≈ 1° at 100 km/h);
4. steer for that curvature with the steady-state understeer of the 2-DOF model (paper Eq. 4):
   δ = atan(L κ_cmd (1 + K v²)), K = m / L² · (b C_r − a C_f) / (C_f C_r);
5. rate limit |δ̇| ≤ steering_rate_max_radps, then saturate |δ| ≤ steering_max_rad.

Speed (the accelerator pedal), a PI on v_ref − v_x with feed-forward (v_ref, a_ref from the speed
profile, or from a drive cycle's trace, :func:`~hubev_gym.maneuvers.cycle.trace_ref`: the table's
linear speed and its segment's slope):
F_x = m_eq (a_ref + k_p e_v + k_i ∫e_v dt) + F_aero + F_roll, clamped to [fx_min_n, fx_max_n].
m_eq = m + 4 J_w / R² (the wheels' spin inertia: F_x is the drive force Σ T_i / R that the
allocation turns into wheel torques, and part of it accelerates the wheels); F_aero = ½ρC_dA v_x|v_x|
and F_roll = f_r m g come from the vehicle's resistance parameters (0 when none are given).
Anti-windup, two parts: conditional integration (∫e_v stops while the output is saturated and e_v
pushes it further into saturation) and a clamp |k_i ∫e_v| ≤ speed_integral_limit_mps2. The clamp
matters when the *tires*, not the pedal, limit the acceleration (low μ: the demand stays below
fx_max_n while the car lags v_ref for seconds); without it the integral built up in the lag makes
the speed overshoot v_ref by several km/h afterwards, and the path's lateral demand v²κ with it.
``DriverParams.longitudinal`` replaces the PI: ``coast`` holds F_x = 0 (pedal released: the sine-
with-dwell test), ``full_demand`` holds F_x = fx_max_n until v_x first reaches the profile's
target speed, then hands over to the PI for good (a full-pedal launch: the split-μ test; the
hand-over is latched in the state, so a speed that dips below the target under the PI does not
floor the pedal again).

Implementation: the whole step (projection, preview, pure pursuit, limits, speed PI) is one compiled
kernel, :func:`driver_step` (``numba.njit``, cached), that calls the same compiled path queries as
:meth:`Path.project` / :meth:`Path.point_at` (:func:`~hubev_gym.maneuvers.path.path_project`,
:func:`~hubev_gym.maneuvers.path.path_point_at`) and :func:`speed_profile_ref`, the compiled
v_ref / a_ref of :class:`~hubev_gym.maneuvers.speed.SpeedProfile` (read from its
:class:`~hubev_gym.maneuvers.speed.SpeedProfileConstants`).
It reads the constants from a :class:`DriverConstants` named tuple, updates a small state array
(δ, ∫e_v dt, path hint) in place and writes every intermediate to an output array, which the
public attributes of :class:`Driver` read. Per :meth:`Driver.act`: one kernel call, no array
allocation, ≈ 2-3 µs in the warm closed loop on the development machine (mostly the call's
argument unboxing), against ≈ 13-17 µs for the former pure-Python version.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from hubev_gym import detmath
from hubev_gym._numba import compiled_entry
from hubev_gym.config import GRAVITY_MPS2, ChassisParams, DriverParams, ResistanceParams
from hubev_gym.control.reference_model import stability_factor
from hubev_gym.maneuvers.cycle import trace_ref
from hubev_gym.maneuvers.path import SAMPLES_TYPE, Path, path_point_at, path_project
from hubev_gym.maneuvers.speed import SpeedProfile, SpeedProfileConstants, speed_profile_ref

_TWO_PI = 2.0 * math.pi


class DriverConstants(NamedTuple):
    """The driver's constants as the compiled kernel reads them (SI; the laws of the module
    docstring)."""

    preview_time_s: float
    min_preview_m: float
    steering_rate_max_radps: float
    steering_max_rad: float
    speed_kp_per_s: float
    speed_ki_per_s2: float
    fx_max_n: float
    fx_min_n: float
    integral_max_m: float      # |∫e_v dt| ≤ this (speed_integral_limit_mps2 / k_i)
    wheelbase_m: float         # L
    stability_factor: float    # K of Eq. 4 [s²/m²]
    equivalent_mass_kg: float  # m_eq = m + 4 J_w / R²
    drag_k: float              # ½ρC_dA [kg/m]
    rolling_n: float           # f_r m g [N]
    longitudinal_mode: float   # LONGITUDINAL_MODES index: 0 speed control, 1 coast, 2 full demand
    speed: SpeedProfileConstants
    trace_mps: np.ndarray      # a drive cycle's speeds every trace_step_s from t = 0 (empty: the profile)
    trace_step_s: float


# the kernel's state array (updated in place): previous steer angle, ∫e_v dt, path hint (< 0: none),
# full_demand hand-over done (1.0 once v_x has reached the target speed)
S_DELTA, S_INTEGRAL, S_HINT, S_HANDED_OVER = 0, 1, 2, 3
N_STATE = 4
# the kernel's output array
(O_DELTA, O_FX, O_STATION, O_LATERAL, O_HEADING, O_PREVIEW, O_CURVATURE, O_DELTA_UNLIMITED,
 O_V_REF, O_SPEED_ERROR, O_FX_UNSATURATED, O_SATURATED) = range(12)
N_OUT = 12


class DriverState(NamedTuple):
    """The driver's memory and its last step's outputs (:meth:`Driver.kernel_state`, in place)."""

    state: np.ndarray  # (N_STATE,) δ, ∫e_v dt, path hint, hand-over (``S_*``)
    out: np.ndarray    # (N_OUT,) every intermediate of the last step (``O_*``)


class DriverOutputs(NamedTuple):
    """What a loop reads of the driver's last step (:func:`driver_outputs`)."""

    station_m: float
    lateral_error_m: float
    heading_error_rad: float


@numba.njit(cache=True, inline="always")
def driver_outputs(ds: DriverState) -> DriverOutputs:
    """Station, lateral and heading error of the driver's last step."""
    out = ds.out
    return DriverOutputs(out[O_STATION], out[O_LATERAL], out[O_HEADING])


_F8 = numba.float64
_F8_ARRAY = numba.float64[::1]
LONGITUDINAL_MODES = ("speed_control", "coast", "full_demand")
"""``DriverParams.longitudinal``: the PI on the speed profile, pedal released (F_x = 0), or full
pedal (F_x = fx_max_n) until the profile's target speed, then the PI."""

_CONSTANTS_TYPE = numba.typeof(DriverConstants(*([0.0] * 15),
                                               SpeedProfileConstants(0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
                                               np.zeros(0), 1.0))
NO_TRACE = np.zeros(0)
"""The trace of a driver that follows its speed profile."""


@numba.njit(cache=True, inline="always")
def _steer(samples: np.ndarray, s0: float, ds: float, prm: DriverConstants, state: np.ndarray,
           out: np.ndarray, s: float, x_m: float, y_m: float, psi_rad: float, vx_mps: float,
           vy_mps: float, dt_s: float) -> float:
    """Steps 2-5 of the steering law at station ``s``: preview point, pure pursuit along the
    course, understeer-compensated steer (Eq. 4), rate and angle limits. Returns δ [rad]."""
    v = detmath.hypot(vx_mps, vy_mps)
    lp = prm.preview_time_s * v
    if lp < prm.min_preview_m:
        lp = prm.min_preview_m
    out[O_PREVIEW] = lp
    px, py, _, _ = path_point_at(samples, s0, ds, s + lp)
    chi = psi_rad + detmath.atan2(vy_mps, vx_mps if vx_mps > 1.0 else 1.0)
    dx = px - x_m
    dy = py - y_m
    l2 = dx * dx + dy * dy
    y_loc = -detmath.sin(chi) * dx + detmath.cos(chi) * dy
    curvature = 2.0 * y_loc / l2 if l2 > 1e-6 else 0.0
    out[O_CURVATURE] = curvature
    vx = vx_mps if vx_mps > 0.0 else 0.0
    d_cmd = detmath.atan(prm.wheelbase_m * curvature * (1.0 + prm.stability_factor * vx * vx))
    out[O_DELTA_UNLIMITED] = d_cmd
    step = prm.steering_rate_max_radps * dt_s
    d_prev = state[S_DELTA]
    if d_cmd > d_prev + step:
        d_cmd = d_prev + step
    elif d_cmd < d_prev - step:
        d_cmd = d_prev - step
    dmax = prm.steering_max_rad
    if d_cmd > dmax:
        d_cmd = dmax
    elif d_cmd < -dmax:
        d_cmd = -dmax
    state[S_DELTA] = d_cmd
    out[O_DELTA] = d_cmd
    return d_cmd


@numba.njit(cache=True, inline="always")
def _speed_control(prm: DriverConstants, state: np.ndarray, out: np.ndarray, t_s: float,
                   vx_mps: float, dt_s: float) -> float:
    """PI speed control with feed-forward and conditional integration (module docstring).
    Returns F_x [N]."""
    if prm.trace_mps.shape[0] > 0:
        v_ref, a_ref = trace_ref(t_s, prm.trace_mps, prm.trace_step_s)
    else:
        v_ref, a_ref = speed_profile_ref(t_s, prm.speed)
    ev = v_ref - vx_mps
    out[O_V_REF] = v_ref
    out[O_SPEED_ERROR] = ev
    if prm.longitudinal_mode == 2.0 and state[S_HANDED_OVER] == 0.0 and vx_mps >= prm.speed[1]:
        state[S_HANDED_OVER] = 1.0  # full demand reached the target: the PI from now on
    if prm.longitudinal_mode == 1.0 or (prm.longitudinal_mode == 2.0 and state[S_HANDED_OVER] == 0.0):
        fx = 0.0 if prm.longitudinal_mode == 1.0 else prm.fx_max_n  # pedal released / floored
        out[O_FX_UNSATURATED] = fx
        out[O_SATURATED] = 1.0 if fx != 0.0 else 0.0
        out[O_FX] = fx
        return fx
    f = (prm.equivalent_mass_kg * (a_ref + prm.speed_kp_per_s * ev
                                   + prm.speed_ki_per_s2 * state[S_INTEGRAL])
         + prm.drag_k * vx_mps * abs(vx_mps) + (prm.rolling_n if vx_mps > 0.0 else 0.0))
    out[O_FX_UNSATURATED] = f
    if f > prm.fx_max_n:
        fx = prm.fx_max_n
        sat = True
        windup = ev > 0.0
    elif f < prm.fx_min_n:
        fx = prm.fx_min_n
        sat = True
        windup = ev < 0.0
    else:
        fx = f
        sat = False
        windup = False
    if not windup:
        i = state[S_INTEGRAL] + ev * dt_s
        imax = prm.integral_max_m
        state[S_INTEGRAL] = imax if i > imax else (-imax if i < -imax else i)
    out[O_SATURATED] = 1.0 if sat else 0.0
    out[O_FX] = fx
    return fx


@numba.njit(numba.types.UniTuple(_F8, 2)(SAMPLES_TYPE, _F8, _F8, _CONSTANTS_TYPE, _F8_ARRAY,
                                         _F8_ARRAY, _F8, _F8, _F8, _F8, _F8, _F8, _F8), cache=True)
def driver_step(samples: np.ndarray, s0: float, ds: float, prm: DriverConstants, state: np.ndarray,
                out: np.ndarray, t_s: float, x_m: float, y_m: float, psi_rad: float, vx_mps: float,
                vy_mps: float, dt_s: float) -> tuple[float, float]:
    """One driver control step (the laws of the module docstring) on the path ``samples`` (rows
    x, y, ψ_p, κ on the grid s0 + i·ds, :attr:`Path.samples`); constants ``prm``, ``state``
    (``S_*``) updated in place, every intermediate written to ``out`` (``O_*``).
    Returns (δ, F_x)."""
    # ---- where am I on the path
    s, e, hp, idx = path_project(samples, s0, ds, x_m, y_m, int(state[S_HINT]))
    state[S_HINT] = idx
    out[O_STATION] = s
    out[O_LATERAL] = e
    out[O_HEADING] = (psi_rad - hp + math.pi) % _TWO_PI - math.pi
    d_cmd = _steer(samples, s0, ds, prm, state, out, s, x_m, y_m, psi_rad, vx_mps, vy_mps, dt_s)
    fx = _speed_control(prm, state, out, t_s, vx_mps, dt_s)
    return d_cmd, fx


def _trace_of(profile) -> tuple[np.ndarray, float]:
    """(speeds, step) of a profile that is a drive cycle's trace
    (:class:`~hubev_gym.maneuvers.cycle.CycleTrace`: ``trace_mps``, ``trace_step_s``); an empty
    trace for a hold-ramp-hold profile."""
    trace = getattr(profile, "trace_mps", None)
    if trace is None:
        return NO_TRACE, 1.0
    return trace, float(profile.trace_step_s)


def _output(index: int, doc: str) -> property:
    """Read-only attribute: entry ``index`` of the kernel's output array, as a Python float."""
    return property(lambda self: self._out.item(index), doc=doc)


def _constant(field: str, doc: str) -> property:
    """Attribute backed by field ``field`` of the kernel's constants (settable)."""
    def fset(self, value: float) -> None:
        self._set_constants(**{field: float(value)})
    return property(lambda self: getattr(self._prm, field), fset, doc=doc)


class Driver:
    """Path-following and speed-tracking driver; see the module docstring for the laws.

    The constants live in a :class:`DriverConstants`, the memory (steer angle, speed integral, path
    hint) in a state array and the last step's intermediates in an output array, all read and
    written by the compiled :func:`driver_step`; the public attributes below are views on them.
    """

    def __init__(self, params: DriverParams, chassis: ChassisParams, cornering_stiffness_front: float,
                 cornering_stiffness_rear: float, path: Path, speed_profile: SpeedProfile,
                 resistance: ResistanceParams | None = None):
        if not (cornering_stiffness_front > 0 and cornering_stiffness_rear > 0):
            raise ValueError("cornering stiffnesses must be > 0")
        self.params = params
        p = params
        if resistance is not None:
            drag_k = resistance.drag_factor_kgpm
            rolling_n = resistance.rolling_resistance_coeff * chassis.mass_kg * GRAVITY_MPS2
        else:
            drag_k = rolling_n = 0.0
        constants = (
            p.preview_time_s, p.min_preview_m, p.steering_rate_max_radps, p.steering_max_rad,
            p.speed_kp_per_s, p.speed_ki_per_s2, p.fx_max_n, p.fx_min_n,
            p.speed_integral_limit_mps2 / p.speed_ki_per_s2 if p.speed_ki_per_s2 > 0 else 0.0,
            chassis.wheelbase_m,
            stability_factor(chassis, cornering_stiffness_front, cornering_stiffness_rear),
            chassis.mass_kg + 4.0 * chassis.wheel_inertia_kgm2 / chassis.wheel_radius_m ** 2,
            drag_k, rolling_n, LONGITUDINAL_MODES.index(p.longitudinal))
        trace, step = _trace_of(speed_profile)
        self._prm = DriverConstants(*(float(c) for c in constants), speed_profile.constants, trace, step)
        self._state = np.zeros(N_STATE)
        self._out = np.zeros(N_OUT)
        self._speed_profile = speed_profile
        self.path = path
        self.reset()

    # ------------------------------------------------------------------------- kernel records
    def kernel_state(self) -> DriverState:
        """The driver's own state and output arrays (:func:`driver_step` updates them in place)."""
        return DriverState(self._state, self._out)

    def kernel_constants(self) -> DriverConstants:
        """The constants :func:`driver_step` reads (replaced when a constant or the profile changes)."""
        return self._prm

    # ------------------------------------------------------- path, speed profile and constants
    @property
    def path(self) -> Path:
        return self._path

    @path.setter
    def path(self, path: Path) -> None:
        self._path = path
        self._set_constants()
        # compiled overload for these argument types (a type-checked call on copies first)
        self._step = compiled_entry(driver_step, path.samples, float(path.s_start_m),
                                    float(path.ds_m), self._prm, self._state.copy(),
                                    self._out.copy(), 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.01)

    def _set_constants(self, **changes) -> None:
        """Replace fields of the kernel's constants and rebind the kernel's leading arguments."""
        self._prm = self._prm._replace(**changes)
        path = self._path
        self._head = (path.samples, float(path.s_start_m), float(path.ds_m), self._prm,
                      self._state, self._out)

    @property
    def speed_profile(self) -> SpeedProfile:
        return self._speed_profile

    @speed_profile.setter
    def speed_profile(self, sp: SpeedProfile) -> None:
        self._speed_profile = sp
        trace, step = _trace_of(sp)
        self._set_constants(speed=sp.constants, trace_mps=trace, trace_step_s=step)

    wheelbase_m = _constant("wheelbase_m", "Wheelbase L [m].")
    stability_factor = _constant("stability_factor", "Understeer stability factor K of Eq. 4 [s²/m²].")
    equivalent_mass_kg = _constant("equivalent_mass_kg", "m_eq = m + 4 J_w / R² [kg].")
    drag_k = _constant("drag_k", "½ρC_dA [kg/m] (F_aero = drag_k v_x|v_x|).")
    rolling_n = _constant("rolling_n", "Rolling resistance f_r m g [N].")

    # ------------------------------------------------------------------------- state / outputs
    @property
    def delta_rad(self) -> float:
        """Last steer command δ [rad] (the start of the next step's rate limit)."""
        return self._state.item(S_DELTA)

    @delta_rad.setter
    def delta_rad(self, value: float) -> None:
        self._state[S_DELTA] = value
        self._out[O_DELTA] = value

    @property
    def speed_integral_m(self) -> float:
        """∫e_v dt of the speed PI [m]."""
        return self._state.item(S_INTEGRAL)

    @speed_integral_m.setter
    def speed_integral_m(self, value: float) -> None:
        self._state[S_INTEGRAL] = value

    @property
    def handed_over(self) -> bool:
        """``full_demand``: whether v_x has reached the target speed (the PI drives from then on)."""
        return self._state.item(S_HANDED_OVER) != 0.0

    @property
    def fx_saturated(self) -> bool:
        """Whether the last F_x demand was clamped to [fx_min_n, fx_max_n]."""
        return self._out.item(O_SATURATED) != 0.0

    fx_demand_n = _output(O_FX, "Last F_x demand [N].")
    station_m = _output(O_STATION, "Station s of the CG's projection on the path [m].")
    lateral_error_m = _output(O_LATERAL, "Lateral error e (left of the path positive) [m].")
    heading_error_rad = _output(O_HEADING, "Heading error ψ − ψ_p wrapped to [−π, π) [rad].")
    preview_m = _output(O_PREVIEW, "Preview distance L_p [m].")
    curvature_cmd_per_m = _output(O_CURVATURE, "Pure-pursuit curvature κ_cmd [1/m].")
    delta_unlimited_rad = _output(O_DELTA_UNLIMITED, "δ before the rate and angle limits [rad].")
    v_ref_mps = _output(O_V_REF, "Reference speed v_ref [m/s].")
    speed_error_mps = _output(O_SPEED_ERROR, "e_v = v_ref − v_x [m/s].")
    fx_unsaturated_n = _output(O_FX_UNSATURATED, "F_x before the clamp [N].")

    def reset(self, delta_rad: float = 0.0) -> None:
        """Forget the integrator, the path hint and the last outputs; start from steer ``delta_rad``."""
        st, out = self._state, self._out
        st[S_DELTA] = float(delta_rad)
        st[S_INTEGRAL] = 0.0
        st[S_HINT] = -1.0
        st[S_HANDED_OVER] = 0.0
        out[:] = 0.0
        out[O_DELTA] = st[S_DELTA]
        out[O_V_REF] = self.speed_profile.v_ref(0.0)

    def act(self, t_s: float, x_m: float, y_m: float, psi_rad: float, vx_mps: float, vy_mps: float,
            dt_s: float) -> tuple[float, float]:
        """One control step: returns (front road-wheel steer angle δ [rad], F_x demand [N])."""
        return self._step(*self._head, float(t_s), float(x_m), float(y_m), float(psi_rad),
                          float(vx_mps), float(vy_mps), float(dt_s))
