"""The second half of a control step, written once for one closed loop and for N.

After a loop's plant advanced, :func:`upper_layer_batch` runs, per loop: the step count and the
previous command, the road μ under the wheels, the friction estimate μ̂, the driver (or a
handwheel program's δ passed in), the 2-DOF reference γ_d (Eq. 4-6), the MPC sample (Eq. 11-34:
built, and solved where its unconstrained optimum satisfies Eq. 30-31) and the sensing of the next
context. The MPC samples left for the solver are solved in Python (piqp,
:meth:`YawMomentMPC.solve_constrained <hubev_gym.control.mpc.YawMomentMPC.solve_constrained>`),
then :func:`outcome_batch` applies their increments, updates the episode metrics and checks
termination. :class:`LoopStages` arranges these calls for the loops of a mask;
:class:`~hubev_gym.simulation.ClosedLoop` is a :class:`LoopStages` of one over its own record,
:class:`~hubev_gym.loop_batch.LoopBatch` one of N, so both run the same compiled code.

Each loop is one :class:`LoopRecord`: the typed records its components expose
(``kernel_state()`` / ``kernel_constants()``), held by reference in a typed list of slots
(:mod:`hubev_gym.slots`). The next contexts are rows of :class:`ContextBlocks`.
"""

from __future__ import annotations

import time
from typing import NamedTuple

import numba
import numpy as np

from hubev_gym import detmath
from hubev_gym._numba import native_entry
from hubev_gym.context import (
    C_BETA,
    C_BETA_DOT,
    C_DELTA,
    C_FX,
    C_GAMMA,
    C_GAMMA_D,
    C_HEADING,
    C_LAT,
    C_MZ,
    C_TIME,
    C_VX,
    C_VY,
    O_LOSS_POWER,
    O_TRUE_SLIP,
    R_IDLE_LOSS,
    R_LIMIT,
    R_LOAD,
    R_LOSS_COEFFICIENT,
    R_MOTOR_ON,
    R_MU_HAT,
    R_OMEGA,
    R_PREV_CMD,
    R_SLIP,
    R_TORQUE,
    R_TORQUE_MAX,
    R_TORQUE_MIN,
    ContextBlocks,
    new_blocks,
)
from hubev_gym.control.effectiveness import effectiveness_matrix
from hubev_gym.control.mpc import (
    U_BATCH_SHORTCUT,
    U_MZ,
    MPCStageConstants,
    MPCState,
    apply_increment,
    build_qp,
    unconstrained_optimum,
)
from hubev_gym.control.reference_model import ReferenceConstants, desired_yaw_rate
from hubev_gym.maneuvers.driver import (
    O_DELTA,
    S_DELTA,
    DriverConstants,
    DriverState,
    driver_outputs,
    driver_step,
)
from hubev_gym.maneuvers.path import PathConstants, path_corridor_excess
from hubev_gym.metrics import update_accumulator
from hubev_gym.plant.motor import MotorGrid, loss_coefficient_w_per_nm
from hubev_gym.plant.road import (
    EstimatorConstants,
    EstimatorState,
    RoadConstants,
    estimator_step,
    mu_at_wheels,
)
from hubev_gym.plant.tire import slip_ratio
from hubev_gym.plant.vehicle import (
    FAULT_DERATED,
    FAULT_NONE,
    FAULT_OPEN,
    FAULT_REVERSED,
    WHEEL_SIDE,
    PlantReadout,
    PlantState,
    motor_loss_j,
    readout,
)
from hubev_gym.slots import new_slots, set_slot
from hubev_gym.status import (
    T_BOUNDARY,
    T_COMPLETED,
    T_OFF_ROAD,
    T_RUNNING,
    T_SPIN_OUT,
    T_TIME_LIMIT,
)

# MPC sample outcome of upper_layer_batch
MPC_NONE, MPC_HELD, MPC_DONE, MPC_SOLVE_BOX, MPC_SOLVE_FULL = range(5)
# LoopState.counters
STEPS, TERMINATION = 0, 1


class SenseConstants(NamedTuple):
    """What the sensing kernel reads besides the plant (SI)."""

    a_m: float                  # CG to front axle
    track_m: float
    radius_m: float
    eps_v_mps: float            # slip's low-speed regularisation (tire.low_speed_eps_mps)
    g_min_torque_nm: float      # g_i of Eq. 9 evaluated at |T| >= this
    g_max_w_per_nm: float       # |g_i| clamp
    control_dt_s: float
    grid: MotorGrid             # the motor's loss map


