"""LoopBatch: the second half of a control step (:meth:`ClosedLoop.finish_step
<hubev_gym.simulation.ClosedLoop.finish_step>`) for N closed loops in two compiled calls.

Per loop, after its plant advanced, :meth:`ClosedLoop.finish_step` runs the road μ, the friction
estimate, the driver, the 2-DOF reference (Eq. 4-6), the MPC (Eq. 11-34), the sensing of the next
context, the metrics and the termination check, each a compiled kernel called from Python. A
:class:`LoopBatch` runs the same kernels for every loop of a batch inside one compiled loop
(:func:`upper_layer_batch`), each loop on its own arrays (typed lists, as
:class:`~hubev_gym.plant.vehicle.PlantBatch`); only the MPC samples whose unconstrained optimum
violates Eq. 30-31 leave it, for the same piqp solve as a single loop
(:meth:`YawMomentMPC.solve_constrained <hubev_gym.control.mpc.YawMomentMPC.solve_constrained>`),
then :func:`outcome_batch` applies their increments and updates metrics and termination. The next
contexts are rows of batch blocks (:meth:`ClosedLoop.set_batch_context
<hubev_gym.simulation.ClosedLoop.set_batch_context>`), so every loop reads as if it had stepped
alone: bit for bit the same state (tests/test_vector_env.py).

A loop is *batchable* (:func:`batchable`) without an open-loop handwheel program or a recorded
history (Python at every step); the caller steps the others with :meth:`ClosedLoop.finish_step`.
A family's criteria (:mod:`hubev_gym.criteria`) are updated after the batch, per loop, in Python.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import numba
import numpy as np

from hubev_gym import detmath
from hubev_gym._numba import native_entry
from hubev_gym.control.mpc import (
    HELD_NON_FINITE,
    U_BATCH_SHORTCUT,
    U_MZ,
    _build,
    _unconstrained_optimum,
    apply_increment,
)
from hubev_gym.control.reference_model import desired_yaw_rate
from hubev_gym.maneuvers.driver import O_HEADING, O_LATERAL, O_STATION, driver_step
from hubev_gym.maneuvers.path import corridor_excess
from hubev_gym.metrics import _update as metrics_update
from hubev_gym.plant.road import _KINDS, _mu_at_wheels, estimator_step
from hubev_gym.plant.vehicle import (
    B_BETA_DOT,
    E_IDLE,
    E_LOSS,
    F_SUBSTEPS,
    F_TIME,
    FAULT_NONE,
    S_OMEGA,
    S_ON,
    S_PSI,
    S_R,
    S_TORQUE,
    S_VX,
    S_VY,
    S_X,
    S_Y,
    W_FZ,
    W_IDLE_LOSS,
    W_SLIP,
    W_TLIM,
)
from hubev_gym.simulation import N_CONTEXT_ROWS, ClosedLoop, _sense
from hubev_gym.status import TerminationReason

# columns of the context's scalar block (CONTEXT_SCALARS order)
(C_TIME, C_FX, C_MZ, C_DELTA, C_VX, C_VY, C_BETA, C_BETA_DOT, C_GAMMA, C_GAMMA_D, C_LAT,
 C_HEADING) = range(12)
# MPC sample outcome of upper_layer_batch
MPC_NONE, MPC_HELD, MPC_DONE, MPC_SOLVE_BOX, MPC_SOLVE_FULL = range(5)
TERMINATION_CODES = (TerminationReason.RUNNING, TerminationReason.SPIN_OUT, TerminationReason.OFF_ROAD,
                     TerminationReason.BOUNDARY, TerminationReason.COMPLETED,
                     TerminationReason.TIME_LIMIT)
"""The termination reasons by the code :func:`outcome_batch` writes."""
_RUNNING, _SPIN_OUT, _OFF_ROAD, _BOUNDARY, _COMPLETED, _TIME_LIMIT = range(6)
FAILED = np.array([r.failed for r in TERMINATION_CODES])
"""By termination code: a failure (the env's ``terminated``)."""
TRUNCATED = np.array([r.truncated for r in TERMINATION_CODES])
"""By termination code: ended without failing (the env's ``truncated``)."""
_NOT_FINITE = 1  # upper_layer_batch's error code: the reference or the MPC got a non-finite input

# float columns of LoopBatch.consts
(K_DT, K_ROAD_KIND, K_MU, K_MU_LEFT, K_MU_RIGHT, K_SPLIT_Y, K_EST_SCALE, K_EST_TAU, K_MPC_ON,
 K_MPC_EVERY, K_U_FREE, K_DU_MAX, K_U_MAX, K_SHORTCUT, K_ANNOUNCE_AT, K_FAULT_MODE, K_FAULT_WHEEL,
 K_DERATE, K_BETA_MAX, K_HEADING_MAX, K_ROAD_HALF_WIDTH, K_END_STATION, K_END_TIME, K_END_ON_BOUNDARY,
 K_MAX_STEPS, K_CORRIDOR_KIND, K_EDGE_HALF_WIDTH, K_BODY_HALF_WIDTH, K_S0, K_DS) = range(30)
N_CONSTS = 30


def batchable(loop: ClosedLoop) -> bool:
    """Whether :class:`LoopBatch` can step ``loop``: no handwheel program, no recorded history
    (each of those is Python at every step)."""
    return loop.steering is None and loop._hist is None


@numba.njit(cache=True)
def _upper_layer_one(k, cmd, consts, states, bodies, faults, wheels, energies, mus, road_starts,
                     road_mu_seg, wheel_xs, wheel_ys, est_lags, mu_hats, samples, drv_prm, drv_state,
                     drv_out, ref_cst, counts, mpc_cst, mpc_ws, mpc_state, mpc_ps, mpc_cs, mpc_hl,
                     mpc_hu, mpc_x, mpc_chol, mpc_du, sense_k, prev_cmds, loss_starts,
                     scalars, rows, b_d, step_rows, mpc_code, error):
    """:func:`upper_layer_batch` for loop ``k``."""
    c = consts[k]
    dt = c[K_DT]
    counts[k] += 1
    prev = prev_cmds[k]
    for i in range(4):
        prev[i] = cmd[k, i]
    x = states[k]
    vx, vy, gamma = x[S_VX], x[S_VY], x[S_R]
    px, py, psi = x[S_X], x[S_Y], x[S_PSI]
    beta = detmath.atan2(vy, max(abs(vx), 1e-3))
    t = faults[k][F_TIME]
    _mu_at_wheels(int(c[K_ROAD_KIND]), c[K_MU], c[K_MU_LEFT], c[K_MU_RIGHT], c[K_SPLIT_Y], road_starts[k],
                  road_mu_seg[k], px, py, psi, wheel_xs[k], wheel_ys[k], mus[k])
    mu_hat = mu_hats[k]
    estimator_step(mus[k], c[K_EST_SCALE], c[K_EST_TAU], dt, est_lags[k], mu_hat)
    delta, fx = driver_step(samples[k], c[K_S0], c[K_DS], drv_prm[k], drv_state[k], drv_out[k], t, px, py,
                            psi, vx, vy, dt)
    mu_mean = 0.25 * (mu_hat[0] + mu_hat[1] + mu_hat[2] + mu_hat[3])
    s = vx + delta + mu_mean
    if s - s != 0.0 or not mu_mean > 0.0:
        error[k] = _NOT_FINITE
        return
    gamma_d = desired_yaw_rate(vx, delta, mu_mean, ref_cst[k])
    mz = 0.0
    if c[K_MPC_ON] == 0.0:
        mpc_code[k] = MPC_NONE
    elif counts[k] % int(c[K_MPC_EVERY]) != 0:
        mpc_code[k] = MPC_HELD
        mz = mpc_state[k][U_MZ]
    else:
        s = beta + gamma + vx + delta + gamma_d
        if s - s != 0.0:
            error[k] = _NOT_FINITE
            return
        u_prev = mpc_state[k][U_MZ]
        _build(vx, delta, beta, gamma, u_prev, 0.0, gamma_d, mpc_cst[k], mpc_ws[k], False)
        free = abs(u_prev) <= c[K_U_FREE]
        if c[K_SHORTCUT] != 0.0 and _unconstrained_optimum(mpc_ps[k], mpc_cs[k], mpc_hl[k], mpc_hu[k],
                                                           not free, mpc_x[k], mpc_chol[k]):
            apply_increment(mpc_state[k], mpc_x[k], True, c[K_DU_MAX], c[K_U_MAX], mpc_du[k])
            mpc_state[k][U_BATCH_SHORTCUT] = 1.0  # the MPC's last_status: "solved (unconstrained)"
            mpc_code[k] = MPC_DONE
            mz = mpc_state[k][U_MZ]
        else:
            mpc_state[k][U_BATCH_SHORTCUT] = 0.0
            mpc_code[k] = MPC_SOLVE_BOX if free else MPC_SOLVE_FULL
    mode = int(c[K_FAULT_MODE])
    if faults[k][F_SUBSTEPS] < c[K_ANNOUNCE_AT]:
        mode = FAULT_NONE
    w, e = wheels[k], energies[k]
    _sense(x[S_OMEGA:S_OMEGA + 4], x[S_TORQUE:S_TORQUE + 4], x[S_ON:S_ON + 4], w[W_FZ], w[W_TLIM],
           w[W_IDLE_LOSS], e[E_LOSS:E_LOSS + 4], e[E_IDLE:E_IDLE + 4], w[W_SLIP], vx, gamma, delta, mu_hat,
           prev, loss_starts[k], sense_k[k], mode, int(c[K_FAULT_WHEEL]), c[K_DERATE], rows[k], b_d[k],
           step_rows[k])
    out = drv_out[k]
    sc = scalars[k]
    sc[C_TIME] = t
    sc[C_FX] = fx
    sc[C_MZ] = mz
    sc[C_DELTA] = delta
    sc[C_VX] = vx
    sc[C_VY] = vy
    sc[C_BETA] = beta
    sc[C_BETA_DOT] = bodies[k][B_BETA_DOT]
    sc[C_GAMMA] = gamma
    sc[C_GAMMA_D] = gamma_d
    sc[C_LAT] = out[O_LATERAL]
    sc[C_HEADING] = out[O_HEADING]


@numba.njit(cache=True)
def upper_layer_batch(ks, cmd, consts, states, bodies, faults, wheels, energies, mus, road_starts,
                      road_mu_seg, wheel_xs, wheel_ys, est_lags, mu_hats, samples, drv_prm, drv_state,
                      drv_out, ref_cst, counts, mpc_cst, mpc_ws, mpc_state, mpc_ps, mpc_cs, mpc_hl,
                      mpc_hu, mpc_x, mpc_chol, mpc_du, sense_k, prev_cmds, loss_starts,
                      scalars, rows, b_d, step_rows, mpc_code, error):
    """The start of :meth:`ClosedLoop.finish_step` for the loops ``ks`` (their indices), whose
    plants have advanced with commands ``cmd`` (N, 4): step count, previous command, road μ,
    μ̂, driver, γ_d, MPC sample (built, and solved where its unconstrained optimum is feasible:
    ``mpc_code`` ``MPC_DONE``; ``MPC_SOLVE_BOX`` / ``MPC_SOLVE_FULL``: the solver must solve the
    box-only / full QP left in the workspace; ``MPC_HELD``: not a sample step, ΔM_z held;
    ``MPC_NONE``: no MPC), sensing. Writes row k of the context blocks (``scalars`` without ΔM_z
    where a solve is pending), B_d, the outcome's rows; ``error[k]`` = 1 where the reference or
    the MPC got a non-finite input (the loop's state is then undefined: the caller raises)."""
    for j in range(ks.shape[0]):
        _upper_layer_one(ks[j], cmd, consts, states, bodies, faults, wheels, energies, mus, road_starts,
                         road_mu_seg, wheel_xs, wheel_ys, est_lags, mu_hats, samples, drv_prm, drv_state,
                         drv_out, ref_cst, counts, mpc_cst, mpc_ws, mpc_state, mpc_ps, mpc_cs, mpc_hl, mpc_hu,
                         mpc_x, mpc_chol, mpc_du, sense_k, prev_cmds, loss_starts, scalars, rows, b_d,
                         step_rows, mpc_code, error)


@numba.njit(cache=True, parallel=True)
def upper_layer_batch_threaded(ks, cmd, consts, states, bodies, faults, wheels, energies, mus, road_starts,
                               road_mu_seg, wheel_xs, wheel_ys, est_lags, mu_hats, samples, drv_prm,
                               drv_state, drv_out, ref_cst, counts, mpc_cst, mpc_ws, mpc_state, mpc_ps,
                               mpc_cs, mpc_hl, mpc_hu, mpc_x, mpc_chol, mpc_du, sense_k, prev_cmds,
                               loss_starts, scalars, rows, b_d, step_rows, mpc_code, error):
    """:func:`upper_layer_batch` with the loops shared out over numba's threads (each loop on its
    own arrays: the same result bit for bit)."""
    for j in numba.prange(ks.shape[0]):
        _upper_layer_one(ks[j], cmd, consts, states, bodies, faults, wheels, energies, mus, road_starts,
                         road_mu_seg, wheel_xs, wheel_ys, est_lags, mu_hats, samples, drv_prm, drv_state,
                         drv_out, ref_cst, counts, mpc_cst, mpc_ws, mpc_state, mpc_ps, mpc_cs, mpc_hl, mpc_hu,
                         mpc_x, mpc_chol, mpc_du, sense_k, prev_cmds, loss_starts, scalars, rows, b_d,
                         step_rows, mpc_code, error)


@numba.njit(cache=True)
def outcome_batch(ks, cmd, residual, consts, mpc_code, mpc_state, mpc_x, mpc_du, solved, counts, accs,
                  samples, gates, drv_out, faults, controller_s, scalars, step_rows, termination, applied):
    """The end of :meth:`ClosedLoop.finish_step` for the loops ``ks``: ΔM_z of the samples the
    solver solved (``solved[k]``: it returned ``mpc_x[k]``; else ΔM_z is held, a failure;
    ``applied[k]``: :func:`~hubev_gym.control.mpc.apply_increment`'s code), the episode metrics
    (commands ``cmd``, allocation residual ``residual`` (N, 2), controller time ``controller_s``)
    and the termination check (``termination[k]``: a code of :data:`TERMINATION_CODES`)."""
    for j in range(ks.shape[0]):
        k = ks[j]
        c = consts[k]
        sc = scalars[k]
        if mpc_code[k] == MPC_SOLVE_BOX or mpc_code[k] == MPC_SOLVE_FULL:
            applied[k] = apply_increment(mpc_state[k], mpc_x[k], solved[k], c[K_DU_MAX], c[K_U_MAX],
                                         mpc_du[k])
            sc[C_MZ] = mpc_state[k][U_MZ]
        out = drv_out[k]
        station, lat = out[O_STATION], out[O_LATERAL]
        outside = corridor_excess(int(c[K_CORRIDOR_KIND]), gates[k], c[K_EDGE_HALF_WIDTH],
                                  c[K_BODY_HALF_WIDTH], samples[k], c[K_S0], c[K_DS], station, lat) > 0.0
        beta = sc[C_BETA]
        metrics_update(accs[k], sc[C_GAMMA] - sc[C_GAMMA_D], beta, step_rows[k][1], lat, outside,
                       residual[k, 0], residual[k, 1], cmd[k], c[K_DT], controller_s[k])
        steps = counts[k]
        if abs(beta) > c[K_BETA_MAX] or abs(out[O_HEADING]) > c[K_HEADING_MAX]:
            termination[k] = _SPIN_OUT
        elif abs(lat) > c[K_ROAD_HALF_WIDTH]:
            termination[k] = _OFF_ROAD
        elif outside and c[K_END_ON_BOUNDARY] != 0.0:
            termination[k] = _BOUNDARY
        elif station >= c[K_END_STATION] or faults[k][F_TIME] >= c[K_END_TIME]:
            termination[k] = _COMPLETED
        elif steps >= c[K_MAX_STEPS]:
            termination[k] = _TIME_LIMIT
        else:
            termination[k] = _RUNNING


def _typed(items: Sequence) -> numba.typed.List:
    return numba.typed.List(items)


class LoopBatch:
    """N :class:`~hubev_gym.simulation.ClosedLoop` s whose :meth:`finish_step` runs as one
    batch (module docstring). Slot ``k`` holds a loop (:meth:`set`, again whenever the slot's
    loop is replaced); :meth:`finish` steps the batchable ones of a mask."""

    _LISTS = ("states", "bodies", "faults", "wheels", "energies", "mus", "road_starts", "road_mu_seg",
              "wheel_xs", "wheel_ys", "est_lags", "mu_hats", "samples", "drv_prm", "drv_state", "drv_out",
              "ref_cst", "mpc_cst", "mpc_ws", "mpc_state", "mpc_ps", "mpc_cs", "mpc_hl", "mpc_hu",
              "mpc_x", "mpc_chol", "mpc_du", "sense_k", "prev_cmds", "loss_starts", "accs", "gates",
              "mpc_xsol")

    def __init__(self, n: int, threaded: bool = False):
        if not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"LoopBatch size must be an integer >= 1, got {n!r}")
        self.n = int(n)
        self.threaded = bool(threaded)
        """Run the loops' upper layers on numba's threads (:func:`upper_layer_batch_threaded`)."""
        self.loops: list[ClosedLoop | None] = [None] * self.n
        self.consts = np.zeros((self.n, N_CONSTS))
        self.steps = np.zeros(self.n, np.int64)
        """Each loop's step count (the kernels count; the loops get it after each batch)."""
        self._lists: dict[str, numba.typed.List] | None = None
        self._spare_mpc = None  # a stand-in MPC's arrays for the slots of loops without one
        self._upper = self._outcome = None  # the kernels' native entry points (typed on first use)

    def _items(self, loop: ClosedLoop) -> tuple[dict, np.ndarray]:
        plant, road, drv, path = loop.plant, loop.road, loop.driver, loop.path
        mpc = loop.mpc
        if mpc is None:  # a stand-in's arrays fill the slot (never read: the slot's MPC flag is off)
            if self._spare_mpc is None:
                from hubev_gym.control.mpc import YawMomentMPC

                self._spare_mpc = YawMomentMPC(loop.setup.controller, loop.setup.vehicle.chassis)
            mpc = self._spare_mpc
        c = np.zeros(N_CONSTS)
        p = road.params
        mode, wheel, derate = loop._fault_kernel_args
        beta_max, heading_max, road_half_width, end_station, end_time = loop._limits
        kind, gates, edge_hw = path.corridor_args
        c[:] = (loop.dt, _KINDS[p.kind], p.mu, p.mu_left, p.mu_right, p.split_line_y_m,
                loop.estimator.scale, loop.estimator.tau, 0.0 if loop.mpc is None else 1.0, loop._mpc_every,
                mpc._u_free, mpc.yaw_moment_increment_max_nm, mpc.yaw_moment_max_nm,
                1.0 if mpc.unconstrained_shortcut else 0.0, loop._announce_at, mode, wheel, derate,
                beta_max, heading_max, road_half_width, end_station, end_time,
                1.0 if loop.end_on_boundary else 0.0, loop.max_steps, kind, edge_hw, path.body_half_width_m,
                path.s_start_m, path.ds_m)
        items = dict(
            states=plant.state, bodies=plant.body, faults=plant.fault_state, wheels=plant.wheel,
            energies=plant.energy, mus=loop.plant_mu, road_starts=road._starts, road_mu_seg=road._mu_seg,
            wheel_xs=loop.wheel_x, wheel_ys=loop.wheel_y, est_lags=loop.estimator.lag,
            mu_hats=loop.estimator.mu_hat, samples=path.samples, drv_prm=drv._prm, drv_state=drv._state,
            drv_out=drv._out, ref_cst=loop.reference.constants, mpc_cst=mpc._cst,
            mpc_ws=mpc._ws, mpc_state=mpc.state, mpc_ps=mpc._Ps, mpc_cs=mpc._cs, mpc_hl=mpc._hl,
            mpc_hu=mpc._hu, mpc_x=mpc._x_free, mpc_chol=mpc._chol, mpc_du=mpc._dU,
            sense_k=loop._sense_constants, prev_cmds=loop._prev_cmd, loss_starts=loop._motor_loss_j,
            accs=loop.metrics.acc, gates=np.ascontiguousarray(gates, dtype=float), mpc_xsol=mpc._x_solver)
        return items, c

    def set(self, k: int, loop: ClosedLoop) -> None:
        """Slot ``k`` holds ``loop`` (its arrays from now on: call again after replacing the
        loop, or the driver's path or the loop's plant)."""
        self.loops[k] = loop
        items, self.consts[k] = self._items(loop)
        self.steps[k] = loop.steps
        if self._lists is None:  # typed by the first loop (every loop has the same types)
            self._lists = {name: _typed([items[name]] * self.n) for name in self._LISTS}
        for name in self._LISTS:
            self._lists[name][k] = items[name]

    def finish(self, ks: np.ndarray, cmd: np.ndarray, residual: np.ndarray,
               allocation_time_s: np.ndarray) -> tuple[tuple[np.ndarray, ...], np.ndarray]:
        """:meth:`ClosedLoop.finish_step` for the loops ``ks`` (int64 indices of batchable slots,
        plants advanced) with commands ``cmd`` (N, 4), residuals ``residual`` (N, 2) [N, N·m] and
        allocation times (N,) [s]. Returns the blocks of the next contexts — scalars (N, 12),
        wheel rows (N, N_CONTEXT_ROWS, 4), B_d (N, 2, 4), outcome rows (N, 2, 4) (loss power [W],
        true slip), read-only, rows outside ``ks`` undefined — and the termination codes (N,)
        (:data:`TERMINATION_CODES`; each loop's :attr:`ClosedLoop.termination_reason` is set too)."""
        L, n = self._lists, self.n
        scalars, rows = np.empty((n, 12)), np.empty((n, N_CONTEXT_ROWS, 4))
        b_d, step_rows = np.empty((n, 2, 4)), np.empty((n, 2, 4))
        mpc_code = np.zeros(n, np.int64)
        error = np.zeros(n, np.int64)
        t0 = time.perf_counter()
        lists = [L[name] for name in self._LISTS[:30]]
        lists.insert(17, self.steps)
        args = (ks, cmd, self.consts, *lists, scalars, rows, b_d, step_rows, mpc_code, error)
        if self._upper is None:
            kernel = upper_layer_batch_threaded if self.threaded else upper_layer_batch
            self._upper = native_entry(kernel, *args)
        self._upper(*args)
        upper_s = (time.perf_counter() - t0) / max(len(ks), 1)
        if error.any():
            bad = np.flatnonzero(error).tolist()
            raise ValueError(f"LoopBatch: non-finite input to the reference model or the MPC in loops {bad} "
                             "(the plant's state is not finite)")
        controller_s = np.full(n, upper_s) + allocation_time_s
        solved = np.zeros(n, np.bool_)
        pending = np.flatnonzero(mpc_code >= MPC_SOLVE_BOX)
        loops = self.loops
        x_list = L["mpc_xsol"]
        if pending.size:
            for k in pending.tolist():
                t1 = time.perf_counter()
                mpc = loops[k].mpc
                x = mpc.solve_constrained(bool(mpc_code[k] == MPC_SOLVE_BOX))
                if x is not None:
                    mpc._x_solver[:] = x  # the array of x_list[k] (no typed-list access from Python)
                    solved[k] = True
                controller_s[k] += time.perf_counter() - t1
        termination = np.zeros(n, np.int64)
        applied = np.zeros(n, np.int64)
        args = (ks, cmd, residual, self.consts, mpc_code, L["mpc_state"], x_list, L["mpc_du"], solved,
                self.steps, L["accs"], L["samples"], L["gates"], L["drv_out"], L["faults"], controller_s,
                scalars, step_rows, termination, applied)
        if self._outcome is None:
            self._outcome = native_entry(outcome_batch, *args)
        self._outcome(*args)
        for k in pending.tolist():  # a solver's non-finite result is an error, as in a single loop
            if solved[k] and applied[k] == HELD_NON_FINITE:
                loops[k].mpc._status = "error: non-finite solution"
        for block in (scalars, rows, b_d, step_rows):
            block.setflags(write=False)
        ended = ks[termination[ks] != _RUNNING].tolist()
        for k in ended:
            loops[k].termination_reason = TERMINATION_CODES[termination[k]]
        for k, steps in zip(ks.tolist(), self.steps[ks].tolist(), strict=True):
            loop = loops[k]
            loop.set_batch_context(scalars, rows, b_d, step_rows, k, steps)
            for c in loop.criteria:
                c.update(loop)
        return (scalars, rows, b_d, step_rows), termination
