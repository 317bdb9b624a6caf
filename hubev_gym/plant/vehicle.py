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
   off motor's shaft torque is its drag, −T_drag(ω);
4. wheel spin, linearly implicit in ω at the tyre's operating point (stable for the stiff
   tyre–wheel mode at any speed): the tyre force is linearised as F_x + k (ω⁺ − ω) with
   k = max(∂F_x/∂κ · ∂κ/∂ω, 0) — the local slope, never negative — so
   ω⁺ = ω + dt (T − R F_x − M_rr) / (J + dt R k);
5. the force handed to the body, F = F_x + k (ω⁺ − ω), is then held to what the tyre can give:
   |F| ≤ √(D² − F_y²) (the friction circle after the lateral force), and each force component
   lies between 0 and the value that stops the sliding it opposes at the sub-step's midpoint
   (F_x against R ω_mid − v_x,w,mid, F_y against v_y,w,mid: tyre slip work ≥ 0, the second law)
   and that does not drive it past zero by the sub-step's end (friction stops sliding);
   the torque the tyre cannot take goes into the wheel: ω⁺ = ω + dt (T − R F − M_rr) / J, so the
   wheel balance closes exactly with the force the body receives;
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
∫T_drag ω of off motors; tyre slip work ∫Σ(R ω F_x − F·v_contact), aerodynamic and
rolling-resistance work.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from hubev_gym._numba import compiled_entry
from hubev_gym.params import GRAVITY_MPS2, MU_MAX, VehicleParams
from hubev_gym.plant.motor import (
    DRAG_SMOOTHING_RADPS,
    MotorModel,
    can_switch_off,
    idle_code,
    map_loss_w,
    off_drag_torque_nm,
    torque_limit_nm,
    zero_command_loss_w,
)
from hubev_gym.plant.tire import (
    TireConstants,
    peak_friction,
    slip_angle,
    slip_ratio,
    tire_constants,
    tire_forces,
)

WHEELS = ("fl", "fr", "rl", "rr")
WHEEL_SIDE = (1.0, -1.0, 1.0, -1.0)  # +1 left (y > 0), −1 right, wheel order fl, fr, rl, rr

# state indices
S_VX, S_VY, S_R, S_X, S_Y, S_PSI = 0, 1, 2, 3, 4, 5
S_OMEGA = 6  # .. 9
S_TORQUE = 10  # .. 13 shaft torque (an off motor's: its drag)
S_AX, S_AY = 14, 15
S_ON = 16  # .. 19 1.0 energised, 0.0 switched off
N_STATE = 20

# energy accumulator indices (J)
E_MECH = 0  # .. 3  ∫ T ω dt per wheel
E_LOSS = 4  # .. 7  ∫ P_loss dt per wheel, energised motors (battery-paid)
E_BATT = 8  # .. 11 ∫ (T ω + P_loss) dt per wheel, energised motors
E_SLIP, E_DRAG, E_ROLL = 12, 13, 14
E_IDLE = 15  # .. 18 ∫ T_drag ω dt per wheel, off motors (paid by the vehicle's kinetic energy)
N_ENERGY = 19

# per-wheel outputs of the last sub-step, rows of ``Plant.wheel``
W_FZ, W_KAPPA, W_ALPHA, W_FX, W_FY, W_TLIM, W_PLOSS, W_DMAX, W_PSLIP, W_PIDLE, W_IDLE_LOSS = range(11)
N_WHEEL_OUT = 11
# W_FX, W_FY: the forces the body received; W_DMAX the tyre's friction limit D; W_PSLIP tyre slip
# power; W_PLOSS energised loss power; W_PIDLE an off motor's drag power; W_IDLE_LOSS the power a
# zero command would cost at this speed (drag if the motor may switch off, else no-load loss)
# body outputs of the last sub-step
B_AX, B_AY, B_BETA_DOT, B_RDOT = range(4)

N_SECOND_LAW_PASSES = 8


