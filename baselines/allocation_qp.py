"""Torque distribution QP of the paper's lower layer (Eq. 35-48), with docs/design.md §7 care.

Problem at one control step (wheel order fl, fr, rl, rr; u in N·m)::

    min  κ_c · J_1(u) / J_1,ref + (1 − κ_c) · J_2(u) / J_2,ref                 (Eq. 41, 46)
    s.t. B_d u = v_d = [F_x, ΔM_z]                                             (Eq. 36-37, 42, 47)
         T_min,i <= u_i <= T_max,i,  T_max,i = min(μ̂ R F_z,i, T_lim,i) = −T_min,i   (Eq. 43-45, 48)

    J_1 = ½ uᵀ H u,  H = diag(σ_i / (μ̂ R F_z,i)²)                              (Eq. 38-39)
    J_2 = Σ P_loss,i = Σ g_i u_i                                               (Eq. 40, Eq. 9)

Departures from the printed equations, each a trap of the paper (docs/design.md §7):

* **Both quadrants of Eq. 9.** g_i has the sign of the torque it was evaluated at, so Gᵀu read
  literally rewards driving one wheel and braking another (a "negative loss"). The loss is
  piecewise linear in u: g⁺_i u_i when motoring and |g⁻_i| |u_i| when generating, with g⁺ and g⁻
  from Eq. 9 at the wheel's speed. The QP is solved in the split variables u = p − n, p, n >= 0
  (8 variables), which is exactly Eq. 7-9 on each side of zero and convex. A 1e-6 relative
  ε (p² + n²) keeps the split unique (and the Hessian positive definite) at κ_c = 1.
* **Normalisation** (``allocation.normalisation: even_split``): J_1 is a dimensionless utilisation,
  J_2 a power in watts; literally weighted, J_2 swamps J_1 for every κ_c < 1. Each term is divided
  by its value at the even (least-norm) split of the same demand (with |u_i| floored at the g_i
  evaluation torque), so both are O(1) at every load level and road and κ_c really blends them.
* **κ_c floor** (``kappa_c_min``): at κ_c = 0 Eq. 41 is a linear program whose optimum jumps between
  vertices; the floor keeps J strictly convex in u, the optimum unique and continuous.
* **g_i** evaluated at |T| >= ``loss_eval_min_torque_nm`` and clamped (Eq. 9 at T -> 0, where η -> 0).
* **Infeasible demand** (v_d outside the set B_d can reach inside the bounds, decided exactly by
  :func:`demand_feasible`): never an exception. The prioritised fallback keeps ΔM_z and scales F_x
  back to the largest feasible fraction (status ``"scaled_fx"``); if ΔM_z alone is out of reach
  both are scaled, ΔM_z as little as possible (``"scaled_fx_mz"``). The scaled demand is then met
  exactly by the same QP. A solver failure returns the clipped least-norm torques (``"failed"``).

``allocation.solver`` picks the solver of the same QP: ``exact`` (the default) enumerates its
KKT conditions (:mod:`baselines.allocation_exact`: no iteration tolerance, ~1 candidate per
solve, within 1e-9 of the peak torque of piqp run to 1e-13 residuals; one compiled call for all
copies of a batch, :func:`solve_exact_rows`); ``piqp`` is piqp's dense interior-point method (the
paper's "primal-dual interior-point method"), set up once and updated every step; ``daqp`` uses
daqp's active-set method through qpsolvers. Variables are scaled by the motor's peak torque and the
equality rows by their magnitudes, so the solver's default tolerances mean the same thing on every road.
"""

from __future__ import annotations

import dataclasses
from typing import Any, NamedTuple

import numba
import numpy as np

from baselines.allocation_exact import exact_split_qp
from hubev_gym import detmath
from hubev_gym._numba import compiled_entry
from hubev_gym.config import AllocationParams
from hubev_gym.control.effectiveness import least_norm_torques
from hubev_gym.plant.motor import MotorGrid, loss_coefficient_w_per_nm
from hubev_gym.status import AllocationStatus