class LoopState(NamedTuple):
    """The closed loop's own state (:meth:`ClosedLoop.kernel_state
    <hubev_gym.simulation.ClosedLoop.kernel_state>`, updated in place by the stages)."""

    mu: np.ndarray            # (4,) true road μ under each wheel (the plant reads it)
    prev_cmd: np.ndarray      # (4,) the commands of the last step [N·m]
    loss_start_j: np.ndarray  # (4,) energised loss + idle drag at the step's start [J]
    counters: np.ndarray      # int64 (2,): steps since reset, termination code (status.TERMINATION_CODES)


class LoopConstants(NamedTuple):
    """The closed loop's constants (:meth:`ClosedLoop.kernel_constants
    <hubev_gym.simulation.ClosedLoop.kernel_constants>`, SI)."""

    dt: float                 # control step [s]
    mpc_on: bool              # the upper layer is the MPC (else ΔM_z = 0)
    mpc_every: int            # the MPC samples every k-th step, ΔM_z held between
    announce_at: float        # plant sub-step from which the fault is announced (inf: never)
    fault_mode: int           # FAULT_* of the scenario's motor fault
    fault_wheel: int
    derate: float
    hold_from: float          # plant sub-steps [hold_from, hold_until): the driver holds δ (a fault's
    hold_until: float         # reaction time, MotorFaultParams.driver_reaction_s; empty: never)
    beta_max_rad: float       # |β| beyond: spin out
    heading_max_rad: float    # |ψ − ψ_p| beyond: spin out
    road_half_width_m: float  # |e| beyond: off road
    end_station_m: float      # station at which the maneuver is completed
    end_time_s: float         # time at which it is completed (a handwheel program's end; else inf)
    end_on_boundary: bool     # leaving the corridor ends the episode
    max_steps: int
    wheel_x: np.ndarray       # (4,) contact positions in the body frame [m]
    wheel_y: np.ndarray
    sense: SenseConstants


class LoopRecord(NamedTuple):
    """One closed loop as the stages read it: its components' typed records."""

    loop: LoopState
    constants: LoopConstants
    plant: PlantState
    road: RoadConstants
    estimator: EstimatorState
    estimator_constants: EstimatorConstants
    driver: DriverState
    driver_constants: DriverConstants
    path: PathConstants
    reference: ReferenceConstants
    mpc: MPCState
    mpc_constants: MPCStageConstants
    metrics: np.ndarray       # the episode's accumulator (metrics.ACCUMULATOR, shape (1,))


# ------------------------------------------------------------------------------------ sensing
@numba.njit(cache=True)
def measured_slip_ratio(omega: np.ndarray, vx: float, yaw_rate: float, radius: float,
                        half_track: float, eps_v: float) -> np.ndarray:
    """Slip from wheel speeds and the Eq. 56 wheel-centre speeds v_w = v ∓ (c/2) γ (sideslip
    neglected), through the plant's slip definition: Eq. 55 when driving, SAE form when braking."""
    out = np.empty(4)
    for i in range(4):
        v_w = vx - WHEEL_SIDE[i] * yaw_rate * half_track
        out[i] = slip_ratio(radius * omega[i], v_w, eps_v)
    return out


@numba.njit(cache=True, inline="always")
def _announced_bounds(limit: float, torque: float, fault_mode: int, derate: float) -> tuple[float, float]:
    """The announced torque bounds of a motor [N·m] (``fault_mode``: its announced fault or
    ``FAULT_NONE``; AllocationContext)."""
    if fault_mode == FAULT_NONE:
        return -limit, limit
    if fault_mode == FAULT_OPEN or fault_mode == FAULT_REVERSED:  # reversed: 0 is what it does right
        return 0.0, 0.0
    if fault_mode == FAULT_DERATED:
        return derate * -limit, derate * limit
    return torque, torque  # stuck, short_circuit, generating, runaway, seized: not the command's


