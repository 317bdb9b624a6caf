"""Physical bounds of the plant that its own definitions cannot make true (docs/design.md §4 trap).

The energy balance closes by construction (slip work is defined from the force the body gets), so
it cannot see a tire handing over more force than friction allows. These tests check the bounds
themselves — friction limit per wheel and sub-step, the body's acceleration, tire slip work ≥ 0
per sub-step — under uniformly random and bang-bang torques at full scale, on μ 0.2, 0.8 and a μ
step; the plant against an independent stiff-solver reference; coast-down per idle model against
the deceleration predicted from the parameters.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from straight_line_reference import StraightLine

from hubev_gym.config import GRAVITY_MPS2, IDLE_LOSS_MODELS, config_file
from hubev_gym.plant.motor import physical_loss_w
from hubev_gym.plant.tire import tire_constants
from hubev_gym.plant.vehicle import (
    B_AX,
    B_AY,
    E_BATT,
    E_DRAG,
    E_IDLE,
    E_LOSS,
    E_ROLL,
    E_SLIP,
    S_OMEGA,
    S_VX,
    S_X,
    W_FX,
    W_FY,
    W_FZ,
    W_PSLIP,
    W_TLIM,
    Plant,
)


def _with_idle(vehicle, idle):
    return dataclasses.replace(vehicle, motor=dataclasses.replace(vehicle.motor, idle_loss=idle))


def _friction_limit(fz, mu, tire):
    """D = λ_μ μ_0(F_z) F_z written from the tire parameters (MF load sensitivity p_D2, floored at
    0.1 λ_μ as docs/physics.md states), not taken from the plant's outputs."""
    dfz = (fz - tire.nominal_load_n) / tire.nominal_load_n
    return mu * np.maximum(0.1, 1.0 + tire.friction_load_sensitivity * dfz) * fz


ROADS = {
    "ice": lambda x: 0.2,
    "dry": lambda x: 0.8,
    "mu_step": lambda x: 0.8 if (x % 40.0) < 20.0 else 0.2,  # a step every 20 m
}


def _campaign(vehicle, road, kind, seed, n_sub=3000, v0=15.0, steer=0.1):
    """Full-scale random or bang-bang torques (a held 10 ms, then redrawn) and random steering
    within ±``steer`` rad, one sub-step at a time; yields the plant after every sub-step with the
    inputs it took."""
    plant = Plant(vehicle)
    plant.reset(v0)
    rng = np.random.default_rng(seed)
    for k in range(n_sub):
        if k % 10 == 0:
            a = rng.uniform(-1, 1, 4) if kind == "random" else rng.choice([-1.0, 1.0], 4)
            delta = rng.uniform(-steer, steer)
        mu = road(plant.state[S_X])
        vx = plant.state[S_VX]
        slip_before = plant.energy[E_SLIP]
        plant.step(a * plant.wheel[W_TLIM], delta, np.full(4, mu), 1)
        yield plant, mu, vx, plant.energy[E_SLIP] - slip_before
        if v0 >= 1.0 and plant.state[S_VX] < 1.0:  # a bang-bang brake stops the car: start again
            plant.reset(v0)


@pytest.mark.parametrize("kind", ["random", "bang_bang"])
@pytest.mark.parametrize("road", sorted(ROADS))
def test_tire_forces_within_friction_and_slip_work_nonnegative(vehicle, road, kind):
    """Per wheel and sub-step: the force the body receives ≤ the friction limit D (margin 1e-9:
    round-off; the cap is exact), the body's horizontal acceleration ≤ Σ D / m + drag / m, and the
    tire slip work ≥ 0 per wheel and in total (second law; round-off margin 1e-9 J)."""
    tire = vehicle.tire
    worst_force = worst_accel = 0.0
    for plant, mu, vx, d_slip in _campaign(vehicle, ROADS[road], kind, seed=1):
        fz = plant.wheel[W_FZ]
        limit = _friction_limit(fz, mu, tire)
        force = np.hypot(plant.wheel[W_FX], plant.wheel[W_FY])
        worst_force = max(worst_force, float(np.max(force - limit)))
        drag = plant.pc.drag_k * vx * vx
        accel = math.hypot(plant.body[B_AX], plant.body[B_AY])
        worst_accel = max(worst_accel, accel - (limit.sum() + drag) / plant.pc.m)
        assert np.all(plant.wheel[W_PSLIP] * plant.dt >= -1e-9), plant.wheel[W_PSLIP]
        assert d_slip >= -1e-9, d_slip
    assert worst_force <= 1e-9 * 5000.0, worst_force
    assert worst_accel <= 1e-9, worst_accel


