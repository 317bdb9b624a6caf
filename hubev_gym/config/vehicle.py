"""The vehicle file's schema (``configs/vehicles/*.yaml``): chassis, resistances, tire,
motor, and the motor's idle-loss models."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from hubev_gym.config.errors import short
from hubev_gym.config.fields import bounded
from hubev_gym.config.limits import GRAVITY_MPS2

IDLE_LOSS_MODELS = ("ideal-off", "induction", "pm", "spinning")
"""What a motor commanded below ``motor.off_torque_threshold_nm`` costs (docs/design.md §5,
:mod:`hubev_gym.plant.motor`): ``ideal-off`` nothing (the paper's reading of Eq. 7, an
idealisation); ``induction`` friction + windage as a drag torque on the wheel; ``pm`` magnet iron
loss + friction + windage as a drag torque, and no switch-off above the back-EMF limit speed;
``spinning`` never off (full no-load loss)."""


@dataclass(frozen=True)
class ChassisParams:
    """Rigid body and geometry (paper Table 1 plus what the paper leaves out)."""

    mass_kg: float = bounded(ge=200, le=10_000)  # a quadricycle ~200 kg .. a 10 t light truck
    wheelbase_m: float = bounded(ge=1, le=6)  # a city car ~1.8 m .. a long van ~4.3 m, bus chassis ~6 m
    # inside the wheelbase (a + b = L, check); >= 0.1 m: 90 % of the load on one axle at L = 1 m
    # (rear-engined cars carry ~60 %); a CG on an axle leaves the other wheels no load
    cg_to_front_axle_m: float = bounded(ge=0.1, le=6)
    cg_to_rear_axle_m: float = bounded(ge=0.1, le=6)  # as cg_to_front_axle_m
    track_width_m: float = bounded(ge=0.8, le=3)  # narrow quadricycle .. 2.55 m road-legal width
    cg_height_m: float = bounded(ge=0.1, le=2.5)  # a race car ~0.3 m .. a loaded truck ~2 m
    wheel_radius_m: float = bounded(ge=0.15, le=0.8)  # 10-inch quadricycle wheel .. truck tire
    yaw_inertia_kgm2: float = bounded(ge=50, le=100_000)  # m k^2 over the mass range, k = 0.5-3 m
    wheel_inertia_kgm2: float = bounded(ge=0.1, le=50)  # bare small wheel .. truck wheel + hub motor
    # an anti-roll bar on one axle only still leaves the other axle's springs >= 5 % of the roll stiffness
    roll_stiffness_front_share: float = bounded(ge=0.05, le=0.95)
    # the body's roll/pitch lag: 10 ms (16 Hz, above wheel hop) .. 1 s (a soft motor home)
    load_transfer_time_constant_s: float = bounded(ge=0.01, le=1)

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

    drag_coefficient: float = bounded(ge=0, le=2)  # 0: no drag (a test) .. 2: a flat plate
    frontal_area_m2: float = bounded(ge=0.5, le=10)  # a velomobile ~0.5 m^2 .. a bus ~8 m^2
    air_density_kgpm3: float = bounded(ge=0.5, le=2)  # 0.66 at the highest road (5.8 km) .. 1.5 at -40 degC
    rolling_resistance_coeff: float = bounded(ge=0, le=0.1)  # 0: none (a test) .. 0.1: soft sand

    @property
    def drag_factor_kgpm(self) -> float:
        """½ ρ C_d A [kg/m]: aerodynamic drag F = drag_factor · v²."""
        return 0.5 * self.air_density_kgpm3 * self.drag_coefficient * self.frontal_area_m2


@dataclass(frozen=True)
class TireParams:
    """Magic-Formula tire without shifts (Pacejka MF 5.2 naming, road μ as λ_μ).

    Pure slip: F = D sin(C atan(B x - E (B x - atan(B x)))) with D = λ_μ μ_0(F_z) F_z and the slip
    stiffness K = B C D independent of λ_μ (so B = K / (C D)). Combined slip by the MF cosine
    weighting functions G_xα, G_yκ.
    """

    nominal_load_n: float = bounded(ge=500, le=50_000)  # F_z0 of a small car tire .. a truck tire
    friction_load_sensitivity: float = bounded(ge=-0.5, le=0)  # p_Dx2: measured -0.2 .. 0 per unit load
    long_stiffness_per_load: float = bounded(ge=1, le=100)  # K_x/F_z: measured tires 10-30
    long_shape_c: float = bounded(gt=1, lt=2)  # C of the MF: 1 < C < 2 makes a peak and a fall (1.65 typical)
    long_curvature_e: float = bounded(ge=-10, lt=1)  # E < 1 keeps the MF curve single-valued
    lat_stiffness_peak_per_nominal_load: float = bounded(ge=1, le=100)  # p_Ky1: measured 10-30
    lat_stiffness_load_at_peak_factor: float = bounded(ge=0.1, le=10)  # p_Ky2: measured 1-3
    lat_shape_c: float = bounded(gt=1, lt=2)  # as long_shape_c (1.3 typical)
    lat_curvature_e: float = bounded(ge=-10, lt=1)  # as long_curvature_e
    # MF combined-slip factors: measured 1-20; 0.1 leaves the slips all but uncoupled
    comb_rbx1: float = bounded(ge=0.1, le=100)
    comb_rbx2: float = bounded(ge=0, le=100)  # as comb_rbx1 (0: no slip dependence)
    comb_rcx1: float = bounded(ge=0.1, le=10)  # shape factors near 1 (measured 0.9-1.2)
    comb_rby1: float = bounded(ge=0.1, le=100)  # as comb_rbx1
    comb_rby2: float = bounded(ge=0, le=100)  # as comb_rbx2
    comb_rcy1: float = bounded(ge=0.1, le=10)  # as comb_rcx1
    # ε_v of Eq. 55, the slip's low-speed guard: 1 cm/s .. 2 m/s (0.1 shipped)
    low_speed_eps_mps: float = bounded(ge=0.01, le=2)


@dataclass(frozen=True)
class MotorParams:
    """Direct-drive in-wheel motor: Eq. 10 envelope, torque lag and the physical loss model."""

    peak_torque_nm: float = bounded(ge=10, le=10_000)  # a scooter hub motor .. 8x the Pd18's 1250 N m
    max_power_w: float = bounded(ge=1000, le=1_000_000)  # 1 kW .. 1 MW per wheel
    rated_speed_rpm: float = bounded(ge=10, le=30_000)  # direct drive ~100s of rpm; geared up to 20k
    max_speed_rpm: float = bounded(ge=10, le=30_000)  # as rated_speed_rpm (> rated + taper, check)
    # below max_speed_rpm (check); >= 1 rpm: the envelope's slope T_peak / taper stays finite
    overspeed_taper_rpm: float = bounded(ge=1, le=30_000)
    # current loop + inverter lag: 1 ms (a 1 kHz loop, the fastest drives) .. 200 ms
    torque_time_constant_s: float = bounded(ge=0.001, le=0.2)
    idle_loss: str = bounded(choices=IDLE_LOSS_MODELS)
    off_torque_threshold_nm: float = bounded(ge=0, le=100)  # a switch-off band, not a torque range
    # pm: no-load back-EMF = bus voltage; no switch-off above (as rated_speed_rpm)
    back_emf_limit_speed_rpm: float = bounded(ge=10, le=30_000)
    copper_loss_w_per_nm2: float = bounded(ge=0, le=1)  # 1: 1.6 MW at 1250 N m, beyond any motor
    iron_loss_w_at_max_speed: float = bounded(ge=0, le=100_000)  # <= 10 % of the largest max_power_w
    iron_loss_speed_exponent: float = bounded(ge=1, le=2)  # hysteresis ~ω .. eddy currents ~ω²
    friction_loss_w_per_radps: float = bounded(ge=0, le=100)  # 0.5 shipped: 44 W at 100 km/h
    windage_loss_w_per_radps3: float = bounded(ge=0, le=0.01)  # 0.01: 47 kW at 1600 rpm
    field_weakening_loss_w: float = bounded(ge=0, le=100_000)  # <= 10 % of the largest max_power_w
    inverter_idle_loss_w: float = bounded(ge=0, le=10_000)  # 80 W shipped
    inverter_loss_w_per_nm: float = bounded(ge=0, le=100)  # 0.25 shipped: 310 W at peak torque
    map_torque_points: int = bounded(ge=5, le=501)  # loss-map grid: 5 .. 501 (a 1001 x 501 map, 4 MB)
    map_speed_points: int = bounded(ge=5, le=501)  # as map_torque_points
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
class BrakeParams:
    """Hydraulic friction brakes and the regeneration limits of the blending stage
    (:mod:`hubev_gym.plant.vehicle`, ``ScenarioParams.braking``)."""

    # per axle (both wheels): a mid-size car's discs give ~1.1 g at the wheels with the usual
    # ~70/30 split (m g R = 4850 N m for 1580 kg at R = 0.313 m); 100 N m .. a truck's 50 kN m
    max_torque_front_axle_nm: float = bounded(ge=100, le=50_000, default=3600.0)
    max_torque_rear_axle_nm: float = bounded(ge=100, le=50_000, default=1600.0)  # the same range
    # first-order lag of the brake pressure (torque): 70 ms, the middle of the 50-100 ms that
    # first-order models of a hydraulic brake's pressure build-up use; 5 ms .. 0.5 s
    pressure_time_constant_s: float = bounded(ge=0.005, le=0.5, default=0.07)
    # below this wheel speed the motors do not regenerate (EVs blend to friction near standstill)
    regen_cutoff_speed_kmh: float = bounded(ge=0, le=50, default=5.0)
    # regeneration fades in linearly from the cut-off to this speed (>= the cut-off, check)
    regen_full_speed_kmh: float = bounded(ge=0, le=100, default=10.0)

    def check(self) -> list[str]:
        if self.regen_full_speed_kmh < self.regen_cutoff_speed_kmh:
            return [f"regen_full_speed_kmh = {self.regen_full_speed_kmh} must be >= regen_cutoff_speed_kmh "
                    f"= {self.regen_cutoff_speed_kmh}"]
        return []


@dataclass(frozen=True)
class BatteryParams:
    """A resistive traction pack (``ScenarioParams.battery: pack``): open-circuit voltage over
    state of charge, an internal resistance and a charge-power limit.

    Default: 96 NMC cells in series (a 400 V class pack of ~60 kWh, 165 Ah): the cell's OCV at
    SOC 0, 10, ..., 100 % is a representative NMC curve (3.0 .. 4.2 V, the shape of published
    NMC OCV tables, e.g. the ``OCV(SOC)`` of Plett, Battery Management Systems vol. 1, ch. 2),
    times 96; R = 0.1 Ω for the pack (~3 mΩ cells of ~55 Ah, 96 in series and 3 in parallel:
    96 × 3 mΩ / 3 ≈ 0.1 Ω); the charge limit 60 kW (~1C regeneration)."""

    capacity_ah: float = bounded(ge=1, le=2000, default=165.0)  # a 1 Ah scooter pack .. a bus
    # SOC grid 0, 10, ..., 100 % (11 values, increasing), pack open-circuit voltage [V]
    ocv_v: tuple[float, ...] = bounded(ge=1, le=2000, default=(
        288.0, 331.2, 341.8, 348.5, 353.3, 358.1, 366.7, 376.3, 386.9, 393.6, 403.2))
    internal_resistance_ohm: float = bounded(ge=0, le=10, default=0.1)  # 0: ideal .. a worn 12 V pack
    charge_power_max_w: float = bounded(ge=100, le=1_000_000, default=60_000.0)  # 100 W .. a 1 MW charger
    initial_soc: float = bounded(ge=0.05, le=1, default=0.8)  # above the 5 % a BMS keeps in reserve

    def check(self) -> list[str]:
        if len(self.ocv_v) != 11:
            return [f"ocv_v must have 11 values (SOC 0, 10, ..., 100 %), got {len(self.ocv_v)}"]
        if any(b <= a for a, b in zip(self.ocv_v[:-1], self.ocv_v[1:], strict=True)):
            return ["ocv_v must increase with the state of charge"]
        return []


@dataclass(frozen=True)
class VehicleParams:
    """A complete vehicle: body, resistances, four identical tires and motors."""

    name: str = bounded()
    chassis: ChassisParams = bounded()
    resistance: ResistanceParams = bounded()
    tire: TireParams = bounded()
    motor: MotorParams = bounded()
    brakes: BrakeParams = bounded(factory=BrakeParams)
    battery: BatteryParams = bounded(factory=BatteryParams)
