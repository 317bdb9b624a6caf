"""Split-μ launch family: the road under each wheel, the mirror, the criteria, full demand.

Scenarios ``configs/scenarios/split_mu_launch.yaml`` and ``split_mu_launch_mirrored.yaml`` (env ids
``HubEV-SplitMu-Launch-v0``, ``HubEV-SplitMu-Launch-Mirrored-v0``), criteria
:mod:`hubev_gym.families.split_mu`, the driver's ``longitudinal: full_demand`` mode
(:mod:`hubev_gym.maneuvers.driver`).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from hubev_gym.config import ConfigError, config_file, load_scenario
from hubev_gym.families.split_mu import SplitMuLaunchCriteria
from hubev_gym.maneuvers.driver import Driver
from hubev_gym.maneuvers.path import double_lane_change
from hubev_gym.maneuvers.speed import SpeedProfile
from hubev_gym.registry import make_policy
from hubev_gym.simulation import ClosedLoop
from hubev_gym.status import TerminationReason

IDS = {"split_mu_launch": (0.2, 0.8), "split_mu_launch_mirrored": (0.8, 0.2)}  # (μ_left, μ_right)
WHEELS = ("fl", "fr", "rl", "rr")


def _run(scenario: str, policy: str = "uniform", overrides: dict | None = None) -> ClosedLoop:
    loop = ClosedLoop(load_scenario(scenario, overrides))
    loop.run(make_policy(policy, loop))
    return loop


@pytest.fixture(scope="module")
def uniform_runs() -> dict[str, ClosedLoop]:
    return {name: _run(name) for name in IDS}


def _wheel_global_y(h: dict, setup) -> np.ndarray:
    """Global Y of the four contact patches (rows: steps, columns fl, fr, rl, rr), from the body
    state and the chassis geometry (ISO 8855: y to the left), independent of the loop's own code."""
    ch = setup.vehicle.chassis
    a, b = ch.cg_to_front_axle_m, ch.cg_to_rear_axle_m
    wx = np.array([a, a, -b, -b])
    half = 0.5 * ch.track_width_m
    wy = np.array([half, -half, half, -half])
    psi = h["psi_rad"][:, None]
    return h["y_m"][:, None] + np.sin(psi) * wx + np.cos(psi) * wy


@pytest.mark.parametrize("name", list(IDS))
def test_mu_under_each_wheel_is_its_side_of_the_road(uniform_runs, name):
    loop = uniform_runs[name]
    h = loop.history
    mu_left, mu_right = IDS[name]
    gy = _wheel_global_y(h, loop.setup)
    expected = np.where(gy > loop.setup.scenario.road.split_line_y_m, mu_left, mu_right)
    mu = np.column_stack([h[f"mu_{w}"] for w in WHEELS])
    np.testing.assert_array_equal(mu, expected)
    # the split line is the path centre: the left wheels stay on the left surface all the way
    # (uniform drifts ≈ 0.3 m, less than the half track 0.78 m)
    assert np.all(mu[:, [0, 2]] == mu_left) and np.all(mu[:, [1, 3]] == mu_right)
    assert len(h["t_s"]) > 500  # a whole launch, not a stub


def test_mu_follows_the_wheels_across_the_split_line():
    """The split line moved to Y = −0.65 m: the right wheels start 0.13 m below it on dry asphalt
    (Y = −0.78 m) and cross onto the ice when the uniform launch drifts left (≈ 0.3 m), so their μ
    columns must switch exactly when their own Y crosses the line."""
    loop = _run("split_mu_launch", overrides={"road": {"split_line_y_m": -0.65}})
    h = loop.history
    gy = _wheel_global_y(h, loop.setup)
    expected = np.where(gy > -0.65, 0.2, 0.8)
    mu = np.column_stack([h[f"mu_{w}"] for w in WHEELS])
    np.testing.assert_array_equal(mu, expected)
    for k in (1, 3):
        assert set(np.unique(mu[:, k])) == {0.2, 0.8}  # the crossing happened


