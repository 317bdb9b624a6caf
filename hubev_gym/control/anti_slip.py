"""Anti-slip regulation (ASR) of the paper's lower layer, Eq. 55-60 (the reference's stage, re-exported
by :mod:`baselines.anti_slip`, and the env's ``safety_layer="asr"``).

Per control step, on the measured slip s_i (Eq. 55-56, :attr:`AllocationContext.slip_ratio`):

* hysteresis flag (Eq. 57): φ_i = 1 above s_on, 0 below s_off, held in between;
* PD correction while active (Eq. 58): ΔT_i = K_p (s_i − s_opt) + K_d (s_i(k) − s_i(k−1)) / T_s,
  floored at 0 (the module only pulls torque back, "capped or pulled back"; a negative ΔT at
  s_i < s_opt would add torque to a wheel that has just been slipping);
* coaxial coordination (Eq. 59): the larger correction of an axle applies to both its wheels, so
  the left–right difference, and with it the axle's share of ΔM_z, is unchanged;
* Eq. 60: T_cmd,i = max(0, T_opt,i − ΔT_axle) for driving torques. A braking (negative) T_opt is
  passed through unchanged: Eq. 60 is stated "under the driving condition", and clamping a
  regenerative torque to 0 would remove braking, not slip.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numba
import numpy as np

from hubev_gym._numba import compiled_entry
from hubev_gym.config import AntiSlipParams


@numba.njit(cache=True)
def anti_slip_step(torque_opt: np.ndarray, slip: np.ndarray, active: np.ndarray, prev_slip: np.ndarray,
                   correction: np.ndarray, first: bool, s_target: float, s_on: float, s_off: float,
                   kp: float, kd: float, dt: float) -> tuple[np.ndarray, bool]:
    """One ASR step (Eq. 57-60): updates ``active`` (4,) bool, ``prev_slip`` (4,) and
    ``correction`` (4,) [N·m] in place and returns (corrected commands (4,) [N·m], True); with a
    non-finite input it changes nothing and returns (``torque_opt``, False)."""
    for i in range(4):
        if not (math.isfinite(slip[i]) and math.isfinite(torque_opt[i])):
            return torque_opt, False
    for i in range(4):
        s = slip[i]
        if s > s_on:            # Eq. 57
            active[i] = True
        elif s < s_off:
            active[i] = False
        rate = 0.0 if first else (s - prev_slip[i]) / dt
        dt_asr = kp * (s - s_target) + kd * rate  # Eq. 58
        correction[i] = max(dt_asr, 0.0) if active[i] else 0.0
        prev_slip[i] = s
    front = max(correction[0], correction[1])   # Eq. 59
    rear = max(correction[2], correction[3])
    out = np.empty(4)
    for i in range(4):
        t = torque_opt[i]
        red = front if i < 2 else rear
        out[i] = max(0.0, t - red) if t > 0.0 else t  # Eq. 60 for driving torques
    return out, True


@numba.njit(cache=True)
def anti_slip_rows(torque_opt: np.ndarray, slip: np.ndarray, active: np.ndarray, prev_slip: np.ndarray,
                   correction: np.ndarray, first: np.ndarray, s_target: float, s_on: float, s_off: float,
                   kp: float, kd: float, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`anti_slip_step` on every row of (N, 4) arrays (N vehicles, one call): ``active``,
    ``prev_slip``, ``correction`` (N, 4) updated in place row by row, ``first`` (N,) bool; returns
    (commands (N, 4) [N·m], ok (N,) bool — False where a row had a non-finite input and was left
    unchanged)."""
    n = torque_opt.shape[0]
    out = np.empty((n, 4))
    ok = np.empty(n, np.bool_)
    for r in range(n):
        row, good = anti_slip_step(torque_opt[r], slip[r], active[r], prev_slip[r], correction[r], first[r],
                                   s_target, s_on, s_off, kp, kd, dt)
        out[r] = row
        ok[r] = good
    return out, ok


class AntiSlipConstants(NamedTuple):
    """What :func:`anti_slip_step` reads besides the state (Eq. 57-58)."""

    slip_target: float     # s_opt of Eq. 58
    slip_on: float         # s_on of Eq. 57
    slip_off: float        # s_off of Eq. 57
    kp_nm: float           # K_p [N·m]
    kd_nms: float          # K_d [N·m·s]
    dt_s: float            # T_s, the control period [s]


class AntiSlipState(NamedTuple):
    """The state :func:`anti_slip_step` updates in place (one stage: (4,) arrays and ``first``
    (1,); N stages stacked: (N, 4) and (N,))."""

    active: np.ndarray          # φ_i of Eq. 57, bool
    prev_slip: np.ndarray       # s_i(k − 1)
    correction_nm: np.ndarray   # ΔT_ASR,i of Eq. 58 after the floor [N·m]
    first: np.ndarray           # no step since reset (Eq. 58's rate is 0 on the first), bool


def stacked_state(n: int) -> AntiSlipState:
    """A reset state of ``n`` stages, stacked ((N, 4) arrays, ``first`` (N,))."""
    return AntiSlipState(np.zeros((n, 4), bool), np.zeros((n, 4)), np.zeros((n, 4)), np.ones(n, np.bool_))


def _step_entry(gains: AntiSlipConstants):
    z = np.zeros(4)
    return compiled_entry(anti_slip_step, z, z, np.zeros(4, bool), z.copy(), z.copy(), True, *gains)


