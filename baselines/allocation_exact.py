"""Exact solver of the allocation QP (Eq. 46-48) in the split form of :mod:`baselines.allocation_qp`.

The QP handed to a solver is, in the scaled split variables x = [p; n] (wheel order fl, fr, rl, rr)::

    min ½ xᵀ P x + cᵀ x,  P = [[W + εI, −W], [−W, W + εI]],  c = [c⁺; c⁻] >= 0
    s.t. [A_u, −A_u] x = b,  0 <= x <= x_u

With c⁺ + c⁻ >= 0 and ε > 0, p_i n_i = 0 at the optimum, so it is the separable, strictly convex,
piecewise-quadratic problem in u = p − n::

    min Σ φ_i(u_i),  φ_i(u) = ½ q_i u² + c⁺_i max(u, 0) + c⁻_i max(−u, 0),  q_i = P_ii
    s.t. A_u u = b,  −x_u,i+4 <= u_i <= x_u,i

At the optimum each wheel is in one of five states: free on the driving side (0 <= u <= x_u,i), free
on the braking side, at zero (the kink of φ), at its upper bound, at its lower bound. For one state
assignment the free wheels' u_i = (A_iᵀλ − c_i)/q_i follow from the equality's two multipliers λ, a
2 × 2 system; the assignment whose u is in its states' ranges and whose λ meets the others'
subgradient conditions (zero: −c⁻ <= A_iᵀλ <= c⁺; upper: A_iᵀλ >= φ'(x_u); lower: A_iᵀλ <= φ'(−x_u))
is the KKT point, and the problem being strictly convex, the unique optimum: exact, no iteration
tolerance. The 5⁴ = 625 assignments (fewer with a zero bound) are enumerated starting from the
assignment a few ascent steps on the (two-dimensional, concave) dual reach (usually the answer:
one candidate), then those that differ from it in one wheel, in two, ...; the first whose KKT
residual is at rounding level is taken; else the one with the smallest residual below
:data:`KKT_LOOSE`. Where λ is not unique (fewer than two independent free columns: zero demand, a
vertex, collinear wheels at δ_f = 0) the optimum is the cheapest primal-feasible candidate (each
candidate minimises the cost on its face's affine hull). The solver reads only the data, not a
previous solve: one copy's answer never depends on another's or on the last step.
"""

from __future__ import annotations

import numba
import numpy as np

FREE_POS, FREE_NEG, ZERO, UPPER, LOWER = 0, 1, 2, 3, 4
KKT_TIGHT = 1e-12  # relative KKT residual taken at once (rounding of the 2 × 2 solve)
KKT_LOOSE = 1e-8  # largest relative KKT residual accepted at all
_RANK_TOL = 1e-12  # det(M) / (M_00 M_11) below this: the free columns are collinear
GUESS_STEPS = 12  # dual ascent steps of the first guess
_FEAS_TOL = 1e-10  # primal feasibility of a degenerate candidate (scaled units, bounds ~1)
# the 5⁴ digit tuples (index into each wheel's state order), by the number of wheels not at their
# first state: the assignments closest to the first guess are tried first
_BY_CHANGES = np.array(sorted(np.ndindex(5, 5, 5, 5), key=lambda t: sum(d > 0 for d in t)), np.int64)


@numba.njit(cache=True)
def _state_of(si: float, q: float, cp: float, cn: float, hi: float, lom: float) -> int:
    """The state of a wheel whose multiplier product A_iᵀλ is ``si`` (the minimiser of
    φ_i(u) − si u on the box)."""
    if si > cp:
        return UPPER if si >= cp + q * hi else FREE_POS
    if si < -cn:
        return LOWER if si <= -cn - q * lom else FREE_NEG
    return ZERO