def test_the_mirrored_id_mirrors(uniform_runs):
    """The model is left-right symmetric (symmetric chassis and tires without shifts, a symmetric
    driver law and a straight path), and uniform allocation has no solver, so swapping the sides
    must flip the sign of every lateral quantity and keep the longitudinal ones; only floating-point
    round-off (atan2, sin/cos of a sign-flipped ψ) separates the two runs. Tolerance: 1e-6 of the
    peak (measured: below 1e-9), far below the 0.3 m, 0.13 rad/s responses being compared."""
    a = uniform_runs["split_mu_launch"].history
    b = uniform_runs["split_mu_launch_mirrored"].history
    assert len(a["t_s"]) == len(b["t_s"])
    for col in ("lateral_error_m", "yaw_rate_radps", "heading_error_rad", "delta_rad", "mz_demand_nm"):
        peak = np.abs(a[col]).max()
        assert peak > 0.0, col
        np.testing.assert_allclose(b[col], -a[col], rtol=0, atol=1e-6 * peak, err_msg=col)
    np.testing.assert_allclose(b["vx_mps"], a["vx_mps"], rtol=1e-9)
    # the left wheels of one run are the right wheels of the other
    np.testing.assert_allclose(b["slip_ratio_fr"], a["slip_ratio_fl"], atol=1e-9)
    np.testing.assert_allclose(b["torque_cmd_rl_nm"], a["torque_cmd_rr_nm"], atol=1e-6)
    # the high-μ side pushes the car towards the low side: left for ice on the left
    assert a["lateral_error_m"].max() > 0.1 and a["yaw_rate_radps"].max() > 0.05


def test_criteria_of_a_run_are_its_history(uniform_runs):
    """The criteria the loop merges into the episode metrics are the extremes of its own trace."""
    loop = uniform_runs["split_mu_launch"]
    h, m = loop.history, loop.episode_metrics()
    assert m["split_mu_max_abs_lateral_deviation_m"] == pytest.approx(np.abs(h["lateral_error_m"]).max())
    assert m["split_mu_peak_abs_yaw_rate_radps"] == pytest.approx(np.abs(h["yaw_rate_radps"]).max())
    assert m["split_mu_max_abs_heading_error_deg"] == pytest.approx(
        math.degrees(np.abs(h["heading_error_rad"]).max()))
    first = int(np.argmax(h["vx_mps"] >= 60.0 / 3.6))
    assert m["split_mu_reached_target"] and m["split_mu_time_to_target_s"] == pytest.approx(h["t_s"][first])
    assert m["termination_reason"] == "completed"
    assert m["split_mu_pass"] == (m["split_mu_max_abs_lateral_deviation_m"] <= 0.85)


def _criteria(target_kmh: float = 36.0) -> SplitMuLaunchCriteria:
    setup = load_scenario("split_mu_launch", {"speed": {"target_kmh": target_kmh}})
    return SplitMuLaunchCriteria(setup)


def test_criteria_on_a_synthetic_trace():
    """Hand-built samples with known extremes: target 36 km/h = 10 m/s, lane limit 1.75 − 0.9."""
    c = _criteria()
    assert c.lane_limit_m == pytest.approx(0.85)
    trace = [  # t, v_x, e, γ, ψ error
        (0.01, 5.0, 0.10, 0.02, 0.01),
        (0.02, 9.99, -0.40, -0.09, -0.03),
        (0.03, 10.0, 0.20, 0.05, 0.02),   # target reached here
        (0.04, 9.5, 0.30, 0.01, 0.00),    # dips below the target: the first time counts
        (0.05, 11.0, 0.05, 0.00, 0.00),
    ]
    for t, v, e, r, psi in trace:
        c.observe(t, v, e, r, psi)
    out = c.result()
    assert set(out) == set(c.names) and all(n.startswith("split_mu_") for n in out)
    assert out["split_mu_max_abs_lateral_deviation_m"] == pytest.approx(0.40)
    assert out["split_mu_peak_abs_yaw_rate_radps"] == pytest.approx(0.09)
    assert out["split_mu_max_abs_heading_error_deg"] == pytest.approx(math.degrees(0.03))
    assert out["split_mu_time_to_target_s"] == pytest.approx(0.03)
    assert out["split_mu_reached_target"] is True and out["split_mu_pass"] is True

    c.observe(0.06, 11.0, -0.86, 0.0, 0.0)  # the body leaves the lane: no pass
    assert c.result()["split_mu_pass"] is False

    slow = _criteria()
    for k in range(1, 101):
        slow.observe(0.01 * k, 5.0 + 0.01 * k, 0.0, 0.0, 0.0)
    out = slow.result()  # never reached 10 m/s: the duration, finite, and no pass
    assert out["split_mu_reached_target"] is False and out["split_mu_pass"] is False
    assert out["split_mu_time_to_target_s"] == pytest.approx(1.0)

    failed = _criteria()
    failed.observe(0.01, 12.0, 0.0, 0.0, 0.0, failed=True)  # reached, in lane, but spun out
    assert failed.result()["split_mu_pass"] is False
    failed.reset_state()
    fresh = failed.result()
    assert fresh["split_mu_time_to_target_s"] == 0.0 and not fresh["split_mu_reached_target"]