class AntiSlip:
    """Stateful ASR for four wheels (fl, fr, rl, rr); :meth:`reset` at the start of an episode.
    Its state is :meth:`kernel_state` (a batch may hand it rows of stacked arrays to continue on,
    :meth:`share_state`), its gains :meth:`kernel_constants`."""

    def __init__(self, params: AntiSlipParams, sample_time_s: float):
        if not sample_time_s > 0:
            raise ValueError(f"sample_time_s = {sample_time_s}: must be > 0")
        self.params = params
        self.dt = float(sample_time_s)
        self.active = np.zeros(4, bool)
        self.prev_slip = np.zeros(4)
        self.correction_nm = np.zeros(4)   # per-wheel ΔT_ASR of Eq. 58 (after the floor)
        self.first = np.ones(1, np.bool_)  # no step since reset (Eq. 58's rate is 0 on the first)
        p = params
        self._gains = AntiSlipConstants(p.slip_target, p.slip_on, p.slip_off, p.kp_nm, p.kd_nms, self.dt)
        self._step = _step_entry(self._gains)

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_step"] = None  # a native entry point: rebound on load
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._gains = AntiSlipConstants(*self._gains)
        self._step = _step_entry(self._gains)

    def kernel_constants(self) -> AntiSlipConstants:
        """The gains and control period :func:`anti_slip_step` reads."""
        return self._gains

    def kernel_state(self) -> AntiSlipState:
        """The stage's own state arrays (views: a kernel that updates them steps this stage)."""
        return AntiSlipState(self.active, self.prev_slip, self.correction_nm, self.first)

    def share_state(self, rows: AntiSlipState, k: int) -> None:
        """Continue on row ``k`` of the stacked state ``rows`` (:func:`stacked_state`; the present
        values copied in): this stage's :meth:`apply` and :meth:`reset` and a kernel stepping
        that row act on the same state."""
        views = AntiSlipState(rows.active[k], rows.prev_slip[k], rows.correction_nm[k], rows.first[k:k + 1])
        for own, view in zip(self.kernel_state(), views, strict=True):
            if own is not view and not np.shares_memory(own, view):
                view[...] = own
        self.active, self.prev_slip, self.correction_nm, self.first = views

    def reset(self) -> None:
        self.active[:] = False
        self.prev_slip[:] = 0.0
        self.correction_nm[:] = 0.0
        self.first[0] = True

    def apply(self, torque_opt_nm: np.ndarray, slip: np.ndarray) -> np.ndarray:
        """Corrected commands (4,) [N·m] from the allocation's T_opt (4,) and measured slip (4,)."""
        s = np.ascontiguousarray(slip, dtype=float)
        t = np.ascontiguousarray(torque_opt_nm, dtype=float)
        out, ok = self._step(t, s, self.active, self.prev_slip, self.correction_nm, bool(self.first[0]),
                             *self._gains)
        if not ok:
            raise ValueError(f"anti-slip: non-finite input, slip {s.tolist()}, torque {t.tolist()}")
        self.first[0] = False
        return out


class AntiSlipRows:
    """The :class:`AntiSlip` stages of N vehicles stepped in one compiled call (:func:`anti_slip_rows`).

    The stages stay the owners of their state: their ``active``, ``prev_slip``,
    ``correction_nm`` and ``first`` become row views of this object's (N, 4) arrays (their present values
    kept), so a stage's own :meth:`AntiSlip.reset` or :meth:`AntiSlip.apply` and :meth:`apply`
    here act on the same state. Every stage must have the same gains and control period.
    """

    def __init__(self, stages: Sequence[AntiSlip]):
        stages = list(stages)
        if not stages:
            raise ValueError("AntiSlipRows: no anti-slip stages")
        gains = stages[0].kernel_constants()
        for k, stage in enumerate(stages):
            if stage.kernel_constants() != gains:
                raise ValueError(f"AntiSlipRows: stage {k} has gains {tuple(stage.kernel_constants())}, "
                                 f"stage 0 {tuple(gains)}")
        n = len(stages)
        self.stages = stages
        self._gains = gains
        self.state = stacked_state(n)
        """The stages' state, stacked (each stage continues on its row)."""
        for k, stage in enumerate(stages):
            stage.share_state(self.state, k)
        self.active, self.prev_slip, self.correction_nm, self.first = self.state
        z = np.zeros((n, 4))
        self._step = compiled_entry(anti_slip_rows, z, z, np.zeros((n, 4), bool), z.copy(), z.copy(),
                                    np.ones(n, bool), *gains)

    def apply(self, torque_opt_nm: np.ndarray, slip: np.ndarray) -> np.ndarray:
        """Corrected commands (N, 4) [N·m]: row k is ``stages[k].apply(torque_opt_nm[k], slip[k])``
        bit for bit (the same kernel). A non-finite row raises ``ValueError`` naming it (the
        other rows have been stepped)."""
        t = np.ascontiguousarray(torque_opt_nm, dtype=float)
        s = np.ascontiguousarray(slip, dtype=float)
        out, ok = self._step(t, s, self.active, self.prev_slip, self.correction_nm, self.first, *self._gains)
        if not ok.all():
            k = int(np.flatnonzero(~ok)[0])
            raise ValueError(f"anti-slip: non-finite input in row {k}, slip {s[k].tolist()}, "
                             f"torque {t[k].tolist()}")
        self.first[:] = False
        return out
