"""The scenario file's schema (``configs/scenarios/*.yaml``): road, path, speed profile,
driver, simulation steps, open-loop steering, motor fault; and :class:`Setup`, a scenario
with the vehicle and controller it names."""

from __future__ import annotations

import math
from dataclasses import dataclass

from hubev_gym.config.controller import ControllerParams
from hubev_gym.config.fields import bounded
from hubev_gym.config.limits import (
    MAX_DURATION_S,
    MAX_LENGTH_M,
    MAX_ROAD_HALF_WIDTH_M,
    MAX_SECTION_M,
    MAX_SPEED_KMH,
    MAX_STEPS,
    MAX_SUBSTEPS,
    MIN_PLANT_DT_S,
    MU_MAX,
    MU_MIN,
    WHEELS,
)
from hubev_gym.config.vehicle import IDLE_LOSS_MODELS, VehicleParams

FAULT_MODES = ("none", "open", "stuck", "derated", "short_circuit", "generating", "runaway", "reversed",
               "seized")
"""Motor fault modes (:class:`MotorFaultParams`, docs/design.md §14; the plant's models:
:func:`hubev_gym.plant.vehicle._motor`): ``open`` inverter off (no electromagnetic torque),
``stuck`` shaft torque held at its value at the fault time, ``derated`` torque limit scaled by
``derate_factor``, ``short_circuit`` three-phase winding short circuit (a speed-dependent braking
torque, :mod:`hubev_gym.plant.motor_faults`), ``generating`` inverter off with the diodes
rectifying above the back-EMF speed (uncontrolled generation), ``runaway`` torque driven to +T_lim
whatever the command, ``reversed`` the command's sign flipped, ``seized`` the wheel locked (ω = 0,
the tire slides)."""
LEGACY_FAULT_MODES = FAULT_MODES[1:4]
"""The modes the fault randomisation draws by default (its draws unchanged by the later modes)."""

DRIVER_REACTION_S = 1.0
"""The driver's hold after a fault [s] of the heavy-fault ids (:attr:`MotorFaultParams.driver_reaction_s`):
the median perception-reaction time to an unexpected event is ~1.25 s, 0.7-0.75 s when the event is
expected (M. Green, "How long does it take to stop? Methodological analysis of driver
perception-brake times", Transportation Human Factors 2(3), 2000, 195-216); steering reactions to a
felt sudden yaw disturbance are of the same order ("Driver steering reaction time to abrupt-onset
crosswinds, as measured in a moving-base driving simulator", Human Factors 25(1), 1983, 103-116).
1 s is the round value between them: a surprised driver who holds the handwheel before correcting."""


def whole_multiple(value: float, step: float) -> int | None:
    """``value / step`` if it is a whole number ≥ 1 (to 1e-9 relative), else ``None``."""
    ratio = value / step
    k = round(ratio)
    return int(k) if k >= 1 and abs(ratio - k) <= 1e-9 * ratio else None


