"""Action parametrisations of the allocation stage (``action_mode``).

All actions are float32 Boxes in [−1, 1]; ``T_lim,i`` is the motor's Eq. 10 torque at the wheel's
present speed (``context.torque_limit_nm``), ``T_peak`` the motor's peak torque.

=============  =====  ==========================================================================
mode           shape  wheel torques [N·m]
=============  =====  ==========================================================================
``absolute``   (4,)   T_i = a_i T_lim,i
``residual``   (4,)   T_i = clip(T_base,i + a_i r T_lim,i, ±T_lim,i); T_base from ``residual_base``
                      (default the even split), r = ``residual_range``; within the deadband
                      d = ``residual_deadband`` (default 0: none), |a_i| < d counts as a_i = 0,
                      so the base torque (e.g. a vertex of the base's) is reached exactly
``nullspace``  (2,)   T = P(u_ln + N(δ_f) z), z = a · ``nullspace_range`` · T_peak: u_ln the
                      least-norm torques meeting F_x and ΔM_z exactly (Eq. 36-37), N = [n_axle,
                      n_diag] two null-space directions of B_d, P the exact projection onto the
                      motors' box within that plane. Every action meets the demand exactly
                      whenever the demand is reachable within the motors' limits.
``axle_split`` (2,)   the rear axle's shares ρ_x = (a_0 + 1)/2 of F_x and ρ_z = (a_1 + 1)/2 of
                      ΔM_z; each axle's two torques solve its own 2×2 block of B_d for its share,
                      so B_d T = [F_x, ΔM_z] exactly, then P (as above) if a motor limit binds.
                      a = 0 is the even axle split; a_0 = a_1 = +1 puts everything on the rear
                      motors with the front ones at exactly 0 N·m (switched off where the idle
                      model allows it, docs/design.md §5) — a vertex a clipped or squashed policy
                      reaches, unlike a null-space point (docs/design.md §10).
``pattern``    (3,)   hybrid: a_0 selects an on/off pattern by five equal intervals of [−1, 1]:
                      [−1, −0.6) front pair, [−0.6, −0.2) diagonal fl–rr, [−0.2, 0.2] all four,
                      (0.2, 0.6] diagonal fr–rl, (0.6, 1] rear pair. The off motors get exactly
                      0 N·m (switched off where the idle model allows it). A pair meets
                      [F_x, ΔM_z] by solving its 2×2 block of B_d (no freedom left: a_1, a_2
                      are unused), clipped to its motors' limits if the demand is out of its
                      reach (``demand_reachable`` False); all four is ``axle_split`` with
                      (a_1, a_2). A clipped action (a_0 = ±1, or any a_0 in an interval)
                      reaches every pattern's vertex, so a squashed policy can switch an axle
                      or a diagonal off exactly.
=============  =====  ==========================================================================

Null-space directions (continuous in δ_f, h = c/2): ``n_axle`` = [1, 1, −cos δ + a sin δ / h,
−cos δ − a sin δ / h] moves drive torque from the rear axle to the front one, ``n_diag`` =
[1, −1, −cos δ, cos δ] from the fr–rl diagonal to the fl–rr one; both satisfy B_d n = 0 (a test
checks it) and are scaled to unit length.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import gymnasium as gym
import numba
import numpy as np

from hubev_gym import detmath
from hubev_gym._numba import compiled_entry
from hubev_gym.control.effectiveness import even_split, least_norm_torques
from hubev_gym.simulation import AllocationContext

ACTION_MODES = ("absolute", "residual", "nullspace", "axle_split", "pattern")

PATTERNS = ("front", "diagonal_fl_rr", "all", "diagonal_fr_rl", "rear")
"""On/off patterns of the ``pattern`` mode, in the order of a_0's intervals (a_0 = 0: all four)."""
PATTERN_WHEELS = {"front": (0, 1), "diagonal_fl_rr": (0, 3), "all": (0, 1, 2, 3),
                  "diagonal_fr_rl": (1, 2), "rear": (2, 3)}
