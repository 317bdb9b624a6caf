"""Scenario families (issue 11): the straight path, the driver's pedal modes, the per-family
criteria seam and the near-limit sweep (docs/design.md §8)."""

from __future__ import annotations

import dataclasses
import math
import re

import gymnasium as gym
import numpy as np
import pytest

import hubev_gym  # noqa: F401  (registers the envs)
from hubev_gym.config import GRAVITY_MPS2, ConfigError, PathParams, build, load_scenario
from hubev_gym.criteria import criteria_for
from hubev_gym.families.near_limit import (
    NEAR_LIMIT_DEMANDS,
    mu_for_demand,
    near_limit_env_id,
)
from hubev_gym.maneuvers.driver import Driver
from hubev_gym.maneuvers.path import double_lane_change, peak_lateral_accel_mps2
from hubev_gym.maneuvers.speed import SpeedProfile


# ------------------------------------------------------------------------------ straight path
def test_straight_path_is_the_x_axis_of_its_length():
    p = build(PathParams, {"kind": "straight", "length_m": 150.0})
    path = double_lane_change(p)
    assert path.length_m == pytest.approx(150.0, abs=1e-9)
    assert np.all(path.y == 0.0) and np.all(path.heading == 0.0) and np.all(path.curvature == 0.0)
    x, y, psi, kappa = path.point_at(75.0)
    assert (x, y, psi, kappa) == pytest.approx((75.0, 0.0, 0.0, 0.0))


@pytest.mark.parametrize("data, field", [
    ({"kind": "straight"}, "length_m"),
    ({"kind": "straight", "length_m": 100.0, "lateral_offset_m": 3.5}, "lateral_offset_m"),
    ({"kind": "straight", "length_m": 100.0, "cones": "iso3888_1"}, "cones"),
    ({"kind": "dlc", "entry_length_m": 10.0, "change_length_m": 30.0, "return_length_m": 30.0,
      "exit_length_m": 10.0, "length_m": 80.0}, "length_m"),
    ({"kind": "dlc", "change_length_m": 30.0, "return_length_m": 30.0}, "exit_length_m"),
])
def test_path_kind_fields_are_checked_by_name(data, field):
    with pytest.raises(ConfigError, match=rf"path\.{field}"):
        build(PathParams, data, where="path")


# ---------------------------------------------------------------------------- pedal modes
def _driver(longitudinal: str, target_kmh: float = 60.0) -> Driver:
    setup = load_scenario("dlc_low_mu")
    sc, veh, ctl = setup.scenario, setup.vehicle, setup.controller
    ref = ctl.reference_model
    speed = SpeedProfile(dataclasses.replace(sc.speed, target_kmh=target_kmh))
    return Driver(dataclasses.replace(sc.driver, longitudinal=longitudinal), veh.chassis,
                  ref.cornering_stiffness_front_npr, ref.cornering_stiffness_rear_npr,
                  double_lane_change(sc.path), speed, veh.resistance)


def test_coast_holds_zero_drive_force_at_any_speed_error():
    drv = _driver("coast")
    for v in (1.0, 11.1, 30.0):
        assert drv.act(0.0, 0.0, 0.0, 0.0, v, 0.0, 0.01)[1] == 0.0
    assert drv.speed_integral_m == 0.0


def test_full_demand_floors_the_pedal_below_target_then_hands_over_to_the_pi():
    drv = _driver("full_demand", target_kmh=60.0)
    pi = _driver("speed_control", target_kmh=60.0)
    fx_max = drv.params.fx_max_n
    for v in (1.0, 10.0, 60 / 3.6 - 1e-6):
        assert drv.act(1.0, 0.0, 0.0, 0.0, v, 0.0, 0.01)[1] == fx_max
        assert drv.fx_saturated
    assert drv.speed_integral_m == 0.0           # no windup while floored
    # at and above the target speed it is the PI law itself (same inputs, same output)
    for v in (60 / 3.6, 17.5):
        t = 30.0  # past the ramp: v_ref = target
        assert drv.act(t, 0.0, 0.0, 0.0, v, 0.0, 0.01)[1] == pi.act(t, 0.0, 0.0, 0.0, v, 0.0, 0.01)[1]