@dataclass(frozen=True)
class RoadParams:
    """Road friction: true μ(x, y) and the estimate μ̂ that controllers see."""

    kind: str = bounded(choices=("uniform", "split", "segments"))
    mu: float = bounded(ge=MU_MIN, le=MU_MAX)  # see MU_MIN, MU_MAX
    mu_left: float = bounded(ge=0, le=MU_MAX, default=0.0)  # kind split: >= MU_MIN (check); 0 unset
    mu_right: float = bounded(ge=0, le=MU_MAX, default=0.0)  # as mu_left
    segment_starts_m: tuple[float, ...] = bounded(ge=-MAX_LENGTH_M, le=MAX_LENGTH_M, default=())  # stations
    segment_mu: tuple[float, ...] = bounded(ge=MU_MIN, le=MU_MAX, default=())  # as mu
    # lateral position of the μ split: on the road (MAX_ROAD_HALF_WIDTH_M)
    split_line_y_m: float = bounded(ge=-MAX_ROAD_HALF_WIDTH_M, le=MAX_ROAD_HALF_WIDTH_M, default=0.0)
    estimate_scale: float = bounded(ge=0.1, le=3, default=1.0)  # μ̂ = scale μ: a 10x misestimate at most
    estimate_time_constant_s: float = bounded(ge=0, le=60, default=0.0)  # an estimator lag, not an episode

    def check(self) -> list[str]:
        errs = []
        if len(self.segment_starts_m) != len(self.segment_mu):
            errs.append("segment_starts_m and segment_mu must have the same length")
        if any(b <= a for a, b in zip(self.segment_starts_m[:-1], self.segment_starts_m[1:], strict=True)):
            errs.append("segment_starts_m must be strictly increasing")
        if any(not MU_MIN <= m <= MU_MAX for m in self.segment_mu):
            errs.append(f"segment_mu values must be in [{MU_MIN}, {MU_MAX}]")
        if not all(math.isfinite(x) for x in self.segment_starts_m):
            errs.append("segment_starts_m values must be finite")
        if self.kind == "split" and not (self.mu_left >= MU_MIN and self.mu_right >= MU_MIN):
            errs.append(f"kind 'split' needs mu_left and mu_right (both >= {MU_MIN})")
        if self.kind == "segments" and not self.segment_mu:
            errs.append("kind 'segments' needs segment_starts_m and segment_mu")
        return errs


@dataclass(frozen=True)
class PathParams:
    """The reference path: a double lane change (straight entry, lane change, hold, change back,
    straight exit; ``kind: dlc``) or a straight line of ``length_m`` (``kind: straight``, for
    open-loop and straight-line tests: sine with dwell, split-μ launch)."""

    kind: str = bounded(choices=("dlc", "straight"))
    entry_length_m: float = bounded(ge=0, le=MAX_SECTION_M, default=0.0)  # 0: the change starts at once
    change_length_m: float = bounded(ge=1, le=MAX_SECTION_M, default=0.0)   # dlc: required
    hold_length_m: float = bounded(ge=0, le=MAX_SECTION_M, default=0.0)  # 0: a single lane change back
    return_length_m: float = bounded(ge=1, le=MAX_SECTION_M, default=0.0)   # dlc: required
    exit_length_m: float = bounded(ge=1, le=MAX_SECTION_M, default=0.0)     # dlc: required
    # the lane change's offset h (sign: side): on the road (MAX_ROAD_HALF_WIDTH_M)
    lateral_offset_m: float = bounded(ge=-MAX_ROAD_HALF_WIDTH_M, le=MAX_ROAD_HALF_WIDTH_M, default=0.0)
    length_m: float = bounded(ge=1, le=MAX_LENGTH_M, default=0.0)  # straight: required; as change_length_m
    cones: str = bounded(choices=("none", "iso3888_1", "iso3888_2"), default="none")
    vehicle_width_m: float = bounded(ge=0.5, le=3, default=1.8)  # body width: as track_width_m
    # the road edge: >= 1 m, half the narrowest single-lane road (2 m)
    road_half_width_m: float = bounded(ge=1, le=MAX_ROAD_HALF_WIDTH_M, default=6.0)
    # cones 'none': lane = path ± this (violations); >= 0.25 m, half the narrowest body (vehicle_width_m)
    lane_half_width_m: float = bounded(ge=0.25, le=MAX_ROAD_HALF_WIDTH_M, default=1.75)

    _DLC_ONLY = ("entry_length_m", "change_length_m", "hold_length_m", "return_length_m",
                 "exit_length_m", "lateral_offset_m")

    def check(self) -> list[str]:
        if self.kind == "straight":
            if self.length_m <= 0:
                return ["length_m is required for kind 'straight' (> 0)"]
            given = [n for n in self._DLC_ONLY if getattr(self, n) != 0.0]
            if given:
                return [f"{given[0]} is a double-lane-change field: kind 'straight' takes length_m only"]
            if self.cones != "none":
                return [f"cones = {self.cones!r} needs kind 'dlc' (the cone gates stand on its sections)"]
            return []
        if self.length_m != 0.0:
            return ["length_m is the straight path's length: kind 'dlc' is set by its sections"]
        missing = [n for n in ("change_length_m", "return_length_m", "exit_length_m")
                   if getattr(self, n) <= 0]
        if missing:
            return [f"{missing[0]} is required for kind 'dlc' (> 0)"]
        # the ISO 3888 cone gates stand on the straights: sections 1, 3 and 5 must fit there
        sections = {"iso3888_1": (15.0, 25.0, 15.0), "iso3888_2": (12.0, 11.0, 12.0)}.get(self.cones)
        if sections is None:
            return []
        errs = []
        for name, need in zip(("entry_length_m", "hold_length_m", "exit_length_m"), sections,
                              strict=True):
            if getattr(self, name) < need:
                errs.append(f"{name} = {getattr(self, name)} must be >= {need} m for cones "
                            f"{self.cones!r} (the standard's cone section stands on it)")
        return errs


