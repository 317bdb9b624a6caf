"""``exact_loss``: the per-step global minimum of the true motor loss (an oracle of the lower layer).

At one control step (wheel order fl, fr, rl, rr; u in N·m) it solves exactly::

    min  Σ_i P_i(u_i)   s.t.  B_d u = v_d = [F_x, ΔM_z],  lo_i <= u_i <= hi_i   (the reference's Eq. 45
                          bounds: μ̂ R F_z ∩ Eq. 10 ∩ the announced fault bounds, ``announced_bounds``)

    P_i(u) = map_loss_w(u, ω_i)         if the motor is on: |u| >= t_off where it may switch off
           = zero_command_loss_w(ω_i)   if u = 0 exactly and it may switch off (the plant's idle model)

over all 16 on/off patterns: the plant switches a motor off for a command below the threshold
``motor.off_torque_threshold_nm`` (t_off), so an on motor's domain is [lo, −t_off] ∪ [t_off, hi] and
an off motor sits at exactly 0. Where the idle model does not allow switching off (``pm`` above the
back-EMF speed, ``spinning``) the domain is all of [lo, hi] with the map's loss (0 included).

**Exact method.** At fixed ω the bilinear map is piecewise linear in T with breakpoints at the grid
torques. Split each motor's domain into segments on which P_i is linear (between consecutive
breakpoints: grid torques, lo, hi, ±t_off; the off point {0} is a segment of its own). For one
choice of segment per motor the problem is a linear program in 4 variables with 2 equalities and
box constraints; when it has an optimum it has one at a vertex: a basis of two wheels j, k with
independent columns of B_d and the other two wheels at an end of their segment, i.e. at a
breakpoint. The global minimum is the least of these vertex optima, so it is the least cost over
all *candidates*: a pair (j, k) with det B_d[:, (j, k)] ≠ 0, the other two wheels at any of their
breakpoints (the off point included), and u_j, u_k solved from the 2×2 system and kept if they lie
in their on-domain. Nothing is approximated: the candidates' costs are the map's, and every
vertex of every segment LP is a candidate. Work: 6 pairs × n_l n_m breakpoint pairs ≤ 6 (n + 5)²
with n the grid torques inside the bounds (≤ 101 on the shipped map): O(6 n²) ~ 6·10⁴ 2×2 solves
per step, no iteration, no tolerance but round-off.

The kernel keeps the best candidate *per on/off pattern* (bit i = u_i ≠ 0), so a switching
hysteresis can prefer the previous pattern: ``hysteresis_w`` (keep it unless the global optimum
saves more than this many watts against the previous pattern's own optimum) and
``min_dwell_steps`` (keep a new pattern at least this many steps, while it stays feasible). The
torque lag (15 ms) makes every switch-on start from zero current, so per-step pattern changes cost
what the step-wise optimum does not see (docs/design.md §7, the oracle bullet).

Infeasible demand: the reference's fallback (``baselines.allocation_qp.scaled_demand``: keep
ΔM_z, scale F_x, then ΔM_z as little as possible, the same margin inside the reachable set; the
off band (−t_off, t_off) is not reachable, the zonotope test counts it).
If no candidate exists (a demand reachable only through the off band) the clipped least-norm
split is returned with status ``failed``. Then the reference's anti-slip (Eq. 55-60) as in
:class:`baselines.policies.ReferencePolicy`; a stuck motor's known torque is taken out of the demand
and put back after, as there.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from baselines.allocation_qp import (
    STATUSES,
    announced_bounds,
    scaled_demand,
    torque_bounds,
)
from baselines.anti_slip import AntiSlip
from hubev_gym import detmath
from hubev_gym.config import ConfigError, Setup
from hubev_gym.context import AllocationContext
from hubev_gym.control.effectiveness import least_norm_torques
from hubev_gym.plant.motor import (
    IdleModel,
    MotorGrid,
    MotorModel,
    can_switch_off,
    map_loss_w,
    zero_command_loss_w,
)
from hubev_gym.policy import AllocationPolicy

N_PATTERNS = 16


@numba.njit(cache=True)
def _column(omega: float, grid: MotorGrid) -> tuple[np.ndarray, float]:
    """The map at fixed |ω| as a 1-D table over the grid torques (the bilinear weight in ω applied):
    map_loss_w(T, ω) = linear interpolation of this table at T·sgn ω (the same clamps)."""
    loss = grid.loss_w
    nt, nw = loss.shape
    y = (abs(omega) - grid.speed0_radps) / grid.speed_step_radps
    y = min(max(y, 0.0), nw - 1.000001)
    j = int(y)
    fy = y - j
    col = np.empty(nt)
    for i in range(nt):
        col[i] = (1.0 - fy) * loss[i, j] + fy * loss[i, j + 1]
    return col, (1.0 if omega >= 0.0 else -1.0)


@numba.njit(cache=True, inline="always")
def _loss_1d(t: float, col: np.ndarray, sgn: float, t0: float, dt: float) -> float:
    nt = col.shape[0]
    x = (sgn * t - t0) / dt
    x = min(max(x, 0.0), nt - 1.000001)
    i = int(x)
    fx = x - i
    return (1.0 - fx) * col[i] + fx * col[i + 1]


@numba.njit(cache=True)
def exact_patterns(b_d: np.ndarray, fx: float, mz: float, lo: np.ndarray, hi: np.ndarray,
                   omega: np.ndarray, t_off: float, idle: IdleModel, grid: MotorGrid,
                   best_cost: np.ndarray, best_u: np.ndarray) -> int:
    """Fill ``best_cost`` (16,) and ``best_u`` (16, 4) with the exact minimum of the true loss of each
    on/off pattern (bit i = u_i ≠ 0; inf where the pattern has no feasible point) for demand
    (fx, mz) within [lo, hi]; returns the number of candidates examined (module docstring)."""
    nt = grid.loss_w.shape[0]
    cand = np.empty((4, nt + 6))
    cost = np.empty((4, nt + 6))
    ncand = np.zeros(4, np.int64)
    cols = np.empty((4, nt))
    sgns = np.empty(4)
    may_off = np.empty(4, np.bool_)
    tol = np.empty(4)
    for i in range(4):
        ncand[i] = _wheel_candidates(i, lo, hi, omega, t_off, idle, grid, cand, cost, cols, sgns,
                                     may_off, tol)
    best_cost[:] = np.inf
    best_u[:, :] = 0.0
    n_seen = 0
    for j in range(4):
        for k in range(j + 1, 4):
            det = b_d[0, j] * b_d[1, k] - b_d[0, k] * b_d[1, j]
            norm = detmath.hypot(b_d[0, j], b_d[1, j]) * detmath.hypot(b_d[0, k], b_d[1, k])
            if abs(det) <= 1e-9 * norm:
                continue
            n_seen += _solve_pair(j, k, det, b_d, fx, mz, lo, hi, t_off, grid, cand, cost, ncand,
                                  cols, sgns, may_off, tol, best_cost, best_u)
    return n_seen


@numba.njit(cache=True)
def _wheel_candidates(i: int, lo: np.ndarray, hi: np.ndarray, omega: np.ndarray, t_off: float,
                      idle: IdleModel, grid: MotorGrid, cand: np.ndarray, cost: np.ndarray,
                      cols: np.ndarray, sgns: np.ndarray, may_off: np.ndarray, tol: np.ndarray) -> int:
    """Wheel ``i``'s candidate torques into ``cand[i]`` and their true loss [W] into ``cost[i]``: off
    (where the motor may switch off), the breakpoints lo, hi, ±t_off and the grid torques inside
    [lo, hi]; its map column, sign, may-switch-off flag and tolerance into ``cols``, ``sgns``,
    ``may_off``, ``tol``. Returns the number of candidates."""
    nt = grid.loss_w.shape[0]
    t0, dt = grid.torque0_nm, grid.torque_step_nm
    col, s = _column(omega[i], grid)
    cols[i] = col
    sgns[i] = s
    may_off[i] = can_switch_off(omega[i], idle)
    tol[i] = 1e-9 * (1.0 + max(abs(lo[i]), abs(hi[i])))
    n = 0
    if may_off[i]:
        cand[i, n] = 0.0
        cost[i, n] = zero_command_loss_w(omega[i], idle, grid)
        n += 1
    # breakpoints of the on-domain: lo, hi, ±t_off, the grid torques (in u: ±grid, symmetric)
    extra = np.array([lo[i], hi[i], -t_off, t_off])
    for e in range(4):
        t = extra[e]
        if lo[i] <= t <= hi[i] and (not may_off[i] or abs(t) >= t_off):
            cand[i, n] = t
            n += 1
    for k in range(nt):
        t = sgns[i] * (t0 + k * dt)
        if lo[i] < t < hi[i] and (not may_off[i] or abs(t) > t_off):
            cand[i, n] = t
            n += 1
    for k in range(1 if may_off[i] else 0, n):
        cost[i, k] = _loss_1d(cand[i, k], cols[i], sgns[i], t0, dt)
    return n


@numba.njit(cache=True, inline="always")
def _admitted(u: float, lo: float, hi: float, tol: float, may_off: bool, t_off: float) -> tuple[bool, float]:
    """(False, u) if ``u`` lies outside [lo, hi], or inside the off band (|u| < t_off) of a motor
    that may switch off, by more than ``tol``; else (True, u clipped to [lo, hi] and snapped out to
    ±t_off)."""
    if u < lo - tol or u > hi + tol:
        return False, u
    if may_off and abs(u) < t_off - tol:
        return False, u
    u = min(max(u, lo), hi)
    if may_off and abs(u) < t_off:
        u = math.copysign(t_off, u)
    return True, u


@numba.njit(cache=True, inline="always")
def _other_two(j: int, k: int) -> tuple[int, int]:
    """The two wheels other than ``j`` and ``k``, in index order."""
    l = -1
    m = -1
    for q in range(4):
        if q != j and q != k:
            if l < 0:
                l = q
            else:
                m = q
    return l, m


@numba.njit(cache=True, inline="always")
def _pattern(u: float, i: int) -> int:
    """Bit ``i`` of the on/off pattern: set if wheel ``i``'s torque ``u`` is not zero."""
    return 1 << i if u != 0.0 else 0


