"""``axle_split``: the rear axle's shares ρ_x = (a_0 + 1)/2 of F_x and ρ_z = (a_1 + 1)/2 of ΔM_z;
each axle's two torques solve its own 2×2 block of B_d for its share, so B_d T = [F_x, ΔM_z]
exactly, then the exact projection onto the motors' box within the null space of B_d if a motor
limit binds (:mod:`~hubev_gym.actions.geometry`). a = 0 is the even axle split;
a_0 = a_1 = +1 puts everything on the rear motors with the front ones at exactly 0 N·m (switched
off where the idle model allows it, docs/design.md §5) — a vertex a clipped or squashed policy
reaches, unlike a null-space point (docs/design.md §10)."""

from __future__ import annotations

import numba
import numpy as np

from hubev_gym import detmath
from hubev_gym.actions.core import RowKernelAction
from hubev_gym.actions.geometry import axle_split_torques, nullspace_basis, project_to_box_plane
from hubev_gym.actions.registry import ActionMode, ModeInputs
from hubev_gym.context import C_DELTA, C_FX, C_MZ, R_LIMIT, AllocationContext


@numba.njit(cache=True)
def axle_split_map(a_fx: float, a_mz: float, b_d: np.ndarray, fx: float, mz: float, delta: float,
                   lim: np.ndarray, a_m: float, half_track: float) -> tuple[np.ndarray, bool]:
    """The torques [N·m] (4,) of the axle-split action (a_fx, a_mz) and whether they meet the demand."""
    rho0 = 0.5 * (np.float64(a_fx) + 1.0)
    rho1 = 0.5 * (np.float64(a_mz) + 1.0)
    u = axle_split_torques(b_d, fx, mz, rho0, rho1)
    inside = True
    for i in range(4):
        if not abs(u[i]) <= lim[i]:
            inside = False
    if inside:
        return u, True
    n = nullspace_basis(delta, a_m, half_track)
    return project_to_box_plane(u, n, np.zeros(2), -lim, lim)


@numba.njit(cache=True)
def axle_split_row(action: np.ndarray, fx: float, mz: float, delta: float, b_d: np.ndarray, lim: np.ndarray,
                   a_m: float, half_track: float) -> tuple[np.ndarray, bool, int]:
    """:func:`axle_split_map` of one action (no aux code)."""
    u, ok = axle_split_map(action[0], action[1], b_d, fx, mz, delta, lim, a_m, half_track)
    return u, ok, -1


@numba.njit(cache=True)
def axle_split_rows(ks, actions, scalars, rows, b_d, a_m, half_track, torque, reachable, aux):
    """:func:`axle_split_row` of the copies ``ks`` (:class:`~hubev_gym.actions.registry.ActionMode`)."""
    for j in range(ks.shape[0]):
        k = ks[j]
        sc = scalars[k]
        u, ok, p = axle_split_row(actions[k], sc[C_FX], sc[C_MZ], sc[C_DELTA], b_d[k], rows[k, R_LIMIT],
                                  a_m[k], half_track[k])
        torque[k] = u
        reachable[k] = ok
        aux[k] = p


class AxleSplitAction(RowKernelAction):
    """Rear-axle shares of F_x and ΔM_z (see the module docstring)."""

    shape = (2,)
    row_kernel = staticmethod(axle_split_row)

    def __init__(self, a_m: float, half_track_m: float):
        self.a_m = float(a_m)
        self.half_track_m = float(half_track_m)
        self.last_feasible = True

    def record_outcome(self, reachable: bool, aux: int) -> None:
        self.last_feasible = bool(reachable)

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


def _make(inputs: ModeInputs) -> AxleSplitAction:
    ch = inputs.setup.vehicle.chassis
    return AxleSplitAction(ch.cg_to_front_axle_m, 0.5 * ch.track_width_m)


MODE = ActionMode("axle_split", _make, (2,), "rear-axle shares of F_x and ΔM_z: meets both", True, 3,
                  axle_split_rows, names=("rear_share_fx", "rear_share_mz"),
                  units=("rear share 0 .. 1 of F_x", "rear share 0 .. 1 of ΔM_z"))
