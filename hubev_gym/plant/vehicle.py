"""Full-vehicle plant: planar body + four wheel-spin DOF + four motors, in compiled sub-steps.

State (``Plant.state``, float64[20], see ``S_*``): body-frame v_x, v_y [m/s], yaw rate r [rad/s],
global X, Y [m], heading ψ [rad], wheel speeds ω_fl..ω_rr [rad/s], motor shaft torques T_fl..T_rr
[N·m], filtered body accelerations a_x, a_y [m/s²] (the quasi-static load transfer reads them),
motor state per wheel (1 energised, 0 switched off).

One sub-step of ``dt`` (1 ms by default):

1. vertical loads: static + longitudinal transfer ∓ m a_x h_g / (2L) + lateral transfer per axle
   ∓ m a_y h_g s_axle / c (s_axle: roll-stiffness share), never negative;
2. wheel-centre velocities, front wheels rotated by δ_f; slip ratio and slip angle (finite at
   standstill, :mod:`hubev_gym.plant.tire`); combined-slip Magic-Formula forces F_x(κ, α),
   F_y(κ, α), the local slope ∂F_x/∂κ and the friction limit D = μ_0(F_z) λ_μ F_z per wheel;
3. motor (:mod:`hubev_gym.plant.motor`): command clipped to the Eq. 10 envelope, first-order lag
   (exact discretisation), switched off below the threshold where the idle model allows it; an
   off motor's shaft torque is its drag, −T_drag(ω); a failed motor (:class:`FaultConstants`,
   from its onset sub-step on) follows its fault mode instead (:func:`_motor`, docs/design.md §14;
   the winding faults' torques: :mod:`hubev_gym.plant.motor_faults`);
4. wheel spin, linearly implicit in ω at the tire's operating point (stable for the stiff
   tire–wheel mode at any speed): the tire force is linearised as F_x + k (ω⁺ − ω) with
   k = max(∂F_x/∂κ · ∂κ/∂ω, 0) — the local slope, never negative — so
   ω⁺ = ω + dt (T − R F_x − M_rr) / (J + dt R k);
5. the force handed to the body, F = F_x + k (ω⁺ − ω), is then held to what the tire can give:
   |F| ≤ √(D² − F_y²) (the friction circle after the lateral force), and each force component
   lies between 0 and the value that stops the sliding it opposes at the sub-step's midpoint
   (F_x against R ω_mid − v_x,w,mid, F_y against v_y,w,mid: tire slip work ≥ 0, the second law)
   and that does not drive it past zero by the sub-step's end (friction stops sliding);
   the torque the tire cannot take goes into the wheel: ω⁺ = ω + dt (T − R F − M_rr) / J, so the
   wheel balance closes exactly with the force the body receives. A *seized* wheel (fault
   ``seized``) is a constraint instead: its force is the tire's at its speed, held to the
   friction circle (no linearisation: ω does not move with F), the rule of step 5 sees a wheel of
   zero mobility, and ω⁺ = 0: the lock's torque T = R F + M_rr − J ω / dt stops the wheel in the
   onset sub-step (its spin energy ½ J ω² goes into the lock, booked as the motor's idle drag)
   and then holds it (T ω = 0: no work); the tire slides at slip −1;
6. body: m(v̇_x − r v_y) = ΣF_x − F_drag, m(v̇_y + r v_x) = ΣF_y, I_z ṙ = M_z, split into the
   force kick v + dt·a and the exact rotation of the body-frame velocity by −r dt (the Coriolis
   terms; a rotation does no work); then X, Y, ψ from the new velocities (semi-implicit Euler).

The midpoint and end velocities of step 5 depend on all four wheels' forces through the body; the
rule is applied wheel by wheel with the body updated after each change (Gauss-Seidel), for up to
``N_SECOND_LAW_PASSES`` passes, each of which only moves forces towards zero. The end-of-step
limit matters where the wheel update is explicit (past the peak, k = 0): without it a wheel could
jump over the whole stable slip range in one step and reflect its slip at zero work, forever.

Friction-type wheel torques (rolling resistance, an off motor's drag) are taken at the sub-step's
starting speed: in a sub-step in which a wheel reverses they do a little negative work (a few µJ),
which the accounting books exactly.

With the wheel balance closed by the body's force and the rotation-split body update, the
discrete scheme conserves energy exactly: battery = ΔKE + drag + rolling + slip work + motor loss
+ idle drag to round-off (tests check 1e-9).

Energy (``Plant.energy``, J): per wheel mechanical work ∫Tω (negative for an off motor's drag),
energised motor loss ∫P_loss (map), battery ∫(Tω + P_loss) of energised motors, idle drag
∫T_drag ω of off motors; tire slip work ∫Σ(R ω F_x − F·v_contact), aerodynamic and
rolling-resistance work.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from hubev_gym import detmath
from hubev_gym._numba import compiled_entry, native_entry
from hubev_gym.config import FAULT_MODES, GRAVITY_MPS2, MU_MAX, MotorFaultParams, VehicleParams
from hubev_gym.config import WHEELS as WHEELS  # wheel order fl, fr, rl, rr (re-exported)
from hubev_gym.plant.motor import (
    DRAG_SMOOTHING_RADPS,
    IdleModel,
    MotorEnvelope,
    MotorGrid,
    MotorModel,
    can_switch_off,
    idle_model,
    map_loss_w,
    motor_envelope,
    off_drag_torque_nm,
    torque_limit_nm,
    zero_command_loss_w,
)
from hubev_gym.plant.motor_faults import (
    WindingConstants,
    generating_powers_w,
    short_circuit_torque_nm,
    winding_constants,
)
from hubev_gym.plant.tire import (
    TireConstants,
    peak_friction,
    slip_angle,
    slip_ratio,
    tire_constants,
    tire_forces,
)
from hubev_gym.slots import new_slots, set_slot

WHEEL_SIDE = (1.0, -1.0, 1.0, -1.0)  # +1 left (y > 0), −1 right, wheel order fl, fr, rl, rr

# state indices
S_VX, S_VY, S_R, S_X, S_Y, S_PSI = 0, 1, 2, 3, 4, 5
S_OMEGA = 6  # .. 9
S_TORQUE = 10  # .. 13 shaft torque (an off motor's: its drag)
S_AX, S_AY = 14, 15
S_ON = 16  # .. 19 1.0 energised, 0.0 switched off
S_BRAKE = 20  # .. 23 friction-brake torque capacity [N·m] after the pressure lag (braking: blended)
S_BRAKE_CMD = 24  # .. 27 the blending stage's friction-brake command of the present call [N·m]
S_SOC = 28  # the pack's state of charge (battery: pack)
N_STATE = 29

# energy accumulator indices (J)
E_MECH = 0  # .. 3  ∫ T ω dt per wheel
E_LOSS = 4  # .. 7  ∫ P_loss dt per wheel, energised motors (battery-paid)
E_BATT = 8  # .. 11 ∫ (T ω + P_loss) dt per wheel, energised motors
E_SLIP, E_DRAG, E_ROLL = 12, 13, 14
E_IDLE = 15  # .. 18 ∫ T_drag ω dt per wheel, off motors (paid by the vehicle's kinetic energy)
E_BRAKE = 19  # ∫ −T_brake ω dt, friction-brake work (>= 0; braking: blended)
E_CHEM = 20   # ∫ V_oc I dt, the pack's energy (bus energy + I²R; battery: pack)
E_OHMIC = 21  # ∫ R I² dt (battery: pack)
E_REGEN = 22  # ∫ max(−P_bus, 0) dt, the energy the motors return to the bus (braking: blended)
N_ENERGY = 23

# per-wheel outputs of the last sub-step, rows of ``Plant.wheel``
W_FZ, W_SLIP, W_ALPHA, W_FX, W_FY, W_TLIM, W_PLOSS, W_DMAX, W_PSLIP, W_PIDLE, W_IDLE_LOSS = range(11)
N_WHEEL_OUT = 11
# W_SLIP: the slip ratio; W_FX, W_FY: the forces the body received; W_DMAX the tire's friction
# limit D; W_PSLIP tire slip power; W_PLOSS energised loss power; W_PIDLE an off motor's drag
# power; W_IDLE_LOSS the power a zero command would cost at this speed (drag if the motor may
# switch off, else no-load loss)
# body outputs of the last sub-step
B_AX, B_AY, B_BETA_DOT, B_RDOT = range(4)

N_SECOND_LAW_PASSES = 8

# motor fault modes (codes of config.FAULT_MODES) and the rows of the plant's fault state
(FAULT_NONE, FAULT_OPEN, FAULT_STUCK, FAULT_DERATED, FAULT_SHORT_CIRCUIT, FAULT_GENERATING, FAULT_RUNAWAY,
 FAULT_REVERSED, FAULT_SEIZED) = range(9)
# sub-steps since reset; a stuck motor's held state; the clock (Σ n_sub·dt over the calls)
F_SUBSTEPS, F_HELD_TORQUE, F_HELD_ON, F_TIME = range(4)
N_FAULT_STATE = 4


@numba.njit(cache=True)
def motor_loss_j(energised_loss_j, idle_drag_j):
    """Motor loss [J]: the energised motors' loss plus the idle drag of the switched-off ones
    (everything dissipated in the motors); per wheel (arrays) or for one wheel (floats)."""
    return energised_loss_j + idle_drag_j


def _read_only(a: np.ndarray) -> np.ndarray:
    """A read-only view of ``a`` (the plant keeps writing through ``a`` itself)."""
    v = a.view()
    v.flags.writeable = False
    return v


class WheelView(NamedTuple):
    """Per-wheel quantities of the plant, (4,) each in wheel order fl, fr, rl, rr: read-only views
    that follow the plant (state after the last sub-step; forces and powers of that sub-step)."""

    omega_radps: np.ndarray        # wheel speed
    shaft_torque_nm: np.ndarray    # motor shaft torque (an off motor's: its drag, negative)
    motor_on: np.ndarray           # 1.0 energised, 0.0 switched off
    slip_ratio: np.ndarray         # true longitudinal slip (the tire model's, not a measurement)
    slip_angle_rad: np.ndarray
    fx_n: np.ndarray               # tire forces the body received, wheel frame
    fy_n: np.ndarray
    fz_n: np.ndarray               # vertical load
    friction_limit_n: np.ndarray   # the tire's friction limit D
    torque_limit_nm: np.ndarray    # Eq. 10 envelope at the wheel's speed
    loss_power_w: np.ndarray       # energised motor loss (map)
    idle_drag_power_w: np.ndarray  # a switched-off motor's drag power
    slip_power_w: np.ndarray       # tire slip power
    idle_loss_w: np.ndarray        # what a zero command would cost at this speed (idle model)


class EnergyView(NamedTuple):
    """Per-wheel energy accumulators since reset [J], (4,) each: read-only views that follow the
    plant (:meth:`Plant.energy_totals` adds the vehicle totals, as copies)."""

    mechanical_j: np.ndarray       # ∫ T ω dt (an off motor's drag counts negative)
    energised_loss_j: np.ndarray   # ∫ P_loss dt of energised motors (map)
    idle_drag_j: np.ndarray        # ∫ T_drag ω dt of switched-off motors
    battery_j: np.ndarray          # ∫ (T ω + P_loss) dt of energised motors


class BodyState(NamedTuple):
    """The body's state after the last sub-step (SI; body frame for velocities and accelerations)."""

    vx_mps: float
    vy_mps: float
    yaw_rate_radps: float
    x_m: float
    y_m: float
    psi_rad: float
    ax_mps2: float
    ay_mps2: float
    sideslip_rate_radps: float
    sideslip_rad: float


