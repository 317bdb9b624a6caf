"""Linear 2-DOF (single-track) reference model of the upper layer (paper Section 2.2, Eq. 1-6).

States ``x = [beta, gamma]`` (sideslip [rad], yaw rate [rad/s]), input the front steering angle
``delta_f`` [rad]. Linear tires ``F_y = -C alpha`` with *axle* cornering stiffnesses ``C_f, C_r``
[N/rad] (positive numbers), ISO 8855 signs (left turn: ``delta_f > 0``, ``gamma > 0``).

* Eq. 1-3: ``x_dot = A(v) x + B(v) delta_f``.
* Stability factor ``K = m / L^2 (b C_r - a C_f) / (C_f C_r)`` [s^2/m^2]; ``K > 0`` understeer.
* Eq. 4: steady state ``gamma_d* = v / ((1 + K v^2) L) delta_f`` and
  ``beta_d* = (b/L - m a v^2 / (L^2 C_r)) / (1 + K v^2) delta_f`` (verified symbolically and by a
  test against ``-A^-1 B delta_f``).
* Eq. 5-6: friction cap ``gamma_d = min(|gamma_d*|, |margin mu g / v|) sgn(delta_f)``,
  ``beta_d = 0``; the margin (0.85 in the paper) comes from the config.

Every ``1/v`` uses ``max(v, min_speed_mps)`` (docs/design.md section 6): at standstill the 2-DOF matrices
and the cap ``mu g / v`` would blow up.

Remark on Eq. 6 (paper): ``sgn(delta_f)`` equals ``sgn(gamma_d*)`` only while ``1 + K v^2 > 0``, i.e.
always for an understeering vehicle and below the critical speed ``sqrt(-1/K)`` for an
oversteering one. Above the critical speed the steady state of Eq. 4 does not exist (the 2-DOF
model is unstable) and ``gamma_d*`` flips sign; Eq. 6 as printed then keeps the driver's turning
direction, which is the sensible choice and what this implementation does.
"""

from __future__ import annotations

from typing import NamedTuple

import numba
import numpy as np

from hubev_gym import detmath
from hubev_gym.config import GRAVITY_MPS2, ChassisParams, ReferenceModelParams


class SingleTrackConstants(NamedTuple):
    """Constants of the linear single-track model (Eq. 1-3), SI."""

    m: float   # mass [kg]
    iz: float  # yaw inertia [kg m²]
    a: float   # CG to front axle [m]
    b: float   # CG to rear axle [m]
    cf: float  # front axle cornering stiffness C_f [N/rad]
    cr: float  # rear axle cornering stiffness C_r [N/rad]


def single_track_constants(chassis: ChassisParams, ref: ReferenceModelParams) -> SingleTrackConstants:
    return SingleTrackConstants(float(chassis.mass_kg), float(chassis.yaw_inertia_kgm2),
                                float(chassis.cg_to_front_axle_m), float(chassis.cg_to_rear_axle_m),
                                float(ref.cornering_stiffness_front_npr),
                                float(ref.cornering_stiffness_rear_npr))


@numba.njit(cache=True)
def single_track_coefficients(v: float, delta: float, st: SingleTrackConstants
                              ) -> tuple[float, float, float, float, float, float]:
    """Entries of the linear single-track model with C_f cos δ_f (Eq. 14-15; Eq. 2-3 at δ_f = 0):
    (ã11, ã12, ã21, ã22, e1, e2) with Ã = [[ã11, ã12], [ã21, ã22]] and E_c = [e1, e2] (= B of
    Eq. 3 at δ_f = 0). ``v`` must already be guarded (> 0)."""
    m, iz, a, b, cf, cr = st
    cfc = cf * detmath.cos(delta)
    return (-(cfc + cr) / (m * v), -(a * cfc - b * cr) / (m * v * v) - 1.0,
            -(a * cfc - b * cr) / iz, -(a * a * cfc + b * b * cr) / (iz * v),
            cfc / (m * v), a * cfc / iz)


def stability_factor(chassis: ChassisParams, c_front_npr: float, c_rear_npr: float) -> float:
    """Understeer stability factor K = m / L² (b C_r − a C_f) / (C_f C_r) of Eq. 4 [s²/m²], from
    the axle cornering stiffnesses; K > 0 means understeer."""
    L = chassis.wheelbase_m
    return (chassis.mass_kg / L**2 * (chassis.cg_to_rear_axle_m * c_rear_npr
                                      - chassis.cg_to_front_axle_m * c_front_npr)
            / (c_front_npr * c_rear_npr))


class ReferenceConstants(NamedTuple):
    """What the capped reference of Eq. 4-6 reads (SI)."""

    min_speed_mps: float      # every 1/v at max(v, this)
    stability_factor: float   # K [s²/m²]
    wheelbase_m: float        # L
    margin_g_mps2: float      # margin · g of Eq. 6