"""The energised wheels (fl 0, fr 1, rl 2, rr 3) of each pattern; the others are at exactly 0 N·m."""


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
def _finite(a: np.ndarray) -> bool:
    """Every element of the float64 array ``a`` (1-D view of the action) is finite."""
    for v in a:
        if not math.isfinite(v):
            return False
    return True


@numba.njit(cache=True)
def _rows_out_of_range(a: np.ndarray) -> np.ndarray:
    """Per row of the float64 (N, n) array ``a``: an element beyond [−1, 1] (finite ``a``)."""
    out = np.zeros(a.shape[0], np.bool_)
    for r in range(a.shape[0]):
        for v in a[r]:
            if v > 1.0 or v < -1.0:
                out[r] = True
                break
    return out


_finite_entry = compiled_entry(_finite, np.zeros(1))
_rows_entry = compiled_entry(_rows_out_of_range, np.zeros((1, 1)))


def as_action(action, shape: tuple[int, ...]) -> np.ndarray:
    """``action`` as a float64 array of ``shape``, or a ``ValueError``: only real numbers (integer
    or floating dtypes; complex, string, object and boolean arrays are refused, never cast), all
    finite (checked element by element: a sum of huge finite values would overflow)."""
    try:
        a = np.asarray(action)
    except (TypeError, ValueError) as exc:  # ragged nesting and the like
        raise ValueError(f"action {type(action).__name__}: not an array of numbers ({exc})") from None
    if a.dtype.kind not in "iuf":
        raise ValueError(f"action of dtype {a.dtype} ({type(action).__name__}): expected real numbers "
                         "(an integer or floating array, e.g. np.float32)")
    if a.shape != shape:
        raise ValueError(f"action shape {a.shape}: expected {shape}")
    if a.dtype.itemsize > 8:  # long double: finite beyond float64's range stays finite (and > 1)
        if not np.isfinite(a).all():
            raise ValueError(f"action contains NaN or inf: {a.tolist()}")
        big = np.finfo(float).max
        return np.clip(a, -big, big).astype(float, order="C")
    out = a.astype(float, order="C")  # exact up to 8-byte dtypes: finite stays finite
    if not _finite_entry(out.reshape(-1)):
        raise ValueError(f"action contains NaN or inf: {a.tolist()}")
    return out


