"""Closed loop: road + plant + driver + 2-DOF reference + MPC, with the allocation left open.

One control step (``control_dt_s``, 10 ms by default)::

    context (state, F_x from the driver, ΔM_z from the MPC, loads, μ̂, limits, ...)
        → allocation (4 wheel torque commands, supplied by the caller)
        → plant: ``control_dt_s / plant_dt_s`` sub-steps
        → driver, reference model and MPC for the next step → next context

:class:`ClosedLoop` is the simulation core: ``hubev-sim`` runs it, and the Gymnasium environment
wraps it. The allocation is the caller's: anything that maps an :class:`AllocationContext` to four
torques (a torque policy, :mod:`hubev_gym.policy`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np
from tqdm import tqdm

from hubev_gym._numba import compiled_entry
from hubev_gym.config import ConfigError, Setup, whole_multiple
from hubev_gym.context import AllocationContext, ContextBlocks, context_from_blocks
from hubev_gym.control.mpc import YawMomentMPC, idle_mpc_records
from hubev_gym.control.reference_model import ReferenceModel
from hubev_gym.criteria import criteria_for, steering_calibration
from hubev_gym.loop_stages import (
    STEPS,
    TERMINATION,
    LoopConstants,
    LoopRecord,
    LoopStages,
    LoopState,
    SenseConstants,
    allocation_residual,
)
from hubev_gym.maneuvers.cycle import CycleTrace, load_cycle
from hubev_gym.maneuvers.driver import Driver
from hubev_gym.maneuvers.path import double_lane_change
from hubev_gym.maneuvers.speed import SpeedProfile
from hubev_gym.maneuvers.steering import SteeringProgram
from hubev_gym.metrics import EpisodeMetrics
from hubev_gym.plant.road import FrictionEstimator, Road
from hubev_gym.plant.vehicle import FAULT_NONE, WHEEL_SIDE, WHEELS, Plant, torque_command
from hubev_gym.status import TERMINATION_CODES, TerminationReason

UPPER_LAYERS = ("mpc", "none")


def steering_program(setup: Setup) -> SteeringProgram | None:
    """The scenario's open-loop handwheel program (``None``: the driver steers). A program whose
    kind needs the reference angle A (the sine with dwell) and whose file gives none gets it from
    the family that registered that kind's calibration (:func:`hubev_gym.criteria.steering_calibration`;
    the sine with dwell's: the slowly increasing steer on this setup's vehicle, cached per vehicle setup)."""
    st = setup.scenario.steering
    if st is None:
        return None
    calibrate = steering_calibration(st.kind)
    if calibrate is None:
        return SteeringProgram(st)
    a_deg = st.reference_angle_deg if st.reference_angle_deg is not None else calibrate(setup)
    return SteeringProgram(st, math.radians(a_deg))


class PendingStep(NamedTuple):
    """A control step between :meth:`ClosedLoop.begin_step` and :meth:`ClosedLoop.finish_step`:
    the checked commands [N·m] (4,), the steer angle they run with [rad], the context they were
    chosen in and their allocation residual B_d u − v_d [N, N·m]."""

    torque_cmd_nm: np.ndarray
    delta_rad: float
    context: AllocationContext
    residual_fx_n: float
    residual_mz_nm: float


class StepOutcome(NamedTuple):
    """What one :meth:`ClosedLoop.step` did (SI; arrays (4,) in wheel order fl, fr, rl, rr).

    ``loss_power_w`` is each motor's mean loss power over the step (energised loss from the map,
    or a switched-off motor's drag power); ``slip_ratio`` the plant's true slip at the step's end
    (not the measured one in the context); the residual is B_d u − v_d of the commands applied,
    before the motors' envelope and lag.
    """

    context: AllocationContext       # the next step's context
    torque_cmd_nm: np.ndarray        # the commands applied
    loss_power_w: np.ndarray
    slip_ratio: np.ndarray
    residual_fx_n: float
    residual_mz_nm: float
    termination: TerminationReason

    @property
    def terminated(self) -> bool:
        """The episode ended in a failure."""
        return self.termination.failed

    @property
    def truncated(self) -> bool:
        """The episode ended without failing (maneuver completed or time limit)."""
        return self.termination.truncated


def write_columns_csv(columns: dict[str, np.ndarray], path: str | Path) -> Path:
    """Write equal-length columns as CSV, header = the column names, 9 significant digits."""
    path = Path(path)
    names = list(columns)
    data = np.column_stack([columns[n] for n in names])
    np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt="%.9g")
    return path


HISTORY_COLUMNS = (
    ["t_s", "x_m", "y_m", "psi_rad", "vx_mps", "vy_mps", "beta_rad", "beta_dot_radps",
     "yaw_rate_radps", "yaw_rate_ref_radps", "delta_rad", "fx_demand_n", "mz_demand_nm",
     "lateral_error_m", "heading_error_rad", "station_m", "speed_ref_mps", "ax_mps2", "ay_mps2"]
    + [f"slip_ratio_{w}" for w in WHEELS]
    + [f"slip_angle_{w}_rad" for w in WHEELS]
    + [f"torque_cmd_{w}_nm" for w in WHEELS]
    + [f"torque_{w}_nm" for w in WHEELS]
    + [f"torque_limit_{w}_nm" for w in WHEELS]
    + [f"fz_{w}_n" for w in WHEELS]
    + [f"omega_{w}_radps" for w in WHEELS]
    + [f"mu_{w}" for w in WHEELS]
    + [f"mu_hat_{w}" for w in WHEELS]
    + [f"loss_power_{w}_w" for w in WHEELS]
    + [f"motor_on_{w}" for w in WHEELS]
    + ["loss_power_w", "motor_loss_j", "idle_drag_j", "battery_energy_j", "slip_work_j"]
)
"""``loss_power_<wheel>_w``: the power dissipated in that motor (energised loss, or an off motor's
drag power); ``motor_loss_j`` their integral (motor loss, idle drag included), ``idle_drag_j``
the idle-drag part of it."""


class ClosedLoop:
    """Plant + driver + upper layer for one scenario; the caller supplies wheel torques.

    Parameters
    ----------
    setup:
        Scenario, vehicle and controller parameters (:func:`hubev_gym.config.files.load_scenario`).
    upper_layer:
        ``"mpc"`` (ΔM_z from the incremental MPC) or ``"none"`` (ΔM_z = 0).
    record:
        Keep the per-step time history (:attr:`history`, :meth:`write_csv`).
    end_on_boundary:
        End the episode (``"boundary"``) when the body leaves the lane corridor or hits a cone gate
        (:meth:`~hubev_gym.maneuvers.path.Path.outside_corridor`); otherwise violations are only
        counted and only the wider road edge (``"off_road"``) ends it.

    A scenario with a ``steering`` section (:class:`~hubev_gym.config.scenario.SteeringParams`) is steered
    open loop by its handwheel program (:attr:`steering`, :mod:`hubev_gym.maneuvers.steering`; the
    driver still measures station and errors and sets F_x), and a sine with dwell is completed by
    time, at :attr:`SteeringProgram.end_time_s <hubev_gym.maneuvers.steering.SteeringProgram.end_time_s>`
    (COS + ``run_after_completion_s``), not by station (docs/design.md §13).

    ``reset()`` returns the first :class:`AllocationContext` (:attr:`context`; its wheel arrays,
    the (4,) fields in field order, are the rows of one read-only (N_CONTEXT_ROWS, 4) array,
    :attr:`context_rows`); ``step(torques)`` a :class:`StepOutcome`; ``run(policy)`` a whole
    episode. The plant's state is read through its
    named views (``plant.wheels``, ``plant.body_state()``, ``plant.energy_totals()``).
    """

    def __init__(self, setup: Setup, upper_layer: str = "mpc", record: bool = True,
                 end_on_boundary: bool = False):
        if upper_layer not in UPPER_LAYERS:
            raise ConfigError(f"upper_layer = {upper_layer!r}: must be one of {list(UPPER_LAYERS)}")
        self.setup = setup
        sc, veh, ctl = setup.scenario, setup.vehicle, setup.controller
        self.upper_layer = upper_layer
        self.sim = sc.simulation
        self.n_sub = self.sim.substeps
        self.dt = self.sim.control_dt_s
        self.max_steps = int(math.ceil(self.sim.max_duration_s / self.dt))
        ch = veh.chassis
        self.wheel_x = np.array([ch.cg_to_front_axle_m] * 2 + [-ch.cg_to_rear_axle_m] * 2)
        self.wheel_y = 0.5 * ch.track_width_m * np.array(WHEEL_SIDE)
        self.fault = sc.fault
        self.plant = Plant(veh, dt=self.sim.plant_dt_s, fault=sc.fault, braking=sc.braking,
                           battery=sc.battery)
        fc = self.plant.pc.fault
        # announced from the first context at or after time_s + detection_delay_s (sub-step clock)
        self._announce_at = (math.ceil((sc.fault.time_s + sc.fault.detection_delay_s) / self.sim.plant_dt_s
                                       - 1e-9) if fc.mode != FAULT_NONE else math.inf)
        self.road = Road(sc.road)
        self.estimator = FrictionEstimator(sc.road)
        self.path = double_lane_change(sc.path)
        # an open-loop handwheel program replaces the driver's steering (the ESC sine with dwell)
        self.steering = steering_program(setup)
        self.cycle = load_cycle(sc.cycle.name) if sc.cycle is not None else None  # None: the profile
        self.speed_profile = SpeedProfile(sc.speed) if self.cycle is None else CycleTrace(self.cycle)
        ref = ctl.reference_model
        self.driver = Driver(sc.driver, ch, ref.cornering_stiffness_front_npr,
                             ref.cornering_stiffness_rear_npr, self.path, self.speed_profile,
                             veh.resistance)
        self.reference = ReferenceModel(ref, ch)
        self.mpc = YawMomentMPC(ctl, ch) if upper_layer == "mpc" else None
        # the MPC runs every k-th control step, ΔM_z held between
        every = whole_multiple(ctl.mpc.sample_time_s, self.dt)
        if upper_layer == "mpc" and every is None:
            raise ConfigError(f"controller {ctl.name!r}: mpc.sample_time_s = {ctl.mpc.sample_time_s} "
                              f"must be an integer multiple of simulation.control_dt_s = {self.dt}")
        self._mpc_every = every or 1
        self.metrics = EpisodeMetrics()
        self.criteria = criteria_for(setup)  # the scenario family's own metrics (hubev_gym.criteria)
        b_ro = np.zeros((2, 4))
        b_ro.flags.writeable = False  # the context's B_d is read-only
        self._residual = compiled_entry(allocation_residual, b_ro, np.zeros(4), 0.0, 0.0)
        self.record = record
        self.end_on_boundary = bool(end_on_boundary)
        self._hist = np.zeros((self.max_steps + 1, len(HISTORY_COLUMNS))) if record else None
        self._state = LoopState(np.zeros(4), np.zeros(4), np.zeros(4), np.zeros(2, np.int64))
        self._constants = self._loop_constants()
        self._stages = LoopStages(1)  # the loop's own stages: a batch of one over its record
        self._one = np.zeros(1, np.int64)
        self._cmd = np.zeros((1, 4))
        self._residual_in = np.zeros((1, 2))
        self._allocation_s = np.zeros(1)
        self._delta_in = np.full(1, math.nan)
        self._blocks: ContextBlocks | None = None  # the present context: row _row of these blocks
        self._row = 0
        self._context: AllocationContext | None = None
        self.reset()

    def _loop_constants(self) -> LoopConstants:
        sim, sc, veh, ctl = self.sim, self.setup.scenario, self.setup.vehicle, self.setup.controller
        ch, alloc, fc = veh.chassis, ctl.allocation, self.plant.pc.fault
        sense = SenseConstants(ch.cg_to_front_axle_m, ch.track_width_m, ch.wheel_radius_m,
                               veh.tire.low_speed_eps_mps, alloc.loss_eval_min_torque_nm,
                               alloc.loss_coefficient_max_w_per_nm, self.dt, self.plant.motor.grid)
        end_time = math.inf if self.steering is None else self.steering.end_time_s - 1e-9
        if self.cycle is not None:  # a drive cycle ends with its trace
            end_time = self.speed_profile.duration_s - 1e-9
        hold = self.driver_hold_substeps
        return LoopConstants(
            float(self.dt), self.mpc is not None, int(self._mpc_every), float(self._announce_at),
            int(fc.mode), int(fc.wheel), float(fc.derate), float(hold[0]), float(hold[1]),
            math.radians(sim.sideslip_limit_deg),
            math.radians(sim.heading_error_limit_deg), float(sc.path.road_half_width_m),
            float(self.path.length_m - 0.5), float(end_time), self.end_on_boundary, int(self.max_steps),
            self.wheel_x, self.wheel_y, sense)

    # ------------------------------------------------------------------------ kernel records
    def kernel_state(self) -> LoopState:
        """The loop's own state arrays (:class:`~hubev_gym.loop_stages.LoopState`)."""
        return self._state

    def kernel_constants(self) -> LoopConstants:
        """The loop's constants (:class:`~hubev_gym.loop_stages.LoopConstants`)."""
        return self._constants

    def kernel_record(self) -> LoopRecord:
        """The loop and its components as the stages read them (their own arrays, by reference):
        a :class:`~hubev_gym.loop_stages.LoopRecord`, built anew after a component changed (reset)."""
        drv, est = self.driver, self.estimator
        mpc_state, mpc_constants = (idle_mpc_records() if self.mpc is None
                                    else (self.mpc.kernel_state(), self.mpc.kernel_constants()))
        return LoopRecord(self._state, self._constants, self.plant.kernel_state(),
                          self.road.kernel_constants(), est.kernel_state(), est.kernel_constants(),
                          drv.kernel_state(), drv.kernel_constants(), self.path.kernel_constants(),
                          self.reference.kernel_constants(), mpc_state, mpc_constants,
                          self.metrics.kernel_state())

    # ------------------------------------------------------------------------------ episode
    def reset(self) -> AllocationContext:
        """Start the scenario: free rolling at the profile's initial speed on the path start."""
        x0, y0, psi0, _ = self.path.point_at(0.0)
        self.plant.reset(self.speed_profile.v_ref(0.0), x_m=x0, y_m=y0, heading_rad=psi0)
        self.estimator.reset()
        self.driver.reset()
        if self.mpc is not None:
            self.mpc.reset()
        self.metrics.reset()
        st = self._state
        st.counters[:] = 0
        st.prev_cmd[:] = 0.0
        st.loss_start_j[:] = 0.0
        self._stages.set(0, self.kernel_record(), self.mpc)
        self._cmd[:] = 0.0
        self._residual_in[:] = 0.0
        self._run_stages(0.0, stepped=False)
        for c in self.criteria:
            c.reset(self)
        return self.context

    def set_speed_profile(self, profile: SpeedProfile) -> None:
        """Drive the next episodes with ``profile`` (the driver's speed reference); call reset()."""
        self.speed_profile = self.driver.speed_profile = profile
        self._constants = self._loop_constants()

    @property
    def driver_hold_substeps(self) -> tuple[float, float]:
        """Plant sub-steps [from, until) in whose contexts the driver holds the handwheel after the
        fault (``fault.driver_reaction_s`` from ``fault.time_s``, any mode; (inf, inf): never)."""
        f, dt = self.setup.scenario.fault, self.sim.plant_dt_s
        if not f.driver_reaction_s > 0.0:
            return math.inf, math.inf
        return (float(math.ceil(f.time_s / dt - 1e-9)),
                float(math.ceil((f.time_s + f.driver_reaction_s) / dt - 1e-9)))

    @property
    def fault_announced(self) -> bool:
        """The scenario's motor fault is announced in the present context (docs/design.md §14)."""
        return self.plant.substeps >= self._announce_at

    @property
    def steps(self) -> int:
        """Control steps since reset."""
        return self._state.counters.item(STEPS)

    @property
    def termination_reason(self) -> TerminationReason:
        """Why the episode ended (``RUNNING`` while it goes on)."""
        return TERMINATION_CODES[self._state.counters.item(TERMINATION)]

    @property
    def done(self) -> bool:
        return self._state.counters.item(TERMINATION) != 0

    @property
    def context(self) -> AllocationContext:
        """The present :class:`AllocationContext` (built from the present blocks when first read)."""
        ctx = self._context
        if ctx is None:
            ctx = self._context = context_from_blocks(self._blocks, self._row)
        return ctx

    @property
    def context_rows(self) -> np.ndarray:
        """The present context's wheel arrays as the rows of one read-only (N_CONTEXT_ROWS, 4) array."""
        return self._blocks.rows[self._row]

    def show_context(self, blocks: ContextBlocks, k: int) -> None:
        """The present context is row ``k`` of ``blocks`` (read-only; a batch that stepped this
        loop hands over the blocks it wrote)."""
        self._blocks = blocks
        self._row = k
        self._context = None

    @property
    def road_mu(self) -> np.ndarray:
        """The road's true μ under each wheel at the present position (read-only copy)."""
        mu = self._state.mu.copy()
        mu.flags.writeable = False
        return mu

    def step(self, torque_cmd_nm: np.ndarray, allocation_time_s: float = 0.0) -> StepOutcome:
        """Apply four torque commands [N·m] for one control step (:class:`StepOutcome`)."""
        pending = self.begin_step(torque_cmd_nm)
        self.advance_plant(pending)
        return self.finish_step(pending, allocation_time_s)

    def advance_plant(self, pending: PendingStep) -> None:
        """The plant's part of a step begun by :meth:`begin_step` (``n_sub`` sub-steps)."""
        # cmd checked by begin_step; δ from the driver is finite; μ comes from the validated road
        self.plant.step_trusted(pending.torque_cmd_nm, pending.delta_rad, self._state.mu, self.n_sub)

    def begin_step(self, torque_cmd_nm: np.ndarray) -> PendingStep:
        """The first half of :meth:`step`, before the plant: the commands checked and their
        allocation residual. The caller then advances the plant ``n_sub`` sub-steps with
        (``torque_cmd_nm``, ``delta_rad``, :attr:`plant_mu`) and calls :meth:`finish_step`
        (:meth:`advance_plant` does that for one loop; :class:`~hubev_gym.envs.vector_env.HubEVVectorEnv`
        advances many plants in one call)."""
        if self.done:
            raise RuntimeError("episode has ended; call reset()")
        cmd = torque_command(torque_cmd_nm)
        ctx = self.context
        res_fx, res_mz = self._residual(ctx.effectiveness, cmd, ctx.fx_demand_n, ctx.yaw_moment_demand_nm)
        return PendingStep(cmd, ctx.delta_rad, ctx, res_fx, res_mz)

    @property
    def plant_mu(self) -> np.ndarray:
        """The road μ per wheel the plant reads during the coming step (the loop's own array,
        float64 (4,), updated in place every step: a batched plant keeps a reference to it)."""
        return self._state.mu

    def finish_step(self, pending: PendingStep, allocation_time_s: float = 0.0) -> StepOutcome:
        """The second half of :meth:`step`, after the plant advanced (:meth:`begin_step`): the
        stages of :mod:`hubev_gym.loop_stages` for this loop alone, the history and the criteria."""
        cmd, _, ctx, res_fx, res_mz = pending
        self._cmd[0] = cmd
        r = self._residual_in[0]
        r[0] = res_fx
        r[1] = res_mz
        blocks = self._run_stages(allocation_time_s, stepped=True)
        self._record(cmd, ctx)
        for c in self.criteria:
            c.update(self)
        loss_w, slip = blocks.step_rows[0]
        return StepOutcome(self.context, cmd, loss_w, slip, res_fx, res_mz, self.termination_reason)

    def _run_stages(self, allocation_time_s: float, stepped: bool) -> ContextBlocks:
        """The stages for this loop with the commands and residual in ``_cmd``, ``_residual_in``."""
        if self.steering is not None:  # the program steers; the driver measured and set the pedal
            self._delta_in[0] = self.steering.road_wheel_rad(self.plant.time_s)
        self._allocation_s[0] = allocation_time_s
        blocks = self._stages.run(self._one, self._cmd, self._residual_in, self._allocation_s, self._delta_in,
                                  stepped, "ClosedLoop")
        self.show_context(blocks, 0)
        return blocks

    def run(self, policy: Callable[[AllocationContext], np.ndarray], progress: bool = False) -> dict:
        """One episode from :meth:`reset` to its end with a torque policy (``allocate(context)``,
        reset first, or any ``callable(context) -> torques``); returns :meth:`episode_metrics`."""
        ctx = self.reset()
        allocate = getattr(policy, "allocate", policy)
        if callable(getattr(policy, "reset", None)):
            policy.reset()
        bar = tqdm(total=self.max_steps, unit="step", disable=not progress, leave=False)
        while not self.done:
            t0 = time.perf_counter()
            torques = allocate(ctx)
            ctx = self.step(torques, allocation_time_s=time.perf_counter() - t0).context
            bar.update(1)
        bar.close()
        return self.episode_metrics()

    # --------------------------------------------------------------------------- history
    def _record(self, cmd: np.ndarray, applied: AllocationContext) -> None:
        """One row for the step just taken: the state and its reference at the end of the step,
        the demands (δ_f, F_x, ΔM_z) and torque commands that were applied during it."""
        if self._hist is None:
            return
        b, w, now = self.plant.body_state(), self.plant.wheels, self.context
        energy = self.plant.energy_totals()
        row = np.concatenate((
            [self.plant.time_s, b.x_m, b.y_m, b.psi_rad, b.vx_mps, b.vy_mps, now.sideslip_rad,
             now.sideslip_rate_radps, b.yaw_rate_radps, now.yaw_rate_ref_radps, applied.delta_rad,
             applied.fx_demand_n, applied.yaw_moment_demand_nm, now.lateral_error_m,
             now.heading_error_rad, self.driver.station_m, self.driver.v_ref_mps, b.ax_mps2, b.ay_mps2],
            w.slip_ratio, w.slip_angle_rad, cmd, w.shaft_torque_nm, w.torque_limit_nm, w.fz_n,
            w.omega_radps, self._state.mu, now.mu_hat, w.loss_power_w + w.idle_drag_power_w, w.motor_on,
            [w.loss_power_w.sum() + w.idle_drag_power_w.sum(), energy.motor_loss_j.sum(),
             energy.idle_drag_j.sum(), energy.battery_j.sum(), energy.slip_work_j]))
        self._hist[self.steps] = row

    @property
    def history(self) -> dict[str, np.ndarray]:
        """Recorded time history, one row per completed control step (column → array)."""
        if self._hist is None:
            raise RuntimeError("ClosedLoop was created with record=False")
        rows = self._hist[1:self.steps + 1]
        return {name: rows[:, k] for k, name in enumerate(HISTORY_COLUMNS)}

    def write_csv(self, path: str | Path) -> Path:
        """Write the time history as CSV (header = :data:`HISTORY_COLUMNS`)."""
        return write_columns_csv(self.history, path)

    def episode_metrics(self) -> dict:
        """The episode's metrics so far (:mod:`hubev_gym.metrics`, docs/design.md §9)."""
        out = self.metrics.result(self.plant.energy_totals(), self.termination_reason, self.plant.time_s,
                                  self.driver.station_m)
        for c in self.criteria:
            out.update(c.result())
        return out
