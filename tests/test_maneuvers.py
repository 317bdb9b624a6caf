"""Reference path, ISO cone tracks, speed profile, driver model and the scenario calibration.

Physics checks, not "it runs": the path's geometry against its analytic form, projection against
points placed at known normal distances, cone gates against the ISO 3888 formulas, the scenario
files against the 0.85 μ g feasibility rule (docs/design.md §8), and the driver closed around the real
plant on the paper's scenario 1.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from hubev_gym.config import GRAVITY_MPS2, PathParams, SpeedProfileParams, load_scenario
from hubev_gym.control.reference_model import stability_factor
from hubev_gym.maneuvers.driver import Driver
from hubev_gym.maneuvers.path import (
    QUINTIC_PEAK_CURVATURE_FACTOR,
    ConeLayout,
    Path,
    RoadEdges,
    cone_layout,
    cone_positions,
    dlc_stations,
    double_lane_change,
    iso3888_widths,
    peak_lateral_accel_mps2,
    quintic_peak_curvature,
)
from hubev_gym.maneuvers.speed import SpeedProfile

SCENARIOS = ("dlc_high_mu", "dlc_low_mu")


def _dlc(**kw) -> PathParams:
    base = dict(kind="dlc", entry_length_m=50.0, change_length_m=62.0, hold_length_m=25.0,
                return_length_m=62.0, exit_length_m=60.0, lateral_offset_m=3.5)
    base.update(kw)
    return PathParams(**base)


@pytest.fixture(scope="module")
def setups():
    return {name: load_scenario(name) for name in SCENARIOS}


def _driver(setup, path=None, speed=None, **driver_overrides):
    sc, veh, ctl = setup.scenario, setup.vehicle, setup.controller
    params = dataclasses.replace(sc.driver, **driver_overrides)
    ref = ctl.reference_model
    return Driver(params, veh.chassis, ref.cornering_stiffness_front_npr,
                  ref.cornering_stiffness_rear_npr,
                  path if path is not None else double_lane_change(sc.path),
                  speed if speed is not None else SpeedProfile(sc.speed), veh.resistance)


# ------------------------------------------------------------------------------------- path
def test_dlc_reaches_and_holds_offset_and_ends_straight():
    p = _dlc()
    path = double_lane_change(p)
    st = dlc_stations(p)
    x, y, h, k = path.x, path.y, path.heading, path.curvature
    entry = x <= st.change_start
    hold = (x >= st.change_end) & (x <= st.return_start)
    exit_ = x >= st.return_end
    assert entry.sum() > 400 and hold.sum() > 200 and exit_.sum() > 500
    # straight parts are exact: the smoothstep is clipped to 0 / 1 outside [0, 1]
    for mask, y_expected in ((entry, 0.0), (hold, 3.5), (exit_, 0.0)):
        assert np.max(np.abs(y[mask] - y_expected)) < 1e-12
        assert np.max(np.abs(h[mask])) < 1e-12 and np.max(np.abs(k[mask])) < 1e-12
    # x covers the layout; arc length > x length by the lane changes' ∫(√(1+y'²) − 1)
    assert x[0] == 0.0 and abs(x[-1] - st.end) < 1e-9
    assert 0.0 < path.length_m - st.end < 0.5
    # left first (offset > 0 is to the left, ISO 8855 y left): heading and curvature positive at
    # the start of the first change
    i = np.searchsorted(x, st.change_start + 0.1 * p.change_length_m)
    assert h[i] > 0 and k[i] > 0


def test_dlc_is_continuous_in_position_heading_and_curvature():
    p = _dlc()
    path = double_lane_change(p)
    ds = path.ds_m
    assert abs(ds - 0.1) < 1e-3
    # consecutive samples are exactly one station step apart (chord error κ² ds³ / 24 ~ 1e-9)
    chord = np.hypot(np.diff(path.x), np.diff(path.y))
    assert np.max(np.abs(chord - ds)) < 1e-6
    # heading = direction of the curve, curvature = dψ/ds (central differences). The chord over
    # ±ds deviates from the tangent by κ' ds² / 6 ≤ (60 h / L_c³) ds² / 6 = 1.5e-6 rad; the
    # curvature's difference quotient is exact to ~1e-8 1/m except at the four section joints,
    # where dκ/ds jumps from 0 to 60 h / L_c³ (the quintic is C² but not C³): error ≤ that · ds / 4
    # = 2.2e-5 1/m there
    hd = np.arctan2(path.y[2:] - path.y[:-2], path.x[2:] - path.x[:-2])
    assert np.max(np.abs(hd - path.heading[1:-1])) < 2e-6
    kd = (path.heading[2:] - path.heading[:-2]) / (2 * ds)
    assert np.max(np.abs(kd - path.curvature[1:-1])) < 1.05 * 60.0 * 3.5 / 62.0 ** 3 * ds / 4
    # no jumps anywhere, in particular at the section joints: |Δκ| per sample is bounded by
    # ds · max|dκ/ds| ≈ ds · 60 h / L_c³ (max |S'''| = 60 at u = 0, 1); a curvature step at a joint
    # would be ~ κ_max = 5e-3, 60x larger
    dk_bound = ds * 60.0 * 3.5 / 62.0 ** 3
    assert np.max(np.abs(np.diff(path.curvature))) < 1.05 * dk_bound
    assert np.max(np.abs(np.diff(path.heading))) < 1.01 * ds * np.max(np.abs(path.curvature))
    # peak curvature = the quintic's 5.7735 h / L_c² within the slope correction (1 + y'²)^-1.5
    kmax = np.max(np.abs(path.curvature))
    est = quintic_peak_curvature(3.5, 62.0)
    assert abs(QUINTIC_PEAK_CURVATURE_FACTOR - 5.7735) < 1e-4
    assert 0.995 * est < kmax <= est


def test_negative_offset_mirrors_the_path():
    a = double_lane_change(_dlc())
    b = double_lane_change(_dlc(lateral_offset_m=-3.5))
    assert np.allclose(a.x, b.x) and np.allclose(a.y, -b.y)
    assert np.allclose(a.heading, -b.heading) and np.allclose(a.curvature, -b.curvature)


def test_point_at_interpolates_and_extrapolates_straight():
    path = double_lane_change(_dlc())
    k = 777
    assert path.point_at(path.s[k]) == pytest.approx(
        (path.x[k], path.y[k], path.heading[k], path.curvature[k]), abs=1e-12)
    s_mid = 0.5 * (path.s[k] + path.s[k + 1])
    x, y, h, c = path.point_at(s_mid)
    assert x == pytest.approx(0.5 * (path.x[k] + path.x[k + 1]), abs=1e-12)
    assert c == pytest.approx(0.5 * (path.curvature[k] + path.curvature[k + 1]), abs=1e-12)
    # beyond the end: straight continuation along the exit heading (0)
    x, y, h, c = path.point_at(path.s_end_m + 10.0)
    assert (x, y, h, c) == pytest.approx((path.x[-1] + 10.0, path.y[-1], 0.0, 0.0), abs=1e-9)
    x, y, h, c = path.point_at(-3.0)
    assert (x, y) == pytest.approx((-3.0, 0.0), abs=1e-12)


@pytest.mark.parametrize("station", [20.0, 63.1, 81.0, 124.5, 150.0, 176.0, 230.0])
@pytest.mark.parametrize("offset", [-2.0, -0.4, 0.0, 0.3, 1.5])
def test_projection_recovers_known_normal_offsets(station, offset):
    path = double_lane_change(_dlc())
    x0, y0, h0, _ = path.point_at(station)
    px, py = x0 - offset * math.sin(h0), y0 + offset * math.cos(h0)
    # Tolerances: the projection is onto the chord between samples, whose direction differs from
    # the tangent by up to κ ds / 2 = 2.6e-4 rad: the station is off by ≤ |d| κ_max ds / 2
    # (5.3e-4 m at d = 2 m); the chord's sagitta κ ds² / 8 < 1e-5 m bounds the lateral error;
    # the interpolated heading is off by ≤ κ' ds² / 8 < 1e-5 rad.
    s_tol = abs(offset) * quintic_peak_curvature(3.5, 62.0) * path.ds_m / 2 + 1e-5
    for hint in (None, int(station / path.ds_m) - 5, int(station / path.ds_m) + 4):
        s, e, h, idx = path.project(px, py, hint)
        assert s == pytest.approx(station, abs=s_tol)
        assert e == pytest.approx(offset, abs=1e-4)
        assert h == pytest.approx(h0, abs=1e-5)
        assert abs(path.s[idx] - station) <= path.ds_m


def test_projection_tracks_a_moving_point_with_hints_and_past_the_ends():
    path = double_lane_change(_dlc())
    hint = None
    # a vehicle at 100 km/h moves 0.28 m (~3 samples) per 10 ms step, 0.5 m left of the path
    for s_true in np.arange(0.0, path.length_m, 0.278):
        x0, y0, h0, _ = path.point_at(s_true)
        s, e, h, hint = path.project(x0 - 0.5 * math.sin(h0), y0 + 0.5 * math.cos(h0), hint)
        # tolerance as in test_projection_recovers_known_normal_offsets: 0.5 κ ds / 2 = 1.3e-4 m
        assert abs(s - s_true) < 1.5e-4 and abs(e - 0.5) < 1e-4
    # before the start and after the end the station extrapolates along the straight ends
    s, e, _, idx = path.project(-5.0, -0.2, 3)
    assert (s, e, idx) == pytest.approx((-5.0, -0.2, 0), abs=1e-9)
    s, e, _, idx = path.project(path.x[-1] + 4.0, 0.7, path.n - 10)
    assert (s, e, idx) == pytest.approx((path.s_end_m + 4.0, 0.7, path.n - 1), abs=1e-9)


def test_path_rejects_non_uniform_stations():
    s = np.array([0.0, 0.1, 0.25])
    with pytest.raises(ValueError, match="uniform"):
        Path(s, s, 0 * s, 0 * s, 0 * s)


# ------------------------------------------------------------------------------------- cones
@pytest.mark.parametrize("w", [1.5, 1.8, 2.1])
def test_iso_gate_widths_follow_the_standard_formulas(w):
    assert iso3888_widths("iso3888_1", w) == pytest.approx((1.1 * w + 0.25, 1.2 * w + 0.25,
                                                             1.3 * w + 0.25))
    assert iso3888_widths("iso3888_2", w) == pytest.approx((1.1 * w + 0.25, w + 1.0,
                                                             max(1.3 * w + 0.25, 3.0)))
    # ISO 3888-2 section 5: 1.3 w + 0.25 but at least 3 m (binds below w = 2.115 m)
    assert iso3888_widths("iso3888_2", 1.5)[2] == 3.0


@pytest.mark.parametrize("standard, lengths", [("iso3888_1", (15.0, 30.0, 25.0, 25.0, 15.0)),
                                               ("iso3888_2", (12.0, 13.5, 11.0, 12.5, 12.0))])
@pytest.mark.parametrize("side", [1.0, -1.0])
def test_iso_track_layout_and_a_centred_vehicle_fits(standard, lengths, side):
    w = 1.8
    l1, l2, l3, l4, l5 = lengths
    p = _dlc(entry_length_m=40.0, change_length_m=l2, hold_length_m=l3, return_length_m=l4,
             exit_length_m=30.0, lateral_offset_m=3.5 * side, cones=standard, vehicle_width_m=w)
    lay = cone_layout(p)
    assert isinstance(lay, ConeLayout)
    g1, g3, g5 = lay.gates
    w1, w3, w5 = iso3888_widths(standard, w)
    assert (g1.width_m, g3.width_m, g5.width_m) == pytest.approx((w1, w3, w5))
    # the standard's section lengths, back to back: total 110 m (-1) / 61 m (-2)
    assert (g1.x_start_m, g1.x_end_m) == pytest.approx((40.0 - l1, 40.0))
    assert g3.x_start_m - g1.x_end_m == pytest.approx(l2)
    assert g3.x_end_m - g3.x_start_m == pytest.approx(l3)
    assert g5.x_start_m - g3.x_end_m == pytest.approx(l4)
    assert g5.x_end_m - g1.x_start_m == pytest.approx(sum(lengths))
    assert g1.center_m == pytest.approx(0.0)
    # lateral offsets (mirrored for a right-first change): 3888-1 3.5 m between the near cone
    # lines of sections 1 and 3; 3888-2 a 1 m gap between section 1's far and section 3's near line
    near1 = g1.y_right_m if side > 0 else -g1.y_left_m
    near3 = g3.y_right_m if side > 0 else -g3.y_left_m
    far1 = g1.y_left_m if side > 0 else -g1.y_right_m
    if standard == "iso3888_1":
        assert near3 - near1 == pytest.approx(3.5)
    else:
        assert near3 - far1 == pytest.approx(1.0)
    # section 5 shares its near cone line with section 1
    assert (g5.y_right_m if side > 0 else g5.y_left_m) == pytest.approx(
        g1.y_right_m if side > 0 else g1.y_left_m)
    # a 1.8 m body driving exactly on the path never touches a cone line ...
    path = double_lane_change(p)
    assert path.corridor == lay and path.body_half_width_m == pytest.approx(0.9)
    assert not any(path.outside_corridor(s, 0.0) for s in path.s[::5])
    # ... but 0.3 m off in section 1 it does (0.9 + 0.3 > (1.1 · 1.8 + 0.25) / 2 = 1.115 m)
    assert path.outside_corridor(0.5 * (g1.x_start_m + g1.x_end_m), 0.3)
    assert path.corridor_excess_m(0.5 * (g1.x_start_m + g1.x_end_m), -0.3) == pytest.approx(
        0.3 + 0.9 - 0.5 * w1)
    pts = cone_positions(p)
    assert pts.shape == (3 * 2 * 3, 2)
    assert set(np.round(pts[:, 1], 9)) == set(np.round(
        [g.y_left_m for g in lay.gates] + [g.y_right_m for g in lay.gates], 9))


def test_no_cones_gives_lane_edges_around_the_path():
    p = _dlc(lane_half_width_m=1.75, vehicle_width_m=1.8)
    assert cone_layout(p) is None and cone_positions(p).shape == (0, 2)
    path = double_lane_change(p)
    edges = path.corridor
    assert isinstance(edges, RoadEdges)
    # edges are the path offset by ± 1.75 m along the normal
    d_left = np.hypot(edges.left_xy[:, 0] - path.x, edges.left_xy[:, 1] - path.y)
    assert np.allclose(d_left, 1.75)
    assert np.all(edges.left_xy[:, 1] >= path.y) and np.all(edges.right_xy[:, 1] <= path.y)
    # the 1.8 m body touches the lane edge at |e| = 1.75 - 0.9 = 0.85 m
    assert not path.outside_corridor(100.0, 0.84) and path.outside_corridor(100.0, -0.86)


# ------------------------------------------------------------------------------ speed profile
def test_speed_profile_ramp_values():
    sp = SpeedProfile(SpeedProfileParams(initial_kmh=40.0, target_kmh=60.0, accel_mps2=2.9,
                                         start_time_s=4.0))
    v0, v1 = 40 / 3.6, 60 / 3.6
    assert sp.max_speed_mps == pytest.approx(v1)
    assert sp.v_ref(0.0) == sp.v_ref(4.0) == pytest.approx(v0)
    assert sp.v_ref(5.0) == pytest.approx(v0 + 2.9)
    assert sp.ramp_end_s == pytest.approx(4.0 + (v1 - v0) / 2.9)
    assert sp.v_ref(sp.ramp_end_s + 1e-9) == pytest.approx(v1) and sp.v_ref(100.0) == pytest.approx(v1)
    assert sp.a_ref(3.9) == 0.0 and sp.a_ref(5.0) == 2.9 and sp.a_ref(7.0) == 0.0
    # station helpers agree with integrating v_ref (trapezoid, 1 ms: error < 1e-5 m)
    t = np.arange(0.0, 12.0 + 1e-9, 1e-3)
    v = np.array([sp.v_ref(ti) for ti in t])
    s_num = np.concatenate(([0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * 1e-3)))
    for ti in (2.0, 4.0, 5.0, 5.9, 8.0, 12.0):
        k = int(round(ti / 1e-3))
        assert sp.station_at(ti) == pytest.approx(s_num[k], abs=1e-4)
        assert sp.v_at_station(s_num[k]) == pytest.approx(v[k], abs=1e-4)
        assert sp.duration_to_station(s_num[k]) == pytest.approx(ti, abs=1e-4)


def test_speed_profile_deceleration_and_constant():
    sp = SpeedProfile(SpeedProfileParams(initial_kmh=72.0, target_kmh=36.0, accel_mps2=4.0,
                                         start_time_s=1.0))
    assert sp.v_ref(2.0) == pytest.approx(16.0) and sp.a_ref(2.0) == -4.0
    assert sp.v_ref(10.0) == pytest.approx(10.0) and sp.max_speed_mps == pytest.approx(20.0)
    const = SpeedProfile(SpeedProfileParams(initial_kmh=100.0, target_kmh=100.0, accel_mps2=0.0,
                                            start_time_s=0.0))
    assert const.v_ref(3.0) == pytest.approx(100 / 3.6) and const.a_ref(3.0) == 0.0
    with pytest.raises(ValueError, match="accel_mps2"):
        SpeedProfile(SpeedProfileParams(initial_kmh=40.0, target_kmh=60.0, accel_mps2=0.0,
                                        start_time_s=0.0))


# ------------------------------------------------------------------- scenario calibration (docs/design.md §8)
@pytest.mark.parametrize("name, ratio_lo, ratio_hi", [("dlc_high_mu", 0.5, 0.6),
                                                      ("dlc_low_mu", 0.65, 0.75)])
def test_scenario_paths_demand_at_most_085_mu_g(setups, name, ratio_lo, ratio_hi):
    sc = setups[name].scenario
    path = double_lane_change(sc.path)
    sp = SpeedProfile(sc.speed)
    mu_g = sc.road.mu * GRAVITY_MPS2
    # conservative: the profile's maximum speed all along the path
    a_max = peak_lateral_accel_mps2(path, sp.max_speed_mps)
    assert a_max <= 0.85 * mu_g
    assert ratio_lo <= a_max / mu_g <= ratio_hi  # the calibration targets written in the file
    # the quintic estimate written in the scenario file agrees with the sampled path
    est = sp.max_speed_mps ** 2 * quintic_peak_curvature(sc.path.lateral_offset_m,
                                                         sc.path.change_length_m)
    assert a_max == pytest.approx(est, rel=0.005)
    # speed as the profile actually reaches each station: never more than the conservative value
    assert peak_lateral_accel_mps2(path, sp.v_at_station) <= a_max + 1e-12
    # the whole path fits in the episode at the reference speed
    assert sp.duration_to_station(path.length_m) < sc.simulation.max_duration_s


def test_both_scenarios_drive_the_same_path(setups):
    # paper section 5.2: "performs the same double-lane-change path as in Scenario 1"
    assert setups["dlc_high_mu"].scenario.path == setups["dlc_low_mu"].scenario.path


def test_low_mu_ramp_demands_more_traction_than_mu_allows(setups):
    setup = setups["dlc_low_mu"]
    sc, ch = setup.scenario, setup.vehicle.chassis
    mu, a = sc.road.mu, sc.speed.accel_mps2
    assert a > mu * GRAVITY_MPS2  # 2.9 > 1.96 m/s²
    # uniform per-wheel torque m a R / 4 beats μ R F_z on every wheel at the static loads
    fz = np.array(ch.static_wheel_loads_n)
    assert fz[:2] == pytest.approx(4731.0, abs=1.0) and fz[2:] == pytest.approx(3019.0, abs=1.0)
    t_uniform = ch.mass_kg * a * ch.wheel_radius_m / 4
    assert np.all(t_uniform > mu * ch.wheel_radius_m * fz)
    # the ramp starts within 10 m before the first lane change
    sp = SpeedProfile(sc.speed)
    s_ramp = sp.station_at(sc.speed.start_time_s)
    assert sc.path.entry_length_m - 10.0 <= s_ramp <= sc.path.entry_length_m
    # the reference reaches 60 km/h inside the first lane change
    s_end = sp.station_at(sp.ramp_end_s)
    assert sc.path.entry_length_m < s_end < sc.path.entry_length_m + sc.path.change_length_m


# ------------------------------------------------------------------------------------ driver
def test_stability_factor_is_eq4(setups):
    setup = setups["dlc_high_mu"]
    ch, ref = setup.vehicle.chassis, setup.controller.reference_model
    cf, cr = ref.cornering_stiffness_front_npr, ref.cornering_stiffness_rear_npr
    k = stability_factor(ch, cf, cr)
    # K = m / L² (b C_r − a C_f) / (C_f C_r) = 1580 / 2.67² · (1.63 · 105698 − 1.04 · 140209)
    #     / (140209 · 105698) = 3.959e-4 s²/m² (understeer: K v² = 0.31 at 100 km/h)
    assert k == pytest.approx(3.9587e-4, rel=1e-4)


def test_driver_steers_a_circle_with_the_understeer_gradient(setups):
    """On a circle of radius R, with the CG on it and the velocity tangent, the pure-pursuit arc is
    the circle itself: δ = atan(L / R · (1 + K v²)), the steady-state steer angle of Eq. 4."""
    setup = setups["dlc_high_mu"]
    radius, v = 150.0, 25.0
    s = np.arange(0.0, 400.0, 0.1)
    th = s / radius
    circle = Path(s, radius * np.sin(th), radius * (1 - np.cos(th)), th, np.full(s.size, 1 / radius))
    speed = SpeedProfile(SpeedProfileParams(initial_kmh=v * 3.6, target_kmh=v * 3.6, accel_mps2=0.0,
                                            start_time_s=0.0))
    drv = _driver(setup, circle, speed, steering_rate_max_radps=100.0)
    k = drv.stability_factor
    x0, y0, h0, _ = circle.point_at(100.0)
    delta, _ = drv.act(0.0, x0, y0, h0, v, 0.0, 0.01)
    L = setup.vehicle.chassis.wheelbase_m
    # the chord to the preview point lies on the circle: exact up to the polyline's sagitta
    assert drv.curvature_cmd_per_m == pytest.approx(1 / radius, rel=1e-4)
    assert delta == pytest.approx(math.atan(L / radius * (1 + k * v * v)), rel=1e-4)
    assert drv.preview_m == pytest.approx(0.6 * v)
    assert abs(drv.lateral_error_m) < 1e-5 and abs(drv.heading_error_rad) < 1e-5


def test_driver_steering_rate_and_angle_limits(setups):
    setup = setups["dlc_high_mu"]
    drv = _driver(setup)
    rate, dmax, dt = setup.scenario.driver.steering_rate_max_radps, \
        setup.scenario.driver.steering_max_rad, 0.01
    # 1 m right of the straight entry at 20 km/h, pointing 57° to the right: the preview point
    # (5 m ahead) lies 75° to the left, κ_cmd = 0.37 1/m, the driver wants δ = 0.78 rad left
    deltas = [drv.act(0.01 * k, 5.0, -1.0, -1.0, 5.5, 0.0, dt)[0] for k in range(120)]
    d = np.diff(np.concatenate(([0.0], deltas)))
    assert np.all(d >= 0)  # steering left, toward the path
    assert np.max(np.abs(d)) <= rate * dt + 1e-12
    assert d[0] == pytest.approx(rate * dt)  # the rate limit binds ...
    assert max(deltas) == pytest.approx(dmax)  # ... then the angle limit
    assert drv.delta_unlimited_rad > dmax


def test_driver_outputs_are_plain_python_values_and_input_types_do_not_matter(setups):
    """The compiled kernel's outputs reach the caller as float / bool; ints and numpy scalars in
    are converted to float64, as plain floats are; reset() restores the initial outputs."""
    setup = setups["dlc_high_mu"]
    drv = _driver(setup)
    ref = drv.act(1.0, 20.0, 0.3, 0.01, 27.0, 0.25, 0.01)
    names = ("lateral_error_m", "heading_error_rad", "station_m", "delta_rad",
             "delta_unlimited_rad", "curvature_cmd_per_m", "preview_m", "v_ref_mps",
             "speed_error_mps", "fx_unsaturated_n", "speed_integral_m", "fx_demand_n")
    values = {k: getattr(drv, k) for k in names}
    assert all(type(v) is float for v in values.values()) and type(drv.fx_saturated) is bool
    assert all(type(v) is float for v in ref) and ref == (drv.delta_rad, drv.fx_demand_n)
    assert values["station_m"] == pytest.approx(20.0, abs=0.1)
    drv.reset()
    assert drv.delta_rad == 0.0 and drv.speed_integral_m == 0.0 and drv.station_m == 0.0
    assert drv.v_ref_mps == drv.speed_profile.v_ref(0.0) and not drv.fx_saturated
    out = drv.act(1, np.float64(20.0), 0.3, np.float64(0.01), 27, np.float32(0.25), 0.01)
    assert out == ref and {k: getattr(drv, k) for k in names} == values
    # the path queries take ints too; the sample rows are contiguous read-only views
    path = drv.path
    assert path.project(20, 0) == path.project(20.0, 0.0)
    assert path.point_at(12) == path.point_at(12.0)
    assert path.x.flags.c_contiguous and not path.x.flags.writeable


def test_driver_speed_pi_feedforward_and_anti_windup(setups):
    setup = setups["dlc_low_mu"]
    sc, veh = setup.scenario, setup.vehicle
    drv = _driver(setup)
    ch, res = veh.chassis, veh.resistance
    m_eq = ch.mass_kg + 4 * ch.wheel_inertia_kgm2 / ch.wheel_radius_m ** 2
    v0 = 40 / 3.6
    # on the reference speed: F_x = aerodynamic drag + rolling resistance (feed-forward only)
    _, fx = drv.act(0.0, 0.0, 0.0, 0.0, v0, 0.0, 0.01)
    f_res = (0.5 * res.air_density_kgpm3 * res.drag_coefficient * res.frontal_area_m2 * v0 ** 2
             + res.rolling_resistance_coeff * ch.mass_kg * GRAVITY_MPS2)
    assert fx == pytest.approx(f_res, rel=1e-9)
    # inside the ramp: + m_eq a_ref
    drv.reset()
    v_ramp = SpeedProfile(sc.speed).v_ref(5.0)
    _, fx = drv.act(5.0, 0.0, 0.0, 0.0, v_ramp, 0.0, 0.01)
    f_res = (0.5 * res.air_density_kgpm3 * res.drag_coefficient * res.frontal_area_m2 * v_ramp ** 2
             + res.rolling_resistance_coeff * ch.mass_kg * GRAVITY_MPS2)
    assert fx == pytest.approx(m_eq * 2.9 + f_res, rel=1e-9)
    # far too slow: saturated at fx_max and the integrator does not wind up
    drv.reset()
    for k in range(300):
        _, fx = drv.act(0.01 * k, 0.0, 0.0, 0.0, 1.0, 0.0, 0.01)
    assert fx == sc.driver.fx_max_n and drv.fx_saturated and drv.speed_integral_m == 0.0
    # too slow but not saturated (the tires limit, not the pedal): the integral is clamped
    drv = _driver(setup, fx_max_n=1e6)
    for k in range(1000):
        drv.act(0.01 * k, 0.0, 0.0, 0.0, 5.0, 0.0, 0.01)
    assert not drv.fx_saturated
    assert sc.driver.speed_ki_per_s2 * drv.speed_integral_m == pytest.approx(
        sc.driver.speed_integral_limit_mps2)


# ------------------------------------------------------------------- closed loop on the plant
def _closed_loop(name, speed=None, t_max=None):
    """The driver on the real plant through :class:`ClosedLoop` with ΔM_z = 0 and the uniform
    allocation T_i = F_x R / 4 (10 ms control steps); returns the path and the time history."""
    from baselines.uniform import uniform_torques
    from hubev_gym.config import load_scenario
    from hubev_gym.simulation import ClosedLoop

    overrides = {}
    if speed is not None:
        overrides["speed"] = speed
    if t_max is not None:
        overrides["simulation"] = {"max_duration_s": t_max}
    loop = ClosedLoop(load_scenario(name, overrides=overrides), upper_layer="none")
    loop.run(uniform_torques)
    h = loop.history
    return loop.path, {"t": h["t_s"], "s": h["station_m"], "e": h["lateral_error_m"],
                       "he": h["heading_error_rad"], "vx": h["vx_mps"], "delta": h["delta_rad"],
                       "ay": h["ay_mps2"],
                       **{f"k{i}": h[f"slip_ratio_{w}"] for i, w in enumerate(("fl", "fr", "rl", "rr"))}}


def test_driver_completes_high_mu_dlc_on_the_plant(setups):
    setup = setups["dlc_high_mu"]
    path, h = _closed_loop("dlc_high_mu")
    dp = setup.scenario.driver
    assert h["s"][-1] >= path.length_m - 0.5  # completed within max_duration_s
    # the paper's tracking claim for scenario 1 (measured: 0.19 m)
    assert np.max(np.abs(h["e"])) < 0.5
    assert np.max(np.abs(h["vx"] - 100 / 3.6)) < 2.0 / 3.6  # measured: 0.2 km/h
    # steering-rate limit never exceeded (first step starts from δ = 0)
    d = np.diff(np.concatenate(([0.0], h["delta"])))
    assert np.max(np.abs(d)) <= dp.steering_rate_max_radps * 0.01 + 1e-12
    # the maneuver is really driven: the peak lateral acceleration matches the path's
    # v² κ_max = 4.06 m/s² within ±25 % (preview smoothing / yaw overshoot; measured 4.0)
    ay_path = (100 / 3.6) ** 2 * quintic_peak_curvature(3.5, 62.0)
    assert 0.75 * ay_path < np.max(np.abs(h["ay"])) < 1.25 * ay_path
    # settled on the exit straight
    assert abs(h["e"][-1]) < 0.05 and abs(h["he"][-1]) < 0.01
    # tires far from the limit (paper section 5.1): small longitudinal slip
    assert np.max(np.abs(np.column_stack([h[f"k{i}"] for i in range(4)]))) < 0.02


def test_low_mu_path_is_followable_at_60_kmh_but_the_ramp_spins_the_wheels():
    # (a) at a constant 60 km/h (no traction demand) the same path is followed: 0.74 μ g is feasible
    const = {"initial_kmh": 60.0, "target_kmh": 60.0, "accel_mps2": 0.0, "start_time_s": 0.0}
    path, h = _closed_loop("dlc_low_mu", speed=const)
    assert h["s"][-1] >= path.length_m - 0.5 and np.max(np.abs(h["e"])) < 0.5
    # (b) the scenario's 2.9 m/s² ramp with uniform torque and no anti-slip: the driven wheels
    # spin (paper Fig. 15c: slip > 0.3 without control) within 2 s of the ramp start
    _, h = _closed_loop("dlc_low_mu", t_max=6.0)
    slip = np.column_stack([h[f"k{i}"] for i in range(4)])
    assert np.max(slip) > 0.3
    assert np.all(np.max(slip[h["t"] < 3.9], axis=0) < 0.02)  # nothing before the ramp