class EnergyTotals(NamedTuple):
    """Energy since reset [J]: per wheel (4,) arrays and vehicle totals (copies)."""

    mechanical_j: np.ndarray   # ∫ T ω dt (an off motor's drag counts negative)
    motor_loss_j: np.ndarray   # energised loss + idle drag: everything dissipated in the motor
    idle_drag_j: np.ndarray    # ∫ T_drag ω dt of switched-off motors
    battery_j: np.ndarray      # ∫ (T ω + P_loss) dt of energised motors
    slip_work_j: float         # tire slip work, longitudinal and lateral
    aero_drag_j: float
    rolling_j: float
    friction_brake_j: float = 0.0    # friction-brake work (braking: blended)
    regenerated_j: float = 0.0       # ∫ max(−P_bus, 0) dt (braking: blended)
    pack_j: float | None = None      # the pack's energy, bus + I²R (battery: pack; None: ideal)
    ohmic_j: float = 0.0             # the pack's I²R loss


BRAKING_CODES = ("motors", "blended")
"""``ScenarioParams.braking`` → the kernel's code (its index)."""
BATTERY_CODES = ("ideal", "pack")
"""``ScenarioParams.battery`` → the kernel's code (its index)."""


class BrakeConstants(NamedTuple):
    """The friction brakes and regeneration limits as the kernel reads them (SI)."""

    max_front_nm: float   # per front wheel (half the axle's)
    max_rear_nm: float
    tau_s: float          # pressure lag
    v_cut_mps: float      # no regeneration below this wheel speed R|ω|
    v_full_mps: float     # full regeneration above


class PackConstants(NamedTuple):
    """The resistive pack (:class:`~hubev_gym.config.vehicle.BatteryParams`, SI)."""

    charge_as: float      # capacity [A·s]
    ocv_v: np.ndarray     # (11,) OCV at SOC 0, 0.1, ..., 1
    r_ohm: float
    charge_max_w: float   # the charge-power limit
    initial_soc: float


def brake_constants(v: VehicleParams) -> BrakeConstants:
    b = v.brakes
    return BrakeConstants(0.5 * b.max_torque_front_axle_nm, 0.5 * b.max_torque_rear_axle_nm,
                          b.pressure_time_constant_s, b.regen_cutoff_speed_kmh / 3.6,
                          b.regen_full_speed_kmh / 3.6)


def pack_constants(v: VehicleParams) -> PackConstants:
    b = v.battery
    return PackConstants(b.capacity_ah * 3600.0, np.array(b.ocv_v, dtype=float), b.internal_resistance_ohm,
                         b.charge_power_max_w, b.initial_soc)


class FaultConstants(NamedTuple):
    """A motor fault as the kernel reads it (:class:`~hubev_gym.config.scenario.MotorFaultParams`)."""

    mode: int              # FAULT_* code; FAULT_NONE: a healthy car
    wheel: int             # 0..3 (fl, fr, rl, rr)
    onset_substep: float   # the fault acts from the sub-step starting at or after time_s
    derate: float          # derated: the Eq. 10 limit is scaled by this
    winding: WindingConstants  # short_circuit, generating (:mod:`hubev_gym.plant.motor_faults`)


NO_WINDING = WindingConstants(0.0, 1.0, 0.0, 1.0)
"""Winding constants of a motor without winding-fault data (the winding faults' torques are 0)."""


def fault_constants(fault: MotorFaultParams | None, dt: float,
                    winding: WindingConstants = NO_WINDING) -> FaultConstants:
    """The kernel's view of ``fault`` (``None``: healthy) for plant sub-steps of ``dt``, with the
    motor's ``winding`` constants."""
    if fault is None or fault.mode == "none":
        return FaultConstants(FAULT_NONE, 0, 0.0, 1.0, winding)
    return FaultConstants(FAULT_MODES.index(fault.mode), fault.wheel_index,
                          float(math.ceil(fault.time_s / dt - 1e-9)), float(fault.derate_factor), winding)


class PlantConstants(NamedTuple):
    """Scalars and motor groups the compiled kernel reads (SI)."""

    m: float
    iz: float
    a: float
    b: float
    half_track: float
    hg: float
    radius: float
    j_wheel: float
    share_f: float
    tau_load: float
    drag_k: float  # ½ ρ C_d A
    f_roll: float
    g: float
    tau_motor: float
    t_off: float     # switch-off torque threshold [N·m]
    envelope: MotorEnvelope
    idle: IdleModel
    fz_front: float  # static load per front wheel [N]
    fz_rear: float   # static load per rear wheel [N]
    fault: FaultConstants
    braking: int     # BRAKING_CODES index: 0 motors only, 1 blended with friction brakes
    battery: int     # BATTERY_CODES index: 0 ideal (bus energy), 1 resistive pack
    brakes: BrakeConstants
    pack: PackConstants