STATUSES = tuple(AllocationStatus)  # indexed by the kernel's status code
_SPLIT_REG = 1e-6           # relative ε of ε (p² + n²) (uniqueness of the split at κ_c = 1)
_FEASIBILITY_TOL = 1e-9     # relative tolerance of the exact feasibility test
# scaled demands sit this fraction inside the reachable set: thick enough for the interior point
# (at 1e-6 piqp returned non-optimal splits of the free wheels: up to 3.2× the optimal cost on
# the split-μ launch;
# tests/test_allocation_qp.py test_scaled_fallback_is_optimal_against_an_independent_solver)
_SCALE_MARGIN = 1e-3


class AllocationResult(NamedTuple):
    """One solve: the torques [N·m] (4,), an :class:`~hubev_gym.status.AllocationStatus`, the
    demand actually met (F_x [N], ΔM_z [N·m]) and the solver's iteration count."""

    torque_nm: np.ndarray
    status: AllocationStatus
    fx_met_n: float
    mz_met_nm: float
    iterations: int


# ----------------------------------------------------------------------------- feasibility
@numba.njit(cache=True)
def _zonotope(b_d: np.ndarray, lo: np.ndarray, hi: np.ndarray,
              row_scale: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The reachable set {B_d u : lo <= u <= hi} (rows scaled) as a 2-D zonotope: centre (2,) and
    face table (6, 3) of unit normals (nx, ny) and support half-widths. The faces of a 2-D
    zonotope are perpendicular to its generators; the two axes are added so that a degenerate
    (collinear) set is still bounded in both directions. A zero generator gives a zero row."""
    centre = np.zeros(2)
    gx = np.empty(4)
    gy = np.empty(4)
    for j in range(4):
        mid = 0.5 * (lo[j] + hi[j])
        half = 0.5 * (hi[j] - lo[j])
        centre[0] += b_d[0, j] * row_scale[0] * mid
        centre[1] += b_d[1, j] * row_scale[1] * mid
        gx[j] = b_d[0, j] * row_scale[0] * half
        gy[j] = b_d[1, j] * row_scale[1] * half
    faces = np.zeros((6, 3))
    for k in range(6):
        if k < 4:
            nx, ny = -gy[k], gx[k]
        else:
            nx, ny = (1.0, 0.0) if k == 4 else (0.0, 1.0)
        norm = detmath.hypot(nx, ny)
        if norm < 1e-12:
            continue
        nx /= norm
        ny /= norm
        support = 0.0
        for j in range(4):
            support += abs(nx * gx[j] + ny * gy[j])
        faces[k, 0], faces[k, 1], faces[k, 2] = nx, ny, support
    return centre, faces


@numba.njit(cache=True)
def _slack(b_d: np.ndarray, lo: np.ndarray, hi: np.ndarray, fx: float, mz: float,
           row_scale: np.ndarray) -> float:
    """min over the zonotope's faces of (support − |n·(v − centre)|), relative; >= 0 iff
    v = (fx, mz) is reachable (B_d u = v with lo <= u <= hi)."""
    centre, faces = _zonotope(b_d, lo, hi, row_scale)
    dx = fx * row_scale[0] - centre[0]
    dy = mz * row_scale[1] - centre[1]
    worst = np.inf
    for k in range(6):
        nx, ny, support = faces[k, 0], faces[k, 1], faces[k, 2]
        if nx != 0.0 or ny != 0.0:
            worst = min(worst, support - abs(nx * dx + ny * dy) + _FEASIBILITY_TOL * (1.0 + support))
    return worst


def demand_feasible(b_d: np.ndarray, lo: np.ndarray, hi: np.ndarray, fx_n: float, mz_nm: float,
                    row_scale: np.ndarray | None = None) -> bool:
    """Exact test: is there u with B_d u = [F_x, ΔM_z] and lo <= u <= hi? (The reachable set is a
    2-D zonotope; a point is inside iff it is inside every face's slab.)"""
    rs = np.ones(2) if row_scale is None else row_scale
    return bool(_slack(b_d, lo, hi, fx_n, mz_nm, rs) >= 0.0)


@numba.njit(cache=True)
def _line_max(b_d: np.ndarray, lo: np.ndarray, hi: np.ndarray, base_fx: float, base_mz: float,
              dir_fx: float, dir_mz: float, row_scale: np.ndarray) -> float:
    """Largest t ∈ [0, 1] with base + t·dir reachable, for a reachable ``base``: every face slab
    |n·(v − centre)| <= support is an interval in t, so the answer is exact, no iteration."""
    centre, faces = _zonotope(b_d, lo, hi, row_scale)
    bx, by = base_fx * row_scale[0] - centre[0], base_mz * row_scale[1] - centre[1]
    dx, dy = dir_fx * row_scale[0], dir_mz * row_scale[1]
    t = 1.0
    for k in range(6):
        nx, ny, support = faces[k, 0], faces[k, 1], faces[k, 2]
        alpha = nx * bx + ny * by
        beta = nx * dx + ny * dy
        if beta > 1e-15:
            t = min(t, (support - alpha) / beta)
        elif beta < -1e-15:
            t = min(t, (support + alpha) / -beta)
    return max(t, 0.0)


@numba.njit(cache=True)
def _max_fraction(b_d: np.ndarray, lo: np.ndarray, hi: np.ndarray, fx: float, mz: float,
                  row_scale: np.ndarray) -> tuple[float, float]:
    """Prioritised scaling (λ_F, λ_M) ∈ [0, 1]²: the largest λ_M (ΔM_z first), then the largest λ_F
    with (λ_F F_x, λ_M ΔM_z) reachable. (0, 0) is always reachable (lo <= 0 <= hi)."""
    lam_m = _line_max(b_d, lo, hi, 0.0, 0.0, 0.0, mz, row_scale)
    lam_f = _line_max(b_d, lo, hi, 0.0, lam_m * mz, fx, 0.0, row_scale)
    return lam_f, lam_m


# ------------------------------------------------------------------------------- QP data
class Scaling(NamedTuple):
    """How the QP is scaled and normalised (fixed per vehicle)."""

    t_scale: float          # variables in units of the motor's peak torque [N·m]
    row_scale: np.ndarray   # (2,) equality rows to ~1 for a full-torque wheel
    normalise: bool         # divide J_1, J_2 by their even-split values
    t_floor: float          # |u_i| floor of that even split [N·m]


class QPData(NamedTuple):
    """The solver's arrays, filled in place every step (piqp reads them)."""

    P: np.ndarray    # (8, 8), Fortran order
    c: np.ndarray    # (8,)
    A: np.ndarray    # (2, 8), Fortran order
    b: np.ndarray    # (2,)
    xl: np.ndarray   # (8,)
    xu: np.ndarray   # (8,)


@numba.njit(cache=True)
def _fill(b_d: np.ndarray, fx: float, mz: float, lo: np.ndarray, hi: np.ndarray, g_pos: np.ndarray,
          g_neg: np.ndarray, h_diag: np.ndarray, kappa_c: float, sc: Scaling, qp: QPData) -> None:
    """Scaled split QP in x = [p; n] / t_scale: P = w_1 t² [[H, −H], [−H, H]], c = w_2 t [g⁺; |g⁻|]."""
    t_scale, row_scale, t_floor = sc.t_scale, sc.row_scale, sc.t_floor
    P, c, A, b, xl, xu = qp
    j1 = j2 = 1.0
    if sc.normalise:
        v = np.empty(2)
        v[0] = fx
        v[1] = mz
        u0 = least_norm_torques(b_d, v)
        j1 = j2 = 0.0
        for i in range(4):
            mag = max(abs(u0[i]), t_floor)
            j1 += 0.5 * h_diag[i] * mag * mag
            j2 += (g_pos[i] if u0[i] >= 0.0 else g_neg[i]) * mag
    w1 = kappa_c / j1 * t_scale * t_scale
    w2 = (1.0 - kappa_c) / j2 * t_scale
    # ε (p² + n²): strictly convex in the split variables (unique p, n even at κ_c = 1, where the
    # p + n direction would be free); at the optimum p n = 0, so it adds ε u² — 1e-6 relative
    eps = _SPLIT_REG * w1 * 0.25 * h_diag.sum() + 1e-12
    P[:, :] = 0.0
    for i in range(4):
        h = w1 * h_diag[i]
        P[i, i] = h + eps
        P[i + 4, i + 4] = h + eps
        P[i, i + 4] = -h
        P[i + 4, i] = -h
        c[i] = w2 * g_pos[i]
        c[i + 4] = w2 * g_neg[i]
        for r in range(2):
            A[r, i] = b_d[r, i] * t_scale * row_scale[r]
            A[r, i + 4] = -A[r, i]
        xl[i] = 0.0
        xl[i + 4] = 0.0
        xu[i] = max(hi[i], 0.0) / t_scale
        xu[i + 4] = max(-lo[i], 0.0) / t_scale
    b[0] = fx * row_scale[0]
    b[1] = mz * row_scale[1]


@numba.njit(cache=True)
def scaled_demand(b_d: np.ndarray, lo: np.ndarray, hi: np.ndarray, fx: float, mz: float,
                  row_scale: np.ndarray) -> tuple[int, float, float]:
    """The prioritised fallback for a demand beyond the reachable set (module docstring):
    (status index of :data:`STATUSES`, F_x, ΔM_z to be met) — the demand itself when reachable;
    else ΔM_z kept and F_x scaled to the largest reachable fraction (1), or both scaled, ΔM_z as
    little as possible (2), :data:`_SCALE_MARGIN` inside the set (an interior-point method needs
    a non-empty interior)."""
    code = 0
    if _slack(b_d, lo, hi, fx, mz, row_scale) < 0.0:
        lam_f, lam_m = _max_fraction(b_d, lo, hi, fx, mz, row_scale)
        fx *= lam_f * (1.0 - _SCALE_MARGIN)
        if lam_m < 1.0:
            code = 2
            mz *= lam_m * (1.0 - _SCALE_MARGIN)
        else:
            code = 1
    return code, fx, mz


@numba.njit(cache=True)
def _prepare(b_d: np.ndarray, fx: float, mz: float, lo: np.ndarray, hi: np.ndarray, g_pos: np.ndarray,
             g_neg: np.ndarray, h_diag: np.ndarray, kappa_c: float, sc: Scaling,
             qp: QPData) -> tuple[int, float, float]:
    """Feasibility test, prioritised scaling if needed, QP data. Returns (status index, F_x, ΔM_z
    to be met)."""
    code, fx, mz = scaled_demand(b_d, lo, hi, fx, mz, sc.row_scale)
    _fill(b_d, fx, mz, lo, hi, g_pos, g_neg, h_diag, kappa_c, sc, qp)
    return code, fx, mz


@numba.njit(cache=True)
def _finish(x: np.ndarray, t_scale: float, lo: np.ndarray, hi: np.ndarray,
            b_d: np.ndarray) -> tuple[np.ndarray, float, float]:
    """u = t (p − n) clipped to the bounds (solver round-off), and B_d u."""
    u = np.empty(4)
    fx = mz = 0.0
    for i in range(4):
        u[i] = min(max((x[i] - x[i + 4]) * t_scale, lo[i]), hi[i])
        fx += b_d[0, i] * u[i]
        mz += b_d[1, i] * u[i]
    return u, fx, mz


@numba.njit(cache=True)
def _solve_exact(b_d: np.ndarray, fx: float, mz: float, lo: np.ndarray, hi: np.ndarray, g_pos: np.ndarray,
                 g_neg: np.ndarray, h_diag: np.ndarray, kappa_c: float, sc: Scaling, qp: QPData,
                 x: np.ndarray) -> tuple[int, np.ndarray, float, float, int]:
    """One solve by :func:`~baselines.allocation_exact.exact_split_qp`: (status index, u (4,),
    F_x and ΔM_z met, candidates evaluated); no solution: the clipped least-norm torques (status
    ``failed``, as a solver failure)."""
    code, fx, mz = _prepare(b_d, fx, mz, lo, hi, g_pos, g_neg, h_diag, kappa_c, sc, qp)
    n = exact_split_qp(qp.P, qp.c, qp.A, qp.b, qp.xu, x)
    if n < 0:
        code, n = 3, 0
        v = np.empty(2)
        v[0], v[1] = fx, mz
        u0 = least_norm_torques(b_d, v)
        for i in range(4):
            ui = min(max(u0[i], lo[i]), hi[i]) / sc.t_scale
            x[i], x[i + 4] = max(ui, 0.0), max(-ui, 0.0)
    u, fx_met, mz_met = _finish(x, sc.t_scale, lo, hi, b_d)
    return code, u, fx_met, mz_met, n


@numba.njit(cache=True)
def solve_exact_rows(b_d: np.ndarray, fx: np.ndarray, mz: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                     fixed: np.ndarray, n_fixed: np.ndarray, g_pos: np.ndarray, g_neg: np.ndarray,
                     h_diag: np.ndarray, kappa_c: np.ndarray, sc: Scaling):
    """The exact QP of every row (N copies of one vehicle, one call): B_d (N, 2, 4), demands (N,),
    bounds, fixed torques, g⁺, |g⁻|, H (N, 4), n_fixed (N,), κ_c (N,) already floored. The fixed
    motors' share is subtracted as :meth:`baselines.policies.ReferencePolicy.solve_qp` does, then
    each row is :func:`_solve_exact`, bit for bit the single solve. Returns u (N, 4), status
    indices, F_x and ΔM_z met, candidates (N,)."""
    n = fx.shape[0]
    qp = QPData(np.zeros((8, 8)), np.zeros(8), np.zeros((2, 8)), np.zeros(2), np.zeros(8), np.ones(8))
    x = np.zeros(8)
    u = np.empty((n, 4))
    code, iters = np.empty(n, np.int64), np.empty(n, np.int64)
    fx_met, mz_met = np.empty(n), np.empty(n)
    for r in range(n):
        f, m = fx[r], mz[r]
        if n_fixed[r]:
            f -= detmath.dot(b_d[r, 0], fixed[r])
            m -= detmath.dot(b_d[r, 1], fixed[r])
        code[r], u[r], fx_met[r], mz_met[r], iters[r] = _solve_exact(
            b_d[r], f, m, lo[r], hi[r], g_pos[r], g_neg[r], h_diag[r], kappa_c[r], sc, qp, x)
    return u, code, fx_met, mz_met, iters


@numba.njit(cache=True)
def quadrant_loss_coefficients(torque_nm: np.ndarray, omega_radps: np.ndarray, min_torque_nm: float,
                               max_abs_w_per_nm: float, grid: MotorGrid) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 9 on both sides of zero at each wheel's speed: (g⁺, |g⁻|) >= 0 [W/(N·m)].

    The side the motor is on is evaluated at its present |T|, the other side at the floor torque
    (the cost of starting to drive / to regenerate there).
    """
    g_pos = np.empty(4)
    g_neg = np.empty(4)
    for i in range(4):
        t = torque_nm[i]
        g_pos[i] = loss_coefficient_w_per_nm(max(t, min_torque_nm), omega_radps[i], min_torque_nm,
                                             max_abs_w_per_nm, grid)
        g_neg[i] = -loss_coefficient_w_per_nm(min(t, -min_torque_nm), omega_radps[i], min_torque_nm,
                                              max_abs_w_per_nm, grid)
    return g_pos, g_neg


@numba.njit(cache=True)
def adhesion_weights(sigma: np.ndarray, mu_hat: np.ndarray, wheel_load_n: np.ndarray, radius_m: float,
                     load_floor_n: float) -> np.ndarray:
    """H of Eq. 39: σ_i / (μ̂_i R F_z,i)² [1/(N·m)²], F_z floored (a lifted wheel)."""
    h = np.empty(4)
    for i in range(4):
        cap = mu_hat[i] * radius_m * max(wheel_load_n[i], load_floor_n)
        h[i] = sigma[i] / (cap * cap)
    return h


@numba.njit(cache=True)
def torque_bounds(mu_hat: np.ndarray, wheel_load_n: np.ndarray, radius_m: float,
                  torque_limit_nm: np.ndarray) -> np.ndarray:
    """Eq. 45: T_max,i = min(μ̂ R F_z,i, T_lim,i) >= 0; the lower bound is −T_max,i."""
    t = np.empty(4)
    for i in range(4):
        t[i] = max(min(mu_hat[i] * radius_m * max(wheel_load_n[i], 0.0), torque_limit_nm[i]), 0.0)
    return t


@numba.njit(cache=True)
def announced_bounds(t_max: np.ndarray, torque_min_nm: np.ndarray,
                     torque_max_nm: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """The Eq. 45 bounds ∓``t_max`` intersected with the context's announced motor bounds
    (:class:`~hubev_gym.context.AllocationContext` ``torque_min_nm`` / ``torque_max_nm``,
    docs/design.md §14): (lo, hi, fixed, n_fixed). A motor announced with lo = hi ≠ 0 (``stuck``)
    is *fixed*: its torque is known, so its bounds become 0 and ``fixed`` holds the torque, whose
    share of the demand the caller subtracts before the QP and adds back after it (the QP keeps
    lo <= 0 <= hi). A healthy motor's bounds are exactly ∓``t_max`` (T_max <= T_lim)."""
    lo = np.empty(4)
    hi = np.empty(4)
    fixed = np.zeros(4)
    n_fixed = 0
    for i in range(4):
        if torque_min_nm[i] == torque_max_nm[i] and torque_max_nm[i] != 0.0:
            fixed[i] = torque_max_nm[i]
            n_fixed += 1
            lo[i] = hi[i] = 0.0
        else:
            lo[i] = -t_max[i] if torque_min_nm[i] <= -t_max[i] else min(torque_min_nm[i], 0.0)
            hi[i] = t_max[i] if torque_max_nm[i] >= t_max[i] else max(torque_max_nm[i], 0.0)
    return lo, hi, fixed, n_fixed


class InputConstants(NamedTuple):
    """What :func:`allocation_inputs` needs besides the context (SI)."""

    sigma: np.ndarray           # σ_i of Eq. 39
    radius_m: float
    load_floor_n: float         # F_z floor in H (a lifted wheel)
    min_torque_nm: float        # g_i evaluated at |T| >= this
    max_abs_w_per_nm: float     # |g_i| clamp
    grid: MotorGrid             # the motor's loss map


def input_constants(params: AllocationParams, radius_m: float, grid: MotorGrid) -> InputConstants:
    return InputConstants(np.asarray(params.wheel_weights, float), float(radius_m),
                          params.wheel_load_floor_n, params.loss_eval_min_torque_nm,
                          params.loss_coefficient_max_w_per_nm, grid)


@numba.njit(cache=True)
def allocation_inputs(mu_hat: np.ndarray, wheel_load_n: np.ndarray, torque_limit_nm: np.ndarray,
                      torque_nm: np.ndarray, omega_radps: np.ndarray,
                      k: InputConstants) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One call for the per-step QP data: (T_max of Eq. 45, g⁺, |g⁻| of Eq. 9, H of Eq. 39)."""
    hi = torque_bounds(mu_hat, wheel_load_n, k.radius_m, torque_limit_nm)
    g_pos, g_neg = quadrant_loss_coefficients(torque_nm, omega_radps, k.min_torque_nm, k.max_abs_w_per_nm,
                                              k.grid)
    h = adhesion_weights(k.sigma, mu_hat, wheel_load_n, k.radius_m, k.load_floor_n)
    return hi, g_pos, g_neg, h


# ------------------------------------------------------------------------------- the solver
class AllocationQP:
    """Eq. 35-48 solved every control step; one instance per vehicle (the piqp workspace is reused).

    Parameters
    ----------
    params:
        ``controller.allocation`` (:class:`~hubev_gym.config.controller.AllocationParams`).
    peak_torque_nm, radius_m, half_track_m:
        Motor peak torque (variable scaling), wheel radius R and half track c/2 (row scaling).
    """

    def __init__(self, params: AllocationParams, peak_torque_nm: float, radius_m: float,
                 half_track_m: float):
        self.params = params
        self.t_scale = float(peak_torque_nm)
        self.sigma = np.asarray(params.wheel_weights, float)
        # rows of B_d u scaled to ~1 for a full-torque wheel: F_x by R/T, ΔM_z by R/((c/2) T)
        self.row_scale = np.array([radius_m / self.t_scale, radius_m / (half_track_m * self.t_scale)])
        self.radius_m = float(radius_m)
        self.half_track_m = float(half_track_m)
        self.P = np.zeros((8, 8), order="F")
        self.c = np.zeros(8)
        self.A = np.zeros((2, 8), order="F")
        self.b = np.zeros(2)
        self.xl = np.zeros(8)
        self.xu = np.ones(8)
        self._x = np.zeros(8)  # the exact solver's [p; n]
        self.iterations = 0
        self.scaling = Scaling(self.t_scale, self.row_scale, params.normalisation == "even_split",
                               float(params.loss_eval_min_torque_nm))
        self.data = QPData(self.P, self.c, self.A, self.b, self.xl, self.xu)
        self._solver = None
        self._bind_kernels()
        if params.solver == "piqp":
            self._setup_piqp()

    def _bind_kernels(self) -> None:
        """Native entry points of the two kernels (no per-call type dispatch, :mod:`hubev_gym._numba`)."""
        b_d = np.zeros((2, 4))
        b_d[0] = 1.0
        b_d[1] = [-1.0, 1.0, -1.0, 1.0]
        v4, one = np.ones(4), np.ones(4)
        self._prepare = compiled_entry(_prepare, b_d, 0.0, 0.0, -v4, v4, one, one, one, 0.5, self.scaling,
                                       self.data)
        self._finish = compiled_entry(_finish, np.zeros(8), 1.0, -v4, v4, b_d)
        self._exact = None
        if self.params.solver == "exact":
            self._exact = compiled_entry(_solve_exact, b_d, 0.0, 0.0, -v4, v4, one, one, one, 0.5,
                                         self.scaling, self.data, self._x)

    def with_solver(self, solver: str) -> AllocationQP:
        """A new instance for the same vehicle and parameters, solved by ``solver`` (``exact``,
        ``piqp``, ``daqp``: ``allocation.solver``)."""
        params = dataclasses.replace(self.params, solver=solver)
        return AllocationQP(params, self.t_scale, self.radius_m, self.half_track_m)

    def _setup_piqp(self) -> None:
        from hubev_gym.control.piqp_build import piqp_module

        piqp = piqp_module()

        s = piqp.DenseSolver()
        s.settings.verbose = False
        s.settings.compute_timings = False
        s.settings.max_iter = 100  # typical solves take 7-15 iterations
        # converged = primal and dual residuals below eps; the extra duality-gap test stalls on
        # degenerate vertices (demand at the edge of the reachable set, many bounds active) although
        # the iterate is already the optimum (tests compare every solve with daqp's active set)
        s.settings.check_duality_gap = False
        # the same set-up data every time (a reset must not depend on the last problem solved)
        self.P[:] = 0.0
        self.c[:] = 0.0
        self.A[:] = 0.0
        self.b[:] = 0.0
        self.xl[:] = 0.0
        self.xu[:] = 1.0
        np.fill_diagonal(self.P, 1.0)
        self.A[0, :4] = 1.0
        self.A[0, 4:] = -1.0
        self.A[1, [1, 3]] = 1.0
        self.A[1, [0, 2]] = -1.0
        s.setup(self.P, self.c, self.A, self.b, None, None, None, self.xl, self.xu)
        self._solver = s
        self._solved = piqp.PIQP_SOLVED

    @property
    def solver_build(self) -> str:
        """The module of the piqp build that solves (``piqp.piqp_python``,
        :mod:`hubev_gym.control.piqp_build`); ``""`` for ``solver: exact`` and ``daqp``."""
        return type(self._solver).__module__ if self._solver is not None else ""

    @property
    def solver_settings(self) -> Any:
        """The settings of the piqp workspace that solves (piqp's ``settings`` object: ``verbose``,
        ``max_iter``, ``check_duality_gap``, ...; the live object, not a copy); None for
        ``solver: exact`` and ``daqp``."""
        return self._solver.settings if self._solver is not None else None

    def reset(self) -> None:
        """A fresh solver workspace. piqp's result depends, at the 1e-8 level, on the problem the
        workspace solved before; an episode must not depend on the episodes before it (same seed,
        same episode), so policies call this at every episode start."""
        if self._solver is not None:
            self._setup_piqp()

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        for key in ("_solver", "_prepare", "_finish", "_exact"):  # native handles: rebuilt on load
            state[key] = None
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind_kernels()
        if self.params.solver == "piqp":
            self._setup_piqp()

    # ------------------------------------------------------------------------------ solve
    def solve(self, b_d: np.ndarray, fx_n: float, mz_nm: float, lo: np.ndarray, hi: np.ndarray,
              g_pos: np.ndarray, g_neg: np.ndarray, h_diag: np.ndarray, kappa_c: float) -> AllocationResult:
        """Solve Eq. 46-48 for demand (F_x [N], ΔM_z [N·m]) at effectiveness B_d (2, 4).

        ``lo``/``hi`` (4,) are the Eq. 45 bounds [N·m] (lo <= 0 <= hi); ``g_pos``/``g_neg`` (4,) the
        Eq. 9 loss coefficients when motoring / generating, both >= 0 [W/(N·m)]; ``h_diag`` (4,) the
        Eq. 39 weights; ``kappa_c`` the Eq. 54 weight (floored at ``kappa_c_min``).
        """
        p = self.params
        k_c = min(max(float(kappa_c), p.kappa_c_min), 1.0)
        if self._exact is not None:
            code, u, fx_met, mz_met, self.iterations = self._exact(
                b_d, float(fx_n), float(mz_nm), lo, hi, g_pos, g_neg, h_diag, k_c, self.scaling, self.data,
                self._x)
            return AllocationResult(u, STATUSES[code], fx_met, mz_met, self.iterations)
        code, fx, mz = self._prepare(b_d, float(fx_n), float(mz_nm), lo, hi, g_pos, g_neg, h_diag, k_c,
                                     self.scaling, self.data)
        x = self._solve_scaled()
        if x is None:
            code = 3
            x = self._fallback_x(b_d, fx, mz, lo, hi)
        u, fx_met, mz_met = self._finish(x, self.t_scale, lo, hi, b_d)
        return AllocationResult(u, STATUSES[code], fx_met, mz_met, self.iterations)

    def _fallback_x(self, b_d, fx, mz, lo, hi) -> np.ndarray:
        u = np.clip(least_norm_torques(b_d, np.array([fx, mz])), lo, hi) / self.t_scale
        return np.concatenate((np.maximum(u, 0.0), np.maximum(-u, 0.0)))

    def _solve_scaled(self) -> np.ndarray | None:
        if self._solver is not None:
            s = self._solver
            s.update(P=self.P, c=self.c, A=self.A, b=self.b, x_l=self.xl, x_u=self.xu)
            ok = s.solve() == self._solved
            res = s.result
            self.iterations = res.info.iter
            return res.x if ok else None
        from qpsolvers import solve_qp

        x = solve_qp(np.ascontiguousarray(self.P), self.c, A=np.ascontiguousarray(self.A), b=self.b,
                     lb=self.xl, ub=self.xu, solver=self.params.solver)
        self.iterations = 0
        return None if x is None or not np.all(np.isfinite(x)) else x