def test_unknown_pedal_mode_is_a_config_error_naming_the_field():
    with pytest.raises(ConfigError, match=r"driver\.longitudinal"):
        load_scenario("dlc_low_mu", overrides={"driver": {"longitudinal": "floor_it"}})


# --------------------------------------------------------------------------- criteria seam
def test_path_following_family_adds_no_criteria_and_no_metrics():
    setup = load_scenario("dlc_high_mu")
    assert setup.scenario.family == "path_following" and criteria_for(setup) == []


def test_unknown_family_is_a_config_error():
    with pytest.raises(ConfigError, match=r"family"):
        load_scenario("dlc_high_mu", overrides={"family": "drag_race"})


# ------------------------------------------------------------------------------ near limit
def test_near_limit_ids_set_mu_so_the_built_path_demands_d_mu_g():
    sc = load_scenario("dlc_near_limit").scenario
    a_peak = peak_lateral_accel_mps2(double_lane_change(sc.path), sc.speed.initial_kmh / 3.6)
    # the path is paper scenario 1's: the same peak lateral acceleration at 100 km/h
    high = load_scenario("dlc_high_mu").scenario
    assert a_peak == pytest.approx(peak_lateral_accel_mps2(double_lane_change(high.path), 100 / 3.6),
                                   rel=1e-12)
    # independent check of the small-slope formula: 5.7735 h v^2 / L^2, exact form 0.3-0.5 % lower
    small_slope = 10 * math.sqrt(3) / 3 * 3.5 * (100 / 3.6) ** 2 / 62.0 ** 2
    assert 0.99 * small_slope < a_peak < small_slope
    for d in NEAR_LIMIT_DEMANDS:
        env = gym.make(near_limit_env_id(d))
        mu = env.unwrapped.setup.scenario.road.mu
        assert mu == pytest.approx(a_peak / (d * GRAVITY_MPS2), rel=1e-5)   # rounded to 1e-6
        assert mu == pytest.approx(mu_for_demand(d), abs=5e-7)
        env.close()


def test_near_limit_criteria_report_the_demand_and_a_lane_pass():
    env = gym.make(near_limit_env_id(1.0))
    env.reset(seed=0)
    m = env.unwrapped.episode_metrics()
    assert m["near_limit_demand_mu_g"] == pytest.approx(1.0, rel=1e-5)
    assert m["near_limit_pass"] is False          # not completed yet
    env.close()


def test_near_limit_sweep_loses_the_uncontrolled_car_first():
    """d = 1.0: the uniform split with the MPC stays in the lane, no yaw control leaves it
    (docs/results.md, "Near-limit double lane change"); 0.85 mu g is followable by both."""
    from hubev_gym.tools.evaluation import evaluate

    res = {}
    for d in (0.85, 1.0):
        for policy in ("mpc_uniform", "no_control"):
            summary, _ = evaluate(near_limit_env_id(d), policy, 1, 0, record=False)
            res[d, policy] = summary["episodes"][0]
    assert all(res[0.85, p]["near_limit_pass"] for p in ("mpc_uniform", "no_control"))
    assert res[1.0, "mpc_uniform"]["near_limit_pass"]
    assert not res[1.0, "no_control"]["near_limit_pass"]
    assert res[1.0, "no_control"]["boundary_violations"] > 0


def test_demand_out_of_range_is_refused():
    with pytest.raises(ValueError, match="demand_mu_g"):
        mu_for_demand(0.0)


# ----------------------------------------------------------------------------- suites
def test_wilson_interval_matches_the_closed_form_and_stays_in_0_1():
    from hubev_gym.tools.leaderboard import wilson_interval

    # Wilson (1927) / Newcombe (1998) table 1: 81/263 -> 0.2553-0.3662; 15/148 -> 0.0624-0.1605
    assert wilson_interval(81, 263) == pytest.approx((0.2553, 0.3662), abs=1e-4)
    assert wilson_interval(15, 148) == pytest.approx((0.0624, 0.1605), abs=1e-4)
    lo, hi = wilson_interval(0, 10)
    assert lo == 0.0 and hi == pytest.approx(0.2775, abs=1e-4)
    lo, hi = wilson_interval(3, 3)
    assert hi == 1.0 and lo == pytest.approx(0.4385, abs=1e-4)
    with pytest.raises(ValueError, match="successes"):
        wilson_interval(4, 3)


