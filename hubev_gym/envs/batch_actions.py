"""The env's first half step after the action mapping, written once for one vehicle and for N:
the safety layer (:func:`~hubev_gym.control.anti_slip.anti_slip_step`) and the counterfactual
energy signal (the even split's loss and the torques' loss relative to it, :mod:`~hubev_gym.envs.reward`),
:func:`safety_and_signal` per vehicle; :func:`begin_batch` runs it over N copies with the command
check and the allocation residual B_d u − v_d, and :class:`BatchedActions` maps the actions of a
batch first (each mode's batched row kernel, :class:`~hubev_gym.actions.registry.ActionMode`),
reading the context blocks the copies' last batched step left (:class:`~hubev_gym.loop_batch.LoopBatch`).

A copy is mapped per copy, through its own :meth:`HubEVEnv.begin_step
<hubev_gym.envs.hubev_env.HubEVEnv.begin_step>`, where its mode has no row kernel (``residual``:
a stateful base policy; ``nullspace``) or its motor's loss map differs from the batch's (every
copy of one vector env has the same motor; the batch keeps one map).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from hubev_gym._numba import compiled_entry, native_entry
from hubev_gym.actions import ActionMode, clip_to
from hubev_gym.context import C_FX, C_MZ, N_CONTEXT_ROWS, R_OMEGA, R_SLIP, R_TORQUE_MAX, R_TORQUE_MIN
from hubev_gym.control.anti_slip import AntiSlipConstants, anti_slip_step, stacked_state
from hubev_gym.control.effectiveness import least_norm_torques
from hubev_gym.loop_stages import allocation_residual
from hubev_gym.plant.motor import IdleModel, MotorGrid, MotorModel, command_loss_sum_w

SAFETY_FAULT, COMMAND_FAULT = 2, 1  # error codes: the safety layer / the command got a non-finite input
_GAINS = np.dtype([(f, float) for f in AntiSlipConstants._fields])


@numba.njit(cache=True)
def safety_and_signal(u: np.ndarray, w: np.ndarray, b_d: np.ndarray, fx: float, mz: float, asr_on: bool,
                      active: np.ndarray, prev_slip: np.ndarray, correction: np.ndarray, first: np.ndarray,
                      s_target: float, s_on: float, s_off: float, kp: float, kd: float, dt: float,
                      counterfactual: bool, off_threshold: float, idle: IdleModel,
                      grid: MotorGrid) -> tuple[np.ndarray, bool, float, float, int]:
    """One vehicle's torques ``u`` (4,) [N·m] after the safety layer (where ``asr_on``: its state
    ``active``, ``prev_slip``, ``correction``, ``first`` (1,) updated in place, gains Eq. 57-58),
    and the counterfactual energy signal (where ``counterfactual``: the even split of [F_x, ΔM_z]
    within the announced bounds, its loss at the step's start ω [W], the torques' loss less it),
    in the context of wheel block ``w`` (N_CONTEXT_ROWS, 4), B_d and demand [F_x, ΔM_z].
    Returns (torques, the layer reduced a torque, P_loss(T_even), signal, error: 0, or
    :data:`SAFETY_FAULT` / :data:`COMMAND_FAULT` for a non-finite input / command)."""
    acted = False
    if asr_on:
        out, fine = anti_slip_step(u, w[R_SLIP], active, prev_slip, correction, first[0], s_target, s_on,
                                   s_off, kp, kd, dt)
        if not fine:
            return u, False, 0.0, 0.0, SAFETY_FAULT
        first[0] = False
        for i in range(4):
            if out[i] < u[i]:
                acted = True
        u = out
    for i in range(4):
        if not math.isfinite(u[i]):
            return u, acted, 0.0, 0.0, COMMAND_FAULT
    base = signal = 0.0
    if counterfactual:  # reward.py: the loss relative to the even split's
        v = np.empty(2)
        v[0], v[1] = fx, mz
        even = least_norm_torques(b_d, v)
        clip_to(even, w[R_TORQUE_MIN], w[R_TORQUE_MAX])
        base = command_loss_sum_w(even, w[R_OMEGA], off_threshold, idle, grid)
        signal = command_loss_sum_w(u, w[R_OMEGA], off_threshold, idle, grid) - base
    return u, acted, base, signal, 0


@numba.njit(cache=True)
def begin_batch(ks, torque, scalars, rows, b_d, asr_on, asr_active, asr_prev, asr_corr, asr_first, gains,
                counterfactual, off_threshold, idle, grid, cmd, residual, acted, counterfactual_w, signal,
                error):
    """:func:`safety_and_signal` of the copies ``ks`` on their mapped ``torque`` (N, 4) (updated:
    what the env's info reports) in the context of row k of the blocks, each copy's flags, ASR
    state rows and ``gains`` record; then the checked commands ``cmd`` (N, 4) and the residual
    B_d u − v_d (N, 2). ``error[k]``: the code of a non-finite input (nothing of that copy moved
    on; the caller raises)."""
    for j in range(ks.shape[0]):
        k = ks[j]
        sc, w, bd, g = scalars[k], rows[k], b_d[k], gains[k]
        fx, mz = sc[C_FX], sc[C_MZ]
        u, a, base, s, e = safety_and_signal(
            torque[k], w, bd, fx, mz, asr_on[k],
            asr_active[k], asr_prev[k], asr_corr[k], asr_first[k:k + 1], g.slip_target, g.slip_on, g.slip_off,
            g.kp_nm, g.kd_nms, g.dt_s, counterfactual[k], off_threshold, idle, grid)
        error[k] = e
        if e != 0:
            continue
        acted[k] = a
        counterfactual_w[k] = base
        signal[k] = s
        for i in range(4):
            torque[k, i] = u[i]
            cmd[k, i] = u[i]
        residual[k, 0], residual[k, 1] = allocation_residual(bd, cmd[k], fx, mz)


def stage_entry(motor: MotorModel):
    """The native entry of :func:`safety_and_signal` for one vehicle's context (read-only arrays;
    a writable one passes too) and ``motor``'s idle model and loss map."""
    w, b_ro = np.zeros((N_CONTEXT_ROWS, 4)), np.zeros((2, 4))
    w.flags.writeable = b_ro.flags.writeable = False
    z = np.zeros(4)
    idle, grid = motor.idle_model, motor.grid
    return compiled_entry(safety_and_signal, z, w, b_ro, 0.0, 0.0, False, np.zeros(4, np.bool_),
                          z.copy(), z.copy(), np.ones(1, np.bool_), 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, False, 0.0,
                          idle, grid)