@numba.njit(cache=True)
def _solve_pair(j: int, k: int, det: float, b_d: np.ndarray, fx: float, mz: float, lo: np.ndarray,
                hi: np.ndarray, t_off: float, grid: MotorGrid, cand: np.ndarray, cost: np.ndarray,
                ncand: np.ndarray, cols: np.ndarray, sgns: np.ndarray, may_off: np.ndarray,
                tol: np.ndarray, best_cost: np.ndarray, best_u: np.ndarray) -> int:
    """Every candidate pair of the other two wheels l, m with wheels j, k solved from the demand
    (det: their 2x2 determinant); a feasible point that lowers its pattern's best cost replaces
    it. Returns the number of points examined."""
    t0, dt = grid.torque0_nm, grid.torque_step_nm
    scale0 = 1e-7 * (1.0 + abs(fx))
    scale1 = 1e-7 * (1.0 + abs(mz))
    l, m = _other_two(j, k)
    n_seen = 0
    for a in range(ncand[l]):
        ua = cand[l, a]
        r0a = fx - b_d[0, l] * ua
        r1a = mz - b_d[1, l] * ua
        ca = cost[l, a]
        for b in range(ncand[m]):
            ub = cand[m, b]
            r0 = r0a - b_d[0, m] * ub
            r1 = r1a - b_d[1, m] * ub
            n_seen += 1
            ok, uj = _admitted((r0 * b_d[1, k] - b_d[0, k] * r1) / det, lo[j], hi[j], tol[j], may_off[j],
                               t_off)
            if not ok:
                continue
            ok, uk = _admitted((b_d[0, j] * r1 - b_d[1, j] * r0) / det, lo[k], hi[k], tol[k], may_off[k],
                               t_off)
            if not ok:
                continue
            c = ca + cost[m, b] + _loss_1d(uj, cols[j], sgns[j], t0, dt) \
                + _loss_1d(uk, cols[k], sgns[k], t0, dt)
            pat = _pattern(ua, l) | _pattern(ub, m) | _pattern(uj, j) | _pattern(uk, k)
            if c < best_cost[pat]:
                # the clip and the snap to ±t_off moved the point by round-off only: check
                e0 = fx - (b_d[0, j] * uj + b_d[0, k] * uk + b_d[0, l] * ua + b_d[0, m] * ub)
                e1 = mz - (b_d[1, j] * uj + b_d[1, k] * uk + b_d[1, l] * ua + b_d[1, m] * ub)
                if abs(e0) > scale0 or abs(e1) > scale1:
                    continue
                best_cost[pat] = c
                best_u[pat, j] = uj
                best_u[pat, k] = uk
                best_u[pat, l] = ua
                best_u[pat, m] = ub
    return n_seen