def plant_constants(v: VehicleParams, fault: MotorFaultParams | None = None,
                    dt: float = 1e-3, braking: str = "motors", battery: str = "ideal") -> PlantConstants:
    c, r, mo = v.chassis, v.resistance, v.motor
    return PlantConstants(
        c.mass_kg, c.yaw_inertia_kgm2, c.cg_to_front_axle_m, c.cg_to_rear_axle_m,
        0.5 * c.track_width_m, c.cg_height_m, c.wheel_radius_m, c.wheel_inertia_kgm2,
        c.roll_stiffness_front_share, c.load_transfer_time_constant_s,
        r.drag_factor_kgpm, r.rolling_resistance_coeff, GRAVITY_MPS2,
        mo.torque_time_constant_s, mo.off_torque_threshold_nm, motor_envelope(mo), idle_model(mo),
        c.static_wheel_loads_n[0], c.static_wheel_loads_n[2],
        fault_constants(fault, dt, winding_constants(mo)),
        BRAKING_CODES.index(braking), BATTERY_CODES.index(battery), brake_constants(v), pack_constants(v))


class PlantState(NamedTuple):
    """The plant's state as its kernels read and write it (:meth:`Plant.kernel_state`: the plant's
    own arrays, updated in place; indices ``S_*``, ``E_*``, ``W_*``, ``B_*``, ``F_*`` of this module
    for the plant's own kernels and tests; other modules read :func:`readout`)."""

    state: np.ndarray   # (N_STATE,) v_x, v_y, r, X, Y, ψ, ω (4), shaft torque (4), a_x, a_y, on (4)
    energy: np.ndarray  # (N_ENERGY,) accumulators [J]
    wheel: np.ndarray   # (N_WHEEL_OUT, 4) per-wheel outputs of the last sub-step
    body: np.ndarray    # (4,) a_x, a_y, β̇, ṙ of the last sub-step
    fault: np.ndarray   # (N_FAULT_STATE,) sub-steps, a stuck motor's held torque and state, clock


class PlantModel(NamedTuple):
    """What the plant's kernel reads besides its state (:meth:`Plant.kernel_constants`, SI)."""

    dt: float                  # sub-step [s]
    constants: PlantConstants
    tire: TireConstants
    grid: MotorGrid            # the motor's loss map


class PlantReadout(NamedTuple):
    """The plant's state as a controller's kernels read it (:func:`readout`; SI, body frame;
    arrays (4,) are read-only-by-convention views in wheel order fl, fr, rl, rr)."""

    vx_mps: float
    vy_mps: float
    yaw_rate_radps: float
    x_m: float
    y_m: float
    psi_rad: float
    sideslip_rate_radps: float
    time_s: float
    substeps: float
    omega_radps: np.ndarray
    shaft_torque_nm: np.ndarray
    motor_on: np.ndarray
    fz_n: np.ndarray
    torque_limit_nm: np.ndarray
    idle_loss_w: np.ndarray
    energised_loss_j: np.ndarray
    idle_drag_j: np.ndarray
    slip_ratio: np.ndarray


@numba.njit(cache=True, inline="always")
def readout(ps: PlantState) -> PlantReadout:
    """The named quantities of ``ps`` a controller reads (views, no copy)."""
    x, e, w = ps.state, ps.energy, ps.wheel
    return PlantReadout(x[S_VX], x[S_VY], x[S_R], x[S_X], x[S_Y], x[S_PSI], ps.body[B_BETA_DOT],
                        ps.fault[F_TIME], ps.fault[F_SUBSTEPS], x[S_OMEGA:S_OMEGA + 4],
                        x[S_TORQUE:S_TORQUE + 4], x[S_ON:S_ON + 4], w[W_FZ], w[W_TLIM], w[W_IDLE_LOSS],
                        e[E_LOSS:E_LOSS + 4], e[E_IDLE:E_IDLE + 4], w[W_SLIP])


class PlantSlot(NamedTuple):
    """One plant of a :class:`PlantBatch`: its state, the road-μ array it reads, its model."""

    plant: PlantState
    mu: np.ndarray
    model: PlantModel


# Rows of the kernel's private work arrays, (rows, 4) per wheel: one 2-D array each rather than a
# named tuple of arrays, whose field reads cost a reference count each in the hot loop.
# The wheel contacts: body-frame position x, y [m], cos δ and sin δ of the wheel's steer.
_XS, _YS, _CS, _SN = range(4)
# The sub-step's scratch, set by steps 1-5, read by step 6: vertical load; the force handed to the
# body (wheel frame); ω at the start; R ω at the midpoint with no tire force; the contact velocity
# at the start (wheel frame); rolling-resistance torque; motor shaft torque; motor energised (1/0);
# the wheel is seized (1/0); a faulted energised motor's loss power (< 0: the map's); the
# friction-brake torque on the wheel (signed, braking: blended).
(_FZ, _FXW, _FYW, _W_START, _RIM_MID, _V_LONG0, _V_LAT0, _M_ROLL, _TORQUE,
 _ON, _SEIZED, _FAULT_LOSS, _BRAKE) = range(13)
_N_SCRATCH = 13


class _TireState(NamedTuple):
    """One tire at the sub-step's start (step 2)."""

    slip: float              # slip ratio κ
    slip_angle_rad: float    # α
    fx_n: float              # combined-slip forces, wheel frame
    fy_n: float
    slope: float             # ∂F_x/∂κ [N per unit slip]
    friction_limit_n: float  # D


@numba.njit(cache=True)
def wheel_loads(ax: float, ay: float, pc: PlantConstants, out: np.ndarray) -> None:
    """Quasi-static vertical loads fl, fr, rl, rr [N] into ``out`` (never negative)."""
    L = pc.a + pc.b
    front = pc.fz_front
    rear = pc.fz_rear
    dlong = 0.5 * pc.m * ax * pc.hg / L
    dlat = pc.m * ay * pc.hg / (2.0 * pc.half_track)
    dlat_f = dlat * pc.share_f
    dlat_r = dlat * (1.0 - pc.share_f)
    # a_y > 0 (left turn): load moves to the right-hand (outer) wheels
    out[0] = max(0.0, front - dlong - dlat_f)
    out[1] = max(0.0, front - dlong + dlat_f)
    out[2] = max(0.0, rear + dlong - dlat_r)
    out[3] = max(0.0, rear + dlong + dlat_r)


@numba.njit(cache=True, inline="always")
def _contacts(delta: float, pc: PlantConstants) -> np.ndarray:
    """Wheel contacts (rows ``_XS``, ``_YS``, ``_CS``, ``_SN``), the front wheels steered by the
    road-wheel angle ``delta`` [rad]."""
    cd = detmath.cos(delta)
    sd = detmath.sin(delta)
    ht = pc.half_track
    ct = np.empty((4, 4))
    for i in range(4):
        ct[_XS, i] = pc.a if i < 2 else -pc.b
        ct[_YS, i] = WHEEL_SIDE[i] * ht
        ct[_CS, i] = cd if i < 2 else 1.0
        ct[_SN, i] = sd if i < 2 else 0.0
    return ct


@numba.njit(cache=True, inline="always")
def _wheel_frame_velocity(vx: float, vy: float, r: float, ct: np.ndarray, i: int
                          ) -> tuple[float, float]:
    """(longitudinal, lateral) velocity [m/s] of wheel ``i``'s centre in its own frame, for body
    velocity (v_x, v_y) and yaw rate r (body frame, then rotated by the wheel's steer)."""
    vxb = vx - r * ct[_YS, i]
    vyb = vy + r * ct[_XS, i]
    return ct[_CS, i] * vxb + ct[_SN, i] * vyb, -ct[_SN, i] * vxb + ct[_CS, i] * vyb


@numba.njit(cache=True, inline="always")
def _fault_of(i: int, fs: np.ndarray, pc: PlantConstants) -> int:
    """The FAULT_* mode motor ``i`` runs in this sub-step (``FAULT_NONE``: healthy)."""
    f = pc.fault
    if f.mode != FAULT_NONE and i == f.wheel and fs[F_SUBSTEPS] >= f.onset_substep:
        return f.mode
    return FAULT_NONE


@numba.njit(cache=True, inline="always")
def _winding_fault(mode: int, w: float, pc: PlantConstants) -> tuple[float, bool, float]:
    """(shaft torque [N·m], energised, loss power [W]) of a ``short_circuit`` or ``generating``
    motor at ω = ``w`` (:mod:`hubev_gym.plant.motor_faults`), the idle model's drag included."""
    drag = off_drag_torque_nm(w, pc.idle)
    wc = pc.fault.winding
    if mode == FAULT_SHORT_CIRCUIT:
        return short_circuit_torque_nm(w, wc) - drag, False, 0.0
    p_bus, p_cu = generating_powers_w(w, wc)
    if p_bus + p_cu > 0.0:  # r > 1, so |ω| > ω_b > 0
        return -math.copysign((p_bus + p_cu) / abs(w), w) - drag, True, p_cu + drag * w
    return -drag, False, 0.0