def test_a_launch_that_never_reaches_the_target_ends_at_the_time_limit_with_finite_metrics():
    """300 N of full demand barely beats rolling resistance (186 N) and drag: the car creeps
    (< 0.1 m/s²), does not reach the 150 m path end in 25 s, and the episode ends at the time limit."""
    loop = _run("split_mu_launch", overrides={"driver": {"fx_max_n": 300.0}})
    m = loop.episode_metrics()
    assert m["termination_reason"] == TerminationReason.TIME_LIMIT
    assert m["split_mu_reached_target"] is False and m["split_mu_pass"] is False
    assert m["split_mu_time_to_target_s"] == pytest.approx(25.0, abs=0.011)
    numbers = [v for v in m.values() if isinstance(v, float)]
    assert numbers and all(math.isfinite(v) for v in numbers)


def _driver(fx_max_n: float = 8000.0) -> Driver:
    setup = load_scenario("split_mu_launch", {"driver": {"fx_max_n": fx_max_n}})
    sc, ch, ref = setup.scenario, setup.vehicle.chassis, setup.controller.reference_model
    return Driver(sc.driver, ch, ref.cornering_stiffness_front_npr, ref.cornering_stiffness_rear_npr,
                  double_lane_change(sc.path), SpeedProfile(sc.speed), setup.vehicle.resistance)


def test_full_demand_floors_the_pedal_until_the_target_then_speed_control():
    d = _driver()
    target = 60.0 / 3.6
    dt = 0.01
    for k, v in enumerate((4.2, 8.0, target - 1e-6)):  # below the target: F_x = fx_max_n exactly
        _, fx = d.act(k * dt, 10.0 * k, 0.0, 0.0, v, 0.0, dt)
        assert fx == 8000.0 and d.fx_saturated and not d.handed_over
    t = 5.0  # v_ref has reached the target (ramp 6 m/s² from 15 km/h ends at 2.08 s)
    v = target + 0.5
    _, fx = d.act(t, 60.0, 0.0, 0.0, v, 0.0, dt)
    assert d.handed_over
    # the PI of the module docstring: m_eq (a_ref + k_p e_v + k_i ∫e_v) + drag + rolling, a_ref = 0
    # and ∫e_v = 0 (nothing integrated under full demand)
    pi = d.equivalent_mass_kg * (1.0 * (target - v)) + d.drag_k * v * v + d.rolling_n
    assert fx == pytest.approx(pi, rel=1e-12) and fx < 0.0
    # latched: a dip below the target afterwards is the PI's business, not a floored pedal
    v = target - 0.2
    integral = d.speed_integral_m  # ∫e_v of the step before (−0.5 m/s × 10 ms), used by this one
    assert integral == pytest.approx(-0.005)
    _, fx = d.act(t + dt, 60.2, 0.0, 0.0, v, 0.0, dt)
    pi = d.equivalent_mass_kg * (1.0 * 0.2 + 0.2 * integral) + d.drag_k * v * v + d.rolling_n
    assert fx == pytest.approx(pi, rel=1e-9) and fx < 8000.0 / 4
    d.reset()  # a new episode floors the pedal again
    _, fx = d.act(0.0, 0.0, 0.0, 0.0, 4.2, 0.0, dt)
    assert fx == 8000.0 and not d.handed_over


def test_the_mirrored_file_differs_only_in_the_sides():
    def read(name: str) -> dict:
        return yaml.safe_load(config_file("scenarios", name).read_text(encoding="utf-8"))

    a, b = read("split_mu_launch"), read("split_mu_launch_mirrored")
    for key in ("name", "description"):
        assert a.pop(key) != b.pop(key)
    assert (a["road"].pop("mu_left"), a["road"].pop("mu_right")) == (b["road"].pop("mu_right"),
                                                                      b["road"].pop("mu_left"))
    assert a == b


def test_scenario_design_full_demand_exceeds_the_low_side():
    """The file's calculation: the even split of full demand asks more than μ R F_z of every
    low-side wheel and less than every high-side wheel's limit (static loads)."""
    setup = load_scenario("split_mu_launch")
    ch, sc = setup.vehicle.chassis, setup.scenario
    fz_front = ch.mass_kg * 9.81 * ch.cg_to_rear_axle_m / (2 * ch.wheelbase_m)
    fz_rear = ch.mass_kg * 9.81 * ch.cg_to_front_axle_m / (2 * ch.wheelbase_m)
    per_wheel_n = sc.driver.fx_max_n / 4
    for fz in (fz_front, fz_rear):
        assert sc.road.mu_left * fz < per_wheel_n < sc.road.mu_right * fz
    assert sc.driver.longitudinal == "full_demand" and sc.family == "split_mu_launch"
    assert sc.path.kind == "straight" and sc.road.split_line_y_m == 0.0