def true_loss_w(torque_nm: np.ndarray, omega_radps: np.ndarray, t_off: float, idle: IdleModel,
                grid: MotorGrid) -> float:
    """Σ of what the plant charges the four commands at these speeds in steady state [W]: the map's
    loss, or the zero-command loss of a motor below the threshold where it may switch off."""
    total = 0.0
    for t, w in zip(np.asarray(torque_nm, float), np.asarray(omega_radps, float), strict=True):
        if abs(t) < t_off and can_switch_off(float(w), idle):
            total += zero_command_loss_w(float(w), idle, grid)
        else:
            total += map_loss_w(float(t), float(w), grid)
    return total


class ExactLossPolicy(AllocationPolicy):
    """The exact per-step minimiser of the true motor loss (module docstring), then anti-slip.

    Parameters
    ----------
    setup:
        The vehicle setup (motor map, idle model, switch-off threshold, anti-slip gains).
    hysteresis_w:
        Keep the previous on/off pattern unless the global optimum is more than this many watts
        cheaper than the previous pattern's optimum (0: no hysteresis).
    min_dwell_steps:
        Keep a pattern at least this many control steps once chosen (while it stays feasible).
    anti_slip:
        Apply the reference's Eq. 55-60 after the allocation.
    """

    name = "exact_loss"
    batched_form = "baselines.batched:BatchedExactLoss"

    def __init__(self, setup: Setup, hysteresis_w: float = 100.0, min_dwell_steps: int = 0,
                 anti_slip: bool = True, name: str = "exact_loss"):
        super().__init__(setup)
        if not (hysteresis_w >= 0.0 and math.isfinite(hysteresis_w)):
            raise ConfigError(f"hysteresis_w = {hysteresis_w}: must be finite and >= 0")
        if int(min_dwell_steps) != min_dwell_steps or min_dwell_steps < 0:
            raise ConfigError(f"min_dwell_steps = {min_dwell_steps}: must be an integer >= 0")
        self.name = name
        self.hysteresis_w = float(hysteresis_w)
        self.min_dwell_steps = int(min_dwell_steps)
        veh, ctl = setup.vehicle, setup.controller
        ch = veh.chassis
        model = MotorModel(veh.motor)
        self.grid = model.grid
        self.idle = model.idle_model
        self.t_off = float(veh.motor.off_torque_threshold_nm)
        self.radius_m = float(ch.wheel_radius_m)
        t_scale = float(veh.motor.peak_torque_nm)
        half_track = 0.5 * ch.track_width_m
        self.row_scale = np.array([self.radius_m / t_scale, self.radius_m / (half_track * t_scale)])
        self.best_cost = np.empty(N_PATTERNS)
        self.best_u = np.empty((N_PATTERNS, 4))
        self.asr = AntiSlip(ctl.anti_slip, setup.scenario.simulation.control_dt_s) if anti_slip else None
        self.reset()

    def reset(self) -> None:
        self._pattern = -1
        self._dwell = 0
        self.n_switches = 0
        if self.asr is not None:
            self.asr.reset()

    def solve(self, b_d: np.ndarray, fx: float, mz: float, lo: np.ndarray, hi: np.ndarray,
              omega: np.ndarray) -> tuple[np.ndarray, int, float, float]:
        """(torques (4,), status code of :data:`~baselines.allocation_qp.STATUSES`, F_x and ΔM_z met)
        of the exact minimum, after the fallback of an infeasible demand; no hysteresis."""
        u, code, fx, mz = self._solve(b_d, fx, mz, lo, hi, omega)
        return u, code, fx, mz

    def _solve(self, b_d, fx, mz, lo, hi, omega):
        b_d = np.ascontiguousarray(b_d, dtype=float)
        lo = np.ascontiguousarray(lo, dtype=float)
        hi = np.ascontiguousarray(hi, dtype=float)
        omega = np.ascontiguousarray(omega, dtype=float)
        code, fx, mz = scaled_demand(b_d, lo, hi, float(fx), float(mz), self.row_scale)
        exact_patterns(b_d, float(fx), float(mz), lo, hi, omega, self.t_off, self.idle, self.grid,
                       self.best_cost, self.best_u)
        best = int(np.argmin(self.best_cost))
        if not np.isfinite(self.best_cost[best]):
            return np.clip(least_norm_torques(b_d, np.array([fx, mz])), lo, hi), 3, fx, mz
        return self.best_u[best].copy(), code, fx, mz

    def allocate(self, ctx: AllocationContext) -> np.ndarray:
        t_max = torque_bounds(ctx.mu_hat, ctx.wheel_load_n, self.radius_m, ctx.torque_limit_nm)
        lo, hi, fixed, n_fixed = announced_bounds(t_max, ctx.torque_min_nm, ctx.torque_max_nm)
        u, code = self.choose(ctx.effectiveness, ctx.fx_demand_n, ctx.yaw_moment_demand_nm, lo, hi, fixed,
                              n_fixed, ctx.omega_radps)
        torque = u
        if self.asr is not None:
            torque = self.asr.apply(torque, ctx.slip_ratio)
        return self.finish(torque, fixed, n_fixed, code)

    # the stages of allocate, shared with the batched form (baselines.batched)
    def choose(self, b_d: np.ndarray, fx: float, mz: float, lo: np.ndarray, hi: np.ndarray, fixed: np.ndarray,
               n_fixed: int, omega: np.ndarray) -> tuple[np.ndarray, int]:
        """(torques (4,) [N·m] before anti-slip, status code): the exact minimum for demand
        (F_x [N], ΔM_z [N·m]) less the fixed motors' share within ``lo``/``hi`` (4,) of
        :func:`announced_bounds`, at wheel speeds ``omega`` (4,) [rad/s], the on/off pattern
        chosen with the hysteresis (its state updated)."""
        if n_fixed:
            fx -= detmath.dot(b_d[0], fixed)   # in index order, not BLAS's
            mz -= detmath.dot(b_d[1], fixed)
        u, code, _, _ = self._solve(b_d, float(fx), float(mz), lo, hi, omega)
        if code != 3:
            best = int(np.argmin(self.best_cost))
            prev = self._pattern
            chosen = best
            if prev >= 0 and best != prev and np.isfinite(self.best_cost[prev]):
                keep = (self._dwell < self.min_dwell_steps
                        or self.best_cost[prev] - self.best_cost[best] <= self.hysteresis_w)
                if keep:
                    chosen = prev
            if chosen != prev:
                if prev >= 0:
                    self.n_switches += 1
                self._pattern = chosen
                self._dwell = 0
            self._dwell += 1
            u = self.best_u[chosen].copy()
        return u, code

    def finish(self, torque: np.ndarray, fixed: np.ndarray, n_fixed: int, code: int) -> np.ndarray:
        """The fixed motors' torques put back into ``torque`` (4,) (after anti-slip), the step's
        :attr:`diagnostics` set; returns the commands (4,) [N·m]."""
        if n_fixed:
            torque = np.where(fixed != 0.0, fixed, torque)
        self.diagnostics = {"qp_status": STATUSES[code], "pattern": self._pattern,
                            "pattern_switches": self.n_switches,
                            "asr_active": None if self.asr is None else self.asr.active.copy()}
        return torque
