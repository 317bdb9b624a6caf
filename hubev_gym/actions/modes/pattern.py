"""``pattern``: hybrid, a_0 selects an on/off pattern by five equal intervals of [−1, 1]:
[−1, −0.6) front pair, [−0.6, −0.2) diagonal fl–rr, [−0.2, 0.2] all four, (0.2, 0.6] diagonal
fr–rl, (0.6, 1] rear pair. The off motors get exactly 0 N·m (switched off where the idle model
allows it). A pair meets [F_x, ΔM_z] by solving its 2×2 block of B_d (no freedom left: a_1, a_2
are unused), clipped to its motors' limits if the demand is out of its reach (``demand_reachable``
False); all four is ``axle_split`` with (a_1, a_2). A clipped action (a_0 = ±1, or any a_0 in an
interval) reaches every pattern's vertex, so a squashed policy can switch an axle or a diagonal
off exactly."""

from __future__ import annotations

import numba
import numpy as np

from hubev_gym.actions.core import RowKernelAction, clip_to
from hubev_gym.actions.geometry import pair_torques
from hubev_gym.actions.modes.axle_split import AxleSplitAction, axle_split_map
from hubev_gym.actions.registry import ActionMode, ModeInputs
from hubev_gym.context import C_DELTA, C_FX, C_MZ, R_LIMIT, AllocationContext

PATTERNS = ("front", "diagonal_fl_rr", "all", "diagonal_fr_rl", "rear")
"""On/off patterns of the ``pattern`` mode, in the order of a_0's intervals (a_0 = 0: all four)."""
PATTERN_WHEELS = {"front": (0, 1), "diagonal_fl_rr": (0, 3), "all": (0, 1, 2, 3),
                  "diagonal_fr_rl": (1, 2), "rear": (2, 3)}
"""The energised wheels (fl 0, fr 1, rl 2, rr 3) of each pattern; the others are at exactly 0 N·m."""
PATTERN_CENTRES = (-0.8, -0.4, 0.0, 0.4, 0.8)
"""a_0 at the middle of each pattern's interval (what :meth:`PatternAction.action_for` gives)."""
ALL_FOUR = PATTERNS.index("all")
_PAIRS = np.array([PATTERN_WHEELS[p] if p != "all" else (0, 0) for p in PATTERNS], np.int64)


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


@numba.njit(cache=True)
def pattern_row(action: np.ndarray, fx: float, mz: float, delta: float, b_d: np.ndarray, lim: np.ndarray,
                a_m: float, half_track: float) -> tuple[np.ndarray, bool, int]:
    """The torques [N·m] (4,) of one action, whether they meet the demand, and the pattern's index."""
    p = pattern_index(np.float64(action[0]))
    if p == ALL_FOUR:
        u, ok = axle_split_map(action[1], action[2], b_d, fx, mz, delta, lim, a_m, half_track)
        return u, ok, p
    u = pair_torques(b_d, fx, mz, _PAIRS[p, 0], _PAIRS[p, 1])
    ok = True
    for i in range(4):
        if not abs(u[i]) <= lim[i]:
            ok = False
    clip_to(u, -lim, lim)
    return u, ok, p


@numba.njit(cache=True)
def pattern_rows(ks, actions, scalars, rows, b_d, a_m, half_track, torque, reachable, aux):
    """:func:`pattern_row` of the copies ``ks`` (:class:`~hubev_gym.actions.registry.ActionMode`)."""
    for j in range(ks.shape[0]):
        k = ks[j]
        sc = scalars[k]
        u, ok, p = pattern_row(actions[k], sc[C_FX], sc[C_MZ], sc[C_DELTA], b_d[k], rows[k, R_LIMIT], a_m[k],
                               half_track[k])
        torque[k] = u
        reachable[k] = ok
        aux[k] = p


class PatternAction(RowKernelAction):
    """Hybrid on/off pattern + continuous split in a flat Box (see the module docstring)."""

    shape = (3,)
    row_kernel = staticmethod(pattern_row)

    def __init__(self, a_m: float, half_track_m: float):
        self.a_m = float(a_m)
        self.half_track_m = float(half_track_m)
        self.all_four = AxleSplitAction(a_m, half_track_m)
        self.last_feasible = True
        self.last_pattern = "all"

    def record_outcome(self, reachable: bool, aux: int) -> None:
        self.last_pattern = PATTERNS[aux]
        if aux == ALL_FOUR:
            self.all_four.record_outcome(reachable, -1)
        self.last_feasible = bool(reachable)

    def action_for(self, torque_nm: np.ndarray, ctx: AllocationContext) -> np.ndarray:
        """The pattern of the wheels with |T| above 1e-9 of the largest (the smallest pattern
        holding them), then all four's axle split where that is the pattern."""
        t = np.asarray(torque_nm, float)
        on = np.abs(t) > 1e-9 * max(float(np.abs(t).max()), 1e-30)
        out = np.zeros(3, np.float32)
        for k, name in enumerate(PATTERNS):
            wheels = PATTERN_WHEELS[name]
            if k != ALL_FOUR and not any(on[w] for w in range(4) if w not in wheels):
                out[0] = PATTERN_CENTRES[k]
                return out
        out[1:] = self.all_four.action_for(t, ctx)
        return out


def _make(inputs: ModeInputs) -> PatternAction:
    ch = inputs.setup.vehicle.chassis
    return PatternAction(ch.cg_to_front_axle_m, 0.5 * ch.track_width_m)


MODE = ActionMode("pattern", _make, (3,), "on/off pattern (a_0) + axle split: off motors at 0", True, 4,
                  pattern_rows, names=("pattern", "rear_share_fx", "rear_share_mz"),
                  units=("front, diagonal fl-rr, all, diagonal fr-rl, rear by fifths",
                         "rear share 0 .. 1 of F_x (all four)", "rear share 0 .. 1 of ΔM_z (all four)"))
