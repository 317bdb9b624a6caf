"""The torque geometry the action modes share: the null space of B_d (Eq. 37) and the exact
projection onto the motors' box within it, and the pair and axle solutions of [F_x, ΔM_z].

Null-space directions (continuous in δ_f, h = c/2): ``n_axle`` = [1, 1, −cos δ + a sin δ / h,
−cos δ − a sin δ / h] moves drive torque from the rear axle to the front one, ``n_diag`` =
[1, −1, −cos δ, cos δ] from the fr–rl diagonal to the fl–rr one; both satisfy B_d n = 0 (a test
checks it) and are scaled to unit length.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from hubev_gym import detmath


@numba.njit(cache=True)
def nullspace_basis(delta_rad: float, a_m: float, half_track_m: float) -> np.ndarray:
    """(4, 2) unit null-space directions [n_axle, n_diag] of B_d at δ_f (see module docstring)."""
    c, s = detmath.cos(delta_rad), detmath.sin(delta_rad)
    k = a_m * s / half_track_m
    n = np.empty((4, 2))
    n[0, 0], n[1, 0], n[2, 0], n[3, 0] = 1.0, 1.0, -c + k, -c - k
    n[0, 1], n[1, 1], n[2, 1], n[3, 1] = 1.0, -1.0, -c, c
    for j in range(2):
        norm = math.sqrt(n[0, j] ** 2 + n[1, j] ** 2 + n[2, j] ** 2 + n[3, j] ** 2)
        for i in range(4):
            n[i, j] /= norm
    return n


@numba.njit(cache=True)
def least_squares_2(n: np.ndarray, d: np.ndarray) -> np.ndarray:
    """argmin_z |n z − d| for n (4, 2) of full rank: the normal equations nᵀn z = nᵀd by Cramer's
    rule, summed in index order (LAPACK's ``lstsq`` sums in a CPU-dependent order). The columns of
    :func:`nullspace_basis` are unit vectors at an angle near 90° (cos = −2kc/|n_a||n_d|), so the
    2 × 2 system is well conditioned."""
    g00 = g01 = g11 = r0 = r1 = 0.0
    for i in range(4):
        g00 += n[i, 0] * n[i, 0]
        g01 += n[i, 0] * n[i, 1]
        g11 += n[i, 1] * n[i, 1]
        r0 += n[i, 0] * d[i]
        r1 += n[i, 1] * d[i]
    det = g00 * g11 - g01 * g01
    z = np.empty(2)
    z[0] = (g11 * r0 - g01 * r1) / det
    z[1] = (g00 * r1 - g01 * r0) / det
    return z


@numba.njit(cache=True)
def project_to_box_plane(u0: np.ndarray, n: np.ndarray, z: np.ndarray, lo: np.ndarray,
                         hi: np.ndarray) -> tuple[np.ndarray, bool]:
    """Closest point (in z, Euclidean in the N-metric's coordinates) to ``z`` of the polygon
    {z : lo <= u0 + N z <= hi}; returns (u0 + N z*, feasible). Exact: the optimum is z itself, a
    projection onto one edge line, or a vertex (intersection of two lines). Empty polygon →
    (clip(u0 + N z), False)."""
    m = 8
    ax = np.empty(m)
    ay = np.empty(m)
    bb = np.empty(m)
    for i in range(4):  # n_i·z <= hi_i − u0_i  and  −n_i·z <= u0_i − lo_i
        ax[i], ay[i], bb[i] = n[i, 0], n[i, 1], hi[i] - u0[i]
        ax[i + 4], ay[i + 4], bb[i + 4] = -n[i, 0], -n[i, 1], u0[i] - lo[i]
    tol = 1e-9 * (1.0 + np.abs(bb).max())

    def inside(x: float, y: float) -> bool:
        for k in range(m):
            if ax[k] * x + ay[k] * y > bb[k] + tol:
                return False
        return True

    best_x, best_y, best_d = 0.0, 0.0, np.inf
    if inside(z[0], z[1]):
        best_x, best_y, best_d = z[0], z[1], 0.0
    else:
        for k in range(m):
            a2 = ax[k] * ax[k] + ay[k] * ay[k]
            if a2 < 1e-18:
                continue
            t = (ax[k] * z[0] + ay[k] * z[1] - bb[k]) / a2
            x, y = z[0] - t * ax[k], z[1] - t * ay[k]
            d = (x - z[0]) ** 2 + (y - z[1]) ** 2
            if d < best_d and inside(x, y):
                best_x, best_y, best_d = x, y, d
        for k in range(m):
            for q in range(k + 1, m):
                det = ax[k] * ay[q] - ay[k] * ax[q]
                if abs(det) < 1e-12:
                    continue
                x = (bb[k] * ay[q] - ay[k] * bb[q]) / det
                y = (ax[k] * bb[q] - bb[k] * ax[q]) / det
                d = (x - z[0]) ** 2 + (y - z[1]) ** 2
                if d < best_d and inside(x, y):
                    best_x, best_y, best_d = x, y, d
    u = np.empty(4)
    feasible = best_d < np.inf
    for i in range(4):
        if feasible:
            u[i] = u0[i] + n[i, 0] * best_x + n[i, 1] * best_y
            u[i] = min(max(u[i], lo[i]), hi[i])
        else:
            u[i] = min(max(u0[i] + n[i, 0] * z[0] + n[i, 1] * z[1], lo[i]), hi[i])
    return u, feasible


@numba.njit(cache=True)
def pair_torques(b_d: np.ndarray, fx: float, mz: float, i: int, j: int) -> np.ndarray:
    """Torques with only wheels ``i`` and ``j`` on, meeting [F_x, ΔM_z] by their 2×2 block of B_d;
    a singular block (|δ_f| → 90° for an axle) gets the least-norm F_x-only solution of the pair."""
    u = np.zeros(4)
    det = b_d[0, i] * b_d[1, j] - b_d[0, j] * b_d[1, i]
    if abs(det) > 1e-12:
        u[i] = (fx * b_d[1, j] - b_d[0, j] * mz) / det
        u[j] = (b_d[0, i] * mz - fx * b_d[1, i]) / det
    else:
        norm = b_d[0, i] * b_d[0, i] + b_d[0, j] * b_d[0, j] + 1e-30
        u[i], u[j] = fx * b_d[0, i] / norm, fx * b_d[0, j] / norm
    return u


@numba.njit(cache=True)
def axle_split_torques(b_d: np.ndarray, fx: float, mz: float, rear_fx: float, rear_mz: float) -> np.ndarray:
    """Torques with the rear axle carrying shares ``rear_fx`` of F_x and ``rear_mz`` of ΔM_z, each
    axle solving its 2×2 block of B_d (Eq. 36-37) exactly; a singular block (|δ_f| → 90°) gets
    the even split of its share."""
    u = np.zeros(4)
    for axle in range(2):
        i, j = 2 * axle, 2 * axle + 1
        share_fx = rear_fx if axle == 1 else 1.0 - rear_fx
        share_mz = rear_mz if axle == 1 else 1.0 - rear_mz
        pair = pair_torques(b_d, share_fx * fx, share_mz * mz, i, j)
        u[i], u[j] = pair[i], pair[j]
    return u