@numba.njit(cache=True)
def sense(p: PlantReadout, delta: float, mu_hat: np.ndarray, lp: LoopState, k: SenseConstants,
          fault_mode: int, fault_wheel: int, derate: float, out: np.ndarray, b_d: np.ndarray,
          step_out: np.ndarray) -> None:
    """From the plant after a step: the per-wheel context rows ``out`` (N_CONTEXT_ROWS, 4) (see
    :class:`~hubev_gym.context.AllocationContext`), B_d (Eq. 37) and ``step_out`` = [mean motor
    loss power over the step (W), true slip] per wheel; the loop's ``loss_start_j`` moves on to the
    step's end. ``fault_mode`` (``FAULT_*``; ``FAULT_NONE`` until announced) at wheel
    ``fault_wheel`` sets the rows of the announced torque bounds."""
    slip = measured_slip_ratio(p.omega_radps, p.vx_mps, p.yaw_rate_radps, k.radius_m, 0.5 * k.track_m,
                               k.eps_v_mps)
    for i in range(4):
        torque, limit = p.shaft_torque_nm[i], p.torque_limit_nm[i]
        out[R_OMEGA, i] = p.omega_radps[i]
        out[R_SLIP, i] = slip[i]
        out[R_LOAD, i] = p.fz_n[i]
        out[R_MU_HAT, i] = mu_hat[i]
        out[R_LIMIT, i] = limit
        out[R_TORQUE, i] = torque
        out[R_PREV_CMD, i] = lp.prev_cmd[i]
        out[R_LOSS_COEFFICIENT, i] = loss_coefficient_w_per_nm(torque, p.omega_radps[i], k.g_min_torque_nm,
                                                               k.g_max_w_per_nm, k.grid)
        out[R_IDLE_LOSS, i] = p.idle_loss_w[i]
        out[R_MOTOR_ON, i] = p.motor_on[i]
        lo, hi = _announced_bounds(limit, torque, fault_mode if i == fault_wheel else FAULT_NONE, derate)
        out[R_TORQUE_MIN, i] = lo
        out[R_TORQUE_MAX, i] = hi
        now = motor_loss_j(p.energised_loss_j[i], p.idle_drag_j[i])
        step_out[O_LOSS_POWER, i] = (now - lp.loss_start_j[i]) / k.control_dt_s
        lp.loss_start_j[i] = now
        step_out[O_TRUE_SLIP, i] = p.slip_ratio[i]
    effectiveness_matrix(delta, k.a_m, k.track_m, k.radius_m, b_d)


@numba.njit(cache=True)
def allocation_residual(b_d: np.ndarray, torque: np.ndarray, fx_n: float,
                        mz_nm: float) -> tuple[float, float]:
    """B_d u − v_d: (F_x residual [N], ΔM_z residual [N·m])."""
    r0 = -fx_n
    r1 = -mz_nm
    for j in range(4):
        r0 += b_d[0, j] * torque[j]
        r1 += b_d[1, j] * torque[j]
    return r0, r1


# -------------------------------------------------------------------------------- upper layer
@numba.njit(cache=True, inline="always")
def _mpc_sample(rec: LoopRecord, vx: float, delta: float, beta: float, gamma: float,
                gamma_d: float) -> int:
    """The MPC's part of a sample step: the QP built and, where its unconstrained optimum is
    feasible, applied (``MPC_DONE``); else ``MPC_SOLVE_BOX`` / ``MPC_SOLVE_FULL``: the solver
    must solve the box-only / full QP left in the workspace."""
    ms, mc = rec.mpc, rec.mpc_constants
    u_prev = ms.state[U_MZ]
    build_qp(vx, delta, beta, gamma, u_prev, 0.0, gamma_d, mc.model, ms.workspace, False)
    free = abs(u_prev) <= mc.u_free_nm
    if mc.shortcut and unconstrained_optimum(ms.ps, ms.cs, ms.hl, ms.hu, not free, ms.x_free, ms.chol):
        apply_increment(ms.state, ms.x_free, True, mc.model.increment_max_nm, mc.model.moment_max_nm,
                        ms.du_seq)
        ms.state[U_BATCH_SHORTCUT] = 1.0  # the MPC's last_status: "solved (unconstrained)"
        return MPC_DONE
    ms.state[U_BATCH_SHORTCUT] = 0.0
    return MPC_SOLVE_BOX if free else MPC_SOLVE_FULL


