"""The ESC sine-with-dwell family (FMVSS No. 126 S5.2, S7.6, S7.9; hubev_gym.families.esc; S7.11:
tests/test_esc_processing.py)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import hubev_gym  # noqa: F401  (registers the envs)
from hubev_gym.config import GRAVITY_MPS2, ConfigError, SteeringParams, load_scenario
from hubev_gym.control.effectiveness import even_split
from hubev_gym.families.esc.criteria import SineWithDwellCriteria
from hubev_gym.families.esc.sis import reference_angle_deg, run_sis, sis_setup
from hubev_gym.maneuvers.steering import SteeringProgram, amplitude_series
from hubev_gym.simulation import ClosedLoop
from hubev_gym.tools.evaluation import evaluate

ENV = "HubEV-ESC-SineWithDwell-v0"
F = 0.7  # S7.9.1


def _program(factor=5.0, direction="left", a_deg=20.0, start=0.5):
    p = SteeringParams(kind="sine_with_dwell", start_time_s=start, direction=direction,
                       amplitude_factor=factor)
    return SteeringProgram(p, math.radians(a_deg))


# ------------------------------------------------------------------------------ the waveform
@pytest.mark.parametrize("direction", ["left", "right"])
def test_handwheel_waveform_is_the_standards_sine_with_dwell(direction):
    """S7.9.1: 0.7 Hz sine to the second peak, 500 ms dwell there, the last quarter back to zero;
    BOS, the sign change, the peaks and COS at their times to 1 ms (sampled at 0.1 ms)."""
    prog = _program(5.0, direction, a_deg=20.0, start=0.5)
    s = 1.0 if direction == "left" else -1.0
    amp = math.radians(100.0)
    t = np.arange(0.0, 5.0, 1e-4)
    d = np.array([prog.handwheel_rad(x) for x in t])
    bos, cos = 0.5, 0.5 + 1 / F + 0.5
    assert prog.bos_s == bos and prog.cos_s == pytest.approx(cos, abs=1e-12)
    # zero before BOS and after COS; first motion right after BOS, in the chosen direction
    assert np.all(d[t <= bos] == 0.0) and np.all(d[t >= cos] == 0.0)
    assert s * d[np.searchsorted(t, bos + 1e-3)] > 0
    # the first quarter-and-half of a 0.7 Hz sine of amplitude 100° (an independent formula)
    lobe = (t > bos) & (t < bos + 0.75 / F)
    np.testing.assert_allclose(d[lobe], s * amp * np.sin(2 * np.pi * F * (t[lobe] - bos)), atol=1e-12)
    # first peak at BOS + 1/(4f), sign change at BOS + 1/(2f)
    assert t[np.argmax(s * d)] == pytest.approx(bos + 0.25 / F, abs=1e-3)
    change = t[np.flatnonzero((s * d[:-1] > 0) & (s * d[1:] <= 0))[0]]
    assert change == pytest.approx(bos + 0.5 / F, abs=1e-3)
    # the dwell: at −amplitude for 500 ms from the second peak at BOS + 3/(4f)
    held = t[np.abs(d + s * amp) < 1e-9]
    assert held[0] == pytest.approx(bos + 0.75 / F, abs=1e-3)
    assert held[-1] - held[0] == pytest.approx(0.5, abs=1e-3)
    # the last quarter: −amplitude · cos back to zero at COS
    tail = (t > held[-1]) & (t < cos)
    np.testing.assert_allclose(d[tail], -s * amp * np.cos(2 * np.pi * F * (t[tail] - held[-1])), atol=2e-3)
    assert t[np.flatnonzero(d != 0)[-1]] == pytest.approx(cos, abs=1e-3)


def test_the_closed_loop_steers_with_the_program_and_coasts():
    """The env applies the program (road wheel = handwheel / 16, held over each control step from its
    start), the pedal is released (F_x = 0), and the episode completes at COS + 2.5 s by time."""
    import gymnasium as gym

    env = gym.make(ENV, record_history=True, scenario_overrides={"steering": {"amplitude_factor": 1.5}})
    base = env.unwrapped
    env.reset(seed=0)
    done = False
    while not done:
        _, _, term, trunc, info = env.step(np.zeros(4))
        done = term or trunc
    h = base.history
    prog = base.loop.steering
    start = h["t_s"] - base.loop.dt
    expected = np.array([prog.road_wheel_rad(x) for x in start])
    np.testing.assert_allclose(h["delta_rad"], expected, atol=1e-12)
    assert np.all(h["fx_demand_n"] == 0.0)
    m = base.episode_metrics()
    assert m["termination_reason"] == "completed" and trunc and not term
    assert h["t_s"][-1] == pytest.approx(prog.cos_s + 2.5, abs=base.loop.dt + 1e-9)


# ------------------------------------------------------------------------- amplitude series
@pytest.mark.parametrize(("a_deg", "last_step", "final_deg"), [
    (20.0, 13.5, None),     # 6.5A = 130° < 270°: the 0.5A steps go on to 13.5A = 270° exactly
    (19.9, 13.5, 270.0),    # 13.5A = 268.65° < 270°, 14A > 270°: then a final run of 270°
    (41.0, 6.5, 270.0),     # 6.5A = 266.5° < 270°: final 270°
    (45.0, 6.5, None),      # 270° <= 6.5A = 292.5° <= 300°: the final run is 6.5A
    (50.0, 6.0, None),      # 6.5A = 325° > 300°: the final run is 300° = 6A
    (55.0, 5.0, 300.0),     # 5.5A = 302.5° > 300°: after 5A = 275° the final run is 300°
])
def test_amplitude_series_follows_s7_9_4(a_deg, last_step, final_deg):
    """S7.9.4: from 1.5A in steps of 0.5A; the final run is the greater of 6.5A and 270°, unless
    6.5A (or any 0.5A step up to it) exceeds 300°, when it is 300°."""
    steps = np.arange(1.5, last_step + 0.25, 0.5)
    expected = list(steps * a_deg) + ([final_deg] if final_deg is not None else [])
    factors, amps = amplitude_series(a_deg)
    np.testing.assert_allclose(amps, expected, rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.array(factors) * a_deg, amps, rtol=1e-12)
    with pytest.raises(ConfigError, match="reference_angle_deg"):
        amplitude_series(-1.0)


# ------------------------------------------------------------------- criteria on a synthetic trace
def _trace(prog, tau_s, ay_mps2, end_s=None):
    """A hand-built run: the program's handwheel angle; a first lobe of yaw rate, a bump to −P
    (the second steer's direction for a left start) peaking at 1.7 s, then exponential decay with
    time constant ``tau_s``; constant a_y from BOS. (Known answers through the standard's filters:
    tests/test_esc_processing.py.)"""
    s = prog.sign
    dt = 0.01
    t = np.arange(0.0, (end_s or prog.end_time_s) + 1e-9, dt)
    peak_t, p = 1.7, 0.6
    y = np.zeros_like(t)
    first = (t > prog.bos_s) & (t <= prog.sign_change_s)
    y[first] = 0.3 * np.sin(np.pi * (t[first] - prog.bos_s) / (prog.sign_change_s - prog.bos_s))
    rise = (t > prog.sign_change_s) & (t <= peak_t)
    y[rise] = -p * np.sin(0.5 * np.pi * (t[rise] - prog.sign_change_s) / (peak_t - prog.sign_change_s))
    fall = t > peak_t
    y[fall] = -p * np.exp(-(t[fall] - peak_t) / tau_s)
    ay = np.where(t >= prog.bos_s - 1e-9, ay_mps2, 0.0)
    hw = np.array([prog.handwheel_rad(x) for x in t])
    return t, hw, s * y, s * ay


def test_a_run_that_ends_early_fails_with_finite_values():
    """Ended at COS + 1.2 s (a spin-out): the 1.75 s ratio is reported as 1.0 and the test fails."""
    prog = _program(6.0)
    tau = (prog.cos_s + 1.0 - 1.7) / math.log(1 / 0.30)
    crit = SineWithDwellCriteria(None, prog)
    for row in zip(*_trace(prog, tau, 4.0, end_s=prog.cos_s + 1.2), strict=True):
        crit.record(*row)
    m = crit.result()
    # 30 % at the program's COS + 1 s; S7.11.7's COS is ~15 ms later: a little less
    assert 0.28 < m["esc_yaw_ratio_1s"] < 0.30 and m["esc_yaw_ratio_1_75s"] == 1.0
    assert not m["esc_measured"] and not m["esc_pass"]
    assert all(math.isfinite(v) for v in m.values())


# --------------------------------------------------------------------------- SIS on the plant
def test_slowly_increasing_steer_finds_the_0_3_g_angle():
    """S7.6: the regression over 0.1-0.375 g gives the angle of 0.3 g. At a quasi-static ramp
    (1 deg/s) a constant steer at that angle gives 0.3 g ± 2 % in steady state at 80 km/h. At the
    standard's 13.5 deg/s the line carries the lateral acceleration's lag behind the ramp (its
    intercept, < 0 g): A is larger, by the lag times the rate, and a constant steer at it gives
    more than 0.3 g; this is the standard's A (the env's), documented, not corrected."""
    setup = load_scenario("esc_sine_with_dwell")
    veh, ctl, drv = setup.vehicle, setup.controller, setup.scenario.driver
    slow = run_sis(sis_setup(veh, ctl, drv, 0.001, 0.01, 16.0, "left", rate_deg_per_s=1.0))
    std = run_sis(sis_setup(veh, ctl, drv, 0.001, 0.01, 16.0, "left"))
    assert abs(slow.intercept_g) < 0.005  # quasi-static: the line goes through the origin
    lag_s = -std.intercept_g / std.slope_g_per_deg / 13.5
    assert 0.05 < lag_s < 0.2  # a passenger car's a_y lag at 80 km/h
    assert reference_angle_deg(setup) == std.angle_deg  # left and right alike (the plant is symmetric)
    assert std.angle_deg > slow.angle_deg

    base = sis_setup(veh, ctl, drv, 0.001, 0.01, 16.0, "left", rate_deg_per_s=13.5)
    sc = dataclasses.replace(base.scenario, steering=dataclasses.replace(
        base.scenario.steering, hold_angle_deg=slow.angle_deg),
        simulation=dataclasses.replace(base.scenario.simulation, max_duration_s=6.0))
    loop = ClosedLoop(dataclasses.replace(base, scenario=sc), upper_layer="none", record=True)
    ctx = loop.reset()
    while not loop.done:
        ctx = loop.step(even_split(ctx.effectiveness, ctx.fx_demand_n, 0.0, ctx.torque_limit_nm)).context
    h = loop.history
    last = h["t_s"] > 5.0  # held since 1 + 18.1/13.5 = 2.3 s
    ay_g = h["ay_mps2"][last] / GRAVITY_MPS2
    assert np.ptp(ay_g) < 1e-3  # steady state
    assert ay_g.mean() == pytest.approx(0.3, rel=0.02)
    assert h["vx_mps"][last].mean() * 3.6 == pytest.approx(80.0, abs=2.0)  # S7.6.1: 80 ± 2 km/h


# -------------------------------------------------------------------- the env and the policies
def test_kappa_c_leaves_its_floor_at_high_amplitude_and_the_double_integral_is_the_displacement():
    """At 6.5A the reference's κ_c leaves allocation.kappa_c_min; reference_kappa_floor keeps it
    there. The S5.2.3 double integral of the body's a_y matches the inertial Y displacement of the CG
    from its straight path at BOS + 1.07 s within 3 %: the body has turned by 6.8° by then, and the
    double integral of the body-frame a_y does not rotate with it (2.1 % apart at 6.5A; 0.3 % at
    1.5A, 3.9 % at 13.5A)."""
    kw = {"scenario_overrides": {"steering": {"amplitude_factor": 6.5}}}
    floor = load_scenario("esc_sine_with_dwell").controller.allocation.kappa_c_min
    _, (ep,) = evaluate(ENV, "reference", 1, 0, kw, record=True)
    _, (ep_floor,) = evaluate(ENV, "reference_kappa_floor", 1, 0, kw, record=True)
    assert ep.history["kappa_c"].max() > 0.5
    assert ep_floor.history["kappa_c"].max() == pytest.approx(floor)
    m, h = ep.metrics, ep.history
    at = m["esc_bos_s"] + 1.07
    inertial = np.interp(at, h["t_s"], h["y_m"]) - np.interp(m["esc_bos_s"], h["t_s"], h["y_m"])
    assert m["esc_lateral_displacement_m"] == pytest.approx(inertial, rel=0.03)
    assert m["completed"] and m["esc_measured"]


@pytest.mark.parametrize(("override", "field"), [
    ({"steering": {"amplitude_factor": -1.0}}, "steering.amplitude_factor"),
    ({"steering": {"direction": "up"}}, "steering.direction"),
    ({"steering": {"kind": "ramp"}}, "steering.amplitude_factor"),
    ({"steering": {"run_after_completion_s": 1.0}}, "steering.run_after_completion_s"),
    ({"steering": {"frequency": 0.7}}, "steering.frequency"),
    ({"driver": {"longitudinal": "speed_control"}}, "driver.longitudinal"),
    ({"simulation": {"max_duration_s": 4.0}}, "steering.start_time_s"),  # the end check names every term
    ({"steering": None}, "family"),
])
def test_bad_steering_config_names_the_field(override, field):
    with pytest.raises(ConfigError, match=f"esc_sine_with_dwell.yaml: {field.replace('.', '[.]')}"):
        load_scenario("esc_sine_with_dwell", override)