@numba.njit(cache=True, inline="always")
def _motor(i: int, cmd: float, t_prev: float, on_prev: float, w: float, tlim: float, alpha_lag: float,
           fs: np.ndarray, pc: PlantConstants) -> tuple[float, bool]:
    """(shaft torque [N·m], energised) of motor ``i`` after one sub-step; see the module
    docstring, step 3. A failed motor (``pc.fault``, from its onset sub-step; docs/design.md §14):

    * ``open`` — inverter off: no electromagnetic torque, whatever the command; what remains is
      the idle model's switched-off drag −T_drag(ω) (:func:`~hubev_gym.plant.motor.off_drag_torque_nm`:
      exactly 0 under ``ideal-off`` and ``spinning``, friction + windage under ``induction``,
      + iron loss under ``pm``, at any speed: the diodes' uncontrolled generation above the
      back-EMF limit is mode ``generating``), paid by the vehicle, not the battery;
    * ``stuck`` — holds the shaft torque it had at the onset (latched into ``fs``), within the
      Eq. 10 envelope at the present speed, energised (its loss comes from the map, its energy
      from the battery); a motor that was off at the onset stays off (its drag);
    * ``derated`` — the Eq. 10 limit scaled by ``derate`` (command, lag and switch-off as healthy);
    * ``short_circuit`` — the three-phase winding short circuit's braking torque T_sc(ω)
      (:func:`~hubev_gym.plant.motor_faults.short_circuit_torque_nm`) plus the drag, switched
      off: the winding dissipates it (idle drag), the battery delivers nothing;
    * ``generating`` — inverter off, the diodes rectify above the back-EMF speed
      (:func:`~hubev_gym.plant.motor_faults.generating_powers_w`): energised, the battery takes
      P_bus, the winding P_cu (:func:`_winding_fault`); below it as ``open``;
    * ``runaway`` — the command is +T_lim(ω) whatever the allocation asks (a torque controller
      stuck at full drive), through the lag, energised;
    * ``reversed`` — the command's sign flipped (a 180° electrical rotor-angle error), otherwise
      healthy;
    * ``seized`` — the wheel is locked (:func:`_start_wheel`, :func:`_finish_wheel`); here: 0, off.
    """
    mode = _fault_of(i, fs, pc)
    if mode != FAULT_NONE:
        f = pc.fault
        if mode == FAULT_STUCK and fs[F_SUBSTEPS] == f.onset_substep:
            fs[F_HELD_TORQUE] = t_prev if on_prev > 0.5 else 0.0
            fs[F_HELD_ON] = on_prev
        if mode == FAULT_OPEN or (mode == FAULT_STUCK and fs[F_HELD_ON] < 0.5):
            return -off_drag_torque_nm(w, pc.idle), False
        if mode == FAULT_STUCK:
            return min(max(fs[F_HELD_TORQUE], -tlim), tlim), True
        if mode == FAULT_SHORT_CIRCUIT or mode == FAULT_GENERATING:
            t, on, _ = _winding_fault(mode, w, pc)
            return t, on
        if mode == FAULT_SEIZED:
            return 0.0, False
        if mode == FAULT_RUNAWAY:
            cmd = tlim
        elif mode == FAULT_REVERSED:
            cmd = -cmd
        else:
            tlim *= f.derate
    may_off = can_switch_off(w, pc.idle)
    # a command below the threshold asks the inverter to switch off: the torque decays
    # through the lag and the inverter stops once it is below the threshold too
    if may_off and abs(cmd) < pc.t_off:
        cmd = 0.0
    target = min(max(cmd, -tlim), tlim)
    t_em = t_prev if on_prev > 0.5 else 0.0  # an inverter switching on starts from zero current
    t_em += alpha_lag * (target - t_em)
    t_em = min(max(t_em, -tlim), tlim)
    if may_off and cmd == 0.0 and abs(t_em) < pc.t_off:
        return -off_drag_torque_nm(w, pc.idle), False
    return t_em, True


@numba.njit(cache=True, inline="always")
def _slip_rate(omega_r: float, vxw: float, radius: float, eps_v: float) -> float:
    """∂κ/∂ω of the slip ratio κ of :func:`~hubev_gym.plant.tire.slip_ratio` [1/(rad/s)], ≥ 0
    while ω and v_x,w do not point opposite ways."""
    if abs(omega_r) >= abs(vxw) and abs(omega_r) >= eps_v:
        return radius * vxw * math.copysign(1.0, omega_r) / (omega_r * omega_r)
    return radius / max(abs(vxw), eps_v)


@numba.njit(cache=True, inline="always")
def _tire(omega: float, vxw: float, vyw: float, fz: float, mu: float, radius: float,
          tc: TireConstants) -> _TireState:
    """Step 2 for one wheel at wheel speed ``omega`` [rad/s] and wheel-frame centre velocity
    (vxw, vyw) [m/s]."""
    slip = slip_ratio(radius * omega, vxw, tc.eps_v)
    alpha = slip_angle(vxw, vyw, tc.eps_v)
    fx, fy, slope = tire_forces(slip, alpha, fz, mu, tc)
    d_max = peak_friction(fz, mu, tc) * fz if fz > 1.0 else 0.0
    return _TireState(slip, alpha, fx, fy, slope, d_max)


@numba.njit(cache=True, inline="always")
def _linearised_wheel_force(w0: float, vxw: float, torque: float, m_roll: float, tire: _TireState,
                            dt: float, pc: PlantConstants, eps_v: float) -> float:
    """Steps 4-5: F_x + k (ω⁺ − ω) of the linearly implicit wheel update, k = max(∂F_x/∂κ ∂κ/∂ω, 0),
    held to the friction circle after F_y, |F| ≤ √(D² − F_y²) [N]."""
    R = pc.radius
    k = max(tire.slope * _slip_rate(R * w0, vxw, R, eps_v), 0.0)
    dw = dt * (torque - R * tire.fx_n - m_roll) / (pc.j_wheel + dt * R * k)
    d_max, fy = tire.friction_limit_n, tire.fy_n
    f_cap = math.sqrt(max(d_max * d_max - fy * fy, 0.0))
    return min(max(tire.fx_n + k * dw, -f_cap), f_cap)


@numba.njit(cache=True, inline="always")
def _oppose(t_stop: float, w0: float, cap: float) -> float:
    """A friction torque [N·m] as close to ``t_stop`` (the torque that stops the wheel) as the
    capacity ``cap`` allows, never driving a wheel that turns at ``w0`` the other way."""
    if w0 > 0.0:
        return min(max(t_stop, -cap), 0.0)
    if w0 < 0.0:
        return max(min(t_stop, cap), 0.0)
    return min(max(t_stop, -cap), cap)


@numba.njit(cache=True, inline="always")
def _brake_torque(i: int, x: np.ndarray, w0: float, vxw: float, torque: float, m_roll: float,
                  tire: _TireState, alpha_brake: float, dt: float, pc: PlantConstants, eps_v: float) -> float:
    """The friction brake's signed torque on wheel ``i`` over the sub-step: its capacity after the
    pressure lag (first order towards the blending stage's command), opposing the rotation and
    at most what stops the wheel in the implicit update of step 4 (held at rest at ω = 0)."""
    cap = x[S_BRAKE + i] + alpha_brake * (x[S_BRAKE_CMD + i] - x[S_BRAKE + i])
    x[S_BRAKE + i] = cap
    if cap <= 0.0:
        return 0.0
    R = pc.radius
    k = max(tire.slope * _slip_rate(R * w0, vxw, R, eps_v), 0.0)
    a = pc.j_wheel + dt * R * k
    w_free = w0 + dt * (torque - R * tire.fx_n - m_roll) / a
    return _oppose(-w_free * a / dt, w0, cap)