@pytest.mark.parametrize("override, field", [
    ({"path": {"length_m": 0.0}}, "length_m"),
    ({"path": {"change_length_m": 62.0}}, "change_length_m"),
    ({"path": {"cones": "iso3888_1"}}, "cones"),
    ({"driver": {"longitudinal": "floored"}}, "longitudinal"),
    ({"family": "split_mu"}, "family"),
    ({"road": {"mu_left": 0.0}}, "mu_left"),
    ({"road": {"mu_right": -0.1}}, "mu_right"),
    ({"speed": {"target_kmh": 0.0}}, "target_kmh"),
])
def test_bad_input_is_a_config_error(override, field):
    with pytest.raises(ConfigError, match=field):
        load_scenario("split_mu_launch", override)


# ------------------------------------------------------------------------------ graded score
def test_traction_bound_and_time_bound_from_the_vehicle_file():
    """Σ μ_i F_z,i with static loads: the sides carry m g / 2 each, so the bound is m g (μ_l + μ_r)/2
    (no wheel reaches T_peak / R = 3994 N: 0.8 × 4731 N = 3785 N). The time bound is the closed
    form ∫ m_eff dv / (F₀ − k v²) = m_eff / √(F₀ k) · [artanh(v √(k / F₀))], F₀ = F − f_r m g."""
    setup = load_scenario("split_mu_launch")
    veh = yaml.safe_load(config_file("vehicles", "default").read_text())
    ch, res = veh["chassis"], veh["resistance"]
    m, g = ch["mass_kg"], 9.81  # the plant's g (hubev_gym.config.GRAVITY_MPS2)
    c = SplitMuLaunchCriteria(setup)
    assert c.traction_bound_n == pytest.approx(m * g * (0.2 + 0.8) / 2, rel=1e-9)
    f0 = c.traction_bound_n - res["rolling_resistance_coeff"] * m * g
    k = 0.5 * res["air_density_kgpm3"] * res["drag_coefficient"] * res["frontal_area_m2"]
    m_eff = m + 4 * ch["wheel_inertia_kgm2"] / ch["wheel_radius_m"] ** 2
    q = math.sqrt(k / f0)
    closed = m_eff / math.sqrt(f0 * k) * (math.atanh(q * 60 / 3.6) - math.atanh(q * 15 / 3.6))
    assert c.time_bound_s == pytest.approx(closed, rel=1e-4)
    assert 2.6 < c.time_bound_s < 2.8  # 12.5 m/s at ~4.7 m/s²


def test_steering_correction_and_score_rank_two_passing_launches():
    """The correction is the largest |δ − δ(0)| × 16 (R13-H's 120° in 2 s, 240° in total); of two
    launches that both pass, the faster one with less correction scores higher; 130° in the
    first 2 s fails the score (< 0) though the lane is kept."""
    def run(t_target, steer_deg, steer_time=1.0):
        c = _criteria(60.0)
        for k in range(1, 801):
            t = 0.01 * k
            v = 15 / 3.6 + (45 / 3.6) * min(t / t_target, 1.0)
            d = math.radians(steer_deg / 16.0) if abs(t - steer_time) < 0.05 else 0.0
            c.observe(t, v, 0.0, 0.0, 0.0, steer_rad=d)
        return c.result()

    fast, slow = run(3.0, 20.0), run(6.0, 20.0)
    assert fast["split_mu_steer_correction_2s_deg"] == pytest.approx(20.0)
    assert fast["split_mu_margin_steer_total_deg"] == pytest.approx(220.0)
    use = fast["split_mu_time_bound_s"] / 3.0
    assert fast["split_mu_traction_utilisation"] == pytest.approx(use, rel=0.01)
    assert fast["split_mu_pass"] and slow["split_mu_pass"]
    assert fast["split_mu_score"] > slow["split_mu_score"] > 0
    late = run(3.0, 130.0, steer_time=3.0)  # after the first 2 s: within 240° total
    assert late["split_mu_steer_correction_2s_deg"] == 0.0 and late["split_mu_score"] > 0
    early = run(3.0, 130.0)
    assert early["split_mu_margin_steer_2s_deg"] == pytest.approx(-10.0) and early["split_mu_score"] < 0
