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

Each mode is one module of :mod:`hubev_gym.actions.modes` with its record in the registry
(:mod:`hubev_gym.actions.registry`: name, action type, shape, batched row kernel, docs line);
the null-space geometry they share is :mod:`hubev_gym.actions.geometry`.
"""

from __future__ import annotations

from hubev_gym.actions.core import (
    ActionType,
    RowKernelAction,
    as_action,
    checked_actions,
    clip_actions,
    clip_to,
    per_limit,
    per_limit_rows,
    uniform_base,
)
from hubev_gym.actions.geometry import (
    axle_split_torques,
    least_squares_2,
    nullspace_basis,
    pair_torques,
    project_to_box_plane,
)
from hubev_gym.actions.modes.absolute import AbsoluteAction
from hubev_gym.actions.modes.axle_split import AxleSplitAction
from hubev_gym.actions.modes.nullspace import NullspaceAction
from hubev_gym.actions.modes.pattern import (
    PATTERN_CENTRES,
    PATTERN_WHEELS,
    PATTERNS,
    PatternAction,
    pattern_index,
)
from hubev_gym.actions.modes.residual import ResidualAction
from hubev_gym.actions.registry import ActionMode, ModeInputs, action_mode, action_mode_names

ACTION_MODES = action_mode_names()
"""The modes' names (the ``action_mode`` option's choices), in the registry's order."""

__all__ = [
    "ACTION_MODES", "PATTERNS", "PATTERN_CENTRES", "PATTERN_WHEELS", "AbsoluteAction", "ActionMode",
    "ActionType", "AxleSplitAction", "ModeInputs", "NullspaceAction", "PatternAction", "ResidualAction",
    "RowKernelAction", "action_mode", "action_mode_names", "as_action", "axle_split_torques",
    "checked_actions", "clip_actions", "clip_to", "least_squares_2", "nullspace_basis", "pair_torques",
    "pattern_index", "per_limit", "per_limit_rows", "project_to_box_plane", "uniform_base",
]