@numba.njit(cache=True, inline="always")
def _start_wheel(i: int, x: np.ndarray, wheel: np.ndarray, cmd: float, mu: float, vx: float,
                 vy: float, r: float, alpha_lag: float, alpha_brake: float, dt: float, ct: np.ndarray,
                 sub: np.ndarray, fs: np.ndarray, pc: PlantConstants, tc: TireConstants) -> None:
    """Steps 2-5 of wheel ``i`` at the sub-step's start: motor torque, tire forces linearised in ω,
    the force handed to the body (before the second-law rule) into ``sub``; outputs into ``wheel``."""
    vxw, vyw = _wheel_frame_velocity(vx, vy, r, ct, i)
    w0 = x[S_OMEGA + i]
    fz = sub[_FZ, i]
    R = pc.radius
    tlim = torque_limit_nm(w0, pc.envelope)
    torque, on = _motor(i, cmd, x[S_TORQUE + i], x[S_ON + i], w0, tlim, alpha_lag, fs, pc)
    tire = _tire(w0, vxw, vyw, fz, mu, R, tc)
    m_roll = pc.f_roll * fz * R * detmath.tanh(w0 / DRAG_SMOOTHING_RADPS)
    mode = _fault_of(i, fs, pc)
    sub[_SEIZED, i] = 1.0 if mode == FAULT_SEIZED else 0.0
    sub[_FAULT_LOSS, i] = _winding_fault(mode, w0, pc)[2] if mode == FAULT_GENERATING else -1.0
    t_wheel = torque
    if pc.braking != 0:  # the pressure lag runs on a seized wheel too; the lock takes its torque
        t_brake = _brake_torque(i, x, w0, vxw, torque, m_roll, tire, alpha_brake, dt, pc, tc.eps_v)
        sub[_BRAKE, i] = 0.0 if mode == FAULT_SEIZED else t_brake
        t_wheel = torque + sub[_BRAKE, i]
    if mode == FAULT_SEIZED:  # ω is held at 0 (reached by this sub-step's end): no linearisation
        f_cap = math.sqrt(max(tire.friction_limit_n ** 2 - tire.fy_n ** 2, 0.0))
        sub[_FXW, i] = min(max(tire.fx_n, -f_cap), f_cap)
        sub[_RIM_MID, i] = R * 0.5 * w0
    else:
        sub[_FXW, i] = _linearised_wheel_force(w0, vxw, t_wheel, m_roll, tire, dt, pc, tc.eps_v)
        sub[_RIM_MID, i] = R * (w0 + 0.5 * dt * (t_wheel - m_roll) / pc.j_wheel)
    sub[_FYW, i] = tire.fy_n
    sub[_W_START, i] = w0
    sub[_V_LONG0, i] = vxw
    sub[_V_LAT0, i] = vyw
    sub[_M_ROLL, i] = m_roll
    sub[_TORQUE, i] = torque
    sub[_ON, i] = 1.0 if on else 0.0
    wheel[W_FZ, i] = fz
    wheel[W_SLIP, i] = tire.slip
    wheel[W_ALPHA, i] = tire.slip_angle_rad
    wheel[W_TLIM, i] = tlim
    wheel[W_DMAX, i] = tire.friction_limit_n


@numba.njit(cache=True, inline="always")
def _between_zero_and(f: float, f_stop: float) -> float:
    """``f`` clipped to the interval between 0 and ``f_stop``."""
    return min(max(f, min(0.0, f_stop)), max(0.0, f_stop))


@numba.njit(cache=True)
def _body_accel(sub: np.ndarray, ct: np.ndarray, f_drag: float, pc: PlantConstants
                ) -> tuple[float, float, float]:
    """(a_x, a_y, ṙ) of the body from the wheel-frame forces in ``sub`` (kick accelerations, body
    frame)."""
    sum_fx = -f_drag
    sum_fy = 0.0
    mz = 0.0
    for i in range(4):
        fxb = ct[_CS, i] * sub[_FXW, i] - ct[_SN, i] * sub[_FYW, i]
        fyb = ct[_SN, i] * sub[_FXW, i] + ct[_CS, i] * sub[_FYW, i]
        sum_fx += fxb
        sum_fy += fyb
        mz += ct[_XS, i] * fyb - ct[_YS, i] * fxb
    return sum_fx / pc.m, sum_fy / pc.m, mz / pc.iz


@numba.njit(cache=True, inline="always")
def _second_law_forces(i: int, accel: tuple[float, float, float], velocity: tuple[float, float, float],
                       dt: float, r2_j: float, ct: np.ndarray, sub: np.ndarray, pc: PlantConstants
                       ) -> tuple[float, float]:
    """Step 5's rule for wheel ``i`` under the body accelerations ``accel`` (a_x, a_y, ṙ) from
    ``velocity`` (v_x, v_y, r) at the sub-step's start: its force components (F_x, F_y) moved
    towards zero until they drive the sliding they oppose neither at the sub-step's midpoint nor
    past zero by its end (``r2_j`` = R²/J, the wheel's mobility)."""
    ax, ay, rdot = accel
    vx, vy, r = velocity
    if sub[_SEIZED, i] != 0.0:  # a locked wheel does not turn: the tire force moves only the body
        r2_j = 0.0
    half = 0.5 * dt
    vxm, vym, rm = vx + half * ax, vy + half * ay, r + half * rdot
    v_long, v_lat = _wheel_frame_velocity(vxm, vym, rm, ct, i)
    xs, ys, cs, sn = ct[_XS, i], ct[_YS, i], ct[_CS, i], ct[_SN, i]
    # the body's mobility at the contact along each wheel axis [1/kg]
    lever_x = xs * sn - ys * cs
    lever_y = xs * cs + ys * sn
    mob_x = 1.0 / pc.m + lever_x * lever_x / pc.iz
    mob_y = 1.0 / pc.m + lever_y * lever_y / pc.iz
    fx, fy = sub[_FXW, i], sub[_FYW, i]
    # longitudinal: slip velocity R ω − v at the midpoint and the end, falling in F_x
    s_mid = sub[_RIM_MID, i] - v_long + half * mob_x * fx
    s_end = 2.0 * s_mid - (pc.radius * sub[_W_START, i] - sub[_V_LONG0, i])
    f = _between_zero_and(fx, s_mid / (half * (r2_j + mob_x)))
    f = _between_zero_and(f, s_end / (dt * (r2_j + mob_x)))
    # lateral: the sliding velocity v_y at the midpoint and the end, rising in F_y
    g = _between_zero_and(fy, fy - v_lat / (half * mob_y))
    g = _between_zero_and(g, fy - (2.0 * v_lat - sub[_V_LAT0, i]) / (dt * mob_y))
    return f, g


@numba.njit(cache=True)
def _hold_to_second_law(sub: np.ndarray, ct: np.ndarray, vx: float, vy: float, r: float, f_drag: float,
                        dt: float, pc: PlantConstants) -> tuple[float, float, float]:
    """Step 5's sign rule on the forces in ``sub`` in place (:func:`_second_law_forces`, the
    midpoint: slip work ≥ 0; the end: a friction force stops sliding, it does not reverse it).
    Returns the body's (a_x, a_y, ṙ) under the final forces.

    The body couples the wheels, so the rule is applied wheel by wheel with the body's
    accelerations updated after each change (Gauss-Seidel: four wheels pushing the same body mode
    must not each remove all of it) until no force moves by more than 1e-9 N."""
    r2_j = pc.radius * pc.radius / pc.j_wheel
    ax, ay, rdot = _body_accel(sub, ct, f_drag, pc)
    for _ in range(N_SECOND_LAW_PASSES):
        moved = False
        for i in range(4):
            f, g = _second_law_forces(i, (ax, ay, rdot), (vx, vy, r), dt, r2_j, ct, sub, pc)
            dfx, dfy = f - sub[_FXW, i], g - sub[_FYW, i]
            if dfx != 0.0 or dfy != 0.0:
                moved = moved or abs(dfx) + abs(dfy) > 1e-9
                dfxb = ct[_CS, i] * dfx - ct[_SN, i] * dfy
                dfyb = ct[_SN, i] * dfx + ct[_CS, i] * dfy
                ax += dfxb / pc.m
                ay += dfyb / pc.m
                rdot += (ct[_XS, i] * dfyb - ct[_YS, i] * dfxb) / pc.iz
                sub[_FXW, i] = f
                sub[_FYW, i] = g
        if not moved:
            break
    return _body_accel(sub, ct, f_drag, pc)


@numba.njit(cache=True, inline="always")
def _body_velocity(vx: float, vy: float, r: float, ax: float, ay: float, rdot: float, dt: float
                   ) -> tuple[float, float, float]:
    """Step 6: (v_x, v_y, r) after the force kick and the exact rotation of the body-frame
    velocity by −r dt (the frame rotates; the rotation does no work, so ΔKE = dt (v + dt a/2)·F)."""
    ux = vx + dt * ax
    uy = vy + dt * ay
    cr = detmath.cos(r * dt)
    sr = detmath.sin(r * dt)
    return cr * ux + sr * uy, -sr * ux + cr * uy, r + dt * rdot