@numba.njit(cache=True, inline="always")
def _write_scalars(sc: np.ndarray, p: PlantReadout, fx: float, mz: float, delta: float, beta: float,
                   gamma_d: float, lat: float, heading: float) -> None:
    sc[C_TIME] = p.time_s
    sc[C_FX] = fx
    sc[C_MZ] = mz
    sc[C_DELTA] = delta
    sc[C_VX] = p.vx_mps
    sc[C_VY] = p.vy_mps
    sc[C_BETA] = beta
    sc[C_BETA_DOT] = p.sideslip_rate_radps
    sc[C_GAMMA] = p.yaw_rate_radps
    sc[C_GAMMA_D] = gamma_d
    sc[C_LAT] = lat
    sc[C_HEADING] = heading


@numba.njit(cache=True)
def _upper_layer_one(rec: LoopRecord, k: int, cmd: np.ndarray, delta_in: np.ndarray, stepped: bool,
                     out: ContextBlocks, mpc_code: np.ndarray) -> bool:
    """:func:`upper_layer_batch` for loop ``k`` (record ``rec``); False on a non-finite input to
    the reference or the MPC."""
    lp, c = rec.loop, rec.constants
    if stepped:
        lp.counters[STEPS] += 1
        for i in range(4):
            lp.prev_cmd[i] = cmd[k, i]
    p = readout(rec.plant)
    vx, gamma = p.vx_mps, p.yaw_rate_radps
    beta = detmath.atan2(p.vy_mps, max(abs(vx), 1e-3))
    mu_at_wheels(rec.road, p.x_m, p.y_m, p.psi_rad, c.wheel_x, c.wheel_y, lp.mu)
    est, ec = rec.estimator, rec.estimator_constants
    estimator_step(lp.mu, ec.scale, ec.tau_s, c.dt, est.lag, est.mu_hat)
    mu_hat = est.mu_hat
    pa = rec.path
    held = rec.driver.state[S_DELTA]
    delta, fx = driver_step(pa.samples, pa.s0_m, pa.ds_m, rec.driver_constants, rec.driver.state,
                            rec.driver.out, p.time_s, p.x_m, p.y_m, p.psi_rad, vx, p.vy_mps, c.dt)
    if c.hold_from <= p.substeps < c.hold_until:  # the driver's reaction time: the handwheel held
        delta = rec.driver.state[S_DELTA] = rec.driver.out[O_DELTA] = held
    if delta_in[k] == delta_in[k]:  # a handwheel program steers (NaN: the driver does)
        delta = delta_in[k]
    mu_mean = 0.25 * (mu_hat[0] + mu_hat[1] + mu_hat[2] + mu_hat[3])
    s = vx + delta + mu_mean
    if s - s != 0.0 or not mu_mean > 0.0:
        return False
    gamma_d = desired_yaw_rate(vx, delta, mu_mean, rec.reference)
    mz = 0.0
    if not c.mpc_on:
        mpc_code[k] = MPC_NONE
    elif lp.counters[STEPS] % c.mpc_every != 0:
        mpc_code[k] = MPC_HELD
        mz = rec.mpc.state[U_MZ]
    else:
        s = beta + gamma + vx + delta + gamma_d
        if s - s != 0.0:
            return False
        mpc_code[k] = _mpc_sample(rec, vx, delta, beta, gamma, gamma_d)
        mz = rec.mpc.state[U_MZ]  # pending a solve: overwritten by outcome_batch
    mode = c.fault_mode if p.substeps >= c.announce_at else FAULT_NONE
    sense(p, delta, mu_hat, lp, c.sense, mode, c.fault_wheel, c.derate, out.rows[k], out.b_d[k],
          out.step_rows[k])
    d = driver_outputs(rec.driver)
    _write_scalars(out.scalars[k], p, fx, mz, delta, beta, gamma_d, d.lateral_error_m, d.heading_error_rad)
    return True


@numba.njit(cache=True)
def upper_layer_batch(slots, ks: np.ndarray, cmd: np.ndarray, delta_in: np.ndarray, stepped: bool,
                      out: ContextBlocks, mpc_code: np.ndarray, error: np.ndarray) -> tuple[int, int]:
    """The start of a step's second half for the loops ``ks`` (indices into ``slots``, a typed
    list of :class:`LoopRecord`), whose plants have advanced with commands ``cmd`` (N, 4)
    (``stepped``; False at a reset: no step counted, no command). ``delta_in[k]`` is a handwheel
    program's δ [rad] (NaN: the driver's). Writes row k of ``out`` (``scalars`` without the ΔM_z of
    a pending solve), ``mpc_code[k]`` (``MPC_*``) and ``error[k]`` (1: a non-finite input to the
    reference or the MPC; the loop's state is then undefined). Returns (errors, pending solves)."""
    n_err = 0
    n_pending = 0
    for j in range(ks.shape[0]):
        k = ks[j]
        ok = _upper_layer_one(slots[k], k, cmd, delta_in, stepped, out, mpc_code)
        error[k] = 0 if ok else 1
        n_err += error[k]
        n_pending += 1 if ok and mpc_code[k] >= MPC_SOLVE_BOX else 0
    return n_err, n_pending


