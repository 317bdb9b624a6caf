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

import numba
import numpy as np
from tqdm import tqdm

from hubev_gym._numba import compiled_entry
from hubev_gym.control.effectiveness import effectiveness_matrix
from hubev_gym.control.mpc import YawMomentMPC
from hubev_gym.control.reference_model import ReferenceModel
from hubev_gym.criteria import criteria_for, steering_calibration
from hubev_gym.maneuvers.driver import Driver
from hubev_gym.maneuvers.path import double_lane_change
from hubev_gym.maneuvers.speed import SpeedProfile
from hubev_gym.maneuvers.steering import SteeringProgram
from hubev_gym.metrics import EpisodeMetrics
from hubev_gym.params import ConfigError, Setup, whole_multiple
from hubev_gym.plant.motor import MotorGrid, loss_coefficient_w_per_nm
from hubev_gym.plant.road import FrictionEstimator, Road
from hubev_gym.plant.tire import slip_ratio
from hubev_gym.plant.vehicle import (
    FAULT_NONE,
    FAULT_OPEN,
    FAULT_STUCK,
    WHEEL_SIDE,
    WHEELS,
    Plant,
    motor_loss_j,
    torque_command,
)
from hubev_gym.status import TerminationReason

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


class AllocationContext(NamedTuple):
    """What an allocation policy may use at one control step (SI, unnormalised; immutable).

    Arrays have shape (4,) in wheel order fl, fr, rl, rr, except ``effectiveness`` (2, 4) = B_d of
    Eq. 37 at the current δ_f. ``loss_coefficient`` is g_i of Eq. 9 at the motor's present torque
    and speed [W/(N·m)] (:func:`~hubev_gym.plant.motor.loss_coefficient_w_per_nm`, floor torque
    and clamp from ``controller.allocation``). ``idle_loss_w`` is what a zero command would cost
    each motor at its present speed under the vehicle's idle-loss model [W] (0 for ``ideal-off``;
    an off motor's drag power where it may switch off; the energised no-load loss where it may not,
    :meth:`~hubev_gym.plant.motor.MotorModel.idle_loss_w`); ``torque_nm`` is the shaft torque (an
    off motor's drag, negative) and ``motor_on`` 1.0 where the motor is energised. ``slip_ratio``
    is the measured slip of Eq. 55-56 (what an anti-slip controller sees), not the plant's true
    κ. The arrays are fresh per step and
    read-only: keeping a context does not alias later states, and a policy cannot change what the
    loop reads back.

    ``torque_min_nm`` / ``torque_max_nm`` are the *announced* bounds of each motor's shaft torque
    [N·m] (docs/design.md §14): ∓``torque_limit_nm`` (Eq. 10) for a healthy motor, and once a motor
    fault is announced (the scenario's ``fault``, ``detection_delay_s`` after it struck) for the
    failed motor: ``open`` 0 and 0 (a command does nothing), ``derated`` ∓ ``derate_factor`` ×
    Eq. 10, ``stuck`` both equal to the torque it holds (its present shaft torque). A policy
    that keeps its commands within them commands what the motors can do (the reference QP
    intersects them with the Eq. 45 adhesion bound). ``torque_limit_nm`` stays the Eq. 10 rating
    at the wheel's speed, faulted or not: before the announcement nothing in the context betrays
    a fault except its effects.
    """

    time_s: float
    fx_demand_n: float
    yaw_moment_demand_nm: float
    delta_rad: float
    speed_mps: float
    lateral_speed_mps: float
    sideslip_rad: float
    sideslip_rate_radps: float
    yaw_rate_radps: float
    yaw_rate_ref_radps: float
    lateral_error_m: float
    heading_error_rad: float
    omega_radps: np.ndarray
    slip_ratio: np.ndarray
    wheel_load_n: np.ndarray
    mu_hat: np.ndarray
    torque_limit_nm: np.ndarray
    torque_nm: np.ndarray
    prev_torque_cmd_nm: np.ndarray
    loss_coefficient: np.ndarray
    idle_loss_w: np.ndarray
    motor_on: np.ndarray
    effectiveness: np.ndarray
    torque_min_nm: np.ndarray
    torque_max_nm: np.ndarray


N_CONTEXT_ROWS = 12  # omega, slip, load, mu_hat, torque limit, torque, previous command, g, idle, on,
#                      announced torque min, max


CONTEXT_SCALARS = AllocationContext._fields[:12]
"""The context's float fields, in order (a batch keeps them as the columns of one (N, 12) block)."""