@dataclass(frozen=True)
class SpeedProfileParams:
    """v_ref(t) = v0 until start_time_s, then ramp at accel_mps2 to target."""

    # >= 1 km/h: the 1/v guards of the reference and the MPC (>= 0.1 m/s) hold; see MAX_SPEED_KMH
    initial_kmh: float = bounded(ge=1, le=MAX_SPEED_KMH)
    target_kmh: float = bounded(ge=1, le=MAX_SPEED_KMH)  # as initial_kmh
    accel_mps2: float = bounded(ge=0, le=15)  # 0: constant speed .. 15: beyond any tire (1.5 g)
    start_time_s: float = bounded(ge=0, le=MAX_DURATION_S)  # within the longest episode

    def check(self) -> list[str]:
        if self.target_kmh != self.initial_kmh and self.accel_mps2 == 0.0:
            return [f"accel_mps2 = 0 cannot take the speed from initial_kmh = {self.initial_kmh} to "
                    f"target_kmh = {self.target_kmh}"]
        return []


@dataclass(frozen=True)
class DriverParams:
    """Preview steering (pure-pursuit with understeer compensation) + PI speed control."""

    preview_time_s: float = bounded(ge=0.05, le=5)  # a driver looks 0.5-2 s ahead; 50 ms is none
    # >= 0.5 m (pure pursuit divides by the preview squared); beyond 100 m it sees past the maneuver
    min_preview_m: float = bounded(ge=0.5, le=100)
    # road wheel; a driver reaches ~1 rad/s, the slowest steering ~0.01 rad/s (10 deg/s at the handwheel)
    steering_rate_max_radps: float = bounded(ge=0.01, le=10)
    steering_max_rad: float = bounded(ge=0.01, le=1.0)  # road-wheel lock: 0.6 deg .. 57 deg
    speed_kp_per_s: float = bounded(ge=0, le=100)  # gains beyond 100 /s outrun the 10 ms control step
    speed_ki_per_s2: float = bounded(ge=0, le=100)  # as speed_kp_per_s
    # >= 100 N, 4x the rolling resistance of the lightest car .. ~1 g of the heaviest
    fx_max_n: float = bounded(ge=100, le=100_000)
    fx_min_n: float = bounded(ge=-100_000, le=-100)  # braking: as fx_max_n
    speed_integral_limit_mps2: float = bounded(ge=0, le=20, default=0.5)  # clamp of |k_i ∫e_v| (anti-windup)
    longitudinal: str = bounded(choices=("speed_control", "coast", "full_demand"), default="speed_control")
    """The pedal: ``speed_control`` (PI on the speed profile), ``coast`` (F_x = 0: pedal released,
    as in the sine-with-dwell test) or ``full_demand`` (F_x = ``fx_max_n`` until the profile's
    ``target_kmh``, then speed control: a full-pedal launch)."""