@pytest.mark.parametrize("v0", [0.0, 0.05, 0.5])
def test_bounds_hold_at_standstill_and_walking_pace(vehicle, v0):
    """The same bounds where the tire is stiffest relative to the wheel (the slip denominator is
    ε_v = 0.1 m/s) and wheels reverse: bang-bang torques of random size from rest, steering up to
    ±0.3 rad, μ switching 0.8 ↔ 0.2, under ``pm`` (off motors drag)."""
    tire = vehicle.tire
    plant = Plant(_with_idle(vehicle, "pm"))
    plant.reset(v0)
    rng = np.random.default_rng(5)
    for k in range(3000):
        if k % 10 == 0:
            a = rng.choice([-1.0, 1.0], 4) * rng.uniform(0, 1)
            delta = rng.uniform(-0.3, 0.3)
        mu = 0.8 if (k // 500) % 2 == 0 else 0.2  # a μ step every 0.5 s
        plant.step(a * plant.wheel[W_TLIM], delta, np.full(4, mu), 1)
        force = np.hypot(plant.wheel[W_FX], plant.wheel[W_FY])
        assert np.all(force <= _friction_limit(plant.wheel[W_FZ], mu, tire) + 1e-9 * 5000.0)
        assert np.all(plant.wheel[W_PSLIP] * plant.dt >= -1e-9), plant.wheel[W_PSLIP]


def test_a_parked_car_with_spinning_wheels_comes_to_rest(vehicle):
    """Car at rest, wheels spinning at 1 rad/s, no torque: friction stops the wheels. Past the
    tire's peak the wheel update is explicit; without the end-of-step limit of the second-law
    rule a wheel would jump over the stable slip range each step and flip its slip and force
    (±2300 N on μ 0.8) for ever at zero slip work. The force does not change sign once the wheels
    have caught up."""
    for mu in (0.2, 0.8):
        plant = Plant(_with_idle(vehicle, "ideal-off"))
        plant.reset(0.0)
        plant.state[S_OMEGA:S_OMEGA + 4] = 1.0
        fx = []
        for _ in range(400):
            plant.step(np.zeros(4), 0.0, np.full(4, mu), 1)
            fx.append(plant.wheel[W_FX, 0])
        late = np.array(fx[100:])
        assert np.all(late < 0.0) or np.all(late > 0.0)   # no sign flips
        assert np.max(np.abs(late)) < 20.0                 # only rolling resistance is left
        slip_speed = plant.pc.radius * plant.state[S_OMEGA:S_OMEGA + 4] - plant.state[S_VX]
        assert np.all(np.abs(slip_speed) < 1e-3)


@pytest.mark.parametrize("dt", [1e-3, 5e-3])
def test_a_sliding_parked_car_stops_sliding(vehicle, dt):
    """A car at rest with 1 cm/s of sideways speed, no torque: the tires stop it. Applied to all
    wheels at once (each removing the whole slide), the second-law rule would collapse the side
    forces to zero and let the car drift on at 5 ms sub-steps; it is applied wheel by wheel
    (Gauss-Seidel, docs/design.md §4), checked here at 1 and 5 ms."""
    plant = Plant(_with_idle(vehicle, "ideal-off"), dt=dt)
    plant.reset(0.0, lateral_speed_mps=0.01)
    plant.step(np.zeros(4), 0.0, np.full(4, 0.8), int(round(0.5 / dt)))
    assert abs(plant.state[1]) < 1e-9 and abs(plant.state[2]) < 1e-9  # v_y, yaw rate
    assert abs(plant.state[4]) < 1e-4  # it moved less than 0.1 mm sideways


def test_body_acceleration_from_state_differences_within_friction(vehicle):
    """The same bound read off the state itself (Δv over each sub-step, no force output used):
    under bang-bang torques on ice the car's speed changes by no more than (Σ D + drag)/m·dt."""
    tire = vehicle.tire
    m = vehicle.chassis.mass_kg
    for plant, mu, vx, _ in _campaign(vehicle, ROADS["ice"], "bang_bang", seed=3, n_sub=2000):
        if plant.state[S_VX] >= 14.999 and abs(plant.state[S_VX] - vx) < 1e-12:
            continue  # the campaign just reset the car
        limit = _friction_limit(plant.wheel[W_FZ], mu, tire).sum()
        dv = abs(plant.state[S_VX] - vx)
        # the body-frame v_x also turns with the yaw rate (Coriolis r v_y dt): a small allowance
        allowance = abs(plant.state[2] * plant.state[1]) * plant.dt + 1e-12
        assert dv <= (limit + plant.pc.drag_k * vx * vx) / m * plant.dt + allowance


def test_full_braking_torque_on_ice_stays_within_friction(vehicle):
    """−1000 N·m on all wheels at 11.1 m/s on μ 0.2. The tire can give about D ≈ 930 N front,
    615 N rear; a wheel update linearised at zero slip would hand the body ≈ 1650 N per front
    wheel (≈ 1.8 μg for ~0.3 s, docs/design.md §4). The deceleration peaks at about 1 μg (load
    sensitivity lets the light rear wheels exceed μ F_z by ~2 %, drag adds 1.6 %) and falls to the
    sliding level, 0.56 μg, as in the independent reference."""
    plant = Plant(_with_idle(vehicle, "ideal-off"))
    plant.reset(11.1)
    decel = []
    for _ in range(300):
        v = plant.state[S_VX]
        plant.step(np.full(4, -1000.0), 0.0, np.full(4, 0.2), 1)
        decel.append((v - plant.state[S_VX]) / plant.dt / (0.2 * GRAVITY_MPS2))
    assert max(decel) <= 1.04
    assert np.mean(decel[100:300]) == pytest.approx(0.56, abs=0.02)


REFERENCE_CASES = [
    ("brake_on_ice", 0.2, [(1.0, -1000.0)]),
    ("spin_up_on_ice", 0.2, [(1.0, 1250.0)]),
    ("brake_then_release_ice", 0.2, [(0.5, -1000.0), (0.5, 1250.0)]),
    ("brake_then_release_dry", 0.8, [(0.5, -1000.0), (0.5, 1250.0)]),
]


@pytest.mark.parametrize("name, mu, segments", REFERENCE_CASES, ids=[c[0] for c in REFERENCE_CASES])
def test_plant_matches_independent_stiff_reference(vehicle, name, mu, segments):
    """Straight line, full-scale torque steps (a motor torque of −1000 N·m does not lock the wheel,
    it drives it backwards to near its top speed; "release" then spins it forwards again): the 1 ms
    plant against the independent Radau solution of the same ODE (tests/straight_line_reference.py)
    every millisecond. Tolerances: body speed 0.02 m/s, wheel speed 2 rad/s (measured at most
    0.007 m/s and 0.7 rad/s: first-order sub-steps of 1 ms against rtol 1e-9); a wheel update
    linearised at the slope at zero slip is 0.2 m/s off after 0.1 s of the first case."""
    ref = StraightLine(config_file("vehicles", "default")).simulate(mu, segments, v0=11.1)
    plant = Plant(_with_idle(vehicle, "ideal-off"))  # the reference has no motor drag
    plant.reset(11.1)
    v, omega = [plant.state[S_VX]], [plant.state[S_OMEGA:S_OMEGA + 4].copy()]
    for duration, cmd in segments:
        for _ in range(int(round(duration / plant.dt))):
            plant.step(np.full(4, cmd), 0.0, np.full(4, mu), 1)
            v.append(plant.state[S_VX])
            omega.append(plant.state[S_OMEGA:S_OMEGA + 4].copy())
    assert len(v) == len(ref["v"])
    assert np.max(np.abs(np.array(v) - ref["v"])) <= 0.02
    assert np.max(np.abs(np.array(omega) - ref["omega"])) <= 2.0


# ------------------------------------------------------------------------ idle models, coast-down
def _predicted_coast_decel(vehicle, speed_mps, idle):
    """Deceleration of the coasting car from the parameters alone: (drag + rolling + 4 motor drag
    torques / R) / (m + 4 J / R²). The motor drag is what each idle model leaves on the wheel:
    ``induction`` friction + windage, ``pm`` also the iron loss, and only below the back-EMF limit
    speed (above it a PM motor stays energised at zero shaft torque)."""
    ch, res, mo = vehicle.chassis, vehicle.resistance, vehicle.motor
    r = ch.wheel_radius_m
    w = speed_mps / r
    drag_torque = 0.0
    if idle in ("induction", "pm"):
        drag_torque = mo.friction_loss_w_per_radps + mo.windage_loss_w_per_radps3 * w * w
    if idle == "pm":
        if w < mo.back_emf_limit_speed_rpm * math.pi / 30:
            iron_w = mo.iron_loss_w_at_max_speed * (w / mo.max_speed_radps) ** mo.iron_loss_speed_exponent
            drag_torque += iron_w / w
        else:
            drag_torque = 0.0
    force = (0.5 * res.air_density_kgpm3 * res.drag_coefficient * res.frontal_area_m2 * speed_mps ** 2
             + res.rolling_resistance_coeff * ch.mass_kg * GRAVITY_MPS2 + 4 * drag_torque / r)
    return force / (ch.mass_kg + 4 * ch.wheel_inertia_kgm2 / r**2)


@pytest.mark.parametrize("speed_kmh", [60.0, 100.0])
@pytest.mark.parametrize("idle", IDLE_LOSS_MODELS)
def test_coast_down_per_idle_model(vehicle, idle, speed_kmh):
    """All four motors commanded to zero: the car decelerates at the predicted rate (to 0.5 %:
    the measurement spans 0.4 s of falling speed; the independent reference gives 60 km/h:
    0.1820 / 0.1864 / 0.2128 m/s² for ideal-off / induction / pm). ``ideal-off`` and
    ``induction`` differ by the friction + windage term, ``pm`` adds the iron loss below the
    back-EMF limit speed (611 rpm = 72 km/h) and equals ``ideal-off`` above it; the battery pays
    nothing for a switched-off motor and the map's no-load loss for an energised one."""
    v = _with_idle(vehicle, idle)
    plant = Plant(v)
    v0 = speed_kmh / 3.6
    plant.reset(v0)
    plant.step(np.zeros(4), 0.0, np.full(4, 0.8), 100)  # settle the wheels' slip and the lags
    v1, e1 = plant.state[S_VX], plant.energy.copy()
    plant.step(np.zeros(4), 0.0, np.full(4, 0.8), 400)
    v2 = plant.state[S_VX]
    measured = (v1 - v2) / 0.4
    assert measured == pytest.approx(_predicted_coast_decel(v, 0.5 * (v1 + v2), idle), rel=0.005)
    battery_w = (plant.energy[E_BATT:E_BATT + 4] - e1[E_BATT:E_BATT + 4]).sum() / 0.4
    idle_w = (plant.energy[E_IDLE:E_IDLE + 4] - e1[E_IDLE:E_IDLE + 4]).sum() / 0.4
    energised = idle == "spinning" or (idle == "pm" and speed_kmh == 100.0)
    if energised:
        no_load = 4 * float(physical_loss_w(0.0, 0.5 * (v1 + v2) / v.chassis.wheel_radius_m, v.motor))
        assert battery_w == pytest.approx(no_load, rel=0.02)  # the map is within 1.5 % + 5 W
        assert idle_w == 0.0
    else:
        assert battery_w == 0.0
        assert (idle_w > 0.0) == (idle != "ideal-off")


@pytest.mark.parametrize("idle", IDLE_LOSS_MODELS)
def test_energy_balance_with_idle_drag(vehicle, idle):
    """battery = ΔKE + drag + rolling + slip work + motor loss + idle drag, to round-off, while
    motors switch on and off (a command that dips below the threshold on every wheel in turn),
    drive, regenerate and steer, under every idle model; and the idle drag is ≥ 0, 0 for ideal-off
    and spinning."""
    plant = Plant(_with_idle(vehicle, idle))
    plant.reset(15.0)
    ke0 = plant.kinetic_energy_j()
    rng = np.random.default_rng(0)
    for k in range(800):
        t = k * 0.01
        torque = 300 * np.sin(0.7 * t + np.arange(4)) + rng.normal(0, 20, 4)
        torque[k // 50 % 4] = 0.0  # one motor asked to switch off, each in turn
        plant.step(torque, 0.06 * math.sin(1.3 * t), np.full(4, 0.4), 10)
    e = plant.energy
    battery = e[E_BATT:E_BATT + 4].sum()
    idle_drag = e[E_IDLE:E_IDLE + 4].sum()
    rhs = (plant.kinetic_energy_j() - ke0 + e[E_DRAG] + e[E_ROLL] + e[E_SLIP]
           + e[E_LOSS:E_LOSS + 4].sum() + idle_drag)
    scale = e[E_LOSS:E_LOSS + 4].sum() + abs(e[0:4]).sum()
    assert abs(battery - rhs) <= 1e-9 * scale, (battery, rhs)
    assert idle_drag >= 0.0
    assert (idle_drag > 0.0) == (idle in ("induction", "pm"))


def test_off_motor_drag_is_paid_by_the_vehicle_not_the_battery(vehicle):
    """pm at 50 km/h (below the back-EMF limit): a switched-off motor draws nothing from the
    battery, its shaft torque is minus its drag (iron + friction + windage at that speed) and the
    drag power equals that torque times the wheel speed."""
    v = _with_idle(vehicle, "pm")
    plant = Plant(v)
    plant.reset(50 / 3.6)
    plant.step(np.array([0.0, 0.0, 100.0, 100.0]), 0.0, np.full(4, 0.8), 200)
    w = plant.omega[0]
    mo = v.motor
    expected = (mo.friction_loss_w_per_radps * w + mo.windage_loss_w_per_radps3 * w**3
                + mo.iron_loss_w_at_max_speed * (w / mo.max_speed_radps) ** mo.iron_loss_speed_exponent) / w
    # (the drag is taken at the sub-step's starting speed: 1e-4 covers one sub-step's speed change)
    np.testing.assert_allclose(plant.torque[:2], -expected, rtol=1e-4)
    before = plant.energy.copy()
    plant.step(np.array([0.0, 0.0, 100.0, 100.0]), 0.0, np.full(4, 0.8), 10)
    d = plant.energy - before
    assert d[E_BATT] == d[E_BATT + 1] == 0.0 and d[E_LOSS] == d[E_LOSS + 1] == 0.0
    assert d[E_IDLE] == pytest.approx(expected * w * 0.01, rel=1e-3)
    assert d[E_BATT + 2] > 0.0  # the driven rear motors pay for the traction


def test_tire_slope_is_the_derivative_of_the_force(vehicle):
    """The local slope ∂F_x/∂κ the wheel update linearises with equals a central difference of the
    combined-slip force, weighting and friction-circle cap included (it goes negative past the
    peak; the wheel update clamps its stiffness at 0, docs/design.md §4)."""
    from hubev_gym.plant.tire import tire_forces

    tc = tire_constants(vehicle.tire)
    rng = np.random.default_rng(1)
    negative = 0
    for _ in range(2000):
        k, a = rng.uniform(-1, 1), rng.uniform(-0.4, 0.4)
        fz, mu = rng.uniform(500, 8000), rng.uniform(0.15, 1.2)
        h = 1e-7
        num = (tire_forces(k + h, a, fz, mu, tc)[0] - tire_forces(k - h, a, fz, mu, tc)[0]) / (2 * h)
        slope = tire_forces(k, a, fz, mu, tc)[2]
        assert slope == pytest.approx(num, abs=1e-5 * fz)
        negative += slope < 0
    assert negative > 200  # the falling branch is really exercised


def test_reference_policy_on_the_mu_drop_stays_within_friction():
    """The reference on ``HubEV-DLC-MuDrop-v0``, where anti-slip acts after the drop (a wheel update
    linearised at zero slip hands over 1.06 μ F_z there): at every control step the force each
    wheel gives the body is within its friction limit."""
    import gymnasium as gym

    import hubev_gym  # noqa: F401
    from hubev_gym import make_policy

    env = gym.make("HubEV-DLC-MuDrop-v0")
    policy = make_policy("reference", env)
    obs, info = env.reset(seed=0)
    plant = env.unwrapped.loop.plant
    tire = env.unwrapped.setup.vehicle.tire
    worst = 0.0
    while True:
        mu = env.unwrapped.loop.road_mu.copy()  # the road under each wheel during the coming step
        obs, _, terminated, truncated, info = env.step(policy.act(obs, info))
        ratio = np.hypot(plant.wheel[W_FX], plant.wheel[W_FY]) / _friction_limit(plant.wheel[W_FZ], mu, tire)
        worst = max(worst, float(ratio.max()))
        if terminated or truncated:
            break
    assert env.unwrapped.episode_metrics()["completed"]
    assert 0.9 < worst <= 1.0 + 1e-9  # the limit is reached (anti-slip territory), never exceeded
