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

import numba
import numpy as np

from hubev_gym._numba import compiled_entry
from hubev_gym.params import AntiSlipParams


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


class AntiSlip:
    """Stateful ASR for four wheels (fl, fr, rl, rr); :meth:`reset` at the start of an episode."""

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
        self._gains = (p.slip_target, p.slip_on, p.slip_off, p.kp_nm, p.kd_nms, self.dt)
        z = np.zeros(4)
        self._step = compiled_entry(anti_slip_step, z, z, np.zeros(4, bool), z.copy(), z.copy(), True,
                                    *self._gains)

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state["_step"] = None  # a native entry point: rebound on load
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        z = np.zeros(4)
        self._step = compiled_entry(anti_slip_step, z, z, np.zeros(4, bool), z.copy(), z.copy(), True,
                                    *self._gains)

    def reset(self) -> None:
        self.active[:] = False
        self.prev_slip[:] = 0.0
        self.correction_nm[:] = 0.0
        self.first[0] = True

    @property
    def axle_correction_nm(self) -> np.ndarray:
        """ΔT_f,co, ΔT_r,co of Eq. 59 [N·m] of the last step."""
        c = self.correction_nm
        return np.array([max(c[0], c[1]), max(c[2], c[3])])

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
        gains = stages[0]._gains
        for k, stage in enumerate(stages):
            if stage._gains != gains:
                raise ValueError(f"AntiSlipRows: stage {k} has gains {stage._gains}, stage 0 {gains}")
        n = len(stages)
        self.stages = stages
        self._gains = gains
        self.active = np.array([s.active for s in stages], bool).reshape(n, 4)
        self.prev_slip = np.array([s.prev_slip for s in stages], float).reshape(n, 4)
        self.correction_nm = np.array([s.correction_nm for s in stages], float).reshape(n, 4)
        self.first = np.array([s.first[0] for s in stages], np.bool_)
        for k, stage in enumerate(stages):
            stage.active, stage.prev_slip, stage.correction_nm, stage.first = (
                self.active[k], self.prev_slip[k], self.correction_nm[k], self.first[k:k + 1])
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
