"""Incremental yaw-moment MPC of the upper layer (paper Section 3, Eq. 11-34).

Prediction model (Eq. 13-15): the 2-DOF model with the corrective yaw moment ``u = Delta M_z`` as
input and the steering angle ``w = delta_f`` as a measured disturbance held constant over the
horizon,

    x_dot = A~(v, delta_f) x + B~ u + E_c(v, delta_f) w,     x = [beta, gamma],

with the ``cos(delta_f)`` factors of Eq. 14-15 and every ``1/v`` at ``max(v, mpc.min_speed_mps)``.
Discretisation with the sample time ``T_s``: forward Euler (Eq. 17-18, the paper's choice) or
``exact`` zero-order hold, ``expm(T_s [[A~, B~, E_c], [0, 0, 0]])`` of the augmented continuous
system (compiled scaling-and-squaring Taylor series; a test checks it against ``scipy.linalg.expm``).
Incremental form (Eq. 19-22): augmented state ``xi = [beta, gamma, u(k-1)]``, input ``Delta u``,
output ``y = C xi = [beta, gamma]``.

Prediction (Eq. 23-26), ``Y = S_xi xi + S_u Delta U + S_w w`` with ``Y = [y(k+1); ...; y(k+N_p)]``
(rows interleave ``beta, gamma``) and, for block row ``j = 1..N_p``:

* ``S_xi``: ``C A^j``;
* ``S_u`` block ``(j, l)``, ``l = 1..N_c``: ``C A^(j-l) B`` if ``l <= j`` else 0 (``Delta u = 0``
  beyond ``N_c``);
* ``S_w``: ``sum_{i=0}^{j-1} C A^i E`` -- a *cumulative* sum. The printed Eq. 26 repeats
  ``sum_{i=0}^{N_p-1}`` in every row below the first, which is wrong (docs/design.md section 6).

Cost (Eq. 28) ``J = (Y - R)^T Q (Y - R) + Delta U^T W Delta U``, ``Q = diag(q_beta, q_gamma, ...)``,
``W = w I``. With the free-response error ``e0 = S_xi xi + S_w w - R``,
``J = Delta U^T H Delta U + F^T Delta U + const``, ``H = S_u^T Q S_u + W``,
``F = 2 S_u^T Q e0``. (The printed Eq. 29 is garbled: it multiplies ``Delta U`` twice, uses
``S_xi^T Q R_k`` and drops ``S_w w`` and ``xi``.) The solver form is ``min 1/2 x^T P x + c^T x``,
``P = 2 H``, ``c = F``.

Constraints: Eq. 30 ``|Delta u_i| <= Delta u_max`` and Eq. 31 on the cumulative input
``-u_max <= u(k-1) + sum_{j<=i} Delta u_j <= u_max`` (i = 0..N_c-1), i.e. ``L Delta U`` with the
lower-triangular matrix of ones ``L`` -- one two-sided inequality ``h_l <= G Delta U <= h_u`` with
``G = [I; L]`` (see :meth:`YawMomentMPC.qp_matrices`). ``Delta U = 0`` is always feasible (the
controller keeps ``|u(k-1)| <= u_max``), so the QP is never infeasible.

Receding horizon (Eq. 34): ``Delta M_z(k) = Delta M_z(k-1) + Delta u*(k)``.

Numerics and speed
------------------
* One ``numba.njit`` kernel builds everything that depends on ``(v, delta_f, xi, r)`` into a
  preallocated workspace (closed-form powers of the block-triangular augmented ``A``; no
  allocation on the Euler path), ~2.5 us per call; ``Q``, ``W``, ``G`` and the solvers are set
  up once.
* The solver sees a *scaled* copy of the QP: variables ``z = Delta U / Delta u_max`` (the
  increment bounds become +-1) and the cost divided by its largest Hessian diagonal. In SI units
  ``H`` is ~1e-7 and piqp's absolute tolerances (1e-8) would be meaningless; the optimum is the
  same.
* The increment bounds go to piqp as box bounds ``x_l, x_u`` and only the ``L`` rows as ``G``
  (measured: stacking ``[I; L]`` as ``G`` costs ~60 % more).
* Exact reduction: while ``|u(k-1)| + N_c Delta u_max <= u_max`` the cumulative rows are implied by
  the box (``|sum_{j<=i} Delta u_j| <= (i+1) Delta u_max``) and a box-only QP is solved (about half
  the time). Same optimum, no approximation.
* The applied increment and moment are finally clipped to their limits: an interior-point
  iterate approaches active bounds from inside to ~1e-9 only.

Solvers (``solver=``): ``"piqp"`` -- piqp's native ``DenseSolver``, set up once, ``update()`` per step
(default: measured fastest, see ``hubev-bench``); ``"qpsolvers"`` --
``qpsolvers.solve_qp(..., solver="piqp")``, which builds a new problem and solver every call.
``hubev-bench`` measures both (docs/benchmarks.md).

Known limitation of the paper's formulation (not changed here): the incremental form is
offset-free only while the plant has the prediction model's equilibria. There is no disturbance
model, so on a mismatched plant (measured on the linear plant: C_r 20 % low -> 4-7 %, C_f 20 %
high -> 2-11 % steady yaw-rate error) an offset remains.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numba
import numpy as np

from hubev_gym._numba import compiled_entry
from hubev_gym.config import ChassisParams, ControllerParams
from hubev_gym.control.reference_model import (
    SingleTrackConstants,
    single_track_coefficients,
    single_track_constants,
)

SOLVERS = ("piqp", "qpsolvers")
"""Solver back-ends of :class:`YawMomentMPC` (the first is the default)."""


class MPCConstants(NamedTuple):
    """What the compiled kernels read (SI): the prediction model and the QP's weights and limits."""

    model: SingleTrackConstants
    sample_time_s: float           # T_s
    weight_sideslip: float         # q_beta of Q (Eq. 28)
    weight_yaw_rate: float         # q_gamma of Q
    weight_increment: float        # w of W = w I
    increment_max_nm: float        # Delta u_max (Eq. 30)
    moment_max_nm: float           # u_max (Eq. 31)
    min_speed_mps: float           # every 1/v at max(v, this)
    n_p: int                       # prediction horizon N_p
    n_c: int                       # control horizon N_c
    exact: bool                    # exact ZOH (else forward Euler, Eq. 17-18)