@numba.njit(cache=True, inline="always")
def _finish_wheel(i: int, x: np.ndarray, energy: np.ndarray, wheel: np.ndarray, vxm: float,
                  vym: float, rm: float, dt: float, ct: np.ndarray, sub: np.ndarray,
                  pc: PlantConstants, grid: MotorGrid) -> float:
    """Wheel ``i`` at the sub-step's end: ω⁺ = ω + dt (T − R F − M_rr) / J with the force the body
    received (step 5), and its energy over the sub-step at the midpoint speeds (vxm, vym, rm).
    Returns the motor's bus power T ω + P_loss over the sub-step [W] (0 when switched off)."""
    w0 = sub[_W_START, i]
    torque = sub[_TORQUE, i]
    fx, fy = sub[_FXW, i], sub[_FYW, i]
    m_roll = sub[_M_ROLL, i]
    if sub[_SEIZED, i] != 0.0:  # the lock's torque stops the wheel in this sub-step and holds it
        torque = pc.radius * fx + m_roll - pc.j_wheel * w0 / dt
        w1 = 0.0
    elif pc.braking != 0:
        w1 = _finish_brake(i, x, energy, w0, torque, fx, m_roll, dt, sub, pc)
    else:
        w1 = w0 + dt * (torque - pc.radius * fx - m_roll) / pc.j_wheel
    x[S_OMEGA + i] = w1
    x[S_TORQUE + i] = torque
    x[S_ON + i] = sub[_ON, i]
    w_mid = 0.5 * (w0 + w1)
    v_long, v_lat = _wheel_frame_velocity(vxm, vym, rm, ct, i)
    p_slip = fx * (pc.radius * w_mid - v_long) - fy * v_lat
    pmech = torque * w_mid
    energy[E_MECH + i] += pmech * dt
    energy[E_SLIP] += p_slip * dt
    energy[E_ROLL] += m_roll * w_mid * dt
    p_bus = 0.0
    if sub[_ON, i] != 0.0:
        ploss = map_loss_w(torque, w_mid, grid) if sub[_FAULT_LOSS, i] < 0.0 else sub[_FAULT_LOSS, i]
        energy[E_LOSS + i] += ploss * dt
        energy[E_BATT + i] += (pmech + ploss) * dt
        wheel[W_PLOSS, i] = ploss
        wheel[W_PIDLE, i] = 0.0
        p_bus = pmech + ploss
    else:
        energy[E_IDLE + i] -= pmech * dt
        wheel[W_PLOSS, i] = 0.0
        wheel[W_PIDLE, i] = -pmech
    wheel[W_FX, i] = fx
    wheel[W_FY, i] = fy
    wheel[W_PSLIP, i] = p_slip
    return p_bus


@numba.njit(cache=True, inline="always")
def _finish_brake(i: int, x: np.ndarray, energy: np.ndarray, w0: float, torque: float, fx: float,
                  m_roll: float, dt: float, sub: np.ndarray, pc: PlantConstants) -> float:
    """ω⁺ of wheel ``i`` with its friction-brake torque, which stops the wheel at zero rather
    than reverse it (the torque is cut to what brings ω⁺ to 0 where the step would cross zero,
    or hold a wheel at rest within the brake's capacity); books the brake work −T_b ω_mid dt ≥ 0."""
    t_br = sub[_BRAKE, i]
    j = pc.j_wheel
    w1 = w0 + dt * (torque + t_br - pc.radius * fx - m_roll) / j
    if t_br != 0.0 and (w0 * w1 < 0.0 or w0 == 0.0):
        t_need = t_br - w1 * j / dt
        t_br = _oppose(t_need, w0, x[S_BRAKE + i])
        w1 = 0.0 if t_br == t_need else w0 + dt * (torque + t_br - pc.radius * fx - m_roll) / j
        sub[_BRAKE, i] = t_br
    energy[E_BRAKE] -= t_br * 0.5 * (w0 + w1) * dt
    return w1


@numba.njit(cache=True)
def blend(t_cmd: np.ndarray, x: np.ndarray, pc: PlantConstants, out: np.ndarray) -> None:
    """The brake-blending stage (``braking: blended``), once per control step before the
    sub-steps: each wheel's braking command u_i < 0 goes to its motor as far as it regenerates,
    m_i = max(u_i, −T_lim(ω_i) φ(R|ω_i|)) (Eq. 10 mirrored, φ the fade from 0 at the cut-off speed
    to 1 at full regeneration), scaled down together where their regenerated power Σ −m_i ω_i
    exceeds the pack's charge limit (``battery: pack``); the motors get ``out`` = m, the friction
    brake of wheel i the rest, b_i = min(m_i − u_i, the axle's capacity / 2) ≥ 0 (``S_BRAKE_CMD``).
    Drive commands (u_i ≥ 0) pass unchanged."""
    bc = pc.brakes
    p_reg = 0.0
    for i in range(4):
        u = t_cmd[i]
        m = u
        if u < 0.0:
            w = x[S_OMEGA + i]
            v = abs(w) * pc.radius
            if v <= bc.v_cut_mps:
                fade = 0.0
            elif v >= bc.v_full_mps:
                fade = 1.0
            else:
                fade = (v - bc.v_cut_mps) / (bc.v_full_mps - bc.v_cut_mps)
            m = max(u, -torque_limit_nm(w, pc.envelope) * fade)
            p_reg += max(-m * w, 0.0)
        out[i] = m
    if pc.battery != 0 and p_reg > pc.pack.charge_max_w:
        scale = pc.pack.charge_max_w / p_reg
        for i in range(4):
            if out[i] < 0.0:
                out[i] *= scale
    for i in range(4):
        cap = bc.max_front_nm if i < 2 else bc.max_rear_nm
        x[S_BRAKE_CMD + i] = min(out[i] - t_cmd[i], cap)


@numba.njit(cache=True, inline="always")
def _pack_step(x: np.ndarray, energy: np.ndarray, p_bus: float, dt: float, pk: PackConstants) -> None:
    """The resistive pack over one sub-step at bus power ``p_bus`` [W]: V_oc(SOC) linear on the
    11-point table, I from P_bus = V_oc I − R I² (I = 2 P / (V_oc + √(V_oc² − 4 R P)), the root
    that is 0 at P = 0; a demand beyond V_oc² / 4R is cut there), the pack energy V_oc I dt, the
    ohmic loss R I² dt and SOC −= I dt / Q."""
    soc = x[S_SOC]
    u = min(max(soc, 0.0), 1.0) * 10.0
    j = min(int(u), 9)
    v_oc = pk.ocv_v[j] + (u - j) * (pk.ocv_v[j + 1] - pk.ocv_v[j])
    disc = max(v_oc * v_oc - 4.0 * pk.r_ohm * p_bus, 0.0)
    cur = 2.0 * p_bus / (v_oc + math.sqrt(disc))
    energy[E_CHEM] += v_oc * cur * dt
    energy[E_OHMIC] += pk.r_ohm * cur * cur * dt
    x[S_SOC] = soc - cur * dt / pk.charge_as


@numba.njit(cache=True, inline="always")
def _finish_body(x: np.ndarray, body: np.ndarray, velocity: tuple[float, float, float],
                 accel: tuple[float, float, float], alpha_load: float, dt: float) -> None:
    """Step 6's end: the new ``velocity`` (v_x, v_y, r); X, Y, ψ from it (semi-implicit Euler); the
    filtered accelerations the load transfer reads; the body outputs of the sub-step under the
    kick ``accel`` (a_x, a_y, ṙ), β̇ at the sub-step's start."""
    vx, vy, r = x[S_VX], x[S_VY], x[S_R]
    vx1, vy1, r1 = velocity
    ax, ay, rdot = accel
    x[S_VX], x[S_VY], x[S_R] = vx1, vy1, r1
    psi = x[S_PSI]
    x[S_X] += dt * (vx1 * detmath.cos(psi) - vy1 * detmath.sin(psi))
    x[S_Y] += dt * (vx1 * detmath.sin(psi) + vy1 * detmath.cos(psi))
    x[S_PSI] = psi + dt * r1
    x[S_AX] += alpha_load * (ax - x[S_AX])
    x[S_AY] += alpha_load * (ay - x[S_AY])
    v2 = vx * vx + vy * vy
    body[B_AX] = ax
    body[B_AY] = ay
    body[B_RDOT] = rdot
    body[B_BETA_DOT] = ((vx * (ay - r * vx) - vy * (ax + r * vy)) / v2) if v2 > 1e-6 else 0.0


