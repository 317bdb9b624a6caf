"""In-wheel motor: Eq. 10 envelope, loss map, Eq. 7-9 and the idle-loss choice."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hubev_gym.plant.motor import MotorModel, generate_map, physical_loss_w, read_stored_map


@pytest.fixture(scope="module")
def motor(vehicle):
    return MotorModel(vehicle.motor)


def test_envelope_eq10(motor, vehicle):
    p = vehicle.motor
    w_n = p.rated_speed_radps
    lim = motor.torque_limit_nm(np.array([0.0, 0.5 * w_n, w_n, w_n * (1 + 1e-9), 1.2 * w_n]))
    assert lim[0] == lim[1] == lim[2] == p.peak_torque_nm
    # continuity at n_N: the constant-power branch meets the constant-torque branch (config check: 1 %)
    assert lim[3] == pytest.approx(p.peak_torque_nm, rel=0.01)
    assert lim[4] == pytest.approx(p.max_power_w / (1.2 * w_n), rel=1e-12)
    # 9550 P / n form of Eq. 10 (n in rpm, P in kW) gives the same torque
    n_rpm = 1.2 * p.rated_speed_rpm
    assert lim[4] == pytest.approx(9550 * (p.max_power_w / 1e3) / n_rpm, rel=1e-3)
    assert motor.torque_limit_nm(p.max_speed_radps) == 0.0
    assert motor.torque_limit_nm(-0.5 * w_n) == p.peak_torque_nm  # symmetric in speed
    w = np.linspace(0, 1.1 * p.max_speed_radps, 5000)
    t = motor.torque_limit_nm(w)
    assert np.all(np.diff(t) <= 1e-9)  # never rises with speed
    assert np.max(np.abs(np.diff(t))) < 0.02 * p.peak_torque_nm  # no jumps on a 0.04 rad/s grid


def _inside_envelope(motor, p, n=60):
    t = np.linspace(-p.peak_torque_nm, p.peak_torque_nm, 2 * n + 1)
    w = np.linspace(1.0, p.max_speed_radps * 0.97, n)
    tt, ww = np.meshgrid(t, w, indexing="ij")
    inside = (np.abs(tt) <= motor.torque_limit_nm(ww)) & (np.abs(tt) >= 5.0)
    return tt[inside], ww[inside]


def test_efficiency_and_loss_bounds(motor, vehicle):
    tt, ww = _inside_envelope(motor, vehicle.motor)
    eta = motor.efficiency(tt, ww)
    loss = motor.loss_w(tt, ww)
    assert np.all(loss >= 0)
    motoring = tt > 0
    assert np.all((eta[motoring] > 0) & (eta[motoring] <= 1))
    assert np.all((eta[~motoring] >= 0) & (eta[~motoring] <= 1))
    # Eq. 7 both ways round: P_loss = Tω(1/η − 1) driving, Tω(η − 1) regenerating
    pm = tt * ww
    np.testing.assert_allclose(loss[motoring], pm[motoring] * (1 / eta[motoring] - 1), rtol=1e-9)
    gen = (~motoring) & (eta > 0)
    np.testing.assert_allclose(loss[gen], pm[gen] * (eta[gen] - 1), rtol=1e-9)


def test_map_peak_efficiency_is_realistic(motor, vehicle):
    tt, ww = _inside_envelope(motor, vehicle.motor, n=120)
    peak = motor.efficiency(tt, ww).max()
    assert 0.90 <= peak <= 0.97, peak


def test_cruise_efficiency_is_poor(motor, vehicle):
    """At 100 km/h each motor carries ~1/4 of drag + rolling resistance: η is visibly poorer there
    than at 4x that torque, the regime the paper's energy saving comes from."""
    ch, r = vehicle.chassis, vehicle.resistance
    v = 100 / 3.6
    f_res = 0.5 * r.air_density_kgpm3 * r.drag_coefficient * r.frontal_area_m2 * v**2 \
        + r.rolling_resistance_coeff * ch.mass_kg * 9.81
    t_cruise = f_res * ch.wheel_radius_m / 4
    w = v / ch.wheel_radius_m
    eta_1, eta_4 = motor.efficiency([t_cruise, 4 * t_cruise], [w, w])
    assert eta_4 - eta_1 > 0.05, (eta_1, eta_4)
    # concentrating the same total torque on two motors loses less than sharing it on four
    assert 2 * motor.loss_w(2 * t_cruise, w) < 4 * motor.loss_w(t_cruise, w)