@dataclass(frozen=True)
class SimulationParams:
    """Step sizes and episode length."""

    plant_dt_s: float = bounded(ge=MIN_PLANT_DT_S, le=0.01)  # >= 0.1 ms: see MIN_PLANT_DT_S
    control_dt_s: float = bounded(ge=0.001, le=0.1)  # 1 ms .. 100 ms control periods
    # >= 0.1 s, one control step of the longest control period; see MAX_DURATION_S
    max_duration_s: float = bounded(ge=0.1, le=MAX_DURATION_S)
    # spin-out: >= 1 deg (ordinary cornering runs 2-5 deg) .. 90 deg (sideways)
    sideslip_limit_deg: float = bounded(ge=1, le=90, default=15.0)
    # as sideslip_limit_deg; 180 deg: driving backwards
    heading_error_limit_deg: float = bounded(ge=1, le=180, default=60.0)

    def check(self) -> list[str]:
        k = whole_multiple(self.control_dt_s, self.plant_dt_s)
        if k is None:
            return [f"control_dt_s = {self.control_dt_s} must be an integer multiple of plant_dt_s "
                    f"= {self.plant_dt_s}"]
        if k > MAX_SUBSTEPS:
            return [f"plant_dt_s = {self.plant_dt_s}: control_dt_s / plant_dt_s = {k} plant steps per "
                    f"control step, at most {MAX_SUBSTEPS} (MAX_SUBSTEPS)"]
        steps = self.max_duration_s / self.control_dt_s
        if steps > MAX_STEPS:
            return [f"max_duration_s = {self.max_duration_s}: {steps:.0f} control steps of "
                    f"{self.control_dt_s} s, at most {MAX_STEPS} (MAX_STEPS)"]
        return []

    @property
    def substeps(self) -> int:
        return whole_multiple(self.control_dt_s, self.plant_dt_s)


SCENARIO_FAMILIES = ("path_following", "near_limit", "sine_with_dwell", "split_mu_launch", "motor_fault",
                     "drive_cycle")
"""The names of the registered scenario families (:func:`hubev_gym.criteria.families`, one module
each in :mod:`hubev_gym.families`): the ``family`` field's choices, checked when a file is read.
A plain list, so that the config layer imports no family module; tests/test_scenario_families.py
holds it equal to the registry's names."""
STEERING_KINDS = ("sine_with_dwell", "ramp")
"""``SteeringParams.kind``: the FMVSS No. 126 S7.9 sine with dwell, or a handwheel ramp (the
S7.6 slowly increasing steer; with ``hold_angle_deg``, a ramp-and-hold constant steer)."""
LAST_MEASURING_TIME_AFTER_COS_S = 1.75
"""FMVSS No. 126 S5.2.2: the later yaw-rate measurement, 1.75 s after the completion of steer."""


