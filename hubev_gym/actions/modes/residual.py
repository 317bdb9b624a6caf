"""``residual``: T_i = clip(T_base,i + a_i r T_lim,i, ±T_lim,i); T_base from ``residual_base``
(default the even split), r = ``residual_range``; within the deadband d = ``residual_deadband``
(default 0: none), |a_i| < d counts as a_i = 0, so the base torque (e.g. a vertex of the base's)
is reached exactly. The base is a policy (stateful, Python): this mode maps per copy."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from hubev_gym.actions.core import ActionType, per_limit
from hubev_gym.actions.registry import ActionMode, ModeInputs
from hubev_gym.context import AllocationContext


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
        return per_limit(delta, ctx.torque_limit_nm)


def _make(inputs: ModeInputs) -> ResidualAction:
    o = inputs.options
    base = inputs.torque_policy(o["residual_base"])
    return ResidualAction(base, o["residual_range"], o["residual_deadband"])


MODE = ActionMode("residual", _make, (4,), "T = T_base + a r T_lim, base = ``residual_base``", False, 1,
                  names=("delta_torque_fl", "delta_torque_fr", "delta_torque_rl", "delta_torque_rr"),
                  units=("r T_lim,fl", "r T_lim,fr", "r T_lim,rl", "r T_lim,rr"))