def motor_loss_j(energy: np.ndarray) -> float:
    """Motor loss [J] from the energy accumulator: the energised motors' loss plus the idle drag
    of the switched-off ones (everything dissipated in the motors)."""
    return float(energy[E_LOSS:E_LOSS + 4].sum() + energy[E_IDLE:E_IDLE + 4].sum())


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
    slip_ratio: np.ndarray         # true longitudinal slip (the tyre model's, not a measurement)
    slip_angle_rad: np.ndarray
    fx_n: np.ndarray               # tyre forces the body received, wheel frame
    fy_n: np.ndarray
    fz_n: np.ndarray               # vertical load
    friction_limit_n: np.ndarray   # the tyre's friction limit D
    torque_limit_nm: np.ndarray    # Eq. 10 envelope at the wheel's speed
    loss_power_w: np.ndarray       # energised motor loss (map)
    idle_drag_power_w: np.ndarray  # a switched-off motor's drag power
    slip_power_w: np.ndarray       # tyre slip power
    idle_loss_w: np.ndarray        # what a zero command would cost at this speed (idle model)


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
    sideslip_rad: float
    sideslip_rate_radps: float


class EnergyTotals(NamedTuple):
    """Energy since reset [J]: per wheel (4,) arrays and vehicle totals (copies)."""

    mechanical_j: np.ndarray   # ∫ T ω dt (an off motor's drag counts negative)
    motor_loss_j: np.ndarray   # energised loss + idle drag: everything dissipated in the motor
    idle_drag_j: np.ndarray    # ∫ T_drag ω dt of switched-off motors
    battery_j: np.ndarray      # ∫ (T ω + P_loss) dt of energised motors
    slip_work_j: float         # tyre slip work, longitudinal and lateral
    aero_drag_j: float
    rolling_j: float


class PlantConstants(NamedTuple):
    """Scalars the compiled kernel reads (SI)."""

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
    t_peak: float
    p_max: float
    w_rated: float
    w_max: float
    w_taper: float
    tau_motor: float
    idle: int        # idle-loss model code, hubev_gym.plant.motor.IDLE_*
    t_off: float
    w_emf: float     # pm: no switch-off above this wheel speed [rad/s]
    k_fric: float    # motor bearing friction [W/(rad/s)]
    k_wind: float    # windage [W/(rad/s)³]
    p_fe_max: float  # iron loss at top speed [W]
    fe_exp: float    # iron-loss speed exponent
    fz_front: float  # static load per front wheel [N]
    fz_rear: float   # static load per rear wheel [N]


def plant_constants(v: VehicleParams) -> PlantConstants:
    c, r, mo = v.chassis, v.resistance, v.motor
    return PlantConstants(
        c.mass_kg, c.yaw_inertia_kgm2, c.cg_to_front_axle_m, c.cg_to_rear_axle_m,
        0.5 * c.track_width_m, c.cg_height_m, c.wheel_radius_m, c.wheel_inertia_kgm2,
        c.roll_stiffness_front_share, c.load_transfer_time_constant_s,
        r.drag_factor_kgpm,
        r.rolling_resistance_coeff, GRAVITY_MPS2, mo.peak_torque_nm, mo.max_power_w,
        mo.rated_speed_radps, mo.max_speed_radps, mo.overspeed_taper_radps,
        mo.torque_time_constant_s, idle_code(mo), mo.off_torque_threshold_nm,
        mo.back_emf_limit_speed_radps, mo.friction_loss_w_per_radps, mo.windage_loss_w_per_radps3,
        mo.iron_loss_w_at_max_speed, mo.iron_loss_speed_exponent,
        c.static_wheel_loads_n[0], c.static_wheel_loads_n[2])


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
def _motor(cmd: float, t_prev: float, on_prev: float, w: float, tlim: float, alpha_lag: float,
           pc: PlantConstants) -> tuple[float, bool]:
    """(shaft torque [N·m], energised) after one sub-step; see the module docstring, step 3."""
    may_off = can_switch_off(w, pc.idle, pc.w_emf)
    # a command below the threshold asks the inverter to switch off: the torque decays
    # through the lag and the inverter stops once it is below the threshold too
    if may_off and abs(cmd) < pc.t_off:
        cmd = 0.0
    target = min(max(cmd, -tlim), tlim)
    t_em = t_prev if on_prev > 0.5 else 0.0  # an inverter switching on starts from zero current
    t_em += alpha_lag * (target - t_em)
    t_em = min(max(t_em, -tlim), tlim)
    if may_off and cmd == 0.0 and abs(t_em) < pc.t_off:
        return -off_drag_torque_nm(w, pc.idle, pc.k_fric, pc.k_wind, pc.p_fe_max, pc.fe_exp,
                                   pc.w_max), False
    return t_em, True