def context_from_batch(scalars: np.ndarray, rows: np.ndarray, b_d: np.ndarray, k: int) -> AllocationContext:
    """Row ``k`` of a batch's context blocks (:meth:`ClosedLoop.set_batch_context`) as one
    :class:`AllocationContext`: Python floats and read-only views of the blocks."""
    w = rows[k]
    return AllocationContext(*scalars[k].tolist(), *w[:10], b_d[k], w[10], w[11])


class SenseConstants(NamedTuple):
    """What the sensing kernel reads besides the plant's views (SI)."""

    a_m: float                  # CG to front axle
    track_m: float
    radius_m: float
    eps_v_mps: float            # slip's low-speed regularisation (tyre.low_speed_eps_mps)
    g_min_torque_nm: float      # g_i of Eq. 9 evaluated at |T| >= this
    g_max_w_per_nm: float       # |g_i| clamp
    control_dt_s: float
    grid: MotorGrid             # the motor's loss map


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
        """The episode ended without failing (manoeuvre completed or time limit)."""
        return self.termination.truncated


@numba.njit(cache=True)
def _sense(omega: np.ndarray, shaft_torque: np.ndarray, motor_on: np.ndarray, fz: np.ndarray,
           torque_limit: np.ndarray, idle_loss: np.ndarray, energised_loss_j: np.ndarray,
           idle_drag_j: np.ndarray, true_slip: np.ndarray, vx: float, yaw_rate: float, delta: float,
           mu_hat: np.ndarray, prev_cmd: np.ndarray, loss_start_j: np.ndarray, k: SenseConstants,
           fault_mode: int, fault_wheel: int, derate: float,
           out: np.ndarray, b_d: np.ndarray, step_out: np.ndarray) -> None:
    """From the plant's views, after a step: the per-wheel context rows ``out`` (see
    :class:`AllocationContext`), B_d (Eq. 37), and ``step_out`` = [mean motor loss power over the
    step (W), true slip] per wheel (:class:`StepOutcome`); ``loss_start_j`` (energised loss + idle
    drag at the step's start) moves on to the step's end. ``fault_mode`` is the announced fault's
    code (``FAULT_*`` of :mod:`hubev_gym.plant.vehicle`; ``FAULT_NONE`` until it is announced) at
    wheel ``fault_wheel``: it sets the rows of the announced torque bounds."""
    slip = measured_slip_ratio(omega, vx, yaw_rate, k.radius_m, 0.5 * k.track_m, k.eps_v_mps)
    for i in range(4):
        out[0, i] = omega[i]
        out[1, i] = slip[i]
        out[2, i] = fz[i]
        out[3, i] = mu_hat[i]
        out[4, i] = torque_limit[i]
        out[5, i] = shaft_torque[i]
        out[6, i] = prev_cmd[i]
        out[7, i] = loss_coefficient_w_per_nm(shaft_torque[i], omega[i], k.g_min_torque_nm, k.g_max_w_per_nm,
                                              k.grid)
        out[8, i] = idle_loss[i]
        out[9, i] = motor_on[i]
        lo, hi = -torque_limit[i], torque_limit[i]
        if fault_mode != FAULT_NONE and i == fault_wheel:
            if fault_mode == FAULT_OPEN:
                lo = hi = 0.0
            elif fault_mode == FAULT_STUCK:
                lo = hi = shaft_torque[i]
            else:
                lo, hi = derate * lo, derate * hi
        out[10, i] = lo
        out[11, i] = hi
        now = motor_loss_j(energised_loss_j[i], idle_drag_j[i])
        step_out[0, i] = (now - loss_start_j[i]) / k.control_dt_s
        loss_start_j[i] = now
        step_out[1, i] = true_slip[i]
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
        Scenario, vehicle and controller parameters (:func:`hubev_gym.params.load_scenario`).
    upper_layer:
        ``"mpc"`` (ΔM_z from the incremental MPC) or ``"none"`` (ΔM_z = 0).
    record:
        Keep the per-step time history (:attr:`history`, :meth:`write_csv`).
    end_on_boundary:
        End the episode (``"boundary"``) when the body leaves the lane corridor or hits a cone gate
        (:meth:`~hubev_gym.maneuvers.path.Path.outside_corridor`); otherwise violations are only
        counted and only the wider road edge (``"off_road"``) ends it.

    A scenario with a ``steering`` section (:class:`~hubev_gym.params.SteeringParams`) is steered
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
        self.plant = Plant(veh, dt=self.sim.plant_dt_s, fault=sc.fault)
        fc = self.plant.pc.fault
        # announced from the first context at or after time_s + detection_delay_s (sub-step clock)
        self._announce_at = (math.ceil((sc.fault.time_s + sc.fault.detection_delay_s) / self.sim.plant_dt_s
                                       - 1e-9) if fc.mode != FAULT_NONE else math.inf)
        self._fault_kernel_args = (fc.mode, fc.wheel, fc.derate)
        self.road = Road(sc.road)
        self.estimator = FrictionEstimator(sc.road)
        self.path = double_lane_change(sc.path)
        # an open-loop handwheel program replaces the driver's steering (the ESC sine with dwell)
        self.steering = steering_program(setup)
        self.speed_profile = SpeedProfile(sc.speed)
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
        self._limits = (math.radians(self.sim.sideslip_limit_deg),
                        math.radians(self.sim.heading_error_limit_deg), sc.path.road_half_width_m,
                        self.path.length_m - 0.5,
                        math.inf if self.steering is None else self.steering.end_time_s - 1e-9)
        self._hist = np.zeros((self.max_steps + 1, len(HISTORY_COLUMNS))) if record else None
        self._mu = np.zeros(4)
        self._prev_cmd = np.zeros(4)  # these arrays are the loop's for good (a LoopBatch holds them)
        self._batch_context: tuple | None = None
        alloc = ctl.allocation
        self._sense_constants = SenseConstants(
            ch.cg_to_front_axle_m, ch.track_width_m, ch.wheel_radius_m, veh.tire.low_speed_eps_mps,
            alloc.loss_eval_min_torque_nm, alloc.loss_coefficient_max_w_per_nm, self.dt,
            self.plant.motor.grid)
        w, e = self.plant.wheels, self.plant.wheel_energy
        self._sense_views = (w.omega_radps, w.shaft_torque_nm, w.motor_on, w.fz_n, w.torque_limit_nm,
                             w.idle_loss_w, e.energised_loss_j, e.idle_drag_j, w.slip_ratio)
        self._motor_loss_j = np.zeros(4)
        self._sense = compiled_entry(_sense, *self._sense_views, 0.0, 0.0, 0.0, self.estimator.mu_hat,
                                     self._prev_cmd, self._motor_loss_j, self._sense_constants, 0, 0, 1.0,
                                     np.empty((N_CONTEXT_ROWS, 4)), np.empty((2, 4)), np.empty((2, 4)))
        self.reset()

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
        self.steps = 0
        self.termination_reason = TerminationReason.RUNNING
        self._prev_cmd[:] = 0.0
        self._motor_loss_j[:] = 0.0
        self._upper_s = 0.0
        self._update_upper_layer()
        for c in self.criteria:
            c.reset(self)
        return self.context

    def set_speed_profile(self, profile: SpeedProfile) -> None:
        """Drive the next episodes with ``profile`` (the driver's speed reference); call reset()."""
        self.speed_profile = self.driver.speed_profile = profile

    @property
    def fault_announced(self) -> bool:
        """The scenario's motor fault is announced in the present context (docs/design.md §14)."""
        return self.plant.substeps >= self._announce_at

    def __getattr__(self, name: str):
        # the present context of a loop a batch stepped: built from its blocks when first read
        src = self.__dict__.get("_batch_context")
        if name == "context" and src is not None:
            ctx = self.__dict__["context"] = context_from_batch(*src)
            return ctx
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def set_batch_context(self, scalars: np.ndarray, rows: np.ndarray, b_d: np.ndarray,
                          step_rows: np.ndarray, k: int, steps: int) -> None:
        """A :class:`~hubev_gym.loop_batch.LoopBatch` stepped this loop: its step count is
        ``steps`` and its present context row ``k`` of the batch's read-only blocks
        (:data:`CONTEXT_SCALARS` (N, 12), wheel rows (N, N_CONTEXT_ROWS, 4), B_d (N, 2, 4), the
        outcome's rows (N, 2, 4)); :attr:`context` builds the named tuple when first read."""
        d = self.__dict__
        d.pop("context", None)
        d["_batch_context"] = (scalars, rows, b_d, k)
        d["steps"] = steps
        d["context_rows"] = rows[k]
        d["_step_rows"] = step_rows[k]

    @property
    def done(self) -> bool:
        return self.termination_reason != TerminationReason.RUNNING

    @property
    def road_mu(self) -> np.ndarray:
        """The road's true μ under each wheel at the present position (read-only copy)."""
        mu = self._mu.copy()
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
        self.plant.step_trusted(pending.torque_cmd_nm, pending.delta_rad, self._mu, self.n_sub)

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
        return self._mu

    def finish_step(self, pending: PendingStep, allocation_time_s: float = 0.0) -> StepOutcome:
        """The second half of :meth:`step`, after the plant advanced (:meth:`begin_step`)."""
        cmd, _, ctx, res_fx, res_mz = pending
        self.steps += 1
        self._prev_cmd[:] = cmd
        self._update_upper_layer()
        new = self.context
        lat = new.lateral_error_m
        outside = self._outside_corridor()
        loss_w, slip = self._step_rows
        self.metrics.update(
            yaw_err=new.yaw_rate_radps - new.yaw_rate_ref_radps, beta=new.sideslip_rad,
            slip=slip, lat_err=lat, violation=outside,
            res_fx=res_fx, res_mz=res_mz, torque_cmd=cmd, dt=self.dt,
            controller_s=self._upper_s + allocation_time_s)
        self._record(cmd, ctx)
        self._check_termination(new.sideslip_rad, lat, outside)
        for c in self.criteria:
            c.update(self)
        return StepOutcome(new, cmd, loss_w, slip, res_fx, res_mz, self.termination_reason)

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

    def _outside_corridor(self) -> bool:
        return bool(self.path.outside_corridor(self.driver.station_m, self.driver.lateral_error_m))

    def _check_termination(self, beta: float, lat: float, outside: bool) -> None:
        beta_max, heading_max, road_half_width, end_station, end_time = self._limits
        if abs(beta) > beta_max or abs(self.driver.heading_error_rad) > heading_max:
            self.termination_reason = TerminationReason.SPIN_OUT
        elif abs(lat) > road_half_width:
            self.termination_reason = TerminationReason.OFF_ROAD
        elif outside and self.end_on_boundary:
            self.termination_reason = TerminationReason.BOUNDARY
        elif self.driver.station_m >= end_station or self.plant.time_s >= end_time:
            self.termination_reason = TerminationReason.COMPLETED
        elif self.steps >= self.max_steps:
            self.termination_reason = TerminationReason.TIME_LIMIT

    # ----------------------------------------------------------------------- upper layer
    def _update_upper_layer(self) -> None:
        t0 = time.perf_counter()
        plant = self.plant
        body = plant.body_state()
        vx, gamma = body.vx_mps, body.yaw_rate_radps
        t = plant.time_s
        self.road.mu_at_wheels(body.x_m, body.y_m, body.psi_rad, self.wheel_x, self.wheel_y, out=self._mu)
        mu_hat = self.estimator.update(self._mu, self.dt)
        t1 = time.perf_counter()
        delta, fx = self.driver.act(t, body.x_m, body.y_m, body.psi_rad, vx, body.vy_mps, self.dt)
        if self.steering is not None:  # the program steers; the driver measured and set the pedal
            delta = self.steering.road_wheel_rad(t)
        t2 = time.perf_counter()
        beta = body.sideslip_rad
        mu_mean = 0.25 * (mu_hat[0] + mu_hat[1] + mu_hat[2] + mu_hat[3])
        beta_d, gamma_d = self.reference.desired(vx, delta, mu_mean)
        if self.mpc is None:
            mz = 0.0
        elif self.steps % self._mpc_every == 0:
            mz = self.mpc.step(beta, gamma, vx, delta, beta_d, gamma_d)
        else:
            mz = self.mpc.delta_mz_nm
        wheel = np.empty((N_CONTEXT_ROWS, 4))
        b_d = np.empty((2, 4))
        rows = np.empty((2, 4))
        mode, wheel_i, derate = self._fault_kernel_args
        if plant.substeps < self._announce_at:
            mode = FAULT_NONE
        self._sense(*self._sense_views, vx, gamma, float(delta), mu_hat, self._prev_cmd, self._motor_loss_j,
                    self._sense_constants, mode, wheel_i, derate, wheel, b_d, rows)
        wheel.setflags(write=False)  # the context's arrays are views of these two
        b_d.setflags(write=False)
        rows.setflags(write=False)
        self._step_rows = rows  # the outcome's loss power and slip (read-only views of a fresh array)
        self.context_rows = wheel  # the context's wheel arrays are its rows (a batch stacks them)
        self.context = AllocationContext(
            t, float(fx), float(mz), float(delta), vx, body.vy_mps, beta, body.sideslip_rate_radps, gamma,
            float(gamma_d), self.driver.lateral_error_m, self.driver.heading_error_rad,
            *wheel[:10], b_d, wheel[10], wheel[11])
        # driver time is the environment's, not the controller's
        self._upper_s = (time.perf_counter() - t0) - (t2 - t1)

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
            w.omega_radps, self._mu, now.mu_hat, w.loss_power_w + w.idle_drag_power_w, w.motor_on,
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
