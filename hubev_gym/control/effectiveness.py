"""Map from wheel torques to the generalised demand v_d = [F_x, ΔM_z] (Eq. 35-37)."""

from __future__ import annotations

import numba
import numpy as np

from hubev_gym import detmath


@numba.njit(cache=True)
def effectiveness_matrix(delta_rad: float, a_m: float, track_m: float, radius_m: float,
                         out: np.ndarray) -> np.ndarray:
    """B_d of Eq. 37 into ``out`` (2, 4), wheel order fl, fr, rl, rr: v_d = B_d u_d [N, N·m] for
    u_d [N·m]."""
    b = out
    c, s = detmath.cos(delta_rad), detmath.sin(delta_rad)
    h = 0.5 * track_m
    inv_r = 1.0 / radius_m
    b[0, 0] = b[0, 1] = c * inv_r
    b[0, 2] = b[0, 3] = inv_r
    b[1, 0] = (-h * c + a_m * s) * inv_r
    b[1, 1] = (h * c + a_m * s) * inv_r
    b[1, 2] = -h * inv_r
    b[1, 3] = h * inv_r
    return b


@numba.njit(cache=True)
def least_norm_torques(b_d: np.ndarray, v_d: np.ndarray) -> np.ndarray:
    """u = B_dᵀ (B_d B_dᵀ)⁻¹ v_d: the minimum-norm torques meeting v_d exactly (at δ_f = 0 an even
    split, T_i = F_x R/4 ∓ ΔM_z R/(2c)). Closed-form 2 x 2 inverse; B_d has full row rank."""
    m00 = m01 = m11 = 0.0
    for j in range(4):
        m00 += b_d[0, j] * b_d[0, j]
        m01 += b_d[0, j] * b_d[1, j]
        m11 += b_d[1, j] * b_d[1, j]
    det = m00 * m11 - m01 * m01
    y0 = (m11 * v_d[0] - m01 * v_d[1]) / det
    y1 = (m00 * v_d[1] - m01 * v_d[0]) / det
    u = np.empty(4)
    for j in range(4):
        u[j] = b_d[0, j] * y0 + b_d[1, j] * y1
    return u


def even_split(b_d: np.ndarray, fx_n: float, mz_nm: float, limit_nm: np.ndarray,
               upper_nm: np.ndarray | None = None) -> np.ndarray:
    """The uniform allocation: least-norm torques for [F_x, ΔM_z], clipped to ±``limit_nm`` (4,),
    or to [``limit_nm``, ``upper_nm``] when both bounds are given (the context's announced
    ``torque_min_nm``, ``torque_max_nm``)."""
    u = least_norm_torques(b_d, np.array([fx_n, mz_nm]))
    if upper_nm is None:
        return np.clip(u, -limit_nm, limit_nm)
    return np.clip(u, limit_nm, upper_nm)
