"""What every action mode shares: the :class:`ActionType` interface, the checks of a raw action
(:func:`as_action`, :func:`clip_actions`) and the even split (:func:`uniform_base`)."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numba
import numpy as np

from hubev_gym._numba import compiled_entry
from hubev_gym.context import AllocationContext
from hubev_gym.control.effectiveness import even_split


@numba.njit(cache=True)
def _scan_rows(a: np.ndarray, out_of_range: np.ndarray) -> int:
    """Over the float64 (N, n) array ``a``: 2 if an element is not finite (checked element by
    element: a sum of huge finite values would overflow), else 1 if an element is beyond [−1, 1],
    else 0; ``out_of_range[r]``: row r has an element beyond [−1, 1] (set where ``a`` is finite)."""
    code = 0
    for r in range(a.shape[0]):
        out_of_range[r] = False
        for v in a[r]:
            if not math.isfinite(v):
                return 2
            if v > 1.0 or v < -1.0:
                out_of_range[r] = True
                code = 1
    return code


_scan_entry = compiled_entry(_scan_rows, np.zeros((1, 1)), np.zeros(1, np.bool_))


def non_finite_message(a: np.ndarray) -> str:
    """One short line for an action with NaN or inf: the first bad element and its value; for a
    batch (N, n) the copy it is in and how many copies have one (never the whole batch)."""
    bad = ~np.isfinite(a)
    if a.ndim < 2:
        j = int(np.flatnonzero(bad.reshape(-1))[0])
        return f"action contains NaN or inf: element {j} is {a.reshape(-1)[j]}"
    rows = bad.reshape(a.shape[0], -1).any(axis=1)
    k = int(np.flatnonzero(rows)[0])
    j = int(np.flatnonzero(bad[k].reshape(-1))[0])
    return (f"action contains NaN or inf: copy {k}, element {j} is {a[k].reshape(-1)[j]} "
            f"({int(rows.sum())} of {a.shape[0]} copies have NaN or inf)")


def _as_float(action, shape: tuple[int, ...]) -> np.ndarray:
    """``action`` as a float64 C array of ``shape`` (real numbers only, long double bounded to
    float64's range), or a ``ValueError``; finiteness unchecked."""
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
            raise ValueError(non_finite_message(a))
        big = np.finfo(float).max
        return np.clip(a, -big, big).astype(float, order="C")
    return a.astype(float, order="C")  # exact up to 8-byte dtypes: finite stays finite


def checked_actions(action, shape: tuple[int, ...]) -> tuple[np.ndarray, np.ndarray | bool]:
    """``action`` (one action of ``shape`` (n,), or a batch (N, n)) as a float64 array clipped to
    [−1, 1], and whether each was out of range (a bool, or (N,) bools); a ``ValueError`` for
    anything but real, finite numbers of that shape (:func:`as_action`). One implementation for
    the single env and :class:`~hubev_gym.envs.vector_env.HubEVVectorEnv` (its whole batch at once)."""
    a = _as_float(action, shape)
    rows = a.reshape(-1, a.shape[-1]) if a.ndim else a.reshape(1, 1)
    clipped = np.empty(rows.shape[0], np.bool_)
    code = _scan_entry(rows, clipped)
    if code == 2:
        raise ValueError(non_finite_message(a))
    if code == 1:  # finite but out of range, however large (1e308)
        a = np.clip(a, -1.0, 1.0)
    return a, (clipped if a.ndim > 1 else code == 1)


def as_action(action, shape: tuple[int, ...]) -> np.ndarray:
    """``action`` as a float64 array of ``shape``, or a ``ValueError``: only real numbers (integer
    or floating dtypes; complex, string, object and boolean arrays are refused, never cast), all
    finite (checked element by element: a sum of huge finite values would overflow)."""
    a = _as_float(action, shape)
    rows = a.reshape(-1, a.shape[-1]) if a.ndim else a.reshape(1, 1)
    if _scan_entry(rows, np.empty(rows.shape[0], np.bool_)) == 2:
        raise ValueError(non_finite_message(a))
    return a


def clip_actions(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Checked actions ``a`` (:func:`as_action`; one action (n,) or a batch (N, n)) clipped to
    [−1, 1], and whether each was out of range (a bool, or (N,) bools)."""
    rows = a.reshape(-1, a.shape[-1])
    clipped = np.empty(rows.shape[0], np.bool_)
    if _scan_entry(rows, clipped) == 1:
        a = np.clip(a, -1.0, 1.0)
    return a, (clipped if a.ndim > 1 else clipped[0])


class ActionType:
    """Maps an action in :attr:`space` to four wheel torques, and back (for model-based policies).

    A mode with a compiled row kernel (:class:`~hubev_gym.actions.registry.ActionMode`
    ``rows``) maps through it in :meth:`torques` too, so one vehicle and a batch run the same
    code; :meth:`record_outcome` takes what the kernel reported (a batch calls it per copy)."""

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

    def record_outcome(self, reachable: bool, aux: int) -> None:
        """What the row kernel reported for the last action: the demand was ``reachable``, and
        the mode's own ``aux`` code (−1: none)."""


@numba.njit(cache=True)
def per_limit(torque_nm: np.ndarray, limit_nm: np.ndarray) -> np.ndarray:
    """T / T_lim as float32, 0 where the limit is 0 (motor at top speed), clipped to [−1, 1]."""
    out = np.zeros(torque_nm.shape[0], np.float32)
    for i in range(torque_nm.shape[0]):
        if limit_nm[i] > 0.0:
            out[i] = min(max(torque_nm[i] / limit_nm[i], -1.0), 1.0)
    return out


@numba.njit(cache=True)
def per_limit_rows(torque_nm: np.ndarray, limit_nm: np.ndarray) -> np.ndarray:
    """:func:`per_limit` of every row of (N, 4) arrays, in one call: (N, 4) float32."""
    out = np.empty(torque_nm.shape, np.float32)
    for r in range(torque_nm.shape[0]):
        out[r] = per_limit(torque_nm[r], limit_nm[r])
    return out


@numba.njit(cache=True)
def clip_to(u: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
    """``u`` clipped to [lo, hi] in place, as ``np.clip`` (maximum, then minimum; NaN kept)."""
    for i in range(u.shape[0]):
        v = u[i] if (u[i] >= lo[i] or u[i] != u[i]) else lo[i]
        u[i] = v if (v <= hi[i] or v != v) else hi[i]


def uniform_base(ctx: AllocationContext) -> np.ndarray:
    """The least-norm (even) split of [F_x, ΔM_z] within the motors' announced bounds
    (``torque_min_nm``, ``torque_max_nm``: ∓Eq. 10 when healthy), the default base."""
    return even_split(ctx.effectiveness, ctx.fx_demand_n, ctx.yaw_moment_demand_nm, ctx.torque_min_nm,
                      ctx.torque_max_nm)


class RowKernelAction(ActionType):
    """An action type that maps through its mode's compiled row kernel :attr:`row_kernel`
    ``(action, fx, mz, delta, b_d, lim, a_m, half_track) -> (torques (4,), reachable, aux)``, the
    kernel a batch runs over its copies (:class:`~hubev_gym.actions.registry.ActionMode`)."""

    row_kernel: Any = None
    a_m: float = 0.0            # CG to front axle [m] (the kernel's geometry)
    half_track_m: float = 0.0   # c / 2 [m]
    _entry: Any = None

    def torques(self, action: np.ndarray, ctx: AllocationContext) -> np.ndarray:
        if self._entry is None:  # compiled for read-only context arrays (a writable one passes too)
            b_d, lim = np.zeros((2, 4)), np.zeros(4)
            b_d.flags.writeable = lim.flags.writeable = False
            self._entry = compiled_entry(self.row_kernel, np.zeros(self.shape), 0.0, 0.0, 0.0, b_d, lim,
                                         1.0, 1.0)
        u, reachable, aux = self._entry(np.ascontiguousarray(action, dtype=float), ctx.fx_demand_n,
                                        ctx.yaw_moment_demand_nm, ctx.delta_rad, ctx.effectiveness,
                                        ctx.torque_limit_nm, self.a_m, self.half_track_m)
        self.record_outcome(reachable, aux)
        return u

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state.pop("_entry", None)  # a native entry point: rebuilt on first use
        return state
