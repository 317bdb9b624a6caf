"""The env's first half step for N copies in one compiled call (:func:`begin_batch`): the action
mapped to torques (``absolute``, ``axle_split``, ``pattern``: the kernels of
:mod:`hubev_gym.envs.actions`), the safety layer (:func:`~hubev_gym.control.anti_slip.anti_slip_step`
on each copy's own ASR state), the command check and the allocation residual B_d u − v_d, read from
the context blocks the copies' last batched step left (:class:`~hubev_gym.loop_batch.LoopBatch`).
The same arithmetic as :meth:`HubEVEnv.begin_step <hubev_gym.envs.hubev_env.HubEVEnv.begin_step>`,
bit for bit, the counterfactual energy signal included (the even split's loss and the torques'
loss relative to it); the other action modes (a stateful ``residual`` base, the ``nullspace``
projection) stay per copy.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from hubev_gym._numba import native_entry
from hubev_gym.control.anti_slip import anti_slip_step
from hubev_gym.control.effectiveness import least_norm_torques
from hubev_gym.envs.actions import (
    AbsoluteAction,
    AxleSplitAction,
    PatternAction,
    axle_split_torques,
    nullspace_basis,
    pair_torques,
    pattern_index,
    project_to_box_plane,
)
from hubev_gym.loop_batch import C_DELTA, C_FX, C_MZ
from hubev_gym.plant.motor import command_loss_sum_w
from hubev_gym.simulation import allocation_residual

MODE_ABSOLUTE, MODE_AXLE_SPLIT, MODE_PATTERN = range(3)
_MODES = {AbsoluteAction: MODE_ABSOLUTE, AxleSplitAction: MODE_AXLE_SPLIT, PatternAction: MODE_PATTERN}
_PAIRS = np.array([[0, 1], [0, 3], [0, 0], [1, 2], [2, 3]], np.int64)  # PATTERN_WHEELS by pattern index
# float columns of BatchedActions.consts
(A_MODE, A_A_M, A_HALF_TRACK, A_ASR, A_S_TARGET, A_S_ON, A_S_OFF, A_KP, A_KD, A_DT, A_COUNTERFACTUAL,
 A_OFF_THRESHOLD) = range(12)
N_ACTION_CONSTS = 12


def action_mode_code(env) -> int | None:
    """The :func:`begin_batch` code of copy ``env``'s action mode, or None where its first half
    step stays per copy (``residual``, ``nullspace``)."""
    return _MODES.get(type(env.action_type))


@numba.njit(cache=True)
def _axle_split(action: np.ndarray, first: int, b_d: np.ndarray, fx: float, mz: float, delta: float,
                lim: np.ndarray, a_m: float, half_track: float) -> tuple[np.ndarray, bool]:
    """:meth:`AxleSplitAction.torques` on ``action[first:first + 2]``: (torques, reachable)."""
    rho0 = 0.5 * (np.float64(action[first]) + 1.0)
    rho1 = 0.5 * (np.float64(action[first + 1]) + 1.0)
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
def _torques(mode: int, action: np.ndarray, b_d: np.ndarray, fx: float, mz: float, delta: float,
             lim: np.ndarray, a_m: float, half_track: float) -> tuple[np.ndarray, bool, int]:
    """The torques of one copy's action (the action types' ``torques``): (torques, reachable,
    pattern index or −1)."""
    if mode == MODE_ABSOLUTE:
        u = np.empty(4)
        for i in range(4):
            u[i] = np.float64(action[i]) * lim[i]
        return u, True, -1
    if mode == MODE_AXLE_SPLIT:
        u, ok = _axle_split(action, 0, b_d, fx, mz, delta, lim, a_m, half_track)
        return u, ok, -1
    p = pattern_index(np.float64(action[0]))
    if p == 2:
        u, ok = _axle_split(action, 1, b_d, fx, mz, delta, lim, a_m, half_track)
        return u, ok, p
    u = pair_torques(b_d, fx, mz, _PAIRS[p, 0], _PAIRS[p, 1])
    ok = True
    for i in range(4):
        if not abs(u[i]) <= lim[i]:
            ok = False
        lo, hi = -lim[i], lim[i]
        v = u[i] if (u[i] >= lo or u[i] != u[i]) else lo  # np.clip: maximum, then minimum (NaN kept)
        u[i] = v if (v <= hi or v != v) else hi
    return u, ok, p


@numba.njit(cache=True)
def begin_batch(ks, actions, consts, scalars, rows, b_d, asr_active, asr_prev, asr_corr, asr_first, idles,
                grids, torque, cmd, residual, reachable, pattern, acted, counterfactual, signal, error):
    """For the copies ``ks``: torques of ``actions`` in the context of row k of the blocks
    (``torque`` (N, 4), what the env's info reports), the safety layer where ``consts`` enables
    it (``acted[k]``: it reduced a torque), the counterfactual energy signal where enabled (the
    even split's loss ``counterfactual`` [W] and the torques' loss less it, ``signal`` [W]; motor
    idle models ``idles``, loss maps ``grids``), the checked commands ``cmd`` (N, 4) and the
    residual B_d u − v_d (N, 2). ``error[k]`` = 1: a non-finite command (nothing of that copy
    moved on; the caller raises); 2: the safety layer got a non-finite input."""
    for j in range(ks.shape[0]):
        k = ks[j]
        c = consts[k]
        sc, w, bd = scalars[k], rows[k], b_d[k]
        fx, mz = sc[C_FX], sc[C_MZ]
        u, ok, p = _torques(int(c[A_MODE]), actions[k], bd, fx, mz, sc[C_DELTA], w[4], c[A_A_M],
                            c[A_HALF_TRACK])
        reachable[k] = ok
        pattern[k] = p
        if c[A_ASR] != 0.0:
            out, fine = anti_slip_step(u, w[1], asr_active[k], asr_prev[k], asr_corr[k], asr_first[k][0],
                                       c[A_S_TARGET], c[A_S_ON], c[A_S_OFF], c[A_KP], c[A_KD], c[A_DT])
            if not fine:
                error[k] = 2
                continue
            asr_first[k][0] = False
            a = False
            for i in range(4):
                if out[i] < u[i]:
                    a = True
            acted[k] = a
            u = out
        for i in range(4):
            if not math.isfinite(u[i]):
                error[k] = 1
        if error[k] != 0:
            continue
        if c[A_COUNTERFACTUAL] != 0.0:  # reward.py: the loss relative to the even split's
            v = np.empty(2)
            v[0], v[1] = fx, mz
            even = least_norm_torques(bd, v)
            for i in range(4):  # np.clip to the announced bounds
                lo, hi = w[10, i], w[11, i]
                e = even[i] if (even[i] >= lo or even[i] != even[i]) else lo
                even[i] = e if (e <= hi or e != e) else hi
            base = command_loss_sum_w(even, w[0], c[A_OFF_THRESHOLD], idles[k], grids[k])
            counterfactual[k] = base
            signal[k] = command_loss_sum_w(u, w[0], c[A_OFF_THRESHOLD], idles[k], grids[k]) - base
        for i in range(4):
            torque[k, i] = u[i]
            cmd[k, i] = u[i]
        residual[k, 0], residual[k, 1] = allocation_residual(bd, cmd[k], fx, mz)


class BatchedActions:
    """Each copy's action-mode code, geometry and ASR state (:meth:`set` after every reset) for
    :func:`begin_batch`."""

    def __init__(self, n: int):
        self.n = int(n)
        self.consts = np.zeros((self.n, N_ACTION_CONSTS))
        self.usable = np.zeros(self.n, np.bool_)
        self.counterfactual_w = np.zeros(self.n)
        """The last begin's even-split loss per copy [W] (where the counterfactual signal is on)."""
        self.signal_w = np.zeros(self.n)
        """The last begin's loss of the torques less the even split's [W] (the energy signal)."""
        self._lists: tuple | None = None
        self._entry = None  # the kernel's native entry point (typed on first use)

    def set(self, k: int, env) -> None:
        """Slot ``k`` takes copy ``env``'s action mapping and safety layer (or marks it per copy)."""
        mode = action_mode_code(env)
        self.usable[k] = mode is not None
        if mode is None:
            return
        ch = env.setup.vehicle.chassis
        asr = env._asr
        c = self.consts[k]
        c[:] = 0.0
        c[A_MODE], c[A_A_M], c[A_HALF_TRACK] = mode, ch.cg_to_front_axle_m, 0.5 * ch.track_width_m
        if asr is not None:
            c[A_ASR] = 1.0
            c[A_S_TARGET:A_DT + 1] = asr._gains
            items = (asr.active, asr.prev_slip, asr.correction_nm, asr.first)
        else:
            items = (np.zeros(4, np.bool_), np.zeros(4), np.zeros(4), np.ones(1, np.bool_))
        motor = env._motor_model()
        c[A_COUNTERFACTUAL] = 1.0 if env.reward_fn.w.loss_baseline == "even_split" else 0.0
        c[A_OFF_THRESHOLD] = motor.params.off_torque_threshold_nm
        items = (*items, motor.idle_model, motor.grid)
        if self._lists is None:
            self._lists = tuple(numba.typed.List([v] * self.n) for v in items)
        for lst, v in zip(self._lists, items, strict=True):
            lst[k] = v

    def begin(self, ks: np.ndarray, actions: np.ndarray, blocks: tuple, torque: np.ndarray, cmd: np.ndarray,
              residual: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:func:`begin_batch` for the copies ``ks`` (``actions`` checked and clipped, (N, A)
        float32; ``blocks`` their present contexts); fills ``torque``, ``cmd``, ``residual`` at
        ``ks`` and returns (reachable, pattern index, safety layer acted), each (N,)."""
        n = self.n
        reachable, pattern = np.ones(n, np.bool_), np.full(n, -1, np.int64)
        acted, error = np.zeros(n, np.bool_), np.zeros(n, np.int64)
        scalars, rows, b_d, _ = blocks
        counterfactual, signal = self.counterfactual_w, self.signal_w
        args = (ks, actions, self.consts, scalars, rows, b_d, *self._lists, torque, cmd, residual, reachable,
                pattern, acted, counterfactual, signal, error)
        if self._entry is None:
            self._entry = native_entry(begin_batch, *args)
        self._entry(*args)
        if error.any():
            bad = np.flatnonzero(error)
            if (error[bad] == 1).any():
                raise ValueError(f"torque command must be finite: copies {bad.tolist()} mapped their actions "
                                 "to non-finite torques")
            raise ValueError(f"anti-slip: non-finite input in copies {bad.tolist()}")
        return reachable, pattern, acted