@numba.njit(cache=True)
def advance(ps: PlantState, t_cmd: np.ndarray, delta: float, mu: np.ndarray, n_sub: int,
            model: PlantModel) -> None:
    """Advance the plant ``ps`` ``n_sub`` sub-steps of ``model.dt`` with wheel torque commands
    ``t_cmd`` [N·m] (4,), road-wheel steer angle ``delta`` [rad] (front wheels) and road friction
    ``mu`` per wheel (4,) (steps 1-6 of the module docstring)."""
    x, energy, wheel, body, fs = ps
    dt, pc, tc, grid = model
    ct = _contacts(delta, pc)
    sub = np.empty((_N_SCRATCH, 4))
    alpha_lag = 1.0 - detmath.exp(-dt / pc.tau_motor)
    alpha_load = 1.0 - detmath.exp(-dt / pc.tau_load)
    alpha_brake = 0.0
    cmd = np.empty(4)
    if pc.braking != 0:  # the brake-blending stage: the motors' share, the brakes' command
        alpha_brake = 1.0 - detmath.exp(-dt / pc.brakes.tau_s)
        blend(t_cmd, x, pc, cmd)
    else:
        cmd[:] = t_cmd
    for _ in range(n_sub):
        vx, vy, r = x[S_VX], x[S_VY], x[S_R]
        wheel_loads(x[S_AX], x[S_AY], pc, sub[_FZ])                         # step 1
        for i in range(4):                                                  # steps 2-5
            _start_wheel(i, x, wheel, cmd[i], mu[i], vx, vy, r, alpha_lag, alpha_brake, dt, ct, sub, fs,
                         pc, tc)
        f_drag = pc.drag_k * vx * abs(vx)
        ax, ay, rdot = _hold_to_second_law(sub, ct, vx, vy, r, f_drag, dt, pc)  # step 5
        vx1, vy1, r1 = _body_velocity(vx, vy, r, ax, ay, rdot, dt)         # step 6
        vxm, vym, rm = vx + 0.5 * dt * ax, vy + 0.5 * dt * ay, 0.5 * (r + r1)
        p_bus = 0.0
        for i in range(4):
            p_bus += _finish_wheel(i, x, energy, wheel, vxm, vym, rm, dt, ct, sub, pc, grid)
        if pc.braking != 0:
            energy[E_REGEN] += max(-p_bus, 0.0) * dt
        if pc.battery != 0:
            _pack_step(x, energy, p_bus, dt, pc.pack)
        energy[E_DRAG] += f_drag * vxm * dt
        _finish_body(x, body, (vx1, vy1, r1), (ax, ay, rdot), alpha_load, dt)
        fs[F_SUBSTEPS] += 1.0
    for i in range(4):  # what a zero command would cost at the final speed (read once per call)
        wheel[W_IDLE_LOSS, i] = zero_command_loss_w(x[S_OMEGA + i], pc.idle, grid)
    fs[F_TIME] += n_sub * dt  # the clock, as one sum per call (not sub-step by sub-step)


@numba.njit(cache=True)
def advance_batch(slots, t_cmd: np.ndarray, delta: np.ndarray, active: np.ndarray, n_sub: int) -> None:
    """:func:`advance` for N plants in one call: plant ``k`` (``slots[k]``, a :class:`PlantSlot`;
    a typed list of N) runs ``n_sub`` sub-steps with commands ``t_cmd[k]`` (N, 4) [N·m] and steer
    ``delta[k]`` [rad] where ``active[k]``. The same kernel as one plant's step, so each plant's
    result is bit for bit that of :meth:`Plant.step_trusted`."""
    for k in range(t_cmd.shape[0]):
        if active[k]:
            slot = slots[k]
            advance(slot.plant, t_cmd[k], delta[k], slot.mu, n_sub, slot.model)


@numba.njit(cache=True, parallel=True)
def advance_batch_threaded(slots, t_cmd: np.ndarray, delta: np.ndarray, active: np.ndarray,
                           n_sub: int) -> None:
    """:func:`advance_batch` with the plants shared out over numba's threads (each plant's
    arithmetic unchanged: the same result bit for bit, in any order)."""
    index = np.arange(t_cmd.shape[0])  # int64 (prange's own index is unsigned)
    for j in numba.prange(t_cmd.shape[0]):
        k = index[j]
        if active[k]:
            slot = slots[k]
            advance(slot.plant, t_cmd[k], delta[k], slot.mu, n_sub, slot.model)


@numba.njit(cache=True)
def _all_finite(x: np.ndarray) -> bool:
    for v in x:
        if not math.isfinite(v):
            return False
    return True


@numba.njit(cache=True)
def _mu_ok(mu: np.ndarray) -> bool:
    if mu.shape[0] != 4:
        return False
    for v in mu:
        if not 0.0 < v <= MU_MAX:
            return False
    return True


def torque_command(torque_nm) -> np.ndarray:
    """Four wheel torque commands as a fresh float64 array, or ``ValueError`` naming the problem
    (wrong shape, NaN or inf)."""
    cmd = np.array(torque_nm, dtype=float)
    if cmd.shape != (4,):
        raise ValueError(f"torque command must have shape (4,) (fl, fr, rl, rr), got {cmd.shape}")
    if not _all_finite_entry(cmd):
        raise ValueError(f"torque command must be finite, got {cmd}")
    return cmd


_all_finite_entry = compiled_entry(_all_finite, np.zeros(4))  # a fresh (4,) float64 array: this overload