@numba.njit(cache=True)
def _dual(
    l0: float,
    l1: float,
    a: np.ndarray,
    q: np.ndarray,
    cp: np.ndarray,
    cn: np.ndarray,
    hi: np.ndarray,
    lom: np.ndarray,
    b: np.ndarray,
    st: np.ndarray,
    m: np.ndarray,
) -> tuple[float, float, float]:
    """The dual function D(λ) = Σ min_u (φ_i(u) − A_iᵀλ u) + λᵀb (concave, C¹) and its gradient
    b − A u(λ); the wheels' states at λ into ``st``, −∇²D (M_00, M_01, M_11) into ``m``."""
    d, g0, g1 = l0 * b[0] + l1 * b[1], b[0], b[1]
    m[:] = 0.0
    for i in range(4):
        si = a[0, i] * l0 + a[1, i] * l1
        s = _state_of(si, q[i], cp[i], cn[i], hi[i], lom[i])
        st[i] = s
        if s == FREE_POS or s == FREE_NEG:
            ui = (si - cp[i]) / q[i] if s == FREE_POS else (si + cn[i]) / q[i]
            d -= 0.5 * q[i] * ui * ui
            m[0] += a[0, i] * a[0, i] / q[i]
            m[1] += a[0, i] * a[1, i] / q[i]
            m[2] += a[1, i] * a[1, i] / q[i]
        elif s == UPPER:
            ui = hi[i]
            d += (0.5 * q[i] * ui + cp[i] - si) * ui
        elif s == LOWER:
            ui = -lom[i]
            d += (0.5 * q[i] * lom[i] + cn[i] + si) * lom[i]
        else:
            ui = 0.0
        g0 -= a[0, i] * ui
        g1 -= a[1, i] * ui
    return d, g0, g1


@numba.njit(cache=True)
def _ascent(m: np.ndarray, g0: float, g1: float, lip: float) -> tuple[float, float]:
    """An ascent direction of D: Newton's, M⁺∇D, in the range of M = −∇²D, and ∇D/L in its null
    space (where D is linear within the piece; L = Σ |A_i|²/q_i bounds M)."""
    m00, m01, m11 = m[0], m[1], m[2]
    det = m00 * m11 - m01 * m01
    if det > _RANK_TOL * m00 * m11 and det > 0.0:
        return (m11 * g0 - m01 * g1) / det, (m00 * g1 - m01 * g0) / det
    tr = m00 + m11
    if tr <= 1e-300:
        return g0 / lip, g1 / lip
    e0, e1 = (m00, m01) if m00 >= m11 else (m01, m11)
    norm = np.sqrt(e0 * e0 + e1 * e1)
    e0, e1 = e0 / norm, e1 / norm
    along = e0 * g0 + e1 * g1
    return e0 * along / tr + (g0 - e0 * along) / lip, e1 * along / tr + (g1 - e1 * along) / lip


@numba.njit(cache=True)
def _first_guess(
    a: np.ndarray,
    q: np.ndarray,
    cp: np.ndarray,
    cn: np.ndarray,
    hi: np.ndarray,
    lom: np.ndarray,
    b: np.ndarray,
) -> np.ndarray:
    """A state assignment to try first: the states at the end of at most :data:`GUESS_STEPS`
    ascent steps on the dual from λ = 0 (:func:`_ascent`, halved until D increases, doubled
    while it still does: D is linear on a piece where no wheel is free). Usually the
    optimum's; only an ordering of the enumeration either way."""
    st, trial, st_new = np.empty(4, np.int64), np.empty(4, np.int64), np.empty(4, np.int64)
    m, mt = np.empty(3), np.empty(3)
    best_step = b0 = b1 = 0.0
    lip = 1e-300
    for i in range(4):
        lip += (a[0, i] * a[0, i] + a[1, i] * a[1, i]) / q[i]
    l0 = l1 = 0.0
    d, g0, g1 = _dual(l0, l1, a, q, cp, cn, hi, lom, b, st, m)
    for _ in range(GUESS_STEPS):
        d0, d1 = _ascent(m, g0, g1, lip)
        step, factor, best = 1.0, 0.5, d
        for _ in range(40):  # halve until D increases; double while it still increases
            dn, h0, h1 = _dual(l0 + step * d0, l1 + step * d1, a, q, cp, cn, hi, lom, b, trial, mt)
            if dn > best:
                best, best_step, b0, b1 = dn, step, h0, h1
                st_new[:], m[:] = trial, mt
                factor = 2.0
            elif factor == 2.0:
                break
            step *= factor
        if best <= d:
            break
        same = True
        for i in range(4):
            same = same and st[i] == st_new[i]
        st[:] = st_new
        l0, l1, d, g0, g1 = l0 + best_step * d0, l1 + best_step * d1, best, b0, b1
        if same and best_step == 1.0 and m[0] * m[2] - m[1] * m[1] > _RANK_TOL * m[0] * m[2]:
            break
    return st


