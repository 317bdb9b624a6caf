"""Closed loop (plant + driver + reference + MPC) and the hubev-sim command."""

import csv
import json

import numpy as np
import pytest

from baselines.uniform import uniform_torques
from hubev_gym.cli.sim import main as sim_main
from hubev_gym.config import load_scenario
from hubev_gym.plant.vehicle import E_BATT, E_DRAG, E_IDLE, E_LOSS, E_ROLL, E_SLIP
from hubev_gym.simulation import HISTORY_COLUMNS, ClosedLoop


@pytest.fixture(scope="module")
def low_mu():
    return load_scenario("dlc_low_mu")


@pytest.fixture(scope="module")
def high_mu():
    return load_scenario("dlc_high_mu")


def test_energy_balance_over_full_scenario(low_mu):
    """Battery energy = ΔKE + resistive work + tire slip work + motor losses (required: within
    1 %), over the whole low-μ scenario (wheel spin, MPC yaw moments, strong slip dissipation)."""
    loop = ClosedLoop(low_mu, upper_layer="mpc", record=False)
    loop.reset()
    ke0 = loop.plant.kinetic_energy_j()
    loop.run(uniform_torques)
    e = loop.plant.energy
    battery = e[E_BATT:E_BATT + 4].sum()
    rhs = (loop.plant.kinetic_energy_j() - ke0 + e[E_DRAG] + e[E_ROLL] + e[E_SLIP]
           + e[E_LOSS:E_LOSS + 4].sum() + e[E_IDLE:E_IDLE + 4].sum())
    assert battery > 100e3  # the test means something: a real amount of energy went through
    assert e[E_SLIP] > 10e3  # and the wheels really slipped
    # exact discrete energy conservation (tests/test_plant.py): round-off only, 1e-9 ≪ the 1 %
    # the brief asks for; a missing or double-counted power term would show at the percent level
    assert abs(battery - rhs) <= 1e-9 * battery, (battery, rhs)


def test_high_mu_uniform_with_mpc_completes(high_mu):
    loop = ClosedLoop(high_mu, upper_layer="mpc", record=False)
    m = loop.run(uniform_torques)
    assert m["completed"] and m["termination_reason"] == "completed"
    assert m["max_lateral_deviation_m"] < 0.5
    assert m["max_slip_ratio"] < 0.05  # μ = 0.8, far from the limit
    assert m["max_allocation_residual"] < 1e-6  # even split meets F_x and ΔM_z exactly when unclipped
    assert m["motor_loss_kj"] > 0 and m["battery_energy_kj"] > m["motor_loss_kj"]


def test_low_mu_without_anti_slip_spins_the_wheels(low_mu):
    """Scenario calibration (docs/design.md §8): the driver demands more than μ = 0.2 can transmit, so
    with uniform torque and no ASR the wheels spin (paper Fig. 15: slip > 0.3 without control)."""
    loop = ClosedLoop(low_mu, upper_layer="none", record=False)
    m = loop.run(uniform_torques)
    assert m["max_slip_ratio"] > 0.3
    assert not m["completed"]


def test_episode_is_deterministic(high_mu):
    loop = ClosedLoop(high_mu, upper_layer="mpc", record=True)
    m1 = loop.run(uniform_torques)
    h1 = loop.history["yaw_rate_radps"].copy()
    m2 = loop.run(uniform_torques)
    h2 = loop.history["yaw_rate_radps"]
    m1.pop("controller_ms_per_step")
    m2.pop("controller_ms_per_step")
    assert m1 == m2
    np.testing.assert_array_equal(h1, h2)


def test_bad_torque_command_raises(high_mu):
    loop = ClosedLoop(high_mu, upper_layer="none", record=False)
    loop.reset()
    with pytest.raises(ValueError, match="finite"):
        loop.step(np.array([0.0, np.nan, 0.0, 0.0]))
    with pytest.raises(ValueError, match="shape"):
        loop.step(np.zeros(3))
    with pytest.raises(ValueError, match="upper_layer"):
        ClosedLoop(high_mu, upper_layer="lqr")


