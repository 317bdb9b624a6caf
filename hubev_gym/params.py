"""Typed, validated parameter sets built from YAML.

Every parameter lives in a frozen dataclass. One loader (:func:`build`) turns a mapping into
those dataclasses; it rejects unknown keys (suggesting close matches), missing keys, wrong types and
out-of-range values with a :class:`ConfigError` that names where the mapping came from and the
dotted field (``configs/vehicles/x.yaml: chassis.mass_kg = -1.0: must be > 0``). The same loader
validates the environment's options (:mod:`hubev_gym.envs.options`), reward weights, randomisation
ranges and the agents' hyper-parameter files. Units are in the field names (SI inside, ``_kmh`` /
``_deg`` only where a config file is friendlier that way).

Field types the loader knows: ``float`` and ``int`` (bounds ``gt``/``ge``/``lt``/``le``; a bool is
not a number), ``bool``, ``str`` (``choices``), ``X | None``, ``tuple[X, ...]`` and fixed-length
``tuple[X, X]`` (bounds apply to every item), ``dict`` (any mapping, checked by its user), nested
dataclasses, and ``Any`` (anything, checked elsewhere).
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import functools
import importlib.resources
import math
import os
import reprlib
import types
import typing
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

if TYPE_CHECKING:
    from importlib.resources.abc import Traversable

CONFIG_ENV = "HUBEV_CONFIG_DIR"
"""Environment variable naming a folder that replaces the shipped configs (same layout)."""
CONFIG_KINDS = ("vehicles", "controllers", "scenarios", "agents", "suites")
"""The sub-folders of a config folder, one per kind of file (``agents``: ``hubev-train``'s; ``suites``:
``hubev-leaderboard --suite``'s)."""
CONFIG_PACKAGE = "hubev_gym.configs"
"""The resource package of the shipped configs: pyproject.toml maps the top-level ``configs/``
folder to it, so a wheel carries it and an editable install reads the checkout's files."""

GRAVITY_MPS2 = 9.81
IDLE_LOSS_MODELS = ("ideal-off", "induction", "pm", "spinning")
"""What a motor commanded below ``motor.off_torque_threshold_nm`` costs (docs/design.md §5,
:mod:`hubev_gym.plant.motor`): ``ideal-off`` nothing (the paper's reading of Eq. 7, an
idealisation); ``induction`` friction + windage as a drag torque on the wheel; ``pm`` magnet iron
loss + friction + windage as a drag torque, and no switch-off above the back-EMF limit speed;
``spinning`` never off (full no-load loss)."""
MU_MAX = 1.5
"""Largest road friction coefficient accepted anywhere (racing slicks on dry asphalt reach ~1.5)."""
MU_MIN = 0.05
"""The lowest road friction accepted (polished wet ice is ~0.05; below it the car cannot be steered
and the 2-DOF reference's μ g underflows to nothing)."""
WHEELS = ("fl", "fr", "rl", "rr")
"""Wheel order everywhere (index 0..3; docs/design.md §3)."""
MIN_PLANT_DT_S = 1e-4
"""Smallest plant step [s]: 0.1 ms resolves the fastest plant mode (the wheel's slip dynamics,
~5 ms at walking speed) twenty times over; smaller steps only multiply the work per control step."""
MAX_SUBSTEPS = 100
"""Largest number of plant sub-steps per control step (``control_dt_s / plant_dt_s``; 10 in the
shipped scenarios): one env step stays below ~10 ms of compiled work, so a step always returns."""
MAX_DURATION_S = 600.0
"""Longest episode [s] (the shipped scenarios run 8-35 s): ten minutes of manoeuvre."""
MAX_STEPS = 100_000
"""Most control steps per episode (``max_duration_s / control_dt_s``): the time history is
allocated for every step (~50 MB at this count)."""
MAX_SPEED_KMH = 250.0
"""Fastest reference speed [km/h]: above any passenger car's manoeuvring speed (the default
motors' top speed is 189 km/h)."""
MAX_SECTION_M = 2000.0
"""Longest section of a double lane change [m] (the shipped ones are 12-62 m)."""
MAX_LENGTH_M = 10_000.0
"""Longest straight path and farthest road-segment station [m] (the path is sampled every 0.1 m)."""
MAX_ROAD_HALF_WIDTH_M = 50.0
"""Largest lateral distance from the path [m]: offsets, lanes, the road edge (a 100 m wide pad)."""
MAX_ITEMS = 1000
"""Longest list in a configuration (road segments, suites); a longer one is refused before it is
converted."""
MAX_YAML_BYTES = 1_000_000
"""Largest config file read (the shipped ones are below 10 kB)."""
MAX_INT = 2**53
"""Largest integer a config accepts (exact as a float; every integer field has far smaller bounds)."""
REPR_LIMIT = 80
"""Quoted values in error messages are cut to this many characters (:func:`short`)."""
FAULT_MODES = ("none", "open", "stuck", "derated")
"""Motor fault modes (:class:`MotorFaultParams`, docs/design.md §14): ``open`` inverter off (no
electromagnetic torque), ``stuck`` shaft torque held at its value at the fault time, ``derated``
torque limit scaled by ``derate_factor``."""


def whole_multiple(value: float, step: float) -> int | None:
    """``value / step`` if it is a whole number ≥ 1 (to 1e-9 relative), else ``None``."""
    ratio = value / step
    k = round(ratio)
    return int(k) if k >= 1 and abs(ratio - k) <= 1e-9 * ratio else None


class ConfigError(ValueError):
    """A configuration (file, option, override) is invalid; the message names where and the field."""


_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxlist, _REPR.maxtuple, _REPR.maxdict = 3, 8, 8, 8
_REPR.maxstring = _REPR.maxother = _REPR.maxlong = REPR_LIMIT


def short(value: Any) -> str:
    """``repr(value)`` cut to :data:`REPR_LIMIT` characters (``...`` marks the cut); computed by
    :mod:`reprlib`, so a huge value is never formatted in full."""
    text = _REPR.repr(value)
    return text if len(text) <= REPR_LIMIT else text[:REPR_LIMIT - 3] + "..."


def bounded(*, gt: float | None = None, ge: float | None = None, lt: float | None = None,
       le: float | None = None, choices: tuple[str, ...] | None = None,
       renamed: dict[str, str] | None = None, default: Any = dataclasses.MISSING,
       factory: Callable[[], Any] | None = None):
    """A dataclass field with metadata checked by the loader: bounds, string ``choices`` (with
    ``renamed`` old names hinted at) and a ``default`` or a ``factory`` (a fresh mutable default)."""
    meta = {"gt": gt, "ge": ge, "lt": lt, "le": le, "choices": choices, "renamed": renamed or {}}
    if factory is not None:
        return field(default_factory=factory, metadata=meta)
    return field(default=default, metadata=meta)


def bounded_like(cls: type, name: str, default: Any = dataclasses.MISSING) -> Any:
    """A field with the bounds and choices of field ``name`` of dataclass ``cls`` (an option that
    replaces that field is checked, and named, where the user gives it)."""
    meta = next(f.metadata for f in dataclasses.fields(cls) if f.name == name)
    return field(default=default, metadata=dict(meta))


# --------------------------------------------------------------------------------------- vehicle
@dataclass(frozen=True)
class ChassisParams:
    """Rigid body and geometry (paper Table 1 plus what the paper leaves out)."""

    mass_kg: float = bounded(ge=200, le=10_000)  # a quadricycle ~200 kg .. a 10 t light truck
    wheelbase_m: float = bounded(ge=1, le=6)  # a city car ~1.8 m .. a long van ~4.3 m, bus chassis ~6 m
    cg_to_front_axle_m: float = bounded(gt=0, le=6)  # inside the wheelbase (a + b = L, check)
    cg_to_rear_axle_m: float = bounded(gt=0, le=6)  # inside the wheelbase (a + b = L, check)
    track_width_m: float = bounded(ge=0.8, le=3)  # narrow quadricycle .. 2.55 m road-legal width
    cg_height_m: float = bounded(ge=0.1, le=2.5)  # a race car ~0.3 m .. a loaded truck ~2 m
    wheel_radius_m: float = bounded(ge=0.15, le=0.8)  # 10-inch quadricycle wheel .. truck tyre
    yaw_inertia_kgm2: float = bounded(ge=50, le=100_000)  # m k^2 over the mass range, k = 0.5-3 m
    wheel_inertia_kgm2: float = bounded(ge=0.1, le=50)  # bare small wheel .. truck wheel + hub motor
    roll_stiffness_front_share: float = bounded(gt=0, lt=1)
    load_transfer_time_constant_s: float = bounded(gt=0, le=1)

    def check(self) -> list[str]:
        a_b = self.cg_to_front_axle_m + self.cg_to_rear_axle_m
        if abs(a_b - self.wheelbase_m) > 1e-3:
            return [f"cg_to_front_axle_m + cg_to_rear_axle_m = {a_b:.4f} m must equal wheelbase_m "
                    f"= {self.wheelbase_m:.4f} m"]
        return []

    @property
    def static_wheel_loads_n(self) -> tuple[float, float, float, float]:
        """Static vertical loads fl, fr, rl, rr [N]."""
        w = self.mass_kg * GRAVITY_MPS2
        front = 0.5 * w * self.cg_to_rear_axle_m / self.wheelbase_m
        rear = 0.5 * w * self.cg_to_front_axle_m / self.wheelbase_m
        return (front, front, rear, rear)


@dataclass(frozen=True)
class ResistanceParams:
    """Aerodynamic drag and rolling resistance."""

    drag_coefficient: float = bounded(ge=0, le=2)
    frontal_area_m2: float = bounded(gt=0, le=10)
    air_density_kgpm3: float = bounded(gt=0, le=2)
    rolling_resistance_coeff: float = bounded(ge=0, le=0.1)

    @property
    def drag_factor_kgpm(self) -> float:
        """½ ρ C_d A [kg/m]: aerodynamic drag F = drag_factor · v²."""
        return 0.5 * self.air_density_kgpm3 * self.drag_coefficient * self.frontal_area_m2


@dataclass(frozen=True)
class TireParams:
    """Magic-Formula tyre without shifts (Pacejka MF 5.2 naming, road μ as λ_μ).

    Pure slip: F = D sin(C atan(B x - E (B x - atan(B x)))) with D = λ_μ μ_0(F_z) F_z and the slip
    stiffness K = B C D independent of λ_μ (so B = K / (C D)). Combined slip by the MF cosine
    weighting functions G_xα, G_yκ.
    """

    nominal_load_n: float = bounded(ge=500, le=50_000)  # F_z0 of a small car tyre .. a truck tyre
    friction_load_sensitivity: float = bounded(ge=-0.5, le=0)
    long_stiffness_per_load: float = bounded(ge=1, le=100)  # K_x/F_z: measured tyres 10-30
    long_shape_c: float = bounded(gt=1, lt=2)
    long_curvature_e: float = bounded(ge=-10, lt=1)
    lat_stiffness_peak_per_nominal_load: float = bounded(ge=1, le=100)  # p_Ky1: measured 10-30
    lat_stiffness_load_at_peak_factor: float = bounded(ge=0.1, le=10)  # p_Ky2: measured 1-3
    lat_shape_c: float = bounded(gt=1, lt=2)
    lat_curvature_e: float = bounded(ge=-10, lt=1)
    comb_rbx1: float = bounded(gt=0, le=100)  # MF combined-slip factors: measured 1-20
    comb_rbx2: float = bounded(ge=0, le=100)
    comb_rcx1: float = bounded(gt=0, le=10)  # shape factors near 1
    comb_rby1: float = bounded(gt=0, le=100)
    comb_rby2: float = bounded(ge=0, le=100)
    comb_rcy1: float = bounded(gt=0, le=10)
    low_speed_eps_mps: float = bounded(gt=0, le=2)


@dataclass(frozen=True)
class MotorParams:
    """Direct-drive in-wheel motor: Eq. 10 envelope, torque lag and the physical loss model."""

    peak_torque_nm: float = bounded(ge=10, le=10_000)  # a scooter hub motor .. 8x the Pd18's 1250 N m
    max_power_w: float = bounded(ge=1000, le=1_000_000)  # 1 kW .. 1 MW per wheel
    rated_speed_rpm: float = bounded(ge=10, le=30_000)  # direct drive ~100s of rpm; geared up to 20k
    max_speed_rpm: float = bounded(ge=10, le=30_000)  # as rated_speed_rpm (> rated + taper, check)
    overspeed_taper_rpm: float = bounded(gt=0, le=30_000)  # below max_speed_rpm (check)
    torque_time_constant_s: float = bounded(gt=0, le=0.2)
    idle_loss: str = bounded(choices=IDLE_LOSS_MODELS)
    off_torque_threshold_nm: float = bounded(ge=0, le=100)  # a switch-off band, not a torque range
    # pm: no-load back-EMF = bus voltage; no switch-off above (as rated_speed_rpm)
    back_emf_limit_speed_rpm: float = bounded(gt=0, le=30_000)
    copper_loss_w_per_nm2: float = bounded(ge=0, le=1)  # 1: 1.6 MW at 1250 N m, beyond any motor
    iron_loss_w_at_max_speed: float = bounded(ge=0, le=100_000)  # <= 10 % of the largest max_power_w
    iron_loss_speed_exponent: float = bounded(ge=1, le=2)
    friction_loss_w_per_radps: float = bounded(ge=0, le=100)  # 0.5 shipped: 44 W at 100 km/h
    windage_loss_w_per_radps3: float = bounded(ge=0, le=0.01)  # 0.01: 47 kW at 1600 rpm
    field_weakening_loss_w: float = bounded(ge=0, le=100_000)  # <= 10 % of the largest max_power_w
    inverter_idle_loss_w: float = bounded(ge=0, le=10_000)  # 80 W shipped
    inverter_loss_w_per_nm: float = bounded(ge=0, le=100)  # 0.25 shipped: 310 W at peak torque
    map_torque_points: int = bounded(ge=5, le=501)
    map_speed_points: int = bounded(ge=5, le=501)
    map_file: str = bounded()  # a file name in hubev_gym/data/ (no folders)

    def check(self) -> list[str]:
        errs = []
        if not self.map_file.endswith(".npz") or Path(self.map_file).name != self.map_file:
            errs.append(f"map_file = {short(self.map_file)}: must be a file name ending in .npz "
                        "(a map in hubev_gym/data/)")
        p_rated = self.peak_torque_nm * self.rated_speed_rpm * math.pi / 30.0
        if abs(p_rated - self.max_power_w) > 0.01 * self.max_power_w:
            errs.append(f"rated_speed_rpm = {self.rated_speed_rpm}: peak_torque_nm x rated speed = "
                        f"{p_rated:.0f} W must equal max_power_w = {self.max_power_w:.0f} W within 1 % "
                        "(Eq. 10 continuity at n_N)")
        if self.max_speed_rpm <= self.rated_speed_rpm + self.overspeed_taper_rpm:
            errs.append(f"max_speed_rpm = {self.max_speed_rpm} must exceed rated_speed_rpm + "
                        "overspeed_taper_rpm")
        return errs

    @property
    def rated_speed_radps(self) -> float:
        return self.rated_speed_rpm * math.pi / 30.0

    @property
    def back_emf_limit_speed_radps(self) -> float:
        return self.back_emf_limit_speed_rpm * math.pi / 30.0

    @property
    def max_speed_radps(self) -> float:
        return self.max_speed_rpm * math.pi / 30.0

    @property
    def overspeed_taper_radps(self) -> float:
        return self.overspeed_taper_rpm * math.pi / 30.0


@dataclass(frozen=True)
class VehicleParams:
    """A complete vehicle: body, resistances, four identical tyres and motors."""

    name: str = bounded()
    chassis: ChassisParams = bounded()
    resistance: ResistanceParams = bounded()
    tire: TireParams = bounded()
    motor: MotorParams = bounded()


# ------------------------------------------------------------------------------------ controller
@dataclass(frozen=True)
class ReferenceModelParams:
    """2-DOF reference (Eq. 1-6)."""

    cornering_stiffness_front_npr: float = bounded(ge=1000, le=1_000_000)  # axle C: 10-500 kN/rad measured
    cornering_stiffness_rear_npr: float = bounded(ge=1000, le=1_000_000)
    lateral_accel_margin: float = bounded(gt=0, le=1)
    min_speed_mps: float = bounded(ge=0.1, le=10)  # the 1/v guard: 0.1-10 m/s


@dataclass(frozen=True)
class MPCParams:
    """Incremental yaw-moment MPC (Eq. 11-34)."""

    sample_time_s: float = bounded(ge=0.001, le=0.1)  # as simulation.control_dt_s
    prediction_horizon: int = bounded(ge=1, le=200)
    control_horizon: int = bounded(ge=1, le=200)
    weight_sideslip: float = bounded(ge=0, le=1e6)  # QP weights: a ratio beyond 1e15 is lost in float64
    weight_yaw_rate: float = bounded(ge=1e-6, le=1e6)
    weight_increment: float = bounded(ge=1e-15, le=1e6)  # 1e-9 shipped (per (N m)^2)
    yaw_moment_max_nm: float = bounded(ge=1, le=100_000)  # 4 x 10 kN m across a 3 m track
    yaw_moment_increment_max_nm: float = bounded(gt=0, le=100_000)
    discretization: str = bounded(choices=("euler", "exact"))
    min_speed_mps: float = bounded(ge=0.1, le=10)  # the 1/v guard: 0.1-10 m/s
    unconstrained_shortcut: bool = bounded(default=True)

    def check(self) -> list[str]:
        if self.control_horizon > self.prediction_horizon:
            return [f"control_horizon = {self.control_horizon} must be <= prediction_horizon = "
                    f"{self.prediction_horizon} (N_c <= N_p)"]
        return []


@dataclass(frozen=True)
class AllocationParams:
    """Lower layer, torque distribution QP (Eq. 35-48) and the docs/design.md §7 care it needs."""

    wheel_weights: tuple[float, ...] = bounded(gt=0, le=100)  # σ_i of Eq. 39, fl, fr, rl, rr (relative)
    kappa_c_min: float = bounded(ge=0, lt=1)       # floor on κ_c: J strictly convex (unique optimum)
    normalisation: str = bounded(choices=("even_split", "none"))
    loss_eval_min_torque_nm: float = bounded(gt=0, le=1000)  # g_i evaluated at |T| >= this (Eq. 9 at T -> 0)
    loss_coefficient_max_w_per_nm: float = bounded(gt=0, le=10_000)  # |g| clamp; 120 at 1600 rpm shipped
    wheel_load_floor_n: float = bounded(gt=0, le=10_000)  # F_z floor in H (Eq. 39) for a lifted wheel
    solver: str = bounded(choices=("piqp", "daqp"), default="piqp")

    def check(self) -> list[str]:
        if len(self.wheel_weights) != 4 or min(self.wheel_weights) <= 0:
            return [f"wheel_weights = {short(list(self.wheel_weights))}: need four values > 0 (fl, fr, "
                    "rl, rr)"]
        return []


@dataclass(frozen=True)
class PhasePlaneParams:
    """β–β̇ stability region of Eq. 49-54: |β̇ + K_1 A* (β − Δd)| = K_2 B*.

    A*, B* hold on the standard road μ = 1; K_1 = μ̂^p_1 and K_2 = μ̂^p_2 (so K(1) = 1);
    Δd = ``steer_shift`` · δ_f.
    """

    slope_per_s: float = bounded(gt=0, le=100)      # A* (7.3 fitted; no car's yaw mode is 100/s)
    half_width_radps: float = bounded(gt=0, le=10)  # B* (1.375 fitted) [rad/s]
    k1_exponent: float = bounded(ge=0, le=3)        # K_1(μ) = μ^p_1
    k2_exponent: float = bounded(ge=0, le=3)        # K_2(μ) = μ^p_2
    steer_shift: float = bounded(ge=-10, le=10)     # Δd/δ_f [rad/rad] (0.92 fitted)
    coordination_ratio: float = bounded(gt=0, lt=1)  # ξ of Eq. 52
    min_mu: float = bounded(gt=0, le=MU_MAX)        # K_1, K_2 evaluated at μ̂ >= this


@dataclass(frozen=True)
class AntiSlipParams:
    """Anti-slip regulation, Eq. 55-60."""

    slip_target: float = bounded(gt=0, lt=1)   # s_opt
    slip_on: float = bounded(gt=0, lt=1)       # s_on
    slip_off: float = bounded(ge=0, lt=1)      # s_off
    kp_nm: float = bounded(gt=0, le=1e6)       # K_p [N·m per unit slip] (1e4 shipped)
    kd_nms: float = bounded(ge=0, le=1e5)      # K_d [N·m·s per unit slip] (50 shipped)

    def check(self) -> list[str]:
        if not self.slip_off < self.slip_target < self.slip_on:
            return [f"need slip_off < slip_target < slip_on, got {self.slip_off}, {self.slip_target}, "
                    f"{self.slip_on}"]
        return []


@dataclass(frozen=True)
class ControllerParams:
    """The paper's controller: upper layer (reference model, MPC) and lower layer (allocation QP,
    phase-plane weight, anti-slip regulation)."""

    name: str = bounded()
    reference_model: ReferenceModelParams = bounded()
    mpc: MPCParams = bounded()
    allocation: AllocationParams = bounded()
    phase_plane: PhasePlaneParams = bounded()
    anti_slip: AntiSlipParams = bounded()


# -------------------------------------------------------------------------------------- scenario
@dataclass(frozen=True)
class RoadParams:
    """Road friction: true μ(x, y) and the estimate μ̂ that controllers see."""

    kind: str = bounded(choices=("uniform", "split", "segments"))
    mu: float = bounded(ge=MU_MIN, le=MU_MAX)
    mu_left: float = bounded(ge=0, le=MU_MAX, default=0.0)
    mu_right: float = bounded(ge=0, le=MU_MAX, default=0.0)
    segment_starts_m: tuple[float, ...] = bounded(ge=-MAX_LENGTH_M, le=MAX_LENGTH_M, default=())
    segment_mu: tuple[float, ...] = bounded(gt=0, le=MU_MAX, default=())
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
    entry_length_m: float = bounded(ge=0, le=MAX_SECTION_M, default=0.0)
    change_length_m: float = bounded(ge=1, le=MAX_SECTION_M, default=0.0)   # dlc: required
    hold_length_m: float = bounded(ge=0, le=MAX_SECTION_M, default=0.0)
    return_length_m: float = bounded(ge=1, le=MAX_SECTION_M, default=0.0)   # dlc: required
    exit_length_m: float = bounded(ge=1, le=MAX_SECTION_M, default=0.0)     # dlc: required
    lateral_offset_m: float = bounded(ge=-MAX_ROAD_HALF_WIDTH_M, le=MAX_ROAD_HALF_WIDTH_M, default=0.0)
    length_m: float = bounded(gt=0, le=MAX_LENGTH_M, default=0.0)  # straight: required
    cones: str = bounded(choices=("none", "iso3888_1", "iso3888_2"), default="none")
    vehicle_width_m: float = bounded(ge=0.5, le=3, default=1.8)  # body width: as track_width_m
    road_half_width_m: float = bounded(gt=0, le=MAX_ROAD_HALF_WIDTH_M, default=6.0)
    # cones 'none': lane = path ± this (violations)
    lane_half_width_m: float = bounded(gt=0, le=MAX_ROAD_HALF_WIDTH_M, default=1.75)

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

    initial_kmh: float = bounded(gt=0, le=MAX_SPEED_KMH)  # see MAX_SPEED_KMH
    target_kmh: float = bounded(gt=0, le=MAX_SPEED_KMH)
    accel_mps2: float = bounded(ge=0, le=15)
    start_time_s: float = bounded(ge=0, le=MAX_DURATION_S)  # within the longest episode

    def check(self) -> list[str]:
        if self.target_kmh != self.initial_kmh and self.accel_mps2 == 0.0:
            return [f"accel_mps2 = 0 cannot take the speed from initial_kmh = {self.initial_kmh} to "
                    f"target_kmh = {self.target_kmh}"]
        return []


@dataclass(frozen=True)
class DriverParams:
    """Preview steering (pure-pursuit with understeer compensation) + PI speed control."""

    preview_time_s: float = bounded(gt=0, le=5)
    min_preview_m: float = bounded(gt=0, le=100)  # a preview beyond 100 m sees past the manoeuvre
    steering_rate_max_radps: float = bounded(gt=0, le=10)  # road wheel; a driver reaches ~1 rad/s
    steering_max_rad: float = bounded(gt=0, le=1.0)
    speed_kp_per_s: float = bounded(ge=0, le=100)  # gains beyond 100 /s outrun the 10 ms control step
    speed_ki_per_s2: float = bounded(ge=0, le=100)
    fx_max_n: float = bounded(gt=0, le=100_000)  # ~1 g of the heaviest car
    fx_min_n: float = bounded(ge=-100_000, lt=0)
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
    max_duration_s: float = bounded(gt=0, le=MAX_DURATION_S)  # see MAX_DURATION_S
    sideslip_limit_deg: float = bounded(gt=0, le=90, default=15.0)
    heading_error_limit_deg: float = bounded(gt=0, le=180, default=60.0)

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


SCENARIO_FAMILIES = ("path_following", "near_limit", "sine_with_dwell", "split_mu_launch", "motor_fault")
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
    amplitude_factor: float = bounded(gt=0, le=30, default=0.0)  # sine_with_dwell: required
    reference_angle_deg: float | None = bounded(ge=0.1, le=300, default=None)  # A; None: SIS on the plant
    run_after_completion_s: float = bounded(ge=LAST_MEASURING_TIME_AFTER_COS_S, le=30, default=2.5)
    ramp_rate_deg_per_s: float = bounded(gt=0, le=1000, default=13.5)  # S7.6.1: 13.5 deg/s
    hold_angle_deg: float | None = bounded(gt=0, le=720, default=None)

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
    (:class:`hubev_gym.context.AllocationContext` ``torque_min_nm`` / ``torque_max_nm``).
    ``mode: none`` (the default) is a healthy car."""

    mode: str = bounded(choices=FAULT_MODES, default="none")
    wheel: str = bounded(choices=WHEELS, default="rl")
    time_s: float = bounded(ge=0, le=MAX_DURATION_S, default=0.0)  # within the longest episode
    derate_factor: float = bounded(gt=0, lt=1, default=0.5)   # derated: T_lim scaled by this
    detection_delay_s: float = bounded(ge=0, le=10, default=0.0)

    @property
    def wheel_index(self) -> int:
        return WHEELS.index(self.wheel)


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


# ---------------------------------------------------------------------------------------- loader
_BOUNDS = (("gt", float.__gt__, ">"), ("ge", float.__ge__, ">="), ("lt", float.__lt__, "<"),
           ("le", float.__le__, "<="))


def _join(where: str, name: str) -> str:
    """Label of field ``name`` under ``where``: ``x.yaml: name`` below a file (ends in ``:``),
    ``HubEVEnv option name`` below a phrase (ends in a space), ``parent.name`` below a field."""
    if not where or where.endswith(" "):
        return f"{where}{name}"
    return f"{where} {name}" if where.endswith(":") else f"{where}.{name}"


def unknown_key(where: str, key: Any, known: Iterable[str]) -> ConfigError:
    """The error for an unknown ``key`` under ``where``: close matches first, then every known key."""
    known = list(known)
    text = str(key) if isinstance(key, str) and len(key) <= REPR_LIMIT else short(key)
    close = difflib.get_close_matches(text, known, n=3)
    hint = f"did you mean {' or '.join(map(repr, close))}? " if close else ""
    return ConfigError(f"{_join(where, text)}: unknown key ({hint}known: {', '.join(known)})")


def _check_value(value: Any, shown: Any, meta: dict, where: str) -> None:
    """Bounds and choices of one converted ``value`` (``shown`` as given); tuples item by item."""
    if value is None:
        return
    if isinstance(value, tuple):
        for i, (item, given) in enumerate(zip(value, shown, strict=True)):
            _check_value(item, given, meta, f"{where}[{i}]")
        return
    choices = meta.get("choices")
    if choices is not None and value not in choices:
        new = meta.get("renamed", {}).get(value)
        hint = f" ({short(value)} is called {short(new)})" if new else ""
        raise ConfigError(f"{where} = {short(shown)}: must be one of {list(choices)}{hint}")
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if not math.isfinite(value):
            raise ConfigError(f"{where} = {short(shown)}: must be finite")
        for key, ok, text in _BOUNDS:
            bound = meta.get(key)
            if bound is not None and not ok(float(value), float(bound)):
                raise ConfigError(f"{where} = {short(shown)}: must be {text} {bound}")


def _convert(tp: Any, value: Any, where: str) -> Any:
    """``value`` as type ``tp`` (lists become tuples, ints floats), or a ConfigError naming ``where``."""
    origin = typing.get_origin(tp)
    if tp is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]  # only ``X | None``
        return _convert(inner, value, where)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: expected a mapping, got {type(value).__name__}")
        return build(tp, value, where=where)
    if tp is dict or origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{where} = {short(value)}: expected a mapping")
        return value
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where} = {short(value)}: expected a list")
        if len(value) > MAX_ITEMS:
            raise ConfigError(f"{where}: a list of {len(value)} items, at most {MAX_ITEMS}")
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            args = (args[0],) * len(value)
        elif len(value) != len(args):
            raise ConfigError(f"{where} = {short(list(value))}: expected a list of {len(args)}")
        return tuple(_convert(a, v, f"{where}[{i}]")
                     for i, (a, v) in enumerate(zip(args, value, strict=True)))
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where} = {short(value)}: expected true or false")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where} = {short(value)}: expected a number")
        try:
            return float(value)
        except OverflowError:  # an int beyond float range
            raise ConfigError(f"{where} = {short(value)}: must be finite") from None
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where} = {short(value)}: expected an integer")
        if abs(value) > MAX_INT:
            raise ConfigError(f"{where} = {short(value)}: must be <= {MAX_INT} in magnitude")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where} = {short(value)}: expected a string")
        return value
    raise TypeError(f"unsupported field type {tp!r} at {where}")


def check_value(tp: Any, value: Any, where: str, **meta: Any) -> Any:
    """One value outside a dataclass: converted to ``tp`` and checked against ``meta`` (the
    keywords of ``_f``: bounds, ``choices``); ``where`` is the full label of the value."""
    converted = _convert(tp, value, where)
    _check_value(converted, value, meta, where)
    return converted


@functools.cache
def type_hints(cls: type) -> dict[str, Any]:
    """``typing.get_type_hints(cls)``, resolved once per class (a randomised env rebuilds its setup,
    dozens of dataclasses, every episode: resolving the string annotations was a third of that)."""
    return typing.get_type_hints(cls)


def build(cls: type, data: dict, where: str = "") -> Any:
    """Build dataclass ``cls`` from mapping ``data``; errors name ``where`` and the dotted field.

    ``where`` labels the mapping: a file ``x.yaml:`` (``x.yaml: a.b``), a parent field
    ``reward`` (``reward.a``) or a phrase ending in a space ``HubEVEnv option `` (``HubEVEnv
    option a``). A message of ``cls.check()`` that starts with a field name is reported at that
    field (``x.yaml: mpc.control_horizon = 30 must be ...``).
    """
    if not isinstance(data, dict):
        raise ConfigError(f"{where.rstrip(': ') or cls.__name__}: expected a mapping, got "
                          f"{type(data).__name__}")
    hints = type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = [key for key in data if key not in fields]
    if unknown:
        raise unknown_key(where, unknown[0], fields)
    kwargs = {}
    for name, f in fields.items():
        loc = _join(where, name)
        if name not in data:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ConfigError(f"{loc}: missing required key")
            continue
        value = _convert(hints[name], data[name], loc)
        _check_value(value, data[name], f.metadata, loc)
        kwargs[name] = value
    obj = cls(**kwargs)
    errors = obj.check() if hasattr(obj, "check") else []
    if errors:
        first = errors[0]
        if first.split(" ", 1)[0] in fields:
            raise ConfigError(_join(where, first))
        label = where.rstrip(": ")
        raise ConfigError(f"{label}: {first}" if label else first)
    return obj


def field_defaults(cls: type) -> dict[str, Any]:
    """``{name: default}`` of every field of dataclass ``cls`` with a default (a factory's fresh value)."""
    out = {}
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            out[f.name] = f.default
        elif f.default_factory is not dataclasses.MISSING:
            out[f.name] = f.default_factory()
    return out


def as_dict(obj: Any) -> dict[str, Any]:
    """Fields of dataclass instance ``obj`` as a shallow ``{name: value}`` (values not copied)."""
    return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}


def config_dir() -> Path | Traversable:
    """The config folder in use: ``$HUBEV_CONFIG_DIR`` if set, else the shipped configs.

    The shipped configs are the resource package :data:`CONFIG_PACKAGE`, read with
    :mod:`importlib.resources` (a real directory for a wheel or an editable install). A source
    checkout put on ``sys.path`` without installing it (or an editable install made before the
    package mapping existed) cannot import that package; it reads the checkout's ``configs/``, the
    same files. The environment variable is read at every call (no state to reset).
    """
    override = os.environ.get(CONFIG_ENV)
    if override:
        path = Path(override).expanduser().absolute()
        if not path.is_dir():
            raise ConfigError(f"${CONFIG_ENV} = {override!r}: {path} is not a directory "
                              f"(it must hold the folders {', '.join(f'{k}/' for k in CONFIG_KINDS)})")
        return path
    try:
        return importlib.resources.files(CONFIG_PACKAGE)
    except ModuleNotFoundError:
        checkout = Path(__file__).resolve().parent.parent
        if (checkout / "pyproject.toml").is_file() and (checkout / "configs" / "__init__.py").is_file():
            return checkout / "configs"
        raise ConfigError(f"the shipped configs (package {CONFIG_PACKAGE}) are not installed: "
                          f"reinstall hubev-gym, or set ${CONFIG_ENV}") from None


def _kind_dir(kind: str) -> Path | Traversable:
    if kind not in CONFIG_KINDS:
        raise ValueError(f"unknown config kind {kind!r} (one of {', '.join(CONFIG_KINDS)})")
    folder = config_dir() / kind
    if not folder.is_dir():
        if os.environ.get(CONFIG_ENV):
            raise ConfigError(f"${CONFIG_ENV} = {os.environ[CONFIG_ENV]!r}: no folder {folder} (the "
                              f"override replaces the shipped configs and needs their layout: "
                              f"{', '.join(f'{k}/' for k in CONFIG_KINDS)})")
        raise ConfigError(f"{folder}: the shipped {kind} configs are missing (a broken install?)")
    return folder


def config_names(kind: str) -> list[str]:
    """Sorted names of the ``kind`` files in :func:`config_dir` (``config_names("scenarios")``)."""
    return sorted(p.name[:-len(".yaml")] for p in _kind_dir(kind).iterdir()
                  if p.name.endswith(".yaml") and p.is_file())


def config_file(kind: str, name: str) -> Path | Traversable:
    """``<config_dir()>/<kind>/<name>.yaml`` (it need not exist)."""
    return _kind_dir(kind) / f"{name}.yaml"


def _resolve(kind: str, name_or_path: str | Path) -> Path | Traversable:
    """The file of a config name or path; ConfigError naming the kind (``scenario '...'``) when
    there is none, also for a name the file system refuses (too long, a NUL byte)."""
    what = kind[:-1]
    try:
        p = Path(name_or_path)
        if p.suffix in (".yaml", ".yml"):
            if not p.is_file():
                raise ConfigError(f"{what} {short(str(p))}: no such file")
            return p
        candidate = config_file(kind, str(name_or_path))
        found = candidate.is_file()
    except (OSError, ValueError) as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(f"{what} {short(str(name_or_path))}: not a usable file name "
                          f"({type(exc).__name__}: {short(str(exc))})") from None
    if not found:
        raise ConfigError(f"unknown {what} {short(name_or_path)} "
                          f"(known: {', '.join(config_names(kind))})")
    return candidate


_YAML_CACHE: dict[Path, tuple[int, int, dict]] = {}


class _NoAliasLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses aliases (``*name``): a config file has no use for them, and
    nested aliases expand exponentially (an "alias bomb" of a few lines is gigabytes of data)."""

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise yaml.composer.ComposerError(
                None, None, f"found the alias *{short(event.anchor)[1:-1]}: aliases (and anchors) "
                "are not accepted in config files, write the value out", event.start_mark)
        return super().compose_node(parent, index)


def parse_yaml(text: str, where: str) -> Any:
    """``text`` parsed as YAML by the safe loader without aliases (:class:`_NoAliasLoader`), at most
    :data:`MAX_YAML_BYTES` long; a ConfigError naming ``where`` (the file) otherwise."""
    if len(text) > MAX_YAML_BYTES:
        raise ConfigError(f"{where}: {len(text)} characters, at most {MAX_YAML_BYTES} in a config file")
    try:
        return yaml.load(text, Loader=_NoAliasLoader)  # noqa: S506 (a SafeLoader)
    except yaml.YAMLError as exc:
        detail = str(exc)
        if len(detail) > 400:
            detail = detail[:397] + "..."
        raise ConfigError(f"{where}: not valid YAML ({detail})") from exc


def read_yaml(path: Path | Traversable) -> dict:
    """Parse a mapping (:func:`parse_yaml`: safe, no aliases, bounded size), errors naming the file.

    Parsed files are cached by (path, modification time, size) and returned as deep copies:
    randomised environments rebuild their setup every episode, and parsing is most of that cost.
    (A resource that is not a file-system path, e.g. inside a zip, is parsed every time.)
    """
    key = None
    if isinstance(path, Path):
        st = path.stat()
        key = (st.st_mtime_ns, st.st_size)
        hit = _YAML_CACHE.get(path)
        if hit is not None and hit[:2] == key:
            return copy.deepcopy(hit[2])
    if key is not None and key[1] > MAX_YAML_BYTES:
        raise ConfigError(f"{path}: {key[1]} bytes, at most {MAX_YAML_BYTES} in a config file")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    data = parse_yaml(text, str(path))
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: top level must be a mapping")
    if key is not None:
        _YAML_CACHE[path] = (*key, data)
    return copy.deepcopy(data)


def check_overrides(cls: type, overrides: Any, where: str) -> None:
    """Every value of ``overrides`` (some fields of dataclass ``cls``, nested mappings for nested
    dataclasses) converted and checked against its field, errors naming ``where`` and the dotted
    field the caller wrote (``HubEVEnv option scenario_overrides.simulation.plant_dt_s``).
    Missing keys and checks between fields are left to :func:`build` of the merged mapping."""
    if not isinstance(overrides, dict):
        raise ConfigError(f"{where} = {short(overrides)}: expected a mapping")
    hints = type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key, value in overrides.items():
        if key not in fields:
            raise unknown_key(where, key, fields)
        loc = _join(where, key)
        tp = inner = hints[key]
        if typing.get_origin(tp) in (typing.Union, types.UnionType):
            (inner,) = [a for a in typing.get_args(tp) if a is not type(None)]
        if dataclasses.is_dataclass(inner) and isinstance(value, dict):
            check_overrides(inner, value, loc)
        elif dataclasses.is_dataclass(inner):
            _convert(tp, value, loc)  # None where allowed, else "expected a mapping"
        else:
            _check_value(_convert(tp, value, loc), value, fields[key].metadata, loc)


def load(cls: type, kind: str, name_or_path: str | Path, overrides: dict | None = None,
         labels: tuple[str, str] | None = None) -> Any:
    """Load ``<config_dir()>/<kind>/<name>.yaml`` (or a path) into ``cls``, deep-merging
    ``overrides``.

    ``labels`` = (``where``, ``who``) name the overrides by what the caller gave: each override
    value is checked first (:func:`check_overrides`, errors at ``where`` + dotted field), and an
    error of the merged mapping (a check between fields) is reported as ``who (on <file>): ...``
    unless the file alone has it (then it is the file's error). Without ``labels`` every error
    names the file and the merged field.
    """
    path = _resolve(kind, name_or_path)
    data = read_yaml(path)
    if not overrides:
        return build(cls, data, where=f"{path}:")
    if labels is not None:
        check_overrides(cls, overrides, labels[0])
    try:
        return build(cls, merge(data, overrides), where=f"{path}:")
    except ConfigError as exc:
        if labels is None:
            raise
        build(cls, data, where=f"{path}:")  # the file's own error, if it has one
        text, prefix = str(exc), f"{path}: "
        raise ConfigError(f"{labels[1]} (on {path}): "
                          f"{text[len(prefix):] if text.startswith(prefix) else text}") from None


def merge(base: dict, overrides: dict) -> dict:
    """Deep-merge ``overrides`` into a copy of ``base`` (nested mappings merge, others replace)."""
    out = dict(base)
    for key, value in overrides.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = value
    return out


def load_vehicle(name: str | Path = "default", overrides: dict | None = None,
                 labels: tuple[str, str] | None = None) -> VehicleParams:
    return load(VehicleParams, "vehicles", name, overrides, labels)


def load_controller(name: str | Path = "default", overrides: dict | None = None,
                    labels: tuple[str, str] | None = None) -> ControllerParams:
    return load(ControllerParams, "controllers", name, overrides, labels)


def load_scenario(name: str | Path, overrides: dict | None = None,
                  vehicle_overrides: dict | None = None,
                  controller_overrides: dict | None = None,
                  labels: dict[str, tuple[str, str]] | None = None) -> Setup:
    """Load a scenario and the vehicle and controller files it names.

    The motor's idle-loss model is, in order of precedence: ``vehicle_overrides["motor"]
    ["idle_loss"]``, the scenario's ``motor_idle_loss``, the vehicle file's ``motor.idle_loss``.
    ``labels`` (keys ``scenario``, ``vehicle``, ``controller``) name each overrides mapping as the
    caller gave it (:func:`load`).
    """
    labels = labels or {}
    scenario = load(ScenarioParams, "scenarios", name, overrides, labels.get("scenario"))
    vehicle = load_vehicle(scenario.vehicle, vehicle_overrides, labels.get("vehicle"))
    explicit = isinstance((vehicle_overrides or {}).get("motor"), dict) and \
        "idle_loss" in vehicle_overrides["motor"]
    if scenario.motor_idle_loss != "vehicle" and not explicit:
        vehicle = dataclasses.replace(vehicle, motor=dataclasses.replace(
            vehicle.motor, idle_loss=scenario.motor_idle_loss))
    return Setup(scenario=scenario, vehicle=vehicle,
                 controller=load_controller(scenario.controller, controller_overrides,
                                            labels.get("controller")))