@dataclass(frozen=True)
class SteeringParams:
    """An open-loop handwheel program (:mod:`hubev_gym.maneuvers.steering`) that replaces the
    driver's steering; the driver still measures station and lateral error and works the pedal.

    ``sine_with_dwell`` (FMVSS No. 126 S7.9, UN R140 Annex 3): δ_sw = A_sw sin(2π f t) to the
    second peak, held there for ``dwell_s``, then the last quarter sine back to zero; A_sw =
    ``amplitude_factor`` × A, A = the handwheel angle of 0.3 g in the slowly increasing steer
    (S7.6): ``reference_angle_deg``, or found on the plant when ``None``
    (:func:`hubev_gym.families.esc.sis.reference_angle_deg`). ``ramp``: δ_sw = ``ramp_rate_deg_per_s`` ×
    (t − start), held at ``hold_angle_deg`` if given. ``direction`` ``left`` steers
    counter-clockwise first (δ > 0, ISO 8855). Road-wheel angle = handwheel / ``steering_ratio``.
    """

    kind: str = bounded(choices=STEERING_KINDS)
    start_time_s: float = bounded(ge=0, le=MAX_DURATION_S)  # beginning of steer (BOS) after the settle
    direction: str = bounded(choices=("left", "right"), default="left")
    steering_ratio: float = bounded(gt=1, le=50, default=16.0)  # handwheel / road-wheel angle
    frequency_hz: float = bounded(ge=0.1, le=5, default=0.7)      # S7.9.1: 0.7 Hz
    dwell_s: float = bounded(ge=0, le=5, default=0.5)           # S7.9.1: 500 ms at the second peak
    # sine_with_dwell: required; 0.1 .. 30 A (the standard's series: 1.5 to 6.5)
    amplitude_factor: float = bounded(ge=0.1, le=30, default=0.0)
    reference_angle_deg: float | None = bounded(ge=0.1, le=300, default=None)  # A; None: SIS on the plant
    # S5.2.2: at least until the last measurement, 1.75 s after the completion of steer
    run_after_completion_s: float = bounded(ge=LAST_MEASURING_TIME_AFTER_COS_S, le=30, default=2.5)
    # S7.6.1: 13.5 deg/s; 0.1 deg/s turns the handwheel once an hour
    ramp_rate_deg_per_s: float = bounded(ge=0.1, le=1000, default=13.5)
    hold_angle_deg: float | None = bounded(ge=0.1, le=720, default=None)  # handwheel: 0.1 deg .. two turns

    def check(self) -> list[str]:
        if self.kind == "sine_with_dwell" and self.amplitude_factor <= 0:
            return ["amplitude_factor: missing required key (kind 'sine_with_dwell' needs it > 0: "
                    "the amplitude in units of A, 1.5 to 6.5 in the standard's series)"]
        if self.kind == "ramp" and self.amplitude_factor != 0.0:
            return ["amplitude_factor is the sine with dwell's: kind 'ramp' takes ramp_rate_deg_per_s "
                    "and hold_angle_deg"]
        return []


@dataclass(frozen=True)
class MotorFaultParams:
    """One motor fails (scenario section ``fault``; docs/design.md §14): from ``time_s`` on, the
    motor of ``wheel`` behaves as ``mode`` says (the plant, :func:`hubev_gym.plant.vehicle._motor`);
    the allocation context announces it ``detection_delay_s`` later
    (:class:`hubev_gym.context.AllocationContext` ``torque_min_nm`` / ``torque_max_nm``), and the
    driver (the path follower, not a handwheel program) holds the handwheel at its angle for
    ``driver_reaction_s`` from ``time_s`` before steering again (:data:`DRIVER_REACTION_S`). The hold
    does not depend on ``mode``: the healthy twin (``mode: none``) of a faulted run holds too, so
    their difference is the fault's. ``mode: none`` (the default) is a healthy car."""

    mode: str = bounded(choices=FAULT_MODES, default="none")
    wheel: str = bounded(choices=WHEELS, default="rl")
    time_s: float = bounded(ge=0, le=MAX_DURATION_S, default=0.0)  # within the longest episode
    # derated: T_lim scaled by this; below 1 % the motor is as good as open (mode open)
    derate_factor: float = bounded(ge=0.01, lt=1, default=0.5)
    detection_delay_s: float = bounded(ge=0, le=10, default=0.0)  # 0: at once .. 10 s: an episode's part
    # the path-following driver holds the handwheel this long from time_s (0: no hold; mode none too)
    driver_reaction_s: float = bounded(ge=0, le=10, default=0.0)
    # the graded score's window after time_s (family motor_fault's fault_window_* metrics; 0: none)
    score_window_s: float = bounded(ge=0, le=10, default=0.0)

    @property
    def wheel_index(self) -> int:
        return WHEELS.index(self.wheel)