@numba.njit(cache=True, parallel=True)
def upper_layer_batch_threaded(slots, ks: np.ndarray, cmd: np.ndarray, delta_in: np.ndarray,
                               stepped: bool, out: ContextBlocks, mpc_code: np.ndarray,
                               error: np.ndarray) -> tuple[int, int]:
    """:func:`upper_layer_batch` with the loops shared out over numba's threads (each loop on its
    own arrays: the same result bit for bit)."""
    n_err = 0
    n_pending = 0
    for j in numba.prange(ks.shape[0]):
        k = ks[j]
        ok = _upper_layer_one(slots[k], k, cmd, delta_in, stepped, out, mpc_code)
        error[k] = 0 if ok else 1
        n_err += 0 if ok else 1
        n_pending += 1 if ok and mpc_code[k] >= MPC_SOLVE_BOX else 0
    return n_err, n_pending


# ------------------------------------------------------------------------------------ outcome
@numba.njit(cache=True, inline="always")
def _termination(rec: LoopRecord, beta: float, station: float, lat: float, heading: float,
                 outside: bool, time_s: float) -> int:
    """The termination code after a step (``status.TERMINATION_CODES``)."""
    c = rec.constants
    if abs(beta) > c.beta_max_rad or abs(heading) > c.heading_max_rad:
        return T_SPIN_OUT
    if abs(lat) > c.road_half_width_m:
        return T_OFF_ROAD
    if outside and c.end_on_boundary:
        return T_BOUNDARY
    if station >= c.end_station_m or time_s >= c.end_time_s:
        return T_COMPLETED
    if rec.loop.counters[STEPS] >= c.max_steps:
        return T_TIME_LIMIT
    return T_RUNNING


@numba.njit(cache=True)
def _outcome_one(rec: LoopRecord, k: int, cmd: np.ndarray, residual: np.ndarray, code: int, solved: bool,
                 controller_s: float, stepped: bool, out: ContextBlocks) -> int:
    """:func:`outcome_batch` for loop ``k``; returns :func:`apply_increment`'s code (-1: none)."""
    sc = out.scalars[k]
    applied = -1
    if code == MPC_SOLVE_BOX or code == MPC_SOLVE_FULL:
        ms, mc = rec.mpc, rec.mpc_constants
        applied = apply_increment(ms.state, ms.x_solver, solved, mc.model.increment_max_nm,
                                  mc.model.moment_max_nm, ms.du_seq)
        sc[C_MZ] = ms.state[U_MZ]
    if not stepped:
        return applied
    d = driver_outputs(rec.driver)
    lat = d.lateral_error_m
    outside = path_corridor_excess(rec.path, d.station_m, lat) > 0.0
    beta = sc[C_BETA]
    update_accumulator(rec.metrics, sc[C_GAMMA] - sc[C_GAMMA_D], beta, out.step_rows[k][O_TRUE_SLIP], lat,
                       outside, residual[k, 0], residual[k, 1], cmd[k], rec.constants.dt, controller_s)
    rec.loop.counters[TERMINATION] = _termination(rec, beta, d.station_m, lat, d.heading_error_rad, outside,
                                                  sc[C_TIME])
    return applied