@numba.njit(cache=True, inline="always")
def _slip_rate(omega_r: float, vxw: float, radius: float, eps_v: float) -> float:
    """∂κ/∂ω of :func:`~hubev_gym.plant.tire.slip_ratio` [1/(rad/s)], ≥ 0 while ω and v_x,w do
    not point opposite ways."""
    if abs(omega_r) >= abs(vxw) and abs(omega_r) >= eps_v:
        return radius * vxw * math.copysign(1.0, omega_r) / (omega_r * omega_r)
    return radius / max(abs(vxw), eps_v)


@numba.njit(cache=True, inline="always")
def _between_zero_and(f: float, f_stop: float) -> float:
    """``f`` clipped to the interval between 0 and ``f_stop``."""
    return min(max(f, min(0.0, f_stop)), max(0.0, f_stop))


@numba.njit(cache=True)
def _body_accel(fxw: np.ndarray, fyw: np.ndarray, cs: np.ndarray, sn: np.ndarray, xs: np.ndarray,
                ys: np.ndarray, f_drag: float, pc: PlantConstants) -> tuple[float, float, float]:
    """(a_x, a_y, ṙ) of the body from wheel-frame forces (kick accelerations, body frame)."""
    sum_fx = -f_drag
    sum_fy = 0.0
    mz = 0.0
    for i in range(4):
        fxb = cs[i] * fxw[i] - sn[i] * fyw[i]
        fyb = sn[i] * fxw[i] + cs[i] * fyw[i]
        sum_fx += fxb
        sum_fy += fyb
        mz += xs[i] * fyb - ys[i] * fxb
    return sum_fx / pc.m, sum_fy / pc.m, mz / pc.iz


@numba.njit(cache=True)
def _hold_to_second_law(fxw: np.ndarray, fyw: np.ndarray, w_start: np.ndarray, rim_mid: np.ndarray,
                        v_long0: np.ndarray, v_lat0: np.ndarray, cs: np.ndarray, sn: np.ndarray,
                        xs: np.ndarray, ys: np.ndarray, vx: float, vy: float, r: float, f_drag: float,
                        dt: float, pc: PlantConstants) -> tuple[float, float, float]:
    """Step 5's sign rule, in place: each force component moves towards zero until it drives the
    sliding it opposes neither at the sub-step's midpoint (slip work ≥ 0) nor past zero by its
    end (a friction force stops sliding, it does not reverse it). Returns the body's (a_x, a_y, ṙ)
    under the final forces.

    ``w_start`` is ω at the start, ``rim_mid`` R ω at the midpoint with no tyre force;
    ``v_long0``/``v_lat0`` the contact velocities at the start (wheel frame). The body couples the
    wheels, so the rule is applied wheel by wheel with the body's accelerations updated after each
    change (Gauss-Seidel: four wheels pushing the same body mode must not each remove all of it)
    until no force moves by more than 1e-9 N."""
    half = 0.5 * dt
    r2_j = pc.radius * pc.radius / pc.j_wheel
    ax, ay, rdot = _body_accel(fxw, fyw, cs, sn, xs, ys, f_drag, pc)
    for _ in range(N_SECOND_LAW_PASSES):
        moved = False
        for i in range(4):
            vxm, vym, rm = vx + half * ax, vy + half * ay, r + half * rdot
            vxb = vxm - rm * ys[i]
            vyb = vym + rm * xs[i]
            v_long = cs[i] * vxb + sn[i] * vyb
            v_lat = -sn[i] * vxb + cs[i] * vyb
            # the body's mobility at the contact along each wheel axis [1/kg]
            lever_x = xs[i] * sn[i] - ys[i] * cs[i]
            lever_y = xs[i] * cs[i] + ys[i] * sn[i]
            mob_x = 1.0 / pc.m + lever_x * lever_x / pc.iz
            mob_y = 1.0 / pc.m + lever_y * lever_y / pc.iz
            # longitudinal: slip velocity R ω − v at the midpoint and the end, falling in F_x
            s_mid = rim_mid[i] - v_long + half * mob_x * fxw[i]
            s_end = 2.0 * s_mid - (pc.radius * w_start[i] - v_long0[i])
            f = _between_zero_and(fxw[i], s_mid / (half * (r2_j + mob_x)))
            f = _between_zero_and(f, s_end / (dt * (r2_j + mob_x)))
            # lateral: the sliding velocity v_y at the midpoint and the end, rising in F_y
            g = _between_zero_and(fyw[i], fyw[i] - v_lat / (half * mob_y))
            g = _between_zero_and(g, fyw[i] - (2.0 * v_lat - v_lat0[i]) / (dt * mob_y))
            dfx, dfy = f - fxw[i], g - fyw[i]
            if dfx != 0.0 or dfy != 0.0:
                moved = moved or abs(dfx) + abs(dfy) > 1e-9
                dfxb = cs[i] * dfx - sn[i] * dfy
                dfyb = sn[i] * dfx + cs[i] * dfy
                ax += dfxb / pc.m
                ay += dfyb / pc.m
                rdot += (xs[i] * dfyb - ys[i] * dfxb) / pc.iz
                fxw[i] = f
                fyw[i] = g
        if not moved:
            break
    return _body_accel(fxw, fyw, cs, sn, xs, ys, f_drag, pc)