BRAKING_MODES = ("motors", "blended")
"""``ScenarioParams.braking``: ``motors`` the allocation's torques go to the motors as they are
(no friction brakes, no regeneration limits beyond the Eq. 10 envelope); ``blended`` the motors
regenerate what the generating envelope, the regeneration cut-off speed and the battery's charge
limit allow, and the friction brakes add the rest of each wheel's braking command
(:mod:`hubev_gym.plant.vehicle`)."""
BATTERY_MODELS = ("ideal", "pack")
"""``ScenarioParams.battery``: ``ideal`` battery energy is the motors' bus energy ∫(Tω + P_loss);
``pack`` the resistive pack of ``VehicleParams.battery`` adds its I²R loss and tracks the SOC."""


@dataclass(frozen=True)
class CycleParams:
    """A standard drive cycle the driver follows (:mod:`hubev_gym.maneuvers.cycle`): it replaces
    the speed profile; the episode ends at the cycle's end."""

    name: str = bounded(choices=("wltc", "udds", "hwfet", "us06"))


@dataclass(frozen=True)
class ScenarioParams:
    """A closed-loop scenario: names of vehicle and controller files plus road, path, driver."""

    name: str = bounded()
    description: str = bounded()
    vehicle: str = bounded()
    controller: str = bounded()
    road: RoadParams = bounded()
    path: PathParams = bounded()
    speed: SpeedProfileParams = bounded()
    driver: DriverParams = bounded()
    simulation: SimulationParams = bounded()
    family: str = bounded(choices=SCENARIO_FAMILIES, default="path_following")
    """The test family: which criteria the episode metrics add (:mod:`hubev_gym.criteria`) and
    how the suite summary groups the scenario."""
    motor_idle_loss: str = bounded(choices=("vehicle",) + IDLE_LOSS_MODELS, default="vehicle")
    """The idle-loss model this scenario runs (replaces the vehicle file's ``motor.idle_loss``
    unless a vehicle override names one; ``vehicle`` keeps it): the paper's scenarios name
    ``ideal-off``, the paper's reading of Eq. 7."""
    fault: MotorFaultParams = bounded(factory=MotorFaultParams)
    """A motor fault (family ``motor_fault``; ``mode: none``, the default, is a healthy car)."""
    braking: str = bounded(choices=BRAKING_MODES, default="motors")
    """Where braking torque goes (:data:`BRAKING_MODES`): ``motors`` for the manoeuvres (their
    pinned numbers), ``blended`` for the drive cycles."""
    battery: str = bounded(choices=BATTERY_MODELS, default="ideal")
    """The battery model (:data:`BATTERY_MODELS`): ``ideal`` for the manoeuvres, ``pack`` for the
    drive cycles."""
    cycle: CycleParams | None = bounded(default=None)
    """A drive cycle the driver follows instead of the speed profile (``None``: the profile)."""
    steering: SteeringParams | None = bounded(default=None)
    """An open-loop handwheel program that replaces the driver's steering (``None``: the driver
    steers); the family ``sine_with_dwell`` needs one of kind ``sine_with_dwell``."""

    def check(self) -> list[str]:
        st = self.steering
        if self.family == "sine_with_dwell":
            if st is None or st.kind != "sine_with_dwell":
                return ["family = 'sine_with_dwell' needs a steering section of kind 'sine_with_dwell'"]
            if self.driver.longitudinal != "coast":
                return [f"driver.longitudinal = {self.driver.longitudinal!r}: the sine with dwell is "
                        "driven with the pedal released (FMVSS No. 126 S7.9.2), use 'coast'"]
        if st is not None and st.kind == "sine_with_dwell":
            end = st.start_time_s + 1.0 / st.frequency_hz + st.dwell_s + st.run_after_completion_s
            if self.simulation.max_duration_s < end:
                return [f"steering.start_time_s + 1 / steering.frequency_hz + steering.dwell_s + "
                        f"steering.run_after_completion_s = {end:.4g} s, the steering program's end, "
                        f"must be <= simulation.max_duration_s = {self.simulation.max_duration_s}"]
        return []


@dataclass(frozen=True)
class Setup:
    """Everything one closed-loop run needs."""

    scenario: ScenarioParams
    vehicle: VehicleParams
    controller: ControllerParams