class Plant:
    """The vehicle plant with its state, energy accumulators and last-sub-step outputs.

    ``step(torque_cmd, delta, mu, n_sub)`` advances ``n_sub`` sub-steps of ``dt``; the compiled
    kernel does all the work, so one call costs one Python→native transition.
    """

    def __init__(self, vehicle: VehicleParams, dt: float = 1e-3, motor: MotorModel | None = None,
                 fault: MotorFaultParams | None = None, braking: str = "motors", battery: str = "ideal"):
        if not dt > 0:
            raise ValueError(f"plant dt must be > 0, got {dt}")
        self.params = vehicle
        self.dt = float(dt)
        self.fault = fault if fault is not None else MotorFaultParams()
        """The motor fault this plant runs (``mode: none``: healthy; docs/design.md §14)."""
        self.pc = plant_constants(vehicle, self.fault, self.dt, braking, battery)
        self.braking = braking
        """``motors`` or ``blended`` (:data:`BRAKING_CODES`; ``ScenarioParams.braking``)."""
        self.battery = battery
        """``ideal`` or ``pack`` (:data:`BATTERY_CODES`; ``ScenarioParams.battery``)."""
        self.fault_state = np.zeros(N_FAULT_STATE)
        self.tc = tire_constants(vehicle.tire)
        self.motor = motor if motor is not None else MotorModel(vehicle.motor)
        self.state = np.zeros(N_STATE)
        self.energy = np.zeros(N_ENERGY)
        self.wheel = np.zeros((N_WHEEL_OUT, 4))
        self.body = np.zeros(4)
        self._kernel_state = PlantState(self.state, self.energy, self.wheel, self.body, self.fault_state)
        self._model = PlantModel(self.dt, self.pc, self.tc, self.motor.grid)
        w, st = self.wheel, self.state
        self.wheels = WheelView(*(_read_only(a) for a in (
            st[S_OMEGA:S_OMEGA + 4], st[S_TORQUE:S_TORQUE + 4], st[S_ON:S_ON + 4], w[W_SLIP],
            w[W_ALPHA], w[W_FX], w[W_FY], w[W_FZ], w[W_DMAX], w[W_TLIM], w[W_PLOSS], w[W_PIDLE],
            w[W_PSLIP], w[W_IDLE_LOSS])))
        """Named read-only views of the per-wheel state and outputs (:class:`WheelView`)."""
        e = self.energy
        self.wheel_energy = EnergyView(*(_read_only(e[k:k + 4]) for k in (E_MECH, E_LOSS, E_IDLE, E_BATT)))
        """Named read-only views of the per-wheel energy accumulators (:class:`EnergyView`)."""
        # one type-checked call (n_sub = 0 changes nothing), then the compiled overload directly
        self._advance = compiled_entry(advance, self._kernel_state, np.zeros(4), 0.0, np.ones(4), 0,
                                       self._model)

    def kernel_state(self) -> PlantState:
        """The plant's own state arrays (:class:`PlantState`; a kernel that writes them moves the plant)."""
        return self._kernel_state

    def kernel_constants(self) -> PlantModel:
        """What the plant's kernel reads besides its state (:class:`PlantModel`)."""
        return self._model

    def reset(self, speed_mps: float, x_m: float = 0.0, y_m: float = 0.0, heading_rad: float = 0.0,
              yaw_rate_radps: float = 0.0, lateral_speed_mps: float = 0.0) -> None:
        """Free rolling at ``speed_mps`` (wheels at R ω = wheel-centre speed), motors switched off
        where the idle model allows it (shaft torque = their drag), else energised at zero torque."""
        values = (speed_mps, x_m, y_m, heading_rad, yaw_rate_radps, lateral_speed_mps)
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"reset: initial state must be finite, got {values}")
        s = self.state
        s[:] = 0.0
        s[S_VX], s[S_VY], s[S_R] = speed_mps, lateral_speed_mps, yaw_rate_radps
        s[S_X], s[S_Y], s[S_PSI] = x_m, y_m, heading_rad
        ht = self.pc.half_track
        for i, side in enumerate(WHEEL_SIDE):
            y = side * ht
            s[S_OMEGA + i] = (speed_mps - yaw_rate_radps * y) / self.pc.radius
        self.energy[:] = 0.0
        self.wheel[:] = 0.0
        self.body[:] = 0.0
        self.fault_state[:] = 0.0  # the clock with it
        wheel_loads(0.0, 0.0, self.pc, self.wheel[W_FZ])
        pc = self.pc
        omega = s[S_OMEGA:S_OMEGA + 4]
        for i in range(4):
            self.wheel[W_TLIM, i] = torque_limit_nm(omega[i], pc.envelope)
        off = self.motor.can_switch_off(omega)
        s[S_ON:S_ON + 4] = np.where(off, 0.0, 1.0)
        s[S_TORQUE:S_TORQUE + 4] = -self.motor.off_drag_torque_nm(omega)
        self.wheel[W_IDLE_LOSS] = self.motor.idle_loss_w(omega)
        s[S_SOC] = self.pc.pack.initial_soc

    def step(self, torque_cmd_nm: np.ndarray, delta_rad: float, mu: np.ndarray, n_sub: int) -> None:
        """Advance ``n_sub`` sub-steps with torque commands [N·m], steer angle [rad] and road μ per
        wheel; ``ValueError`` for non-finite inputs, μ outside (0, 1.5] or a bad ``n_sub``."""
        torque_cmd_nm = torque_command(torque_cmd_nm)
        if not math.isfinite(delta_rad):
            raise ValueError(f"steer angle must be finite, got {delta_rad}")
        mu = np.ascontiguousarray(mu, dtype=float)
        if not _mu_ok(mu):
            raise ValueError(f"road mu must be 4 values in (0, {MU_MAX}], got {mu}")
        if not isinstance(n_sub, (int, np.integer)) or n_sub < 0:
            raise ValueError(f"n_sub must be an integer >= 0, got {n_sub!r}")
        self.step_trusted(torque_cmd_nm, float(delta_rad), mu, int(n_sub))

    def step_trusted(self, torque_cmd_nm: np.ndarray, delta_rad: float, mu: np.ndarray,
                     n_sub: int) -> None:
        """:meth:`step` without input checks, for callers that validated already: torques a
        float64 (4,) finite array (:func:`torque_command`), ``delta_rad`` a finite float, ``mu`` a
        float64 (4,) array in (0, 1.5], ``n_sub`` an int ≥ 0. Anything else is undefined."""
        self._advance(self._kernel_state, torque_cmd_nm, delta_rad, mu, n_sub, self._model)

    @property
    def time_s(self) -> float:
        """Time since reset [s]: ``n_sub · dt`` summed over the kernel's calls (its own clock, so a
        :class:`PlantBatch` moves it too)."""
        return self.fault_state.item(F_TIME)

    # ---- named read-only views
    @property
    def substeps(self) -> int:
        """Sub-steps since reset (the fault's clock: exact, unlike the summed ``time_s``)."""
        return int(self.fault_state[F_SUBSTEPS])

    @property
    def fault_active(self) -> bool:
        """The configured fault has struck (its onset sub-step has started)."""
        f = self.pc.fault
        return f.mode != FAULT_NONE and self.fault_state[F_SUBSTEPS] > f.onset_substep

    @property
    def speed_mps(self) -> float:
        return float(self.state[S_VX])

    @property
    def sideslip_rad(self) -> float:
        """β = atan2(v_y, max(|v_x|, 1 mm/s)) [rad]."""
        return detmath.atan2(self.state[S_VY], max(abs(self.state[S_VX]), 1e-3))

    @property
    def omega(self) -> np.ndarray:
        return self.wheels.omega_radps

    @property
    def torque(self) -> np.ndarray:
        return self.wheels.shaft_torque_nm

    def body_state(self) -> BodyState:
        """The body's state after the last sub-step (:class:`BodyState`)."""
        s = self.state[S_VX:S_PSI + 1].tolist()  # v_x, v_y, r, X, Y, ψ (indices 0 .. 5)
        s += self.body[B_AX:B_BETA_DOT + 1].tolist()  # a_x, a_y, β̇ (indices 0 .. 2)
        s.append(detmath.atan2(s[1], max(abs(s[0]), 1e-3)))
        return BodyState._make(s)


    def energy_totals(self) -> EnergyTotals:
        """Energy since reset (:class:`EnergyTotals`, copies)."""
        e, w = self.energy, self.wheel_energy
        return EnergyTotals(w.mechanical_j.copy(), motor_loss_j(w.energised_loss_j, w.idle_drag_j),
                            w.idle_drag_j.copy(), w.battery_j.copy(), float(e[E_SLIP]), float(e[E_DRAG]),
                            float(e[E_ROLL]), float(e[E_BRAKE]), float(e[E_REGEN]),
                            float(e[E_CHEM]) if self.pc.battery != 0 else None, float(e[E_OHMIC]))

    @property
    def soc(self) -> float:
        """The pack's state of charge (``battery: pack``; the initial value under ``ideal``)."""
        return self.state.item(S_SOC)

    def kinetic_energy_j(self) -> float:
        """Translational + yaw + wheel-spin kinetic energy [J]."""
        s, pc = self.state, self.pc
        return (0.5 * pc.m * (s[S_VX] ** 2 + s[S_VY] ** 2) + 0.5 * pc.iz * s[S_R] ** 2
                + 0.5 * pc.j_wheel * float(np.sum(s[S_OMEGA:S_OMEGA + 4] ** 2)))


class PlantBatch:
    """N plants advanced by one compiled call (:func:`advance_batch`), each on its own arrays: slot
    ``k`` holds a :class:`Plant` and the road-μ array it reads (:meth:`set`, again whenever the
    slot's plant is replaced), :meth:`step` advances the active ones. A plant in a batch stays an
    ordinary plant (its views, its own :meth:`Plant.step`). The slots are a typed list of
    :class:`PlantSlot` built and written by cached kernels (:mod:`hubev_gym.slots`): nothing is
    compiled when a batch is made."""

    def __init__(self, n: int, threaded: bool = False):
        if not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"PlantBatch size must be an integer >= 1, got {n!r}")
        self.n = int(n)
        self.threaded = bool(threaded)
        """Advance the plants on numba's threads (:func:`advance_batch_threaded`)."""
        self.plants: list[Plant | None] = [None] * self.n
        self._slots = None
        self._entry = None

    def set(self, k: int, plant: Plant, mu: np.ndarray) -> None:
        """Slot ``k`` runs ``plant`` on road μ ``mu`` (float64 (4,), read at every step: the
        caller updates it in place)."""
        slot = PlantSlot(plant.kernel_state(), mu, plant.kernel_constants())
        if self._slots is None:  # typed by the first plant (all plants share the types)
            self._slots = new_slots(slot, self.n)
        set_slot(self._slots, k, slot)
        self.plants[k] = plant

    def step(self, torque_cmd_nm: np.ndarray, delta_rad: np.ndarray, active: np.ndarray,
             n_sub: int) -> None:
        """Advance every plant ``k`` with ``active[k]`` by ``n_sub`` sub-steps with commands
        ``torque_cmd_nm[k]`` ((N, 4) float64 C-contiguous, finite) and steer ``delta_rad[k]`` ((N,),
        finite); inputs unchecked, as :meth:`Plant.step_trusted`."""
        if self._entry is None:
            if any(p is None for p in self.plants):
                raise RuntimeError("PlantBatch.step: every slot needs a plant (set)")
            kernel = advance_batch_threaded if self.threaded else advance_batch
            self._entry = native_entry(kernel, self._slots, torque_cmd_nm, delta_rad, active, n_sub)
        self._entry(self._slots, torque_cmd_nm, delta_rad, active, n_sub)
