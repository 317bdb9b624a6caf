"""``absolute``: T_i = a_i T_lim,i (Eq. 10 at the wheel's present speed), fl, fr, rl, rr."""

from __future__ import annotations

import numba
import numpy as np

from hubev_gym.actions.core import RowKernelAction, per_limit, per_limit_rows
from hubev_gym.actions.registry import ActionMode, ModeInputs
from hubev_gym.context import C_DELTA, C_FX, C_MZ, R_LIMIT, AllocationContext


@numba.njit(cache=True)
def absolute_row(action: np.ndarray, fx: float, mz: float, delta: float, b_d: np.ndarray, lim: np.ndarray,
                 a_m: float, half_track: float) -> tuple[np.ndarray, bool, int]:
    """The torques a_i T_lim,i [N·m] (4,) of one action (always reachable; no aux code)."""
    u = np.empty(4)
    for i in range(4):
        u[i] = np.float64(action[i]) * lim[i]
    return u, True, -1


@numba.njit(cache=True)
def absolute_rows(ks, actions, scalars, rows, b_d, a_m, half_track, torque, reachable, aux):
    """:func:`absolute_row` of the copies ``ks`` (:class:`~hubev_gym.actions.registry.ActionMode`)."""
    for j in range(ks.shape[0]):
        k = ks[j]
        sc = scalars[k]
        u, ok, p = absolute_row(actions[k], sc[C_FX], sc[C_MZ], sc[C_DELTA], b_d[k], rows[k, R_LIMIT], a_m[k],
                                half_track[k])
        torque[k] = u
        reachable[k] = ok
        aux[k] = p


class AbsoluteAction(RowKernelAction):
    """Each wheel's share of its present torque limit."""

    row_kernel = staticmethod(absolute_row)

    def action_for(self, torque_nm: np.ndarray, ctx: AllocationContext) -> np.ndarray:
        return per_limit(np.asarray(torque_nm, float), ctx.torque_limit_nm)

    def action_for_rows(self, torque_nm: np.ndarray, limit_nm: np.ndarray) -> np.ndarray:
        """:meth:`action_for` of N vehicles in one call: torques (N, 4) [N·m] and each row's
        ``torque_limit_nm`` (N, 4) (a batched context's) → actions (N, 4) float32, row k bit for bit
        ``action_for`` of row k."""
        return per_limit_rows(np.ascontiguousarray(torque_nm, dtype=float),
                              np.ascontiguousarray(limit_nm, dtype=float))


def _make(inputs: ModeInputs) -> AbsoluteAction:
    return AbsoluteAction()


MODE = ActionMode("absolute", _make, (4,), "T_i = a_i T_lim,i(ω_i), fl, fr, rl, rr", False, 0, absolute_rows,
                  names=("torque_fl", "torque_fr", "torque_rl", "torque_rr"),
                  units=("T_lim,fl", "T_lim,fr", "T_lim,rl", "T_lim,rr"))