def test_stored_map_matches_loss_model(vehicle):
    """The data file is what the physical loss model generates from the config (no drift)."""
    stored = read_stored_map(vehicle.motor)
    fresh = generate_map(vehicle.motor)
    np.testing.assert_allclose(stored.loss_w, fresh.loss_w, rtol=1e-12)
    np.testing.assert_allclose(stored.efficiency, fresh.efficiency, rtol=1e-12)


@settings(max_examples=200, deadline=None)
@given(st.floats(-1250, 1250), st.floats(0, 167))
def test_bilinear_map_reproduces_loss_model(t, w):
    """Between grid nodes the interpolated loss stays within 1.5 % of the loss model (+5 W)."""
    from hubev_gym.config import load_vehicle
    p = load_vehicle().motor
    m = _cached_model(p)
    exact = float(physical_loss_w(t, w, p))
    assert abs(m.loss_w(t, w) - exact) <= 0.015 * exact + 5.0 or abs(t) < p.off_torque_threshold_nm


_MODELS = {}


def _cached_model(p):
    if p not in _MODELS:
        _MODELS[p] = MotorModel(p)
    return _MODELS[p]


def _model(vehicle, idle):
    return MotorModel(dataclasses.replace(vehicle.motor, idle_loss=idle))


@pytest.mark.parametrize("w", [40.0, 80.0])  # 45 km/h (below the 64 rad/s back-EMF limit), 90 km/h
def test_idle_loss_models(vehicle, w):
    """What a zero command costs at ω, by technology, from the loss-model terms themselves:
    ideal-off nothing; induction friction + windage; pm iron + friction + windage below the
    back-EMF limit speed and the full energised no-load loss above it; spinning the full no-load
    loss. Energised (|T| above the threshold) every model pays the same map loss."""
    mo = vehicle.motor
    friction_windage = mo.friction_loss_w_per_radps * w + mo.windage_loss_w_per_radps3 * w**3
    iron = mo.iron_loss_w_at_max_speed * (w / mo.max_speed_radps) ** mo.iron_loss_speed_exponent
    no_load = float(physical_loss_w(0.0, w, mo))
    below_emf = w < mo.back_emf_limit_speed_radps
    expected = {"ideal-off": 0.0, "induction": friction_windage,
                "pm": friction_windage + iron if below_emf else no_load, "spinning": no_load}
    for idle, loss in expected.items():
        m = _model(vehicle, idle)
        # the map is within 1.5 % + 5 W of the model; the drag terms are exact
        assert float(m.loss_w(0.0, w)) == pytest.approx(loss, rel=0.015, abs=5.0 if loss else 0.0)
        assert float(m.idle_loss_w(w)) == float(m.loss_w(0.0, w))
        assert m.loss_w(100.0, w) == _model(vehicle, "spinning").loss_w(100.0, w)
    assert no_load > friction_windage + iron > friction_windage > 0  # the inverter idle at least


def test_loss_coefficient_eq9(motor):
    w = 80.0
    for t in (50.0, 300.0, -200.0):
        g = motor.loss_coefficient(t, w)
        assert g * t == pytest.approx(float(motor.loss_w(t, w)), rel=1e-9)  # Eq. 8
        assert math.copysign(1, g) == math.copysign(1, t)  # Eq. 9 sign: g > 0 driving, < 0 regen
    # near zero torque η → 0: g is taken at the floor torque, never explodes
    g0 = motor.loss_coefficient(0.0, w)
    assert np.isfinite(g0) and 0 < g0 <= 200.0