@numba.njit(cache=True)
def advance(x: np.ndarray, energy: np.ndarray, wheel: np.ndarray, body: np.ndarray,
            t_cmd: np.ndarray, delta: float, mu: np.ndarray, n_sub: int, dt: float,
            pc: PlantConstants, tc: TireConstants, mt0: float, mdt: float, mw0: float, mdw: float,
            mloss: np.ndarray) -> None:
    """Advance the plant ``n_sub`` sub-steps of ``dt`` with wheel torque commands ``t_cmd`` [N·m],
    road-wheel steer angle ``delta`` [rad] (front wheels) and road friction ``mu`` per wheel."""
    fz = np.empty(4)
    fxw = np.empty(4)
    fyw = np.empty(4)
    rim_mid = np.empty(4)
    v_long0 = np.empty(4)
    v_lat0 = np.empty(4)
    w_start = np.empty(4)
    m_roll = np.empty(4)
    torque = np.empty(4)
    on = np.empty(4, dtype=np.bool_)
    xs = np.array([pc.a, pc.a, -pc.b, -pc.b])
    ys = np.array([WHEEL_SIDE[0] * pc.half_track, WHEEL_SIDE[1] * pc.half_track,
                   WHEEL_SIDE[2] * pc.half_track, WHEEL_SIDE[3] * pc.half_track])
    cd = math.cos(delta)
    sd = math.sin(delta)
    cs = np.array([cd, cd, 1.0, 1.0])
    sn = np.array([sd, sd, 0.0, 0.0])
    alpha_lag = 1.0 - math.exp(-dt / pc.tau_motor)
    alpha_load = 1.0 - math.exp(-dt / pc.tau_load)
    R = pc.radius
    J = pc.j_wheel
    for _ in range(n_sub):
        vx, vy, r = x[S_VX], x[S_VY], x[S_R]
        wheel_loads(x[S_AX], x[S_AY], pc, fz)
        for i in range(4):
            # wheel-centre velocity, body then wheel frame
            vxb = vx - r * ys[i]
            vyb = vy + r * xs[i]
            vxw = cs[i] * vxb + sn[i] * vyb
            vyw = -sn[i] * vxb + cs[i] * vyb
            w0 = x[S_OMEGA + i]
            tlim = torque_limit_nm(w0, pc.t_peak, pc.p_max, pc.w_rated, pc.w_max, pc.w_taper)
            torque[i], on[i] = _motor(t_cmd[i], x[S_TORQUE + i], x[S_ON + i], w0, tlim, alpha_lag, pc)
            # tyre at the start of the step, linearised in ω at its operating point
            kappa = slip_ratio(R * w0, vxw, tc.eps_v)
            alpha = slip_angle(vxw, vyw, tc.eps_v)
            fx0, fy, slope = tire_forces(kappa, alpha, fz[i], mu[i], tc)
            d_max = peak_friction(fz[i], mu[i], tc) * fz[i] if fz[i] > 1.0 else 0.0
            m_roll[i] = pc.f_roll * fz[i] * R * math.tanh(w0 / DRAG_SMOOTHING_RADPS)
            k = max(slope * _slip_rate(R * w0, vxw, R, tc.eps_v), 0.0)
            dw = dt * (torque[i] - R * fx0 - m_roll[i]) / (J + dt * R * k)
            f_cap = math.sqrt(max(d_max * d_max - fy * fy, 0.0))
            fxw[i] = min(max(fx0 + k * dw, -f_cap), f_cap)
            fyw[i] = fy
            w_start[i] = w0
            rim_mid[i] = R * (w0 + 0.5 * dt * (torque[i] - m_roll[i]) / J)
            v_long0[i] = vxw
            v_lat0[i] = vyw
            wheel[W_FZ, i] = fz[i]
            wheel[W_KAPPA, i] = kappa
            wheel[W_ALPHA, i] = alpha
            wheel[W_TLIM, i] = tlim
            wheel[W_DMAX, i] = d_max
        f_drag = pc.drag_k * vx * abs(vx)
        ax, ay, rdot = _hold_to_second_law(fxw, fyw, w_start, rim_mid, v_long0, v_lat0, cs, sn, xs, ys,
                                           vx, vy, r, f_drag, dt, pc)
        # force kick, then the body-frame velocity turns exactly by −r dt (the frame rotates):
        # the rotation does no work, so ΔKE = dt (v + dt a/2)·F exactly
        ux = vx + dt * ax
        uy = vy + dt * ay
        cr = math.cos(r * dt)
        sr = math.sin(r * dt)
        vx1 = cr * ux + sr * uy
        vy1 = -sr * ux + cr * uy
        r1 = r + dt * rdot
        vxm, vym, rm = vx + 0.5 * dt * ax, vy + 0.5 * dt * ay, 0.5 * (r + r1)
        for i in range(4):
            w0 = w_start[i]
            w1 = w0 + dt * (torque[i] - R * fxw[i] - m_roll[i]) / J
            x[S_OMEGA + i] = w1
            x[S_TORQUE + i] = torque[i]
            x[S_ON + i] = 1.0 if on[i] else 0.0
            w_mid = 0.5 * (w0 + w1)
            v_long = cs[i] * (vxm - rm * ys[i]) + sn[i] * (vym + rm * xs[i])
            v_lat = -sn[i] * (vxm - rm * ys[i]) + cs[i] * (vym + rm * xs[i])
            p_slip = fxw[i] * (R * w_mid - v_long) - fyw[i] * v_lat
            pmech = torque[i] * w_mid
            energy[E_MECH + i] += pmech * dt
            energy[E_SLIP] += p_slip * dt
            energy[E_ROLL] += m_roll[i] * w_mid * dt
            if on[i]:
                ploss = map_loss_w(torque[i], w_mid, mt0, mdt, mw0, mdw, mloss)
                energy[E_LOSS + i] += ploss * dt
                energy[E_BATT + i] += (pmech + ploss) * dt
                wheel[W_PLOSS, i] = ploss
                wheel[W_PIDLE, i] = 0.0
            else:
                energy[E_IDLE + i] -= pmech * dt
                wheel[W_PLOSS, i] = 0.0
                wheel[W_PIDLE, i] = -pmech
            wheel[W_FX, i] = fxw[i]
            wheel[W_FY, i] = fyw[i]
            wheel[W_PSLIP, i] = p_slip
        energy[E_DRAG] += f_drag * vxm * dt
        x[S_VX], x[S_VY], x[S_R] = vx1, vy1, r1
        psi = x[S_PSI]
        x[S_X] += dt * (vx1 * math.cos(psi) - vy1 * math.sin(psi))
        x[S_Y] += dt * (vx1 * math.sin(psi) + vy1 * math.cos(psi))
        x[S_PSI] = psi + dt * r1
        x[S_AX] += alpha_load * (ax - x[S_AX])
        x[S_AY] += alpha_load * (ay - x[S_AY])
        v2 = vx * vx + vy * vy
        body[B_AX] = ax
        body[B_AY] = ay
        body[B_RDOT] = rdot
        body[B_BETA_DOT] = ((vx * (ay - r * vx) - vy * (ax + r * vy)) / v2) if v2 > 1e-6 else 0.0
    for i in range(4):  # what a zero command would cost at the final speed (read once per call)
        wheel[W_IDLE_LOSS, i] = zero_command_loss_w(x[S_OMEGA + i], pc.idle, pc.w_emf, pc.k_fric, pc.k_wind,
                                                    pc.p_fe_max, pc.fe_exp, pc.w_max, mt0, mdt, mw0, mdw,
                                                    mloss)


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
    if not _all_finite(cmd):
        raise ValueError(f"torque command must be finite, got {cmd}")
    return cmd