class WorkspaceLayout(NamedTuple):
    """Offsets of the arrays inside the flat workspace (:func:`workspace_layout`), in storage
    order; ``size`` is the workspace's length."""

    Aa: int    # augmented A (3, 3), Eq. 20
    Ba: int    # augmented B (3,)
    Ea: int    # augmented E (3,)
    Sxi: int   # S_xi (2 N_p, 3), Eq. 24
    Su: int    # S_u (2 N_p, N_c), Eq. 25
    Sw: int    # S_w (2 N_p,), Eq. 26 corrected
    Mb: int    # Markov parameters C A^j B (N_p, 2)
    e0: int    # free-response error (2 N_p,)
    P: int     # P = 2 H (N_c, N_c)
    c: int     # c = F (N_c,)
    Ps: int    # scaled P (N_c, N_c)
    cs: int    # scaled c (N_c,)
    hl: int    # Eq. 31 lower bounds on L z (N_c,)
    hu: int    # Eq. 31 upper bounds (N_c,)
    size: int


@numba.njit(cache=True)
def workspace_layout(n_p: int, n_c: int) -> WorkspaceLayout:
    """The one definition of the workspace's layout (the kernels and the controller's views)."""
    o_sxi = 15
    o_su = o_sxi + 6 * n_p
    o_sw = o_su + 2 * n_p * n_c
    o_mb = o_sw + 2 * n_p
    o_e0 = o_mb + 2 * n_p
    o_p = o_e0 + 2 * n_p
    o_c = o_p + n_c * n_c
    o_ps = o_c + n_c
    o_cs = o_ps + n_c * n_c
    o_hl = o_cs + n_c
    o_hu = o_hl + n_c
    return WorkspaceLayout(0, 9, 12, o_sxi, o_su, o_sw, o_mb, o_e0, o_p, o_c, o_ps, o_cs, o_hl, o_hu,
                           o_hu + n_c)


def _mpc_constants(cp: ControllerParams, ch: ChassisParams, ts: float, exact: bool) -> MPCConstants:
    mp = cp.mpc
    return MPCConstants(single_track_constants(ch, cp.reference_model), float(ts), float(mp.weight_sideslip),
                        float(mp.weight_yaw_rate), float(mp.weight_increment),
                        float(mp.yaw_moment_increment_max_nm), float(mp.yaw_moment_max_nm),
                        float(mp.min_speed_mps), int(mp.prediction_horizon), int(mp.control_horizon),
                        bool(exact))


# --------------------------------------------------------------------------- numba kernels
@numba.njit(cache=True)
def _expm_taylor(M: np.ndarray) -> np.ndarray:
    """``expm(M)`` of a small square matrix: scaling and squaring + degree-12 Taylor series.

    After scaling ``||M / 2^s||_inf <= 0.25`` the truncation error is < 0.25^13 / 13! ~ 2e-18
    (relative), far below double rounding; for the 2-DOF model ``||A~ T_s||`` is O(1), s = 0..3.
    """
    n = M.shape[0]
    nrm = 0.0
    for i in range(n):
        row = 0.0
        for j in range(n):
            row += abs(M[i, j])
        nrm = max(nrm, row)
    s = 0
    while nrm > 0.25:
        nrm *= 0.5
        s += 1
    X = M * (0.5 ** s)
    term = np.eye(n)
    acc = np.eye(n)
    for k in range(1, 13):
        term = _matmul(term, X) / k
        acc += term
    for _ in range(s):
        acc = _matmul(acc, acc)
    return acc