@numba.njit(cache=True)
def outcome_batch(slots, ks: np.ndarray, cmd: np.ndarray, residual: np.ndarray, mpc_code: np.ndarray,
                  solved: np.ndarray, upper_s: float, solve_s: np.ndarray, allocation_s: np.ndarray,
                  stepped: bool, out: ContextBlocks, applied: np.ndarray, termination: np.ndarray) -> None:
    """The end of a step's second half for the loops ``ks``: ΔM_z of the samples the solver
    solved (``solved[k]``: it left its solution in the MPC's ``x_solver``; else ΔM_z is held, a
    failure; ``applied[k]``: :func:`~hubev_gym.control.mpc.apply_increment`'s code), and where
    ``stepped`` the episode metrics (commands ``cmd`` (N, 4), allocation residual ``residual`` (N, 2),
    controller time ``upper_s + solve_s[k] + allocation_s[k]`` [s]) and the termination check
    (``termination[k]``, also the loop's own counter: a code of ``status.TERMINATION_CODES``)."""
    for j in range(ks.shape[0]):
        k = ks[j]
        rec = slots[k]
        applied[k] = _outcome_one(rec, k, cmd, residual, mpc_code[k], solved[k],
                                  upper_s + solve_s[k] + allocation_s[k], stepped, out)
        solve_s[k] = 0.0
        termination[k] = rec.loop.counters[TERMINATION]


# ------------------------------------------------------------------------------ arrangement
class LoopStages:
    """The stages of N closed loops: slot ``k`` holds a loop's :class:`LoopRecord` and its MPC
    (:meth:`set`); :meth:`run` steps the loops of a mask through both kernels and the solver
    between them. ``threaded`` shares the upper layer out over numba's threads."""

    def __init__(self, n: int, threaded: bool = False):
        self.n = n
        self.threaded = threaded
        self.slots = None  # typed list of LoopRecord (hubev_gym.slots)
        self.mpcs: list = [None] * n
        self.mpc_code = np.zeros(n, np.int64)
        self.error = np.zeros(n, np.int64)
        self.solved = np.zeros(n, np.bool_)
        self.solve_s = np.zeros(n)
        self.applied = np.zeros(n, np.int64)
        self.termination = np.zeros(n, np.int64)
        self._upper = self._outcome = None  # the kernels' native entry points (typed on first use)

    def set(self, k: int, record: LoopRecord, mpc) -> None:
        """Slot ``k`` runs the loop of ``record`` (its arrays by reference) with ``mpc`` (a
        :class:`~hubev_gym.control.mpc.YawMomentMPC` or None)."""
        if self.slots is None:  # typed by the first record (every loop's record has the same types)
            self.slots = new_slots(record, self.n)
        set_slot(self.slots, k, record)
        self.mpcs[k] = mpc

    def run(self, ks: np.ndarray, cmd: np.ndarray, residual: np.ndarray, allocation_s: np.ndarray,
            delta_in: np.ndarray, stepped: bool, who: str) -> ContextBlocks:
        """Both stages and the solves between them for the loops ``ks`` (int64 indices); inputs
        as :func:`upper_layer_batch` and :func:`outcome_batch` read them; returns the read-only
        blocks of the next contexts (rows outside ``ks`` undefined) and leaves the termination
        codes in :attr:`termination`. ``who`` names the loops in the error of a non-finite state."""
        out = new_blocks(self.n)
        args = (self.slots, ks, cmd, delta_in, stepped, out, self.mpc_code, self.error)
        if self._upper is None:
            kernel = upper_layer_batch_threaded if self.threaded else upper_layer_batch
            self._upper = native_entry(kernel, *args)
        t0 = time.perf_counter()
        n_err, n_pending = self._upper(*args)
        upper_s = (time.perf_counter() - t0) / max(len(ks), 1)
        if n_err:
            bad = ks[self.error[ks] != 0].tolist()
            raise ValueError(f"{who}: non-finite input to the reference model or the MPC in loops {bad} "
                             "(the plant's state is not finite)")
        pending = ks[self.mpc_code[ks] >= MPC_SOLVE_BOX].tolist() if n_pending else ()
        for k in pending:
            t1 = time.perf_counter()
            mpc = self.mpcs[k]
            self.solved[k] = mpc.take_solution(mpc.solve_constrained(bool(self.mpc_code[k] == MPC_SOLVE_BOX)))
            self.solve_s[k] = time.perf_counter() - t1
        args = (self.slots, ks, cmd, residual, self.mpc_code, self.solved, upper_s, self.solve_s,
                allocation_s, stepped, out, self.applied, self.termination)
        if self._outcome is None:
            self._outcome = native_entry(outcome_batch, *args)
        self._outcome(*args)
        for k in pending:  # a solver's non-finite result is an error, as in a single loop
            self.mpcs[k].note_applied(int(self.applied[k]))
        for block in out:
            block.setflags(write=False)
        return out