class Plant:
    """The vehicle plant with its state, energy accumulators and last-sub-step outputs.

    ``step(torque_cmd, delta, mu, n_sub)`` advances ``n_sub`` sub-steps of ``dt``; the compiled
    kernel does all the work, so one call costs one Python→native transition.
    """

    def __init__(self, vehicle: VehicleParams, dt: float = 1e-3, motor: MotorModel | None = None):
        if not dt > 0:
            raise ValueError(f"plant dt must be > 0, got {dt}")
        self.params = vehicle
        self.dt = float(dt)
        self.pc = plant_constants(vehicle)
        self.tc = tire_constants(vehicle.tire)
        self.motor = motor if motor is not None else MotorModel(vehicle.motor)
        self._grid = self.motor.grid
        self.state = np.zeros(N_STATE)
        self.energy = np.zeros(N_ENERGY)
        self.wheel = np.zeros((N_WHEEL_OUT, 4))
        self.body = np.zeros(4)
        self.time_s = 0.0
        w, st = self.wheel, self.state
        self.wheels = WheelView(*(_read_only(a) for a in (
            st[S_OMEGA:S_OMEGA + 4], st[S_TORQUE:S_TORQUE + 4], st[S_ON:S_ON + 4], w[W_KAPPA],
            w[W_ALPHA], w[W_FX], w[W_FY], w[W_FZ], w[W_DMAX], w[W_TLIM], w[W_PLOSS], w[W_PIDLE],
            w[W_PSLIP], w[W_IDLE_LOSS])))
        """Named read-only views of the per-wheel state and outputs (:class:`WheelView`)."""
        # one type-checked call (n_sub = 0 changes nothing), then the compiled overload directly
        self._advance = compiled_entry(
            advance, self.state, self.energy, self.wheel, self.body, np.zeros(4), 0.0, np.ones(4), 0,
            self.dt, self.pc, self.tc, *self._grid)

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
        self.time_s = 0.0
        wheel_loads(0.0, 0.0, self.pc, self.wheel[W_FZ])
        pc = self.pc
        omega = s[S_OMEGA:S_OMEGA + 4]
        for i in range(4):
            self.wheel[W_TLIM, i] = torque_limit_nm(omega[i], pc.t_peak, pc.p_max, pc.w_rated,
                                                    pc.w_max, pc.w_taper)
        off = self.motor.can_switch_off(omega)
        s[S_ON:S_ON + 4] = np.where(off, 0.0, 1.0)
        s[S_TORQUE:S_TORQUE + 4] = -self.motor.off_drag_torque_nm(omega)
        self.wheel[W_IDLE_LOSS] = self.motor.idle_loss_w(omega)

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
        self._advance(self.state, self.energy, self.wheel, self.body, torque_cmd_nm, delta_rad, mu,
                      n_sub, self.dt, self.pc, self.tc, *self._grid)
        self.time_s += n_sub * self.dt

    # ---- named read-only views
    @property
    def speed_mps(self) -> float:
        return float(self.state[S_VX])

    @property
    def sideslip_rad(self) -> float:
        return math.atan2(self.state[S_VY], max(abs(self.state[S_VX]), 1e-3))

    @property
    def omega(self) -> np.ndarray:
        return self.wheels.omega_radps

    @property
    def torque(self) -> np.ndarray:
        return self.wheels.shaft_torque_nm

    def body_state(self) -> BodyState:
        """The body's state after the last sub-step (:class:`BodyState`)."""
        s = self.state
        return BodyState(float(s[S_VX]), float(s[S_VY]), float(s[S_R]), float(s[S_X]), float(s[S_Y]),
                         float(s[S_PSI]), float(self.body[B_AX]), float(self.body[B_AY]),
                         self.sideslip_rad, float(self.body[B_BETA_DOT]))

    def energy_totals(self) -> EnergyTotals:
        """Energy since reset (:class:`EnergyTotals`, copies)."""
        e = self.energy
        idle = e[E_IDLE:E_IDLE + 4].copy()
        return EnergyTotals(e[E_MECH:E_MECH + 4].copy(), e[E_LOSS:E_LOSS + 4] + idle, idle,
                            e[E_BATT:E_BATT + 4].copy(), float(e[E_SLIP]), float(e[E_DRAG]),
                            float(e[E_ROLL]))

    def kinetic_energy_j(self) -> float:
        """Translational + yaw + wheel-spin kinetic energy [J]."""
        s, pc = self.state, self.pc
        return (0.5 * pc.m * (s[S_VX] ** 2 + s[S_VY] ** 2) + 0.5 * pc.iz * s[S_R] ** 2
                + 0.5 * pc.j_wheel * float(np.sum(s[S_OMEGA:S_OMEGA + 4] ** 2)))