def test_torque_lag_is_first_order(vehicle):
    """A command step reaches 1 − e⁻¹ of its value after one time constant (exact discretisation
    of the lag; 1 ms sub-steps)."""
    from hubev_gym.plant.vehicle import Plant

    plant = Plant(vehicle)
    plant.reset(20.0)
    tau = vehicle.motor.torque_time_constant_s
    n = int(round(tau / plant.dt))
    plant.step(np.full(4, 400.0), 0.0, np.full(4, 0.9), n)
    np.testing.assert_allclose(plant.torque, 400.0 * (1 - math.exp(-n * plant.dt / tau)), rtol=1e-9)
    plant.step(np.full(4, 400.0), 0.0, np.full(4, 0.9), 10 * n)
    np.testing.assert_allclose(plant.torque, 400.0, rtol=1e-4)
    # the envelope clips the command: above n_N the motor cannot give the peak torque
    fast = Plant(vehicle)
    w = 1.5 * vehicle.motor.rated_speed_radps
    fast.reset(w * vehicle.chassis.wheel_radius_m)
    fast.step(np.full(4, 5000.0), 0.0, np.full(4, 1.2), 200)
    assert np.all(fast.torque <= vehicle.motor.max_power_w / w * 1.001)


@pytest.mark.parametrize("mode, zero_loss", [("ideal-off", True), ("spinning", False)])
def test_idle_loss_choice_decides_coasting_loss(vehicle, mode, zero_loss):
    """docs/design.md §5: coasting with zero torque costs nothing under ideal-off, and the no-load loss
    of four spinning motors when they cannot switch off (the other models: test_plant_bounds)."""
    from hubev_gym.plant.vehicle import E_BATT, E_LOSS, Plant

    v = dataclasses.replace(vehicle, motor=dataclasses.replace(vehicle.motor, idle_loss=mode))
    plant = Plant(v)
    plant.reset(100 / 3.6)
    plant.step(np.zeros(4), 0.0, np.full(4, 0.8), 1000)
    loss = plant.energy[E_LOSS:E_LOSS + 4]
    if zero_loss:
        assert np.all(loss == 0.0) and np.all(plant.energy[E_BATT:E_BATT + 4] == 0.0)
    else:
        w = plant.omega.mean()
        # ~600 W per motor at 100 km/h for 1 s (speed falls a little while coasting)
        assert loss.sum() == pytest.approx(4 * float(physical_loss_w(0.0, w, v.motor)), rel=0.05)


def test_switch_off_follows_the_torque_lag(vehicle):
    """ideal-off: a zero command lets the torque decay through the lag (no instant drop) and the
    inverter stops, at zero loss, once the torque is below the threshold."""
    from hubev_gym.plant.vehicle import E_LOSS, W_PLOSS, Plant

    plant = Plant(dataclasses.replace(vehicle, motor=dataclasses.replace(vehicle.motor,
                                                                         idle_loss="ideal-off")))
    plant.reset(20.0)
    plant.step(np.full(4, 300.0), 0.0, np.full(4, 0.9), 200)
    t0 = plant.torque.copy()
    plant.step(np.zeros(4), 0.0, np.full(4, 0.9), 1)
    tau = vehicle.motor.torque_time_constant_s
    np.testing.assert_allclose(plant.torque, t0 * math.exp(-plant.dt / tau), rtol=1e-9)
    assert np.all(plant.wheel[W_PLOSS] > 0)  # still energised while the torque decays
    # below 1 N·m after τ ln(300) ≈ 86 ms: then off, torque exactly 0 and no more loss
    plant.step(np.zeros(4), 0.0, np.full(4, 0.9), 100)
    assert np.all(plant.torque == 0.0) and np.all(plant.wheel[W_PLOSS] == 0.0)
    loss = plant.energy[E_LOSS:E_LOSS + 4].copy()
    plant.step(np.zeros(4), 0.0, np.full(4, 0.9), 100)
    np.testing.assert_array_equal(plant.energy[E_LOSS:E_LOSS + 4], loss)