class BatchedActions:
    """Each copy's action mode, geometry, safety-layer state and energy-signal flag (:meth:`set`
    after every reset) for the batched first half step (:meth:`begin`). The copies' ASR stages
    continue on this object's stacked state rows (:meth:`AntiSlip.share_state
    <hubev_gym.control.anti_slip.AntiSlip.share_state>`)."""

    def __init__(self, n: int):
        self.n = int(n)
        self.usable = np.zeros(self.n, np.bool_)
        """The copies whose first half step runs here (else per copy, module docstring)."""
        self.asr_state = stacked_state(self.n)
        self.gains = np.zeros(self.n, _GAINS)
        self.asr_on = np.zeros(self.n, np.bool_)
        self.counterfactual = np.zeros(self.n, np.bool_)
        self.a_m, self.half_track = np.zeros(self.n), np.zeros(self.n)
        self.counterfactual_w = np.zeros(self.n)
        """The last begin's even-split loss per copy [W] (where the counterfactual signal is on)."""
        self.signal_w = np.zeros(self.n)
        """The last begin's loss of the torques less the even split's [W] (the energy signal)."""
        self.motor: MotorModel | None = None  # the batch's loss map (the first copy's motor)
        self._mode = np.full(self.n, -1, np.int64)  # index into _modes
        self._modes: list[ActionMode] = []
        self._entries: dict[str, object] = {}  # native entry points (typed on first use)

    def set(self, k: int, env) -> None:
        """Slot ``k`` takes copy ``env``'s action mapping, safety layer and energy signal (or
        marks it per copy)."""
        mode, motor = env.action_mode, env.motor_model()
        if self.motor is None:
            self.motor = motor
        self.usable[k] = mode.rows is not None and motor.params == self.motor.params
        if not self.usable[k]:
            return
        if mode not in self._modes:
            self._modes.append(mode)
        self._mode[k] = self._modes.index(mode)
        at = env.action_type
        self.a_m[k], self.half_track[k] = at.a_m, at.half_track_m
        safety = env.safety
        self.asr_on[k] = safety is not None
        if safety is not None:
            safety.asr.share_state(self.asr_state, k)
            self.gains[k] = tuple(safety.asr.kernel_constants())
        self.counterfactual[k] = env.reward_fn.counterfactual

    def _entry(self, name: str, kernel, args: tuple):
        entry = self._entries.get(name)
        if entry is None:
            entry = self._entries[name] = native_entry(kernel, *args)
        return entry

    def begin(self, ks: np.ndarray, actions: np.ndarray, blocks: tuple, torque: np.ndarray, cmd: np.ndarray,
              residual: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The first half step of the copies ``ks`` (``actions`` checked and clipped, (N, A)
        float64; ``blocks`` their present contexts); fills ``torque``, ``cmd``, ``residual`` at
        ``ks`` and returns (reachable, the mode's aux code, safety layer acted), each (N,)."""
        n = self.n
        reachable, aux = np.ones(n, np.bool_), np.full(n, -1, np.int64)
        acted, error = np.zeros(n, np.bool_), np.zeros(n, np.int64)
        scalars, rows, b_d, _ = blocks
        for i, mode in enumerate(self._modes):
            group = ks if len(self._modes) == 1 else ks[self._mode[ks] == i]
            args = (group, actions, scalars, rows, b_d, self.a_m, self.half_track, torque, reachable, aux)
            self._entry(mode.name, mode.rows, args)(*args)
        m = self.motor
        args = (ks, torque, scalars, rows, b_d, self.asr_on, *self.asr_state, self.gains, self.counterfactual,
                m.params.off_torque_threshold_nm, m.idle_model, m.grid, cmd, residual, acted,
                self.counterfactual_w, self.signal_w, error)
        self._entry("", begin_batch, args)(*args)
        if error.any():
            bad = np.flatnonzero(error)
            if (error[bad] == COMMAND_FAULT).any():
                raise ValueError(f"torque command must be finite: copies {bad.tolist()} mapped their actions "
                                 "to non-finite torques")
            raise ValueError(f"anti-slip: non-finite input in copies {bad.tolist()}")
        return reachable, aux, acted