def clip_actions(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Checked actions ``a`` (:func:`as_action`; one action (n,) or a batch (N, n)) clipped to
    [−1, 1], and whether each was out of range (a bool, or (N,) bools). One implementation for the
    single env and :class:`~hubev_gym.envs.vector_env.HubEVVectorEnv` (its whole batch at once)."""
    clipped = _rows_entry(a.reshape(-1, a.shape[-1]))  # a is finite
    if clipped.any():  # finite but out of range, however large (1e308)
        a = np.clip(a, -1.0, 1.0)
    return a, (clipped if a.ndim > 1 else clipped[0])


class ActionType:
    """Maps an action in :attr:`space` to four wheel torques, and back (for model-based policies)."""

    shape: tuple[int, ...] = (4,)

    @property
    def space(self) -> gym.spaces.Box:
        return gym.spaces.Box(-1.0, 1.0, shape=self.shape, dtype=np.float32)

    def reset(self) -> None:
        """Start of an episode (stateful bases)."""

    def torques(self, action: np.ndarray, ctx: AllocationContext) -> np.ndarray:
        raise NotImplementedError

    def action_for(self, torque_nm: np.ndarray, ctx: AllocationContext) -> np.ndarray:
        """The action (in [−1, 1]) whose torques are closest to ``torque_nm`` in this context."""
        raise NotImplementedError


@numba.njit(cache=True)
def _per_limit(torque_nm: np.ndarray, limit_nm: np.ndarray) -> np.ndarray:
    """T / T_lim as float32, 0 where the limit is 0 (motor at top speed), clipped to [−1, 1]."""
    out = np.zeros(torque_nm.shape[0], np.float32)
    for i in range(torque_nm.shape[0]):
        if limit_nm[i] > 0.0:
            out[i] = min(max(torque_nm[i] / limit_nm[i], -1.0), 1.0)
    return out


@numba.njit(cache=True)
def _per_limit_rows(torque_nm: np.ndarray, limit_nm: np.ndarray) -> np.ndarray:
    """:func:`_per_limit` of every row of (N, 4) arrays, in one call: (N, 4) float32."""
    out = np.empty(torque_nm.shape, np.float32)
    for r in range(torque_nm.shape[0]):
        out[r] = _per_limit(torque_nm[r], limit_nm[r])
    return out


class AbsoluteAction(ActionType):
    def torques(self, action: np.ndarray, ctx: AllocationContext) -> np.ndarray:
        return action * ctx.torque_limit_nm

    def action_for(self, torque_nm: np.ndarray, ctx: AllocationContext) -> np.ndarray:
        return _per_limit(np.asarray(torque_nm, float), ctx.torque_limit_nm)

    def action_for_rows(self, torque_nm: np.ndarray, limit_nm: np.ndarray) -> np.ndarray:
        """:meth:`action_for` of N vehicles in one call: torques (N, 4) [N·m] and each row's
        ``torque_limit_nm`` (N, 4) (a batched context's) → actions (N, 4) float32, row k bit for bit
        ``action_for`` of row k."""
        return _per_limit_rows(np.ascontiguousarray(torque_nm, dtype=float),
                               np.ascontiguousarray(limit_nm, dtype=float))


def uniform_base(ctx: AllocationContext) -> np.ndarray:
    """The least-norm (even) split of [F_x, ΔM_z] within the motors' announced bounds
    (``torque_min_nm``, ``torque_max_nm``: ∓Eq. 10 when healthy), the default base."""
    return even_split(ctx.effectiveness, ctx.fx_demand_n, ctx.yaw_moment_demand_nm, ctx.torque_min_nm,
                      ctx.torque_max_nm)


class ResidualAction(ActionType):
    def __init__(self, base: Callable[[AllocationContext], np.ndarray], residual_range: float,
                 deadband: float = 0.0):
        self.base = base
        self.range = float(residual_range)
        self.deadband = float(deadband)
        self._base_torque = np.zeros(4)
        self._base_ctx: AllocationContext | None = None

    def reset(self) -> None:
        if hasattr(self.base, "reset"):
            self.base.reset()
        self._base_ctx = None

    def base_torques(self, ctx: AllocationContext) -> np.ndarray:
        """The base allocation for this context, computed once per step (the base may be stateful)."""
        if ctx is not self._base_ctx:
            self._base_torque = np.asarray(self.base(ctx), float)
            self._base_ctx = ctx
        return self._base_torque

    def torques(self, action: np.ndarray, ctx: AllocationContext) -> np.ndarray:
        lim = ctx.torque_limit_nm
        if self.deadband > 0.0:
            action = np.where(np.abs(action) < self.deadband, 0.0, action)
        return np.clip(self.base_torques(ctx) + action * self.range * lim, -lim, lim)

    def action_for(self, torque_nm: np.ndarray, ctx: AllocationContext) -> np.ndarray:
        delta = (np.asarray(torque_nm, float) - self.base_torques(ctx)) / self.range
        return _per_limit(delta, ctx.torque_limit_nm)


class NullspaceAction(ActionType):
    shape = (2,)

    def __init__(self, a_m: float, half_track_m: float, peak_torque_nm: float, nullspace_range: float):
        self.a_m = float(a_m)
        self.half_track_m = float(half_track_m)
        self.z_scale = float(nullspace_range) * float(peak_torque_nm)
        self.last_feasible = True

    def _frame(self, ctx: AllocationContext) -> tuple[np.ndarray, np.ndarray]:
        u0 = least_norm_torques(ctx.effectiveness, np.array([ctx.fx_demand_n, ctx.yaw_moment_demand_nm]))
        return u0, nullspace_basis(ctx.delta_rad, self.a_m, self.half_track_m)

    def torques(self, action: np.ndarray, ctx: AllocationContext) -> np.ndarray:
        u0, n = self._frame(ctx)
        lim = ctx.torque_limit_nm
        u, self.last_feasible = project_to_box_plane(u0, n, action * self.z_scale, -lim, lim)
        return u

    def action_for(self, torque_nm: np.ndarray, ctx: AllocationContext) -> np.ndarray:
        u0, n = self._frame(ctx)
        z = least_squares_2(n, np.asarray(torque_nm, float) - u0)
        return np.clip(z / self.z_scale, -1.0, 1.0).astype(np.float32)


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


class AxleSplitAction(ActionType):
    """Rear-axle shares of F_x and ΔM_z (see the module docstring)."""

    shape = (2,)

    def __init__(self, a_m: float, half_track_m: float):
        self.a_m = float(a_m)
        self.half_track_m = float(half_track_m)
        self.last_feasible = True
        self._zero = np.zeros(2)

    def torques(self, action: np.ndarray, ctx: AllocationContext) -> np.ndarray:
        rho = 0.5 * (np.asarray(action, float) + 1.0)
        u = axle_split_torques(ctx.effectiveness, ctx.fx_demand_n, ctx.yaw_moment_demand_nm, rho[0], rho[1])
        lim = ctx.torque_limit_nm
        if np.all(np.abs(u) <= lim):
            self.last_feasible = True
            return u
        n = nullspace_basis(ctx.delta_rad, self.a_m, self.half_track_m)
        u, self.last_feasible = project_to_box_plane(u, n, self._zero, -lim, lim)
        return u

    def action_for(self, torque_nm: np.ndarray, ctx: AllocationContext) -> np.ndarray:
        t = np.asarray(torque_nm, float)
        b = ctx.effectiveness
        out = np.zeros(2, np.float32)
        for k, total in enumerate((ctx.fx_demand_n, ctx.yaw_moment_demand_nm)):
            rear = b[k, 2] * t[2] + b[k, 3] * t[3]
            scale = max(abs(total), abs(detmath.dot(b[k], t)))
            rho = rear / total if scale > 1e-9 and abs(total) > 1e-6 * scale else 0.5
            out[k] = 2.0 * min(max(rho, 0.0), 1.0) - 1.0
        return out


@numba.njit(cache=True)
def pattern_index(a0: float) -> int:
    """The pattern (index into :data:`PATTERNS`) that a_0 in [−1, 1] selects."""
    if a0 < -0.6:
        return 0
    if a0 < -0.2:
        return 1
    if a0 <= 0.2:
        return 2
    return 3 if a0 <= 0.6 else 4


PATTERN_CENTRES = (-0.8, -0.4, 0.0, 0.4, 0.8)
"""a_0 at the middle of each pattern's interval (what :meth:`PatternAction.action_for` gives)."""


class PatternAction(ActionType):
    """Hybrid on/off pattern + continuous split in a flat Box (see the module docstring)."""

    shape = (3,)

    def __init__(self, a_m: float, half_track_m: float):
        self.all_four = AxleSplitAction(a_m, half_track_m)
        self.last_feasible = True
        self.last_pattern = "all"

    def torques(self, action: np.ndarray, ctx: AllocationContext) -> np.ndarray:
        k = pattern_index(float(action[0]))
        self.last_pattern = PATTERNS[k]
        if k == 2:
            u = self.all_four.torques(np.asarray(action[1:], float), ctx)
            self.last_feasible = self.all_four.last_feasible
            return u
        i, j = PATTERN_WHEELS[PATTERNS[k]]
        u = pair_torques(ctx.effectiveness, ctx.fx_demand_n, ctx.yaw_moment_demand_nm, i, j)
        lim = ctx.torque_limit_nm
        self.last_feasible = bool(np.all(np.abs(u) <= lim))
        return np.clip(u, -lim, lim)

    def action_for(self, torque_nm: np.ndarray, ctx: AllocationContext) -> np.ndarray:
        """The pattern of the wheels with |T| above 1e-9 of the largest (the smallest pattern
        holding them), then all four's axle split where that is the pattern."""
        t = np.asarray(torque_nm, float)
        on = np.abs(t) > 1e-9 * max(float(np.abs(t).max()), 1e-30)
        out = np.zeros(3, np.float32)
        for k, name in enumerate(PATTERNS):
            wheels = PATTERN_WHEELS[name]
            if k != 2 and not any(on[w] for w in range(4) if w not in wheels):
                out[0] = PATTERN_CENTRES[k]
                return out
        out[1:] = self.all_four.action_for(t, ctx)
        return out