def test_suite_files_load_and_name_registered_envs():
    from hubev_gym.tools.suites import load_suite, suite_names

    assert {"smoke", "standard"} <= set(suite_names())
    for name in suite_names():
        suite = load_suite(name)
        assert all(e.env in gym.registry for e in suite.entries), name


def test_suite_rejects_duplicate_labels_and_bad_fields(tmp_path):
    from hubev_gym.tools.suites import load_suite

    f = tmp_path / "s.yaml"
    f.write_text("name: s\ndescription: d\nentries:\n  - {env: HubEV-DLC-HighMu-v0}\n"
                 "  - {env: HubEV-DLC-HighMu-v0}\n")
    with pytest.raises(ConfigError, match="repeats the label"):
        load_suite(str(f))
    f.write_text("name: s\ndescription: d\nentries:\n  - {env: HubEV-DLC-HighMu-v0, episodes: 0}\n")
    with pytest.raises(ConfigError, match=r"entries\[0\]\.episodes"):
        load_suite(str(f))


def test_suite_leaderboard_summarises_per_group_with_the_largest_demand_passed(tmp_path):
    import json

    from hubev_gym.cli.leaderboard import main

    assert main(["--suite", "smoke", "--policies", "mpc_uniform", "no_control", "--out", str(tmp_path)]) == 0
    doc = json.loads((tmp_path / "leaderboard.json").read_text())
    rows = {(r["group"], r["policy"]): r for r in doc["suite"]}
    near = rows["near_limit", "mpc_uniform"]
    # 1.0 mu g passes and 1.4 fails for the MPC with the even split (test above: 1.0 passes)
    assert near["family_summary"].endswith("1.00 (first failure: 1.40)")
    assert near["passed"] == "1/2"   # deterministic entries: a fixed set of episodes, no interval
    assert rows["near_limit", "no_control"]["passed"] == "0/2"
    assert rows["held-out random", "mpc_uniform"]["episodes"] == 2
    assert re.fullmatch(r"\d/2 \(\d+–\d+ %\)", rows["held-out random", "mpc_uniform"]["completed"])  # sampled
    text = (tmp_path / "leaderboard.md").read_text()
    assert text.index("## Suite `smoke`") < text.index("## HubEV-DLC-HighMu-v0")
    assert (tmp_path / "suite_summary.csv").read_text().startswith("group,family,policy")


def test_suite_skips_a_model_that_cannot_see_the_env_and_says_why():
    """A shipped agent (43 observation entries) on a motor-fault id (51): that pair is not run, the
    table says why, the other pairs are."""
    pytest.importorskip("stable_baselines3")
    from agents import pretrained_dir
    from hubev_gym.tools.leaderboard import markdown, run_entries
    from hubev_gym.tools.suites import SuiteEntryParams

    model = str(pretrained_dir() / "ppo_axle_split" / "seed0" / "model.zip")
    board = run_entries(["reference", model], [SuiteEntryParams(env="HubEV-DLC-HighMu-v0"),
                                               SuiteEntryParams(env="HubEV-Fault-HighMu-v0")])
    assert len(board["HubEV-DLC-HighMu-v0"]) == 2
    fault = board["HubEV-Fault-HighMu-v0"]
    assert [e["policy"] for e in fault] == ["reference"]
    assert "observation shape (43,)" in next(iter(fault[0]["not_run"].values()))
    assert "Not run: ppo_axle_split/seed0" in markdown(board)  # named by its configuration and seed


def test_hubev_eval_table_shows_the_family_pass_column():
    from hubev_gym.tools.evaluation import evaluate, format_table

    summary, _ = evaluate(near_limit_env_id(1.4), "no_control", 1, 0, record=False)
    head, rule, row, mean = format_table(summary).splitlines()
    assert "near_limit pass" in head
    assert row.split("|")[3].strip() == "False" and mean.split("|")[3].strip() == "0%"


def test_a_family_brings_its_own_report_figure():
    """``hubev-report`` finds a family's figure through its record, not through a branch on its name."""
    from hubev_gym.criteria import families, family_figure
    from hubev_gym.families.esc.figure import esc_figure

    assert family_figure("sine_with_dwell") is esc_figure
    assert {f.name for f in families() if f.figure} == {"sine_with_dwell"}
    assert family_figure("near_limit") is None