@numba.njit(cache=True)
def _state_order(first: np.ndarray, hi: np.ndarray, lom: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each wheel's states in the order tried (4, 5) and their count (4,): ``first`` first, then
    its side's, then the other side's; states of a zero bound left out (they are the zero state)."""
    order = np.empty((4, 5), np.int64)
    count = np.zeros(4, np.int64)
    for i in range(4):
        driving = first[i] == FREE_POS or first[i] == UPPER or first[i] == ZERO
        rest = (
            (FREE_POS, ZERO, UPPER, FREE_NEG, LOWER) if driving else (FREE_NEG, ZERO, LOWER, FREE_POS, UPPER)
        )
        for k in range(6):
            s = first[i] if k == 0 else rest[k - 1]
            if (k > 0 and s == first[i]) or ((s == FREE_POS or s == UPPER) and hi[i] <= 0.0):
                continue
            if (s == FREE_NEG or s == LOWER) and lom[i] <= 0.0:
                continue
            order[i, count[i]] = s
            count[i] += 1
    return order, count


@numba.njit(cache=True)
def _multipliers(
    st: np.ndarray,
    a: np.ndarray,
    q: np.ndarray,
    cp: np.ndarray,
    cn: np.ndarray,
    hi: np.ndarray,
    lom: np.ndarray,
    b: np.ndarray,
    u: np.ndarray,
) -> tuple[int, float, float]:
    """The fixed wheels' u into ``u``; λ of the free ones (rank of their columns, λ_0, λ_1). Rank
    1: the least-squares λ (pseudo-inverse of the rank-1 M); rank 0: λ = 0."""
    m00 = m01 = m11 = 0.0
    r0, r1 = b[0], b[1]
    for i in range(4):
        s = st[i]
        if s == FREE_POS or s == FREE_NEG:
            lin = cp[i] if s == FREE_POS else -cn[i]
            w = 1.0 / q[i]
            m00 += a[0, i] * a[0, i] * w
            m01 += a[0, i] * a[1, i] * w
            m11 += a[1, i] * a[1, i] * w
            r0 += a[0, i] * lin * w
            r1 += a[1, i] * lin * w
        else:
            ui = 0.0 if s == ZERO else (hi[i] if s == UPPER else -lom[i])
            u[i] = ui
            r0 -= a[0, i] * ui
            r1 -= a[1, i] * ui
    det = m00 * m11 - m01 * m01
    if det > _RANK_TOL * m00 * m11 and det > 0.0:
        l0, l1 = (m11 * r0 - m01 * r1) / det, (m00 * r1 - m01 * r0) / det
        for _ in range(2):  # iterative refinement: nearly collinear free columns (δ_f ~ 0)
            e0, e1 = r0, r1
            for i in range(4):
                if st[i] == FREE_POS or st[i] == FREE_NEG:
                    si = (a[0, i] * l0 + a[1, i] * l1) / q[i]
                    e0 -= a[0, i] * si
                    e1 -= a[1, i] * si
            l0 += (m11 * e0 - m01 * e1) / det
            l1 += (m00 * e1 - m01 * e0) / det
        return 2, l0, l1
    tr = m00 + m11
    if tr <= 0.0:
        return 0, 0.0, 0.0
    e0, e1 = (m00, m01) if m00 >= m11 else (m01, m11)
    norm2 = e0 * e0 + e1 * e1
    t = (e0 * r0 + e1 * r1) / (norm2 * tr)
    return 1, e0 * t, e1 * t


@numba.njit(cache=True)
def _candidate(
    st: np.ndarray,
    a: np.ndarray,
    q: np.ndarray,
    cp: np.ndarray,
    cn: np.ndarray,
    hi: np.ndarray,
    lom: np.ndarray,
    b: np.ndarray,
    u: np.ndarray,
) -> tuple[int, float, float, float]:
    """u of one state assignment into ``u``: (rank, primal residual, dual residual, cost). The
    residuals are in the units of A_iᵀλ (primal: q_i times the distance to the state's range, and
    the equality's residual); the dual residual is inf where λ is not unique."""
    rank, l0, l1 = _multipliers(st, a, q, cp, cn, hi, lom, b, u)
    primal = dual = cost = 0.0
    for i in range(4):
        s = st[i]
        si = a[0, i] * l0 + a[1, i] * l1
        if s == FREE_POS:
            u[i] = (si - cp[i]) / q[i]
            primal = max(primal, q[i] * max(-u[i], u[i] - hi[i]))
        elif s == FREE_NEG:
            u[i] = (si + cn[i]) / q[i]
            primal = max(primal, q[i] * max(u[i], -lom[i] - u[i]))
        elif s == ZERO:
            dual = max(dual, max(-cn[i] - si, si - cp[i]))
        elif s == UPPER:
            dual = max(dual, q[i] * hi[i] + cp[i] - si)
        else:
            dual = max(dual, si + q[i] * lom[i] + cn[i])
        cost += 0.5 * q[i] * u[i] * u[i] + (cp[i] * u[i] if u[i] >= 0.0 else -cn[i] * u[i])
    e0 = b[0] - (a[0, 0] * u[0] + a[0, 1] * u[1] + a[0, 2] * u[2] + a[0, 3] * u[3])
    e1 = b[1] - (a[1, 0] * u[0] + a[1, 1] * u[1] + a[1, 2] * u[2] + a[1, 3] * u[3])
    primal = max(primal, abs(e0), abs(e1))
    if rank < 2:
        dual = np.inf
    return rank, primal, dual, cost


@numba.njit(cache=True)
def _problem(P: np.ndarray, c: np.ndarray, A: np.ndarray, xu: np.ndarray):
    """The reduced problem's data (q, c⁺, c⁻, A_u (2, 4), upper, |lower|) and its scale (the
    largest |φ'| on the box); scale NaN if any datum is not finite or c⁺ + c⁻ < 0."""
    q, cp, cn, hi, lom = np.empty(4), np.empty(4), np.empty(4), np.empty(4), np.empty(4)
    a = np.empty((2, 4))
    scale = 0.0
    for i in range(4):
        q[i], cp[i], cn[i] = P[i, i], c[i], c[i + 4]
        hi[i], lom[i] = xu[i], xu[i + 4]
        a[0, i], a[1, i] = A[0, i], A[1, i]
        ok = q[i] > 0.0 and cp[i] + cn[i] >= 0.0 and hi[i] >= 0.0 and lom[i] >= 0.0
        data = q[i] + cp[i] + cn[i] + hi[i] + lom[i] + a[0, i] + a[1, i]
        if not ok or not np.isfinite(data):
            return q, cp, cn, a, hi, lom, np.nan
        scale = max(scale, abs(cp[i]) + abs(cn[i]) + q[i] * max(hi[i], lom[i]))
    return q, cp, cn, a, hi, lom, scale + 1e-300


@numba.njit(cache=True)
def exact_split_qp(
    P: np.ndarray, c: np.ndarray, A: np.ndarray, b: np.ndarray, xu: np.ndarray, x: np.ndarray
) -> int:
    """The optimum of the split QP (module docstring; lower bounds 0) into ``x`` (8,) = [p; n];
    returns the number of candidates evaluated, −1 if there is none (data not finite, c⁺ + c⁻ < 0,
    or no feasible point: ``x`` untouched)."""
    q, cp, cn, a, hi, lom, scale = _problem(P, c, A, xu)
    if not np.isfinite(scale) or not (np.isfinite(b[0]) and np.isfinite(b[1])):
        return -1
    order, count = _state_order(_first_guess(a, q, cp, cn, hi, lom, b), hi, lom)
    st, u, best_kkt, best_cost = np.empty(4, np.int64), np.empty(4), np.empty(4), np.empty(4)
    kkt_res, cost_min, n = np.inf, np.inf, 0
    for idx in range(_BY_CHANGES.shape[0]):
        skip = False
        for i in range(4):
            k = _BY_CHANGES[idx, i]
            skip = skip or k >= count[i]
            st[i] = order[i, min(k, count[i] - 1)]
        if skip:
            continue
        rank, primal, dual, cost = _candidate(st, a, q, cp, cn, hi, lom, b, u)
        n += 1
        res = max(primal, dual) / scale
        if rank == 2 and res < kkt_res and res <= KKT_LOOSE:
            kkt_res = res
            best_kkt[:] = u
            if res <= KKT_TIGHT:
                break
        if primal <= _FEAS_TOL * scale and cost < cost_min:
            cost_min = cost
            best_cost[:] = u
    if kkt_res <= KKT_LOOSE:
        u[:] = best_kkt
    elif cost_min < np.inf:
        u[:] = best_cost
    else:
        return -1
    for i in range(4):
        x[i] = max(u[i], 0.0)
        x[i + 4] = max(-u[i], 0.0)
    return n
