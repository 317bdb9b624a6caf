"""Full-vehicle plant physics: tire, slip, loads, resistances, stability of the integration."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from hubev_gym.config import GRAVITY_MPS2
from hubev_gym.plant.tire import (
    axle_cornering_stiffness,
    slip_ratio,
    tire_constants,
    tire_forces,
)
from hubev_gym.plant.vehicle import B_AX, B_AY, S_R, S_VX, S_VY, W_FZ, W_SLIP, Plant

MU_DRY = np.full(4, 0.8)


@pytest.fixture(scope="module")
def plant(vehicle):
    return Plant(vehicle)


def _hold_speed(plant, v_target, delta, mu, seconds, k_p=2.0):
    """Uniform torque = resistances + P control on speed; 10 ms control steps."""
    pc = plant.pc
    for _ in range(int(seconds / 0.01)):
        v = plant.state[S_VX]
        f = pc.drag_k * v * v + pc.f_roll * pc.m * pc.g + pc.m * k_p * (v_target - v)
        plant.step(np.full(4, f * pc.radius / 4), delta, mu, 10)


def test_steady_state_yaw_gain_matches_eq4(plant, vehicle, controller):
    """At <= 0.3 g the plant's yaw-rate gain is within 5 % of Eq. 4 with the config's C_f, C_r.

    5 %: the plant has load transfer (degressive K_y), Magic-Formula curvature at ~20-30 % of the
    friction limit and steered-wheel kinematics that the linear 2-DOF model leaves out.
    """
    ch, ref = vehicle.chassis, controller.reference_model
    m, L, a, b = ch.mass_kg, ch.wheelbase_m, ch.cg_to_front_axle_m, ch.cg_to_rear_axle_m
    cf, cr = ref.cornering_stiffness_front_npr, ref.cornering_stiffness_rear_npr
    k = m / L**2 * (b * cr - a * cf) / (cf * cr)
    for v, a_y_target in ((15.0, 0.15), (25.0, 0.3)):
        gain = v / ((1 + k * v * v) * L)
        delta = a_y_target * GRAVITY_MPS2 / v / gain
        plant.reset(v)
        _hold_speed(plant, v, delta, np.full(4, 1.0), 6.0)
        r = plant.state[S_R]
        assert abs(r * plant.state[S_VX]) <= 0.3 * GRAVITY_MPS2 * 1.05
        assert r / delta == pytest.approx(v / ((1 + k * plant.state[S_VX] ** 2) * L), rel=0.05)


def test_config_cornering_stiffness_is_tire_slope(vehicle, controller):
    fz = vehicle.chassis.static_wheel_loads_n
    ref = controller.reference_model
    assert ref.cornering_stiffness_front_npr == pytest.approx(
        axle_cornering_stiffness(vehicle.tire, fz[0]), rel=1e-4)
    assert ref.cornering_stiffness_rear_npr == pytest.approx(
        axle_cornering_stiffness(vehicle.tire, fz[2]), rel=1e-4)
    # and the combined-slip tire at a small slip angle has that slope (finite difference)
    tc = tire_constants(vehicle.tire)
    alpha = 1e-4
    fy = tire_forces(0.0, alpha, fz[0], 0.8, tc)[1]
    assert -2 * fy / alpha == pytest.approx(ref.cornering_stiffness_front_npr, rel=1e-3)


def test_spin_on_ice_with_90_percent_torque(plant, vehicle):
    plant.reset(40 / 3.6)
    t = np.full(4, 0.9 * vehicle.motor.peak_torque_nm)
    for _ in range(100):  # 1 s
        plant.step(t, 0.0, np.full(4, 0.2), 10)
        if np.all(plant.wheel[W_SLIP] > 0.3):
            break
    assert np.all(plant.wheel[W_SLIP] > 0.3), plant.wheel[W_SLIP]
    assert plant.time_s <= 1.0 + 1e-9


def test_no_spin_on_dry_with_moderate_torque(plant):
    plant.reset(40 / 3.6)
    for _ in range(100):
        plant.step(np.full(4, 300.0), 0.0, MU_DRY, 10)
        assert np.all(plant.wheel[W_SLIP] < 0.05)
    # the car accelerates by about ΣT/R / (m + 4J/R²) less resistances
    assert plant.state[S_VX] > 40 / 3.6 + 1.5


def test_coasting_deceleration_is_drag_plus_rolling(vehicle):
    """ideal-off motors (no drag): drag + rolling resistance only (idle models: test_plant_bounds)."""
    plant = Plant(dataclasses.replace(vehicle, motor=dataclasses.replace(vehicle.motor,
                                                                         idle_loss="ideal-off")))
    v0 = 60 / 3.6
    plant.reset(v0)
    plant.step(np.zeros(4), 0.0, MU_DRY, 100)  # settle the wheels
    v1 = plant.state[S_VX]
    plant.step(np.zeros(4), 0.0, MU_DRY, 500)
    v2 = plant.state[S_VX]
    pc = plant.pc
    vm = 0.5 * (v1 + v2)
    expected = (pc.drag_k * vm * vm + pc.f_roll * pc.m * pc.g) / pc.m
    # 5 %: the spinning wheels' inertia (4J/R² = 3 % of m) also decelerates
    assert (v1 - v2) / 0.5 == pytest.approx(expected, rel=0.05)
    # with the wheels' inertia in the effective mass the match is to 0.5 %
    m_eff = pc.m + 4 * pc.j_wheel / pc.radius**2
    assert (v1 - v2) / 0.5 == pytest.approx(expected * pc.m / m_eff, rel=0.005)
    # free rolling: only the rolling-resistance moment, κ = −f_r F_z / K_x ≈ −7e-4
    assert np.all(np.abs(plant.wheel[W_SLIP]) < 2e-3)


def test_wheel_loads_and_transfer(plant, vehicle):
    plant.reset(20.0)
    fz = plant.wheel[W_FZ]
    np.testing.assert_allclose(fz, vehicle.chassis.static_wheel_loads_n, rtol=1e-12)
    # strong acceleration on dry road: load moves to the rear by m a_x h_g / L
    for _ in range(50):
        plant.step(np.full(4, 1000.0), 0.0, MU_DRY, 10)
    ax = plant.body[B_AX]
    ch = vehicle.chassis
    rear_gain = plant.wheel[W_FZ][2:].sum() - 2 * vehicle.chassis.static_wheel_loads_n[2]
    assert rear_gain == pytest.approx(ch.mass_kg * ax * ch.cg_height_m / ch.wheelbase_m, rel=0.05)
    assert plant.wheel[W_FZ].sum() == pytest.approx(ch.mass_kg * GRAVITY_MPS2, rel=1e-9)


def test_loads_never_negative_in_hard_cornering(plant):
    plant.reset(25.0)
    for _ in range(200):
        plant.step(np.full(4, 50.0), 0.12, np.full(4, 1.2), 10)
        assert np.all(plant.wheel[W_FZ] >= 0.0)


def test_mu_scales_peak_not_stiffness(vehicle):
    tc = tire_constants(vehicle.tire)
    fz = 4000.0
    k_small = 1e-4
    f_ice = tire_forces(k_small, 0.0, fz, 0.2, tc)[0]
    f_dry = tire_forces(k_small, 0.0, fz, 0.8, tc)[0]
    assert f_ice == pytest.approx(f_dry, rel=1e-2)  # same slip stiffness
    slips = np.linspace(0, 1, 2001)
    peak_ice = max(tire_forces(k, 0.0, fz, 0.2, tc)[0] for k in slips)
    peak_dry = max(tire_forces(k, 0.0, fz, 0.8, tc)[0] for k in slips)
    assert peak_dry / peak_ice == pytest.approx(4.0, rel=1e-3)
    assert peak_ice == pytest.approx(0.2 * fz, rel=1e-3)  # F_z = F_z0: no load sensitivity


def test_combined_slip_reduces_both_forces(vehicle):
    tc = tire_constants(vehicle.tire)
    fx_pure, _, _ = tire_forces(0.1, 0.0, 4000.0, 0.8, tc)
    _, fy_pure, _ = tire_forces(0.0, 0.05, 4000.0, 0.8, tc)
    fx_c, fy_c, _ = tire_forces(0.1, 0.05, 4000.0, 0.8, tc)
    assert 0 < fx_c < fx_pure and 0 > fy_c > fy_pure
    # a spinning wheel keeps little side force: the mechanism of low-μ spin-out
    _, fy_spin, _ = tire_forces(0.8, 0.05, 4000.0, 0.8, tc)
    assert abs(fy_spin) < 0.25 * abs(fy_pure)
    # friction ellipse is respected everywhere on a grid
    for k in np.linspace(-1, 1, 21):
        for a in np.linspace(-0.5, 0.5, 21):
            fx, fy, _ = tire_forces(k, a, 4000.0, 0.8, tc)
            assert math.hypot(fx, fy) <= 0.8 * 4000.0 * 1.0001


def test_tire_is_similar_across_mu(vehicle):
    """λ_μ scales the peak, not the stiffness, and the combined-slip weighting acts on slips
    normalised by λ_μ: in normalised slips (κ/λ_μ, α/λ_μ) the force/λ_μ is the same on every road."""
    tc = tire_constants(vehicle.tire)
    for kn in np.linspace(-1.5, 1.5, 13):
        for an in np.linspace(-0.6, 0.6, 13):
            ref = np.array(tire_forces(kn, an, 4500.0, 1.0, tc)[:2])
            for lam in (0.2, 0.5, 0.8):
                f = np.array(tire_forces(lam * kn, lam * an, 4500.0, lam, tc)[:2]) / lam
                np.testing.assert_allclose(f, ref, rtol=1e-9, atol=1e-6)


@given(st.floats(-200, 200), st.floats(-60, 60))
def test_slip_ratio_finite_and_bounded(omega_r, v):
    k = slip_ratio(omega_r, v, 0.1)
    assert math.isfinite(k)
    if omega_r * v >= 0:
        assert -1.0 <= k <= 1.0


def test_low_speed_stability(plant):
    """Brake to a stop, then stand still: the stiff wheel mode at v → 0 stays stable."""
    plant.reset(3.0)
    while plant.state[S_VX] > 0.3:
        plant.step(np.full(4, -150.0), 0.0, MU_DRY, 10)
    for _ in range(300):
        plant.step(np.zeros(4), 0.05, MU_DRY, 10)
        assert np.all(np.isfinite(plant.state))
    assert abs(plant.state[S_VX]) < 0.1 and abs(plant.state[S_VY]) < 0.05
    assert np.all(np.abs(plant.omega) < 0.5)
    # from rest, a drive torque starts the car without blowing up
    for _ in range(100):
        plant.step(np.full(4, 200.0), 0.0, MU_DRY, 10)
        assert np.all(np.isfinite(plant.state))
    assert plant.state[S_VX] > 1.0


def test_plant_energy_balance_random_drive(plant):
    """Battery energy = ΔKE + drag + rolling + tire slip work + motor loss (to round-off), while
    driving, braking (regeneration) and steering on a slippery road (no motor switches off here;
    with idle drag: test_plant_bounds)."""
    rng = np.random.default_rng(0)
    plant.reset(15.0)
    ke0 = plant.kinetic_energy_j()
    t = 0.0
    for k in range(800):
        t = k * 0.01
        torque = 350 * np.sin(0.7 * t + np.arange(4)) + rng.normal(0, 20, 4)
        plant.step(torque, 0.06 * math.sin(1.3 * t), np.full(4, 0.4), 10)
    e = plant.energy
    battery = e[8:12].sum()
    rhs = plant.kinetic_energy_j() - ke0 + e[13] + e[14] + e[12] + e[4:8].sum()
    scale = e[4:8].sum() + abs(e[0:4]).sum()
    # the discrete scheme conserves energy exactly (implicit wheel force closes the wheel balance,
    # the body update splits into a kick and a work-free rotation): only round-off remains over
    # 8000 sub-steps, far below the 1 % the brief asks for
    assert abs(battery - rhs) <= 1e-9 * scale, (battery, rhs)
    assert e[12] > 0 and e[13] > 0 and e[14] > 0  # dissipation is dissipation


def test_bad_inputs_raise_clear_errors(plant):
    plant.reset(10.0)
    mu = np.full(4, 0.8)
    with pytest.raises(ValueError, match="finite"):
        plant.step(np.array([0.0, np.inf, 0.0, 0.0]), 0.0, mu, 1)
    with pytest.raises(ValueError, match="shape"):
        plant.step(np.zeros(2), 0.0, mu, 1)
    with pytest.raises(ValueError, match="steer angle"):
        plant.step(np.zeros(4), float("nan"), mu, 1)
    with pytest.raises(ValueError, match="road mu"):
        plant.step(np.zeros(4), 0.0, np.array([0.8, 0.8, 0.0, 0.8]), 1)
    assert np.all(np.isfinite(plant.state))


@pytest.mark.parametrize("mu", [0.8, 0.2])
def test_skidpad_limit_is_near_mu_g(plant, mu):
    """Slowly increasing steer at 15 m/s: the body's lateral acceleration saturates at about μ g
    (85-100 %: the tires' load sensitivity costs a few percent under lateral load transfer, more
    on the high-μ road where the transfer is larger; measured 0.93 and 0.98)."""
    plant.reset(15.0)
    mus = np.full(4, mu)
    peak = 0.0
    pc = plant.pc
    for k in range(800):
        v = plant.state[S_VX]
        f = pc.drag_k * v * v + pc.f_roll * pc.m * pc.g + pc.m * 2.0 * (15.0 - v)
        plant.step(np.full(4, f * pc.radius / 4), 0.0005 * k * mu / 0.8, mus, 10)
        peak = max(peak, abs(plant.body[B_AY]))
    assert 0.85 * mu * GRAVITY_MPS2 <= peak <= 1.0 * mu * GRAVITY_MPS2, peak / (mu * GRAVITY_MPS2)