def test_hubev_sim_writes_history_and_metrics(tmp_path, capsys):
    out = tmp_path / "run"
    assert sim_main(["--scenario", "dlc_high_mu", "--allocation", "uniform", "--out", str(out),
                     "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert "motor_loss_kj" in printed and "termination_reason" in printed
    with open(out / "history.csv") as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == tuple(HISTORY_COLUMNS)
    for name in ("t_s", "vx_mps", "beta_rad", "slip_ratio_fl", "torque_fl_nm", "loss_power_w"):
        assert name in rows[0]
    data = np.array(rows[1:], dtype=float)
    t = data[:, rows[0].index("t_s")]
    np.testing.assert_allclose(np.diff(t), 0.01, atol=1e-9)  # one row per control step
    # each row pairs the torques with the demand they were applied for: Σ T / R = F_x (uniform
    # split, δ_f small: the front wheels' cos δ_f is within 1e-3 of 1 here)
    head = rows[0]
    torque_sum = sum(data[:, head.index(f"torque_cmd_{w}_nm")] for w in ("fl", "fr", "rl", "rr"))
    fx = data[:, head.index("fx_demand_n")]
    np.testing.assert_allclose(torque_sum / 0.313, fx, rtol=2e-3, atol=1.0)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["completed"] is True
    # the CSV's cumulative loss equals the metric
    final_loss_kj = data[-1, rows[0].index("motor_loss_j")] / 1e3
    assert final_loss_kj == pytest.approx(metrics["motor_loss_kj"], rel=1e-6)


def test_hubev_sim_rejects_unknown_scenario(capsys):
    assert sim_main(["--scenario", "no_such_scenario", "--no-progress"]) == 2
    assert "unknown scenario" in capsys.readouterr().err


def test_mpc_sample_time_multiple_of_control_step(high_mu):
    import dataclasses

    from hubev_gym.config import load_controller

    slow = load_controller(overrides={"mpc": {"sample_time_s": 0.02}})
    loop = ClosedLoop(dataclasses.replace(high_mu, controller=slow), record=True)
    m = loop.run(uniform_torques)
    mz = loop.history["mz_demand_nm"]
    assert m["completed"]
    # ΔM_z is held for two control steps between MPC samples (rows = applied demands; the MPC
    # runs on the even steps 0, 2, 4, ...)
    n = len(mz) // 2 * 2
    assert np.all(mz[0:n:2] == mz[1:n:2]) and np.any(mz != 0.0)
    odd = load_controller(overrides={"mpc": {"sample_time_s": 0.015}})
    with pytest.raises(ValueError, match="integer multiple"):
        ClosedLoop(dataclasses.replace(high_mu, controller=odd))


def test_iso3888_cone_scenario_is_feasible_and_counts_violations():
    """The cone option in a closed loop: the ISO 3888-1 track at 60 km/h on a dry road demands
    ≤ 0.85 μ g and is driven without touching a cone; a body pushed 1 m sideways in the side lane
    does touch one."""
    from hubev_gym.config import GRAVITY_MPS2
    from hubev_gym.maneuvers.path import peak_lateral_accel_mps2

    setup = load_scenario("iso3888_1_dry")
    loop = ClosedLoop(setup, upper_layer="mpc", record=False)
    v = setup.scenario.speed.target_kmh / 3.6
    assert peak_lateral_accel_mps2(loop.path, v) <= 0.85 * setup.scenario.road.mu * GRAVITY_MPS2
    m = loop.run(uniform_torques)
    assert m["completed"] and m["boundary_violations"] == 0
    hold_mid = setup.scenario.path.entry_length_m + setup.scenario.path.change_length_m + 12.5
    assert not loop.path.outside_corridor(hold_mid, 0.0)
    assert loop.path.outside_corridor(hold_mid, 1.0)


def test_mu_drop_scenario_estimate_lags_the_transition():
    """Road model end to end: μ under the front wheels drops to 0.25 at X = 45 m, the estimate
    follows with the configured 0.5 s lag (1 − e⁻¹ of the drop after 0.5 s), and the path stays
    feasible on snow at the top speed (≤ 0.85 μ g)."""
    from hubev_gym.config import GRAVITY_MPS2
    from hubev_gym.maneuvers.path import peak_lateral_accel_mps2

    setup = load_scenario("dlc_mu_drop")
    loop = ClosedLoop(setup, upper_layer="mpc", record=True)
    v_max = setup.scenario.speed.target_kmh / 3.6
    assert peak_lateral_accel_mps2(loop.path, v_max) <= 0.85 * 0.25 * GRAVITY_MPS2
    m = loop.run(uniform_torques)
    assert m["completed"]
    h = loop.history
    mu, mu_hat, t = h["mu_fl"], h["mu_hat_fl"], h["t_s"]
    k = int(np.argmax(mu < 0.5))  # first step with the front-left wheel on snow
    assert mu[k - 1] == 0.8 and mu[k] == 0.25
    k_half = k + int(round(0.5 / 0.01))
    # μ̂ takes its first lag step in row k (that update already sees the snow): n + 1 steps of
    # dt = 10 ms by row k + n, each multiplying the remaining gap by e^(−dt/τ)
    expected = 0.25 + (0.8 - 0.25) * np.exp(-(t[k_half] - t[k]) / 0.5 - 0.01 / 0.5)
    assert mu_hat[k_half] == pytest.approx(expected, rel=1e-6)


# docs/physics.md, "The energy assumption that decides the results": rear-only against the even split on
# dlc_high_mu (100 km/h, above the pm back-EMF limit), saving in motor loss and in battery energy.
# Pinned to ±0.5 percentage points: the runs are deterministic, the margin is for platform round-off.
IDLE_SAVINGS = {"ideal-off": (0.454, 0.064), "induction": (0.408, 0.058), "pm": (-0.023, -0.007),
                "spinning": (-0.023, -0.007)}


@pytest.mark.parametrize("idle_loss", sorted(IDLE_SAVINGS))
def test_idle_loss_assumption_decides_whether_concentrating_torque_saves_energy(idle_loss, rear_only):
    """docs/design.md §5 on the high-μ scenario: carrying the demand on two motors instead of four saves
    45 % of motor loss when an idle motor costs nothing (the paper reports 42 %), 41 % when its
    friction and windage still drag (induction), and nothing when it cannot switch off (pm above
    its back-EMF limit speed, spinning). In battery energy the saving is 6.4 % at most: most of the
    battery's energy is traction work the maneuver fixes. Same F_x and ΔM_z either way."""
    setup = load_scenario("dlc_high_mu", {"motor_idle_loss": idle_loss})
    even = ClosedLoop(setup, record=False).run(uniform_torques)
    rear = ClosedLoop(setup, record=False).run(rear_only)
    assert even["completed"] and rear["completed"]
    assert rear["max_allocation_residual"] < 1e-6 and rear["max_allocation_residual_mz_nm"] < 1e-6
    loss_saving = 1 - rear["motor_loss_kj"] / even["motor_loss_kj"]
    battery_saving = 1 - rear["battery_energy_kj"] / even["battery_energy_kj"]
    assert (loss_saving, battery_saving) == pytest.approx(IDLE_SAVINGS[idle_loss], abs=0.005)
    assert (rear["idle_drag_kj"] > 0) == (idle_loss == "induction")  # pm cannot be off at 100 km/h


def test_plant_views_are_read_only_and_follow_the_plant():
    loop = ClosedLoop(load_scenario("dlc_low_mu"), record=False)
    w = loop.plant.wheels
    with pytest.raises(ValueError, match="read-only"):
        w.slip_ratio[0] = 1.0
    before = w.omega_radps.copy()
    loop.step(np.full(4, 300.0))
    assert np.all(w.omega_radps > before)  # the same view object shows the new state
    body = loop.plant.body_state()
    assert body.vx_mps == loop.context.speed_mps and body.yaw_rate_radps == loop.context.yaw_rate_radps
    with pytest.raises(ValueError, match="read-only"):
        loop.road_mu[0] = 0.9


def test_step_outcome_under_bang_bang_torques():
    """Per-wheel loss power is a power dissipated (≥ 0) and at most the map's largest loss; the
    outcome's arrays are copies (a later step does not change them); the termination reason is
    the loop's and ends the episode as the env reports it."""
    setup = load_scenario("dlc_low_mu")
    loop = ClosedLoop(setup, record=False)
    peak = setup.vehicle.motor.peak_torque_nm
    p_max = float(loop.plant.motor.map.loss_w.max())
    rng = np.random.default_rng(3)
    out = None
    while not loop.done:
        prev = out
        out = loop.step(rng.choice([-peak, peak], size=4))
        assert np.all(out.loss_power_w >= 0.0) and np.all(out.loss_power_w <= p_max * (1 + 1e-9))
        if prev is not None:
            assert not np.shares_memory(prev.slip_ratio, out.slip_ratio)
        assert out.termination is loop.termination_reason
    assert out.terminated == out.termination.failed and out.truncated == out.termination.truncated
    assert out.terminated != out.truncated