@numba.njit(cache=True)
def desired_yaw_rate(v_mps: float, delta_rad: float, mu_hat: float, rc: ReferenceConstants) -> float:
    """γ_d of Eq. 6: min(|γ_d*|, margin μ̂ g / v) sgn(δ_f), γ_d* of Eq. 4, at the guarded speed;
    inputs finite and μ̂ > 0 (checked by :meth:`ReferenceModel.desired`)."""
    if delta_rad == 0.0:
        return 0.0
    v = v_mps if v_mps > rc.min_speed_mps else rc.min_speed_mps
    den = 1.0 + rc.stability_factor * v * v
    gamma_star = abs(v / (den * rc.wheelbase_m) * delta_rad)
    cap = rc.margin_g_mps2 * abs(mu_hat) / v
    g = gamma_star if gamma_star < cap else cap
    return g if delta_rad > 0.0 else -g


_desired_yaw_rate = desired_yaw_rate.py_func  # the same code in Python: cheaper than a native call here


class ReferenceModel:
    """2-DOF reference model and the capped desired ``(beta_d, gamma_d)`` of Eq. 6.

    ``desired`` runs on plain floats (no numpy) so it costs well under a microsecond.
    """

    def __init__(self, ref_params: ReferenceModelParams, chassis_params: ChassisParams):
        self.params = ref_params
        self.chassis = chassis_params
        self._m = float(chassis_params.mass_kg)
        self._a = float(chassis_params.cg_to_front_axle_m)
        self._b = float(chassis_params.cg_to_rear_axle_m)
        self._l = float(chassis_params.wheelbase_m)
        self._cf = float(ref_params.cornering_stiffness_front_npr)
        self._cr = float(ref_params.cornering_stiffness_rear_npr)
        self._single_track = single_track_constants(chassis_params, ref_params)
        self._vmin = float(ref_params.min_speed_mps)
        self._margin_g = float(ref_params.lateral_accel_margin) * GRAVITY_MPS2
        m, a, b, l_, cr = self._m, self._a, self._b, self._l, self._cr
        self._k = stability_factor(chassis_params, self._cf, self._cr)
        self._beta_c0 = b / l_                      # beta_d* numerator: b/L - (m a / (L^2 C_r)) v^2
        self._beta_c2 = m * a / (l_**2 * cr)
        self.constants = ReferenceConstants(self._vmin, self._k, self._l, self._margin_g)
        """The constants of :func:`desired_yaw_rate` (:meth:`kernel_constants`)."""

    def kernel_constants(self) -> ReferenceConstants:
        """The constants :func:`desired_yaw_rate` reads."""
        return self.constants

    # ------------------------------------------------------------------ model
    @property
    def stability_factor(self) -> float:
        """``K = m / L^2 (b C_r - a C_f) / (C_f C_r)`` [s^2/m^2] (Eq. 4); > 0 means understeer."""
        return self._k

    def guarded_speed(self, v_mps: float) -> float:
        """``max(v, min_speed_mps)``: the speed every 1/v of this model is evaluated at."""
        return v_mps if v_mps > self._vmin else self._vmin

    def state_matrices(self, v_mps: float) -> tuple[np.ndarray, np.ndarray]:
        """``A(v)`` (2x2, Eq. 2) and ``B(v)`` (2,, Eq. 3) at the guarded speed."""
        a11, a12, a21, a22, b1, b2 = single_track_coefficients(self.guarded_speed(v_mps), 0.0,
                                                               self._single_track)
        return np.array([[a11, a12], [a21, a22]]), np.array([b1, b2])

    def steady_state(self, v_mps: float, delta_rad: float) -> tuple[float, float]:
        """Uncapped steady state ``(beta_d*, gamma_d*)`` of Eq. 4 at the guarded speed."""
        v = self.guarded_speed(v_mps)
        den = 1.0 + self._k * v * v
        return ((self._beta_c0 - self._beta_c2 * v * v) / den * delta_rad,
                v / (den * self._l) * delta_rad)

    # -------------------------------------------------------------- reference
    def desired(self, v_mps: float, delta_rad: float, mu_hat: float) -> tuple[float, float]:
        """Capped reference ``(beta_d, gamma_d)`` of Eq. 6.

        ``gamma_d = min(|gamma_d*|, |margin mu_hat g / v|) sgn(delta_f)`` and ``beta_d = 0``.
        Raises ``ValueError`` on non-finite input or ``mu_hat <= 0``.
        """
        s = v_mps + delta_rad + mu_hat
        if s - s != 0.0 or not mu_hat > 0.0:     # NaN or inf anywhere (one cheap test), or mu <= 0
            raise ValueError(f"ReferenceModel.desired: non-finite or invalid input v_mps={v_mps!r}, "
                             f"delta_rad={delta_rad!r}, mu_hat={mu_hat!r} (mu_hat must be > 0)")
        return 0.0, _desired_yaw_rate(v_mps, delta_rad, mu_hat, self.constants)
