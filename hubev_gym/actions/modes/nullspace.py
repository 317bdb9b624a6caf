"""``nullspace``: T = P(u_ln + N(δ_f) z), z = a · ``nullspace_range`` · T_peak: u_ln the least-norm
torques meeting F_x and ΔM_z exactly (Eq. 36-37), N = [n_axle, n_diag] two null-space directions
of B_d (:mod:`~hubev_gym.actions.geometry`), P the exact projection onto the motors' box
within that plane. Every action meets the demand exactly whenever the demand is reachable within
the motors' limits. Maps per copy."""

from __future__ import annotations

import numpy as np

from hubev_gym.actions.core import ActionType
from hubev_gym.actions.geometry import least_squares_2, nullspace_basis, project_to_box_plane
from hubev_gym.actions.registry import ActionMode, ModeInputs
from hubev_gym.context import AllocationContext
from hubev_gym.control.effectiveness import least_norm_torques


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


def _make(inputs: ModeInputs) -> NullspaceAction:
    veh = inputs.setup.vehicle
    ch = veh.chassis
    return NullspaceAction(ch.cg_to_front_axle_m, 0.5 * ch.track_width_m, veh.motor.peak_torque_nm,
                           inputs.options["nullspace_range"])


MODE = ActionMode("nullspace", _make, (2,), "u_ln + N(δ_f) z: always meets F_x and ΔM_z", True, 2,
                  names=("nullspace_axle", "nullspace_diagonal"), units=("r T_peak", "r T_peak"))