@numba.njit(cache=True)
def _matmul(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """``A @ B`` summed in index order (numba's ``@`` calls BLAS, whose order depends on the CPU)."""
    out = np.zeros((A.shape[0], B.shape[1]))
    for i in range(A.shape[0]):
        for k in range(A.shape[1]):
            a = A[i, k]
            for j in range(B.shape[1]):
                out[i, j] = out[i, j] + a * B[k, j]
    return out


@numba.njit(cache=True)
def _discrete_model(v: float, delta: float, cst: MPCConstants, Aa: np.ndarray, Ba: np.ndarray,
                    Ea: np.ndarray) -> None:
    """Augmented discrete model (Eq. 20-22) ``Aa`` (3x3), ``Ba`` (3), ``Ea`` (3) at ``(v, delta)``.

    Continuous Eq. 14-15 at the guarded speed ``max(v, v_min)``; Euler (Eq. 17-18) or exact ZOH.
    """
    ts = cst.sample_time_s
    if v < cst.min_speed_mps:
        v = cst.min_speed_mps
    a11, a12, a21, a22, e1, e2 = single_track_coefficients(v, delta, cst.model)
    b2 = 1.0 / cst.model.iz            # B~ = [0, 1/I_z]
    if not cst.exact:
        Aa[0, 0] = 1.0 + a11 * ts
        Aa[0, 1] = a12 * ts
        Aa[1, 0] = a21 * ts
        Aa[1, 1] = 1.0 + a22 * ts
        Aa[0, 2] = 0.0
        Aa[1, 2] = b2 * ts
        Ea[0] = e1 * ts
        Ea[1] = e2 * ts
    else:
        Mc = np.zeros((4, 4))          # d/dt [x, u, w] = [[A~, B~, E_c], [0, 0, 0]] [x, u, w]
        Mc[0, 0] = a11 * ts
        Mc[0, 1] = a12 * ts
        Mc[1, 0] = a21 * ts
        Mc[1, 1] = a22 * ts
        Mc[1, 2] = b2 * ts
        Mc[0, 3] = e1 * ts
        Mc[1, 3] = e2 * ts
        Ex = _expm_taylor(Mc)
        Aa[0, 0] = Ex[0, 0]
        Aa[0, 1] = Ex[0, 1]
        Aa[1, 0] = Ex[1, 0]
        Aa[1, 1] = Ex[1, 1]
        Aa[0, 2] = Ex[0, 2]
        Aa[1, 2] = Ex[1, 2]
        Ea[0] = Ex[0, 3]
        Ea[1] = Ex[1, 3]
    Aa[2, 0] = 0.0
    Aa[2, 1] = 0.0
    Aa[2, 2] = 1.0
    Ba[0] = Aa[0, 2]                   # B = [B_d; 1]: the same column as A's u(k-1) column
    Ba[1] = Aa[1, 2]
    Ba[2] = 1.0
    Ea[2] = 0.0


@numba.njit(cache=True, inline="always")
def _predict(delta: float, beta: float, gamma: float, u_prev: float, beta_d: float, gamma_d: float,
             n_p: int, ws: np.ndarray, lay: WorkspaceLayout, with_prediction: bool) -> None:
    """Stage 2 (and ``e0`` of stage 3): per prediction step j+1 the Markov parameter
    ``C A^j B = s_{j+1}`` and ``e0 = C A^{j+1} xi + S_w w - R``; with ``with_prediction`` also
    ``S_xi`` (``C A^{j+1} = [A_d^{j+1}, s_{j+1}]``) and ``S_w`` (Eq. 24, 26 corrected)."""
    oA, oE, oSxi, oSw, oMb, oe0 = lay.Aa, lay.Ea, lay.Sxi, lay.Sw, lay.Mb, lay.e0
    d00, d01, d10, d11 = ws[oA], ws[oA + 1], ws[oA + 3], ws[oA + 4]
    bd0, bd1 = ws[oA + 2], ws[oA + 5]
    ed0, ed1 = ws[oE], ws[oE + 1]
    p00, p01, p10, p11 = 1.0, 0.0, 0.0, 1.0      # A_d^j
    s0, s1 = 0.0, 0.0                           # s_j
    w0, w1 = 0.0, 0.0                           # sum_{i<j} A_d^i E_d
    for j in range(n_p):
        # s_{j+1} = A_d^j B_d + s_j ;  sum_{i<=j} A_d^i E_d ;  then A_d^{j+1}
        s0, s1 = p00 * bd0 + p01 * bd1 + s0, p10 * bd0 + p11 * bd1 + s1
        w0, w1 = p00 * ed0 + p01 * ed1 + w0, p10 * ed0 + p11 * ed1 + w1
        p00, p01, p10, p11 = (d00 * p00 + d01 * p10, d00 * p01 + d01 * p11,
                              d10 * p00 + d11 * p10, d10 * p01 + d11 * p11)
        if with_prediction:
            r = oSxi + 6 * j                    # C A^{j+1} = [A_d^{j+1}, s_{j+1}]
            ws[r] = p00
            ws[r + 1] = p01
            ws[r + 2] = s0
            ws[r + 3] = p10
            ws[r + 4] = p11
            ws[r + 5] = s1
            ws[oSw + 2 * j] = w0                # S_w, prediction step j+1
            ws[oSw + 2 * j + 1] = w1
        ws[oMb + 2 * j] = s0                    # Markov parameter C A^j B = s_{j+1}
        ws[oMb + 2 * j + 1] = s1
        ws[oe0 + 2 * j] = p00 * beta + p01 * gamma + s0 * u_prev + w0 * delta - beta_d
        ws[oe0 + 2 * j + 1] = p10 * beta + p11 * gamma + s1 * u_prev + w1 * delta - gamma_d


@numba.njit(cache=True, inline="always")
def _fill_su(n_p: int, n_c: int, ws: np.ndarray, lay: WorkspaceLayout) -> None:
    """``S_u`` (Eq. 25): block (j, l) = ``C A^(j-l) B`` for l <= j, else 0 (inspection only)."""
    for j in range(n_p):
        r0 = lay.Su + 2 * j * n_c
        for col in range(n_c):
            if col <= j:
                ws[r0 + col] = ws[lay.Mb + 2 * (j - col)]
                ws[r0 + n_c + col] = ws[lay.Mb + 2 * (j - col) + 1]
            else:
                ws[r0 + col] = 0.0
                ws[r0 + n_c + col] = 0.0


@numba.njit(cache=True, inline="always")
def _gradient(cst: MPCConstants, ws: np.ndarray, lay: WorkspaceLayout) -> None:
    """Stage 3, ``c = F = 2 S_u^T Q e0`` (Toeplitz ``S_u``): ``c_i = 2 sum_{j>=i} q M_{j-i} e0_j``."""
    qb2 = 2.0 * cst.weight_sideslip
    qg2 = 2.0 * cst.weight_yaw_rate
    use_b = qb2 != 0.0                          # default config: yaw rate only
    oMb, oe0 = lay.Mb, lay.e0
    for i in range(cst.n_c):
        acc_b = 0.0
        acc_g = 0.0
        for j in range(i, cst.n_p):
            t = oMb + 2 * (j - i)
            acc_g += ws[t + 1] * ws[oe0 + 2 * j + 1]
            if use_b:
                acc_b += ws[t] * ws[oe0 + 2 * j]
        ws[lay.c + i] = qb2 * acc_b + qg2 * acc_g


@numba.njit(cache=True, inline="always")
def _hessian(cst: MPCConstants, ws: np.ndarray, lay: WorkspaceLayout) -> float:
    """Stage 3, ``P = 2 (S_u^T Q S_u + W)``; returns its largest diagonal entry.

    ``P_{i,i+d} = 2 sum_{t=0}^{N_p-1-i-d} q M_{t+d} M_t (+ 2 w if d = 0)``: one running sum per
    diagonal d, read off at the N_c - d lengths it is needed for."""
    n_p, n_c, oMb, oP = cst.n_p, cst.n_c, lay.Mb, lay.P
    qb2 = 2.0 * cst.weight_sideslip
    qg2 = 2.0 * cst.weight_yaw_rate
    w2 = 2.0 * cst.weight_increment
    use_b = qb2 != 0.0
    diag_max = 0.0
    for d in range(n_c):
        acc_b = 0.0
        acc_g = 0.0
        for t in range(n_p - d):
            t1 = oMb + 2 * (t + d)
            t2 = oMb + 2 * t
            acc_g += ws[t1 + 1] * ws[t2 + 1]
            if use_b:
                acc_b += ws[t1] * ws[t2]
            i = n_p - d - 1 - t                 # this prefix length serves row i
            if i < n_c - d:
                val = qb2 * acc_b + qg2 * acc_g
                if d == 0:
                    val += w2
                    if val > diag_max:
                        diag_max = val
                ws[oP + i * n_c + i + d] = val
                ws[oP + (i + d) * n_c + i] = val
    return diag_max


@numba.njit(cache=True, inline="always")
def _scaled_qp(u_prev: float, cost_scale: float, cst: MPCConstants, ws: np.ndarray,
               lay: WorkspaceLayout) -> None:
    """Stage 4: ``Ps = P du^2 / cost_scale``, ``cs = c du / cost_scale`` and the Eq. 31 bounds
    ``hl <= L z <= hu`` in ``z = Delta U / du``."""
    n_c = cst.n_c
    du = cst.increment_max_nm
    umax = cst.moment_max_nm
    sp = du * du / cost_scale
    sc = du / cost_scale
    lo = (-umax - u_prev) / du
    hi = (umax - u_prev) / du
    for i in range(n_c):
        ws[lay.cs + i] = ws[lay.c + i] * sc
        ws[lay.hl + i] = lo
        ws[lay.hu + i] = hi
    for i in range(n_c * n_c):
        ws[lay.Ps + i] = ws[lay.P + i] * sp


@numba.njit(cache=True)
def build_qp(v: float, delta: float, beta: float, gamma: float, u_prev: float, beta_d: float,
           gamma_d: float, cst: MPCConstants, ws: np.ndarray, with_prediction: bool) -> float:
    """Fill the flat workspace ``ws`` (layout: :func:`workspace_layout`) and return the cost scale
    (the solver's cost is the physical one divided by it).

    ``with_prediction`` also fills ``S_xi``, ``S_u`` and ``S_w`` (for inspection and the tests);
    the QP itself needs only the Markov parameters and ``e0``, so the per-step solve skips them.

    1. Augmented discrete model ``A, B, E`` (Eq. 20-22), :func:`_discrete_model`.
    2. ``S_xi``, ``S_u``, ``S_w`` (Eq. 24-26, S_w corrected) from the block structure
       ``A = [[A_d, B_d], [0, 1]]``: ``A^j = [[A_d^j, s_j], [0, 1]]`` with
       ``s_j = sum_{i<j} A_d^i B_d``, so ``C A^j = [A_d^j, s_j]``, the Markov parameters
       ``C A^j B = s_{j+1}`` and ``C A^j E = A_d^j E_d`` -- scalar recursions, no allocation
       (:func:`_predict`, :func:`_fill_su`).
    3. Free-response error ``e0 = S_xi xi + S_w w - R``, ``P = 2 (S_u^T Q S_u + W)``,
       ``c = F = 2 S_u^T Q e0``, using the Toeplitz structure of ``S_u`` (column l = column 0
       shifted down l blocks) (:func:`_gradient`, :func:`_hessian`).
    4. Scaled copy for the solver, ``z = Delta U / du``: ``Ps = P du^2 / cost_scale``,
       ``cs = c du / cost_scale`` with ``cost_scale = max diag(P) du^2``, and the cumulative
       bounds ``hl <= L z <= hu`` of Eq. 31 (:func:`_scaled_qp`).
    """
    lay = workspace_layout(cst.n_p, cst.n_c)
    Aa = ws[lay.Aa:lay.Ba].reshape((3, 3))
    _discrete_model(v, delta, cst, Aa, ws[lay.Ba:lay.Ea], ws[lay.Ea:lay.Sxi])
    _predict(delta, beta, gamma, u_prev, beta_d, gamma_d, cst.n_p, ws, lay, with_prediction)
    if with_prediction:
        _fill_su(cst.n_p, cst.n_c, ws, lay)
    _gradient(cst, ws, lay)
    du = cst.increment_max_nm
    cost_scale = _hessian(cst, ws, lay) * (du * du)
    _scaled_qp(u_prev, cost_scale, cst, ws, lay)
    return cost_scale


@numba.njit(cache=True)
def unconstrained_optimum(Ps: np.ndarray, cs: np.ndarray, hl: np.ndarray, hu: np.ndarray,
                           check_cumulative: bool, x: np.ndarray, work: np.ndarray) -> bool:
    """Solve ``Ps x = -cs`` (Cholesky, Ps is positive definite) into ``x`` and return whether ``x``
    satisfies the scaled Eq. 30 box (|x| <= 1) and, if asked, the Eq. 31 rows ``hl <= L x <= hu``.

    For a convex QP a feasible unconstrained minimiser *is* the constrained optimum (KKT with
    zero multipliers), so the interior-point solve can be skipped exactly.
    """
    n = cs.shape[0]
    Lc = work[:n * n].reshape((n, n))
    for j in range(n):
        d = Ps[j, j]
        for k in range(j):
            d -= Lc[j, k] * Lc[j, k]
        if d <= 0.0:
            return False
        d = math.sqrt(d)
        Lc[j, j] = d
        for i in range(j + 1, n):
            v = Ps[i, j]
            for k in range(j):
                v -= Lc[i, k] * Lc[j, k]
            Lc[i, j] = v / d
    for i in range(n):                       # forward: L y = -c
        v = -cs[i]
        for k in range(i):
            v -= Lc[i, k] * x[k]
        x[i] = v / Lc[i, i]
    for i in range(n - 1, -1, -1):           # backward: L^T x = y
        v = x[i]
        for k in range(i + 1, n):
            v -= Lc[k, i] * x[k]
        x[i] = v / Lc[i, i]
    cum = 0.0
    for i in range(n):
        if x[i] > 1.0 or x[i] < -1.0:
            return False
        cum += x[i]
        if check_cumulative and (cum > hu[i] or cum < hl[i]):
            return False
    return True


class MPCState(NamedTuple):
    """The controller's arrays as the closed loop's kernels read and write them
    (:meth:`YawMomentMPC.kernel_state`: its own arrays, updated in place)."""

    state: np.ndarray       # (4,) ΔM_z(k−1), last increment, failures, shortcut flag (``U_*``)
    workspace: np.ndarray   # the flat workspace (:func:`workspace_layout`)
    ps: np.ndarray          # (N_c, N_c) F-order view: the scaled Hessian
    cs: np.ndarray          # (N_c,) views: scaled gradient, Eq. 31 bounds
    hl: np.ndarray
    hu: np.ndarray
    x_free: np.ndarray      # (N_c,) the unconstrained optimum
    chol: np.ndarray        # (N_c²,) its Cholesky factor
    x_solver: np.ndarray    # (N_c,) the solver's solution (:meth:`YawMomentMPC.take_solution`)
    du_seq: np.ndarray      # (N_c,) ΔU* [N·m] of the last sample


class MPCStageConstants(NamedTuple):
    """What the closed loop's MPC stage reads (:meth:`YawMomentMPC.kernel_constants`, SI)."""

    model: MPCConstants
    u_free_nm: float        # below this |ΔM_z(k−1)| Eq. 31 is implied by Eq. 30 (box-only QP)
    shortcut: bool          # try the unconstrained optimum first


@functools.cache
def idle_mpc_records() -> tuple[MPCState, MPCStageConstants]:
    """Records of the types :meth:`YawMomentMPC.kernel_state` / :meth:`~YawMomentMPC.kernel_constants`
    return, for a loop without an MPC (its stage never reads them)."""
    z = np.zeros(1)
    state = MPCState(np.zeros(4), z, np.zeros((2, 2), order="F"), z, z, z, z, z, z, z)
    model = MPCConstants(SingleTrackConstants(*([1.0] * 6)), 1.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1, 1, False)
    return state, MPCStageConstants(model, 0.0, False)


# the controller's numeric state (YawMomentMPC.state): ΔM_z(k−1), the last increment, failures
# and 1.0 while the last sample was solved by the unconstrained shortcut inside a batch
U_MZ, U_INCREMENT, U_FAILURES, U_BATCH_SHORTCUT = range(4)
APPLIED, HELD_FAILED, HELD_NON_FINITE = range(3)


@numba.njit(cache=True)
def apply_increment(state: np.ndarray, x: np.ndarray, solved: bool, du_max: float, u_max: float,
                    du_seq: np.ndarray) -> int:
    """Eq. 34 with the first increment of the scaled solution ``x`` (``du_seq`` = ``x`` Δu_max,
    the whole sequence), clipped to Eq. 30-31, on ``state`` (``U_*``, in place). Holds ΔM_z(k−1)
    when the solve failed (``solved`` False: ``HELD_FAILED``) or its increment is not finite
    (``HELD_NON_FINITE``); ``APPLIED`` otherwise."""
    u_prev = state[U_MZ]
    du = x[0] * du_max if solved else math.nan
    if du - du != 0.0:                            # failed or non-finite: hold Delta M_z
        state[U_FAILURES] += 1.0
        state[U_INCREMENT] = 0.0
        du_seq[:] = 0.0
        return HELD_NON_FINITE if solved else HELD_FAILED
    for i in range(x.shape[0]):
        du_seq[i] = x[i] * du_max
    # clip: the interior-point iterate may sit ~1e-9 outside an active bound
    du = min(max(du, -du_max), du_max)
    u = min(max(u_prev + du, -u_max), u_max)
    state[U_INCREMENT] = u - u_prev
    state[U_MZ] = u
    return APPLIED


# ----------------------------------------------------------------------------- controller
class YawMomentMPC:
    """Incremental MPC for the corrective yaw moment ``Delta M_z`` (Eq. 11-34).

    Parameters
    ----------
    controller_params : ``ControllerParams`` (cornering stiffnesses from ``reference_model``;
        horizons, weights, limits, discretisation and speed guard from ``mpc``).
    chassis_params : ``ChassisParams`` (m, I_z, a, b).
    sample_time_s : fixed MPC sample time ``T_s`` of the discretisation; default
        ``mpc.sample_time_s``. Call :meth:`step` every ``T_s`` of simulated time.
    solver : ``"piqp"`` (native dense piqp, default) or ``"qpsolvers"``.
    discretization : override ``mpc.discretization`` (``"euler"`` | ``"exact"``).
    unconstrained_shortcut : override ``mpc.unconstrained_shortcut``: first solve the QP without
        constraints (5 x 5 Cholesky, ~1 us) and call the solver only if that optimum violates
        Eq. 30-31. Exact for a convex QP; ``last_status`` then reads ``"solved (unconstrained)"``.
    """

    def __init__(self, controller_params: ControllerParams, chassis_params: ChassisParams, *,
                 sample_time_s: float | None = None, solver: str = "piqp",
                 discretization: str | None = None, unconstrained_shortcut: bool | None = None):
        mp = controller_params.mpc
        ts = mp.sample_time_s if sample_time_s is None else float(sample_time_s)
        if not (math.isfinite(ts) and ts > 0):
            raise ValueError(f"sample_time_s = {sample_time_s!r}: must be a finite number > 0")
        if solver not in SOLVERS:
            raise ValueError(f"solver = {solver!r}: must be one of {list(SOLVERS)}")
        disc = mp.discretization if discretization is None else discretization
        if disc not in ("euler", "exact"):
            raise ValueError(f"discretization = {disc!r}: must be 'euler' or 'exact'")
        if mp.control_horizon > mp.prediction_horizon:     # the loader rejects this already
            raise ValueError(f"control_horizon = {mp.control_horizon} must be <= "
                             f"prediction_horizon = {mp.prediction_horizon}")
        self.params = controller_params
        self.chassis = chassis_params
        self.sample_time_s = ts
        self.solver = solver
        self.discretization = disc
        self.unconstrained_shortcut = (mp.unconstrained_shortcut if unconstrained_shortcut is None
                                       else bool(unconstrained_shortcut))
        self.n_p = n_p = int(mp.prediction_horizon)
        self.n_c = n_c = int(mp.control_horizon)
        self.yaw_moment_max_nm = float(mp.yaw_moment_max_nm)
        self.yaw_moment_increment_max_nm = float(mp.yaw_moment_increment_max_nm)
        # below this |u(k-1)| the cumulative constraints (Eq. 31) are implied by Eq. 30
        self._u_free = self.yaw_moment_max_nm - n_c * self.yaw_moment_increment_max_nm

        self._cst = cst = _mpc_constants(controller_params, chassis_params, ts, disc == "exact")
        self._workspace_views(n_p, n_c)
        # constant structure of Eq. 30-31
        self._L = np.asfortranarray(np.tril(np.ones((n_c, n_c))))
        self._G = np.asfortranarray(np.vstack([np.eye(n_c), self._L]))
        self._xl = -np.ones(n_c)
        self._xu = np.ones(n_c)
        self._dU = np.zeros(n_c)
        self.state = np.zeros(4)
        """ΔM_z(k−1) [N·m], the last increment [N·m], the failure count (``U_*``; read through
        :attr:`delta_mz_nm`, :attr:`last_increment_nm`, :attr:`n_failures`)."""
        self._x_free = np.zeros(n_c)
        self._x_solver = np.zeros(n_c)
        self._chol = np.zeros(n_c * n_c)
        # compiled overloads for exactly these (owned) arrays: no per-call type dispatch
        self._build_entry = compiled_entry(build_qp, 20.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, cst, self._ws,
                                           False)
        self._unconstrained_entry = compiled_entry(
            unconstrained_optimum, self._Ps, self._cs, self._hl, self._hu, True, self._x_free,
            self._chol)
        self._apply_entry = compiled_entry(apply_increment, np.zeros(4), self._x_free, True, 1.0, 1.0,
                                           self._dU.copy())
        self._solved = "solved"
        if solver == "piqp":
            self._setup_native()
        else:
            import qpsolvers
            self._solve_qp = qpsolvers.solve_qp
            self._qp_G = np.vstack([self._L, -self._L])      # one-sided G x <= h
            self._qp_h = np.zeros(2 * n_c)
        self.reset()

    # ------------------------------------------------------------------ kernel records
    def kernel_state(self) -> MPCState:
        """The controller's own arrays (:class:`MPCState`; the loop's kernels update them in place)."""
        return MPCState(self.state, self._ws, self._Ps, self._cs, self._hl, self._hu, self._x_free,
                        self._chol, self._x_solver, self._dU)

    def kernel_constants(self) -> MPCStageConstants:
        """The constants of the closed loop's MPC stage."""
        return MPCStageConstants(self._cst, self._u_free, bool(self.unconstrained_shortcut))

    def take_solution(self, x: np.ndarray | None) -> bool:
        """Keep a solver's solution ``x`` (:meth:`solve_constrained`) in :attr:`MPCState.x_solver`
        for a kernel to apply; False when the solve failed (``None``)."""
        if x is None:
            return False
        self._x_solver[:] = x
        return True

    def note_applied(self, code: int) -> None:
        """A kernel applied the kept solution with :func:`apply_increment`'s ``code``: a non-finite
        solution is a failure of its own (:attr:`last_status`)."""
        if code == HELD_NON_FINITE:
            self._status = "error: non-finite solution"

    # ------------------------------------------------------------------ setup
    def _workspace_views(self, n_p: int, n_c: int) -> None:
        """The flat workspace and the named views on it (layout: :func:`workspace_layout`)."""
        lay = workspace_layout.py_func(n_p, n_c)
        self._ws = ws = np.zeros(lay.size)
        ends = dict(zip(WorkspaceLayout._fields, lay[1:], strict=False))

        def view(name, columns=None, order="C"):
            off = getattr(lay, name)
            block = ws[off:ends[name]]
            return block if columns is None else block.reshape((-1, columns), order=order)

        self._Sxi, self._Su, self._Sw = view("Sxi", 3), view("Su", n_c), view("Sw")
        self._P, self._c = view("P", n_c, "F"), view("c")
        self._Ps, self._cs = view("Ps", n_c, "F"), view("cs")    # piqp wants f-contiguous matrices
        self._hl, self._hu = view("hl"), view("hu")

    def _setup_native(self) -> None:
        from hubev_gym.control.piqp_build import piqp_module

        piqp = piqp_module()

        def new():
            s = piqp.DenseSolver()
            s.settings.verbose = False
            s.settings.compute_timings = False
            s.settings.max_iter = 100                 # typical solves take 6-12 iterations
            return s

        self._solved = piqp.PIQP_SOLVED
        self._build(20.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)   # representative values for setup
        full, box = new(), new()
        full.setup(self._Ps, self._cs, None, None, self._L, self._hl, self._hu, self._xl, self._xu)
        box.setup(self._Ps, self._cs, None, None, None, None, None, self._xl, self._xu)
        self._full_update, self._full_solve, self._full_result = full.update, full.solve, full.result
        self._box_update, self._box_solve, self._box_result = box.update, box.solve, box.result
        self._native = (full, box)

    def _build(self, v, delta, beta, gamma, u_prev, beta_d, gamma_d) -> float:
        return build_qp(v, delta, beta, gamma, u_prev, beta_d, gamma_d, self._cst, self._ws, True)

    # ------------------------------------------------------------------ state
    def reset(self, delta_mz_nm: float = 0.0) -> None:
        """Forget the past: ``Delta M_z(k-1) = delta_mz_nm`` (clipped to ``+-u_max``), and the
        solver workspaces (piqp's result depends, at the 1e-8 level, on the problems solved
        before: an episode must not depend on the episodes before it)."""
        if not math.isfinite(delta_mz_nm):
            raise ValueError(f"reset: delta_mz_nm = {delta_mz_nm!r} must be finite")
        solved_since = getattr(self, "_status", "not solved") != "not solved"
        if getattr(self, "_native", None) is not None and solved_since:
            self._setup_native()
        u = self.yaw_moment_max_nm
        self.state[U_MZ] = min(max(float(delta_mz_nm), -u), u)
        self._dU[:] = 0.0
        self._status = "not solved"
        self.state[U_INCREMENT] = 0.0
        self.state[U_FAILURES] = 0.0
        self.state[U_BATCH_SHORTCUT] = 0.0

    @property
    def solver_build(self) -> str:
        """The module of the piqp build that solves (``piqp.piqp_python``,
        :mod:`hubev_gym.control.piqp_build`); ``""`` for ``solver: qpsolvers``."""
        native = getattr(self, "_native", None)
        return type(native[0]).__module__ if native else ""

    @property
    def delta_mz_nm(self) -> float:
        """ΔM_z(k−1): the corrective yaw moment in force [N·m]."""
        return self.state.item(U_MZ)

    @property
    def last_increment_nm(self) -> float:
        """Δu of the last sample as applied (after the clips; 0 when it held) [N·m]."""
        return self.state.item(U_INCREMENT)

    @property
    def n_failures(self) -> int:
        """Solves since reset that failed or returned a non-finite increment (ΔM_z held)."""
        return int(self.state.item(U_FAILURES))

    @property
    def last_status(self) -> str:
        """Status of the last solve: ``"solved"``, ``"not solved"`` (after reset) or the
        failure (piqp status name such as ``"PIQP_MAX_ITER_REACHED"``,
        ``"qpsolvers: no solution"``, ``"error: ..."``)."""
        if self.state[U_BATCH_SHORTCUT] != 0.0:
            return "solved (unconstrained)"
        s = self._status
        if isinstance(s, str):
            return s
        return "solved" if s == self._solved else s.name

    @property
    def last_solution_nm(self) -> np.ndarray:
        """Optimal increment sequence ``Delta U*`` [N m] of the last solve (a copy; zeros after
        a failure)."""
        return self._dU.copy()

    # ------------------------------------------------------------------ step
    def step(self, beta: float, gamma: float, v_mps: float, delta_rad: float,
             beta_d: float, gamma_d: float) -> float:
        """One MPC sample. Measured ``beta`` [rad], ``gamma`` [rad/s], speed ``v_mps`` [m/s],
        steering ``delta_rad`` [rad], references ``beta_d`` [rad], ``gamma_d`` [rad/s]; returns
        ``Delta M_z(k) = Delta M_z(k-1) + Delta u*(k)`` [N m] (Eq. 34).

        Raises ``ValueError`` on a non-finite input. A solver failure holds ``Delta M_z(k-1)``
        (``last_status`` says why): it never raises and never returns NaN.
        """
        s = beta + gamma + v_mps + delta_rad + beta_d + gamma_d
        if s - s != 0.0:                              # NaN or +-inf somewhere (one cheap test)
            raise ValueError(
                "YawMomentMPC.step: non-finite input "
                f"(beta={beta!r}, gamma={gamma!r}, v_mps={v_mps!r}, delta_rad={delta_rad!r}, "
                f"beta_d={beta_d!r}, gamma_d={gamma_d!r})")
        u_prev = self.delta_mz_nm
        self._build_entry(v_mps, delta_rad, beta, gamma, u_prev, beta_d, gamma_d, self._cst, self._ws,
                          False)
        free = abs(u_prev) <= self._u_free           # Eq. 31 implied by Eq. 30: box-only QP
        return self._apply(u_prev, self._solve(free))

    def _solve(self, free: bool) -> np.ndarray | None:
        """The scaled QP's solution z = ΔU / Δu_max (``None`` on failure; ``_status`` says why);
        ``free``: the cumulative rows of Eq. 31 cannot bind (box-only QP)."""
        self.state[U_BATCH_SHORTCUT] = 0.0
        if self.unconstrained_shortcut and self._unconstrained_entry(
                self._Ps, self._cs, self._hl, self._hu, not free, self._x_free, self._chol):
            self._status = "solved (unconstrained)"
            return self._x_free
        return self.solve_constrained(free)

    def solve_constrained(self, free: bool) -> np.ndarray | None:
        """:meth:`_solve` by the solver (no unconstrained shortcut), on the QP the last
        :func:`build_qp` left in the workspace: the scaled solution or ``None`` (``_status``)."""
        try:
            if self.solver == "piqp":
                if free:
                    self._box_update(self._Ps, self._cs)
                    status, result = self._box_solve(), self._box_result
                else:
                    self._full_update(P=self._Ps, c=self._cs, h_l=self._hl, h_u=self._hu)
                    status, result = self._full_solve(), self._full_result
                self._status = status
                return result.x if status == self._solved else None
            if free:
                x = self._solve_qp(self._Ps, self._cs, lb=self._xl, ub=self._xu, solver="piqp")
            else:
                n_c, qh = self.n_c, self._qp_h
                qh[:n_c] = self._hu
                qh[n_c:] = -self._hl
                x = self._solve_qp(self._Ps, self._cs, self._qp_G, qh, lb=self._xl, ub=self._xu,
                                   solver="piqp")
            self._status = "solved" if x is not None else "qpsolvers: no solution"
            return x
        except Exception as exc:                      # noqa: BLE001 - a solve must never raise
            self._status = f"error: {type(exc).__name__}: {exc}"
            return None

    def _apply(self, u_prev: float, x: np.ndarray | None) -> float:
        """Eq. 34 with the first increment of ``x`` (:func:`apply_increment`; ``u_prev`` is the
        state's ΔM_z(k−1)); holds ΔM_z(k−1) when the solve failed or is not finite."""
        if x is not None and x is not self._x_free:  # a solver's array: into our own (the entry's type)
            self._x_solver[:] = x
            x = self._x_solver
        code = self._apply_entry(self.state, self._x_free if x is None else x, x is not None,
                                 self.yaw_moment_increment_max_nm, self.yaw_moment_max_nm, self._dU)
        if code == HELD_NON_FINITE:
            self._status = "error: non-finite solution"
        return self.state.item(U_MZ)

    # ------------------------------------------------------------------ inspection (tests)
    def discrete_model(self, v_mps: float, delta_rad: float
                       ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Augmented discrete model ``(A, B, E)`` of Eq. 20-22 (3x3, 3, 3) at ``(v, delta_f)``."""
        Aa, Ba, Ea = np.zeros((3, 3)), np.zeros(3), np.zeros(3)
        _discrete_model(float(v_mps), float(delta_rad), self._cst, Aa, Ba, Ea)
        return Aa, Ba, Ea

    def prediction_matrices(self, v_mps: float, delta_rad: float
                            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(S_xi, S_u, S_w)`` of Eq. 24-26 (S_w corrected), shapes (2N_p, 3), (2N_p, N_c),
        (2N_p,); rows interleave ``beta, gamma`` of prediction steps 1..N_p."""
        self._build(float(v_mps), float(delta_rad), 0.0, 0.0, 0.0, 0.0, 0.0)
        return self._Sxi.copy(), self._Su.copy(), self._Sw.copy()

    def qp_matrices(self, beta: float, gamma: float, v_mps: float, delta_rad: float,
                    beta_d: float, gamma_d: float, u_prev_nm: float | None = None
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The physical QP ``min 1/2 x^T P x + c^T x  s.t.  h_l <= G x <= h_u`` in
        ``x = Delta U`` [N m]: ``P = 2 H``, ``c = F`` (Eq. 28-29, corrected), ``G = [I; L]`` and
        ``h_l = [-Delta u_max; -u_max - u(k-1)]``, ``h_u = [Delta u_max; u_max - u(k-1)]``
        (Eq. 30-31). ``u_prev_nm`` defaults to the present ``Delta M_z(k-1)``. The controller
        state is not changed."""
        u_prev = self.delta_mz_nm if u_prev_nm is None else float(u_prev_nm)
        self._build(float(v_mps), float(delta_rad), float(beta), float(gamma), u_prev,
                    float(beta_d), float(gamma_d))
        n_c = self.n_c
        du, um = self.yaw_moment_increment_max_nm, self.yaw_moment_max_nm
        h_l = np.concatenate([np.full(n_c, -du), np.full(n_c, -um - u_prev)])
        h_u = np.concatenate([np.full(n_c, du), np.full(n_c, um - u_prev)])
        return np.array(self._P), self._c.copy(), self._G.copy(), h_l, h_u
