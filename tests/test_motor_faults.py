"""Motor faults (docs/design.md §14): the plant's fault modes, the announcement in the context and
the observation, the reference QP's announced bounds, physics bounds under faults, the
randomisation's fault option (off: Random-v0 unchanged) and the configuration errors."""

from __future__ import annotations

import dataclasses
import math

import gymnasium as gym
import numpy as np
import pytest

from hubev_gym.config import ConfigError, MotorFaultParams, load_scenario
from hubev_gym.envs.randomization import Randomization
from hubev_gym.plant.motor import MotorModel
from hubev_gym.plant.vehicle import (
    B_AX,
    B_AY,
    E_BATT,
    E_DRAG,
    E_IDLE,
    E_LOSS,
    E_ROLL,
    E_SLIP,
    W_FX,
    W_FY,
    W_FZ,
    W_PSLIP,
    W_TLIM,
    Plant,
)
from hubev_gym.simulation import ClosedLoop

RL = 2  # rear left, the default faulted wheel


def _with_idle(vehicle, idle):
    return dataclasses.replace(vehicle, motor=dataclasses.replace(vehicle.motor, idle_loss=idle))


def _commands(n, seed=3):
    """Per control step (10 sub-steps) four commands: a slow sine plus noise, within ±900 N·m
    (below T_lim = 1250 N·m at the test's speeds, so a healthy motor follows through its lag)."""
    rng = np.random.default_rng(seed)
    t = np.arange(n)[:, None] * 0.01
    return 500.0 * np.sin(3.0 * t + np.arange(4)) + rng.uniform(-400.0, 400.0, (n, 4))


def _run_substeps(plant, cmds, v0=10.0):
    """Each command held for 10 single sub-steps; per sub-step the shaft torques, the wheel speeds
    at the sub-step's start and the Eq. 10 limit there."""
    plant.reset(v0)
    torque, omega0, tlim = [], [], []
    for c in cmds:
        for _ in range(10):
            omega0.append(plant.omega.copy())
            tlim.append(MotorModel(plant.params.motor).torque_limit_nm(plant.omega))
            plant.step(c, 0.02, np.full(4, 0.8), 1)
            torque.append(plant.torque.copy())
    return np.array(torque), np.array(omega0), np.array(tlim)


@pytest.mark.parametrize("mode", ["open", "stuck", "derated"])
def test_fault_changes_only_the_faulted_motor_as_its_mode_says(vehicle, mode):
    """Same commands, healthy plant against faulted plant (rear left fails at 0.3 s = sub-step 300):
    bit-identical up to the onset; after it the other three motors' shaft torques stay
    bit-identical to the healthy plant's (their commands pass through the same envelope and lag:
    speeds differ, but T_lim is flat at these speeds), and the faulted motor does what its mode
    says: ``open`` exactly 0 under ideal-off / −T_drag(ω) under pm, ``stuck`` exactly its torque at
    the onset, ``derated`` within f T_lim and at it (to 1 %) while the command asks more."""
    cmds = _commands(60)
    cmds[35:, RL] = 1200.0  # after the fault a command the derated motor cannot give
    for idle in ("ideal-off", "pm"):
        veh = _with_idle(vehicle, idle)
        fault = MotorFaultParams(mode=mode, wheel="rl", time_s=0.3, derate_factor=0.4)
        healthy, _, _ = _run_substeps(Plant(veh), cmds)
        faulted, omega0, tlim = _run_substeps(Plant(veh, fault=fault), cmds)
        onset = 300
        np.testing.assert_array_equal(faulted[:onset], healthy[:onset])
        others = [0, 1, 3]
        np.testing.assert_array_equal(faulted[:, others], healthy[:, others])
        after = faulted[onset:, RL]
        if mode == "open":
            drag = MotorModel(veh.motor).off_drag_torque_nm(omega0[onset:, RL])
            np.testing.assert_allclose(after, -drag, rtol=1e-12, atol=0.0)
            if idle == "ideal-off":
                assert np.all(after == 0.0)
            else:
                assert np.all(after < 0.0)  # the pm motor's iron + friction + windage drag
        elif mode == "stuck":
            assert np.all(after == healthy[onset - 1, RL])
            assert np.ptp(healthy[onset:, RL]) > 100.0  # the healthy motor did move
        else:
            assert np.all(np.abs(after) <= 0.4 * tlim[onset:, RL] * (1 + 1e-12))
            assert after[-1] >= 0.99 * 0.4 * tlim[-1, RL]
            assert np.max(np.abs(healthy[onset:, RL])) > 0.4 * 1250.0 * 1.5


def _uniform(ctx):
    from hubev_gym.control.effectiveness import even_split

    return even_split(ctx.effectiveness, ctx.fx_demand_n, ctx.yaw_moment_demand_nm, ctx.torque_min_nm,
                      ctx.torque_max_nm)


def _loop(name, fault=None):
    return ClosedLoop(load_scenario(name, {"fault": fault} if fault else None))


def test_before_the_fault_time_the_closed_loop_is_the_healthy_one():
    """The fault scenario and its healthy twin (same file but ``family`` and ``fault``) give
    bit-identical histories up to the fault time, and differ after it."""
    a, b = _loop("fault_dlc_high_mu"), _loop("dlc_high_mu")
    for loop in (a, b):
        ctx = loop.reset()
        while loop.plant.time_s < 3.0 - 1e-9:
            ctx = loop.step(_uniform(ctx)).context
    ha, hb = a.history, b.history
    before = ha["t_s"] <= 2.5 + 1e-9
    assert before.sum() == 250
    for name in ha:
        np.testing.assert_array_equal(ha[name][before], hb[name][before], err_msg=name)
    assert not np.array_equal(ha["torque_rl_nm"][~before], hb["torque_rl_nm"][~before])
    assert np.all(ha["torque_rl_nm"][~before] == 0.0)  # open under the scenario's ideal-off


@pytest.mark.parametrize("delay", [0.0, 0.15])
@pytest.mark.parametrize("mode", ["open", "stuck", "derated"])
def test_context_announces_at_once_or_after_exactly_the_delay(mode, delay):
    """Healthy bounds ∓T_lim exactly until time_s + detection_delay_s; from that context on the
    rear-left bounds are the mode's (open 0, 0; stuck both the held shaft torque; derated ∓ f T_lim),
    the other wheels' stay ∓T_lim. Low-μ path, fault at 5.5 s in the ramp (large torques)."""
    loop = _loop("fault_dlc_low_mu", {"mode": mode, "detection_delay_s": delay, "derate_factor": 0.3})
    ctx = loop.reset()
    first = None
    while ctx.time_s < 6.0:
        lim = ctx.torque_limit_nm
        healthy = np.array_equal(ctx.torque_min_nm, -lim) and np.array_equal(ctx.torque_max_nm, lim)
        if first is None and not healthy:
            first = ctx.time_s
        if first is not None:
            others = [0, 1, 3]
            np.testing.assert_array_equal(ctx.torque_max_nm[others], lim[others])
            lo, hi = ctx.torque_min_nm[RL], ctx.torque_max_nm[RL]
            expected = {"open": (0.0, 0.0), "stuck": (ctx.torque_nm[RL],) * 2,
                        "derated": (-0.3 * lim[RL], 0.3 * lim[RL])}[mode]
            assert (lo, hi) == expected
        assert loop.fault_announced == (first is not None)
        ctx = loop.step(_uniform(ctx)).context
    assert first == pytest.approx(5.5 + delay, abs=1e-9)
    if mode == "stuck":
        assert abs(loop.context.torque_max_nm[RL]) > 50.0  # it holds a real drive torque


def test_observation_shows_the_fault_only_on_fault_ids():
    """Existing ids keep 43 entries (the shipped agents); the fault ids have 51: the announced
    bounds / T_peak, healthy ∓T_lim / T_peak, the open motor's 0 and 0 from the fault time."""
    assert gym.make("HubEV-DLC-HighMu-v0").observation_space.shape == (43,)
    env = gym.make("HubEV-Fault-HighMu-v0")
    assert env.observation_space.shape == (51,)
    u = env.unwrapped
    names = u.observation_names
    k_min, k_max, k_lim = (names.index(f"{n}_rl") for n in ("torque_min", "torque_max", "torque_limit"))
    obs, info = env.reset(seed=0)
    seen = []
    for _ in range(260):
        seen.append((info["context"].time_s, obs[k_min], obs[k_max], obs[k_lim]))
        obs, _, term, trunc, info = env.step(np.full(4, 0.05))
    for t, lo, hi, lim in seen:
        if t < 2.5 - 1e-9:
            assert lo == -lim and hi == lim and lim > 0.5
        else:
            assert lo == 0.0 and hi == 0.0


@pytest.mark.parametrize("mode", ["open", "stuck", "derated"])
def test_reference_qp_respects_the_announced_bound(mode):
    """The reference (QP + κ_c + anti-slip) after the announcement, low-μ ramp: open → exactly
    0 N·m at the faulted wheel (the QP's bounds are [0, 0] and its output is clipped to them; 1e-9
    is round-off), stuck → exactly the announced held torque, derated → within f T_lim; uniform
    stays within the announced bounds too; before the announcement the bounds are ∓T_lim."""
    from hubev_gym import make_policy

    loop = _loop("fault_dlc_low_mu", {"mode": mode, "time_s": 5.0, "derate_factor": 0.3})
    ref, uni = make_policy("reference", loop), make_policy("uniform", loop)
    ref.reset()
    ctx = loop.reset()
    n_after = 0
    for _ in range(560):  # to 5.6 s: 60 steps after the announcement at 5.0 s
        u = ref.allocate(ctx)
        v = uni.allocate(ctx)
        lo, hi = ctx.torque_min_nm, ctx.torque_max_nm
        assert np.all(v >= lo) and np.all(v <= hi)
        if loop.fault_announced:
            n_after += 1
            if mode == "open":
                assert abs(u[RL]) <= 1e-9
            elif mode == "stuck":
                assert u[RL] == hi[RL] == lo[RL]
            else:
                assert abs(u[RL]) <= 0.3 * ctx.torque_limit_nm[RL] * (1 + 1e-12)
            others = [0, 1, 3]
            assert np.all(np.abs(u[others]) <= ctx.torque_limit_nm[others] * (1 + 1e-12))
        ctx = loop.step(u).context
    assert n_after == 60


ROADS = {"ice": 0.2, "dry": 0.8}


def _friction_limit(fz, mu, tire):
    dfz = (fz - tire.nominal_load_n) / tire.nominal_load_n
    return mu * np.maximum(0.1, 1.0 + tire.friction_load_sensitivity * dfz) * fz


@pytest.mark.parametrize("kind", ["random", "bang_bang"])
@pytest.mark.parametrize("mode", ["open", "stuck", "derated"])
def test_physics_bounds_and_energy_balance_hold_under_faults(vehicle, mode, kind):
    """Under pm (an open motor drags), full-scale random or bang-bang torques with steering, on μ
    0.2 then 0.8, rear left failing at 0.5 s: force per wheel ≤ the friction limit D and the
    body's acceleration ≤ Σ D / m + drag / m (1e-9: round-off; the caps are exact), slip work ≥ 0
    per sub-step, and battery = ΔKE + drag + rolling + slip work + motor loss + idle drag to 1e-9
    of the energy turned over (as tests/test_plant_bounds.py); the open motor takes nothing from
    the battery after the onset, the stuck one keeps drawing it (energised, map loss)."""
    veh = _with_idle(vehicle, "pm")
    plant = Plant(veh, fault=MotorFaultParams(mode=mode, wheel="rl", time_s=0.5, derate_factor=0.5))
    plant.reset(15.0)
    ke0 = plant.kinetic_energy_j()
    rng = np.random.default_rng(11)
    batt_rl_at_onset = None
    for k in range(2000):
        if k % 10 == 0:
            a = rng.uniform(-1, 1, 4) if kind == "random" else rng.choice([-1.0, 1.0], 4)
            delta = rng.uniform(-0.1, 0.1)
        mu = ROADS["ice"] if k < 1000 else ROADS["dry"]
        if k == 500:
            batt_rl_at_onset = plant.energy[E_BATT + RL]
        vx = plant.state[0]
        slip_before = plant.energy[E_SLIP]
        plant.step(a * plant.wheel[W_TLIM], delta, np.full(4, mu), 1)
        limit = _friction_limit(plant.wheel[W_FZ], mu, veh.tire)
        assert np.all(np.hypot(plant.wheel[W_FX], plant.wheel[W_FY]) <= limit + 1e-9 * 5000.0)
        accel = math.hypot(plant.body[B_AX], plant.body[B_AY])
        assert accel <= (limit.sum() + plant.pc.drag_k * vx * vx) / plant.pc.m + 1e-9
        assert np.all(plant.wheel[W_PSLIP] * plant.dt >= -1e-9)
        assert plant.energy[E_SLIP] - slip_before >= -1e-9
    e = plant.energy
    rhs = (plant.kinetic_energy_j() - ke0 + e[E_DRAG] + e[E_ROLL] + e[E_SLIP]
           + e[E_LOSS:E_LOSS + 4].sum() + e[E_IDLE:E_IDLE + 4].sum())
    battery = e[E_BATT:E_BATT + 4].sum()
    assert abs(battery - rhs) <= 1e-9 * (e[E_LOSS:E_LOSS + 4].sum() + abs(e[0:4]).sum())
    d_batt_rl = e[E_BATT + RL] - batt_rl_at_onset
    if mode == "open":
        assert d_batt_rl == 0.0 and plant.wheels.motor_on[RL] == 0.0
    elif mode == "stuck":
        assert plant.wheels.motor_on[RL] == 1.0 and abs(d_batt_rl) > 1.0


# Random-v0 at a2c66d6 (before the fault option): the draw of two held-out seeds (numpy's RNG:
# exact) and the observation after 50 steps of a = 0.1 (float32; 1e-6 relative covers libm
# differences between machines, any change of the draw or the dynamics is far larger)
PINNED_DRAW = {
    100000: {"mu": 0.3007477967365051, "mu_hat_scale": 0.9874142969396634, "mass_kg": 1898.7647398397346,
             "offset_m": -3.7303119923550105, "lateral_demand": 0.4056917868466684,
             "speed_gain_kmh": 11.45071834888832, "accel_mps2": 1.420683817198114,
             "target_kmh": 52.61817298797158, "initial_kmh": 41.16745463908326},
    100019: {"mu": 0.4435151999745952, "mu_hat_scale": 0.9243179542132999, "mass_kg": 1748.2762813963127,
             "offset_m": -3.8925090345203146, "lateral_demand": 0.8164602899046471,
             "speed_gain_kmh": 9.86810195300377, "accel_mps2": 1.479775220676754,
             "target_kmh": 88.739296337451, "initial_kmh": 78.87119438444722},
}
PINNED_OBS_100019 = [
    0.7395305633544922, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, -0.014990432187914848, 0.0,
    0.4243761897087097, 0.4243761897087097, 0.42519184947013855, 0.42519184947013855,
    0.03141716122627258, 0.03141716122627258, 0.050539951771497726, 0.050539951771497726,
    1.3245680332183838, 1.3245680332183838, 0.888439953327179, 0.888439953327179,
    0.5268713235855103, 0.5268713235855103, 0.3533933758735657, 0.3533933758735657,
    0.9001017212867737, 0.9001017212867737, 0.8983750343322754, 0.8983750343322754,
    0.023790180683135986, 0.023790180683135986, 0.0238734632730484, 0.0238734632730484,
    0.09003347158432007, 0.09003347158432007, 0.08986072242259979, 0.08986072242259979,
    0.23963619768619537, 0.23963619768619537, 0.24037161469459534, 0.24037161469459534]


def test_fault_randomisation_is_off_by_default_and_leaves_random_v0_unchanged():
    """Default Random-v0: the held-out seeds draw exactly what they drew before the option
    existed, no fault keys, family path_following, 43 observations equal to the pinned ones.
    Switched on, the non-fault draws of a seed are unchanged (the fault draw comes last), every
    episode is a motor_fault scenario and the observation has 51 entries."""
    env = gym.make("HubEV-Random-v0")
    assert env.unwrapped.randomization.fault.probability == 0.0
    for seed, pinned in PINNED_DRAW.items():
        obs, info = env.reset(seed=seed)
        assert info["scenario_draw"] == pinned
        assert env.unwrapped.setup.scenario.family == "path_following"
        assert env.unwrapped.setup.scenario.fault.mode == "none"
    for _ in range(50):
        obs, *_ = env.step(np.full(4, 0.1))
    np.testing.assert_allclose(obs, PINNED_OBS_100019, rtol=1e-6, atol=1e-9)

    on = gym.make("HubEV-Random-v0", randomize={"fault": {"probability": 1.0, "modes": ["stuck"],
                                                          "wheels": ["fr"]}})
    assert on.observation_space.shape == (51,)
    _, info = on.reset(seed=100000)
    draw = info["scenario_draw"]
    assert {k: draw[k] for k in PINNED_DRAW[100000]} == PINNED_DRAW[100000]
    fault = on.unwrapped.setup.scenario.fault
    assert (fault.mode, fault.wheel) == ("stuck", "fr") and 1.5 <= fault.time_s <= 6.0
    assert on.unwrapped.setup.scenario.family == "motor_fault"
    none = Randomization.from_config({"fault": {"probability": 0.0}})
    assert none == Randomization()


@pytest.mark.parametrize(("fault", "texts"), [
    ({"wheel": "rx"}, ["fault_dlc_high_mu.yaml: fault.wheel = 'rx'", "must be one of"]),
    ({"derate_factor": 1.0}, ["fault.derate_factor = 1.0", "must be < 1"]),
    ({"derate_factor": 0.0}, ["fault.derate_factor = 0.0", "must be >= 0.01"]),
    ({"time_s": -0.5}, ["fault.time_s = -0.5", "must be >= 0"]),
    ({"mode": "broken"}, ["fault.mode = 'broken'", "must be one of"]),
    ({"delay_s": 0.1}, ["fault.delay_s: unknown key", "detection_delay_s"]),
])
def test_bad_fault_config_is_a_config_error_naming_the_field(fault, texts):
    with pytest.raises(ConfigError) as err:
        load_scenario("fault_dlc_high_mu", {"fault": fault})
    for text in texts:
        assert text in str(err.value), str(err.value)


def test_bad_fault_randomisation_is_a_config_error():
    with pytest.raises(ConfigError, match=r"randomize\.fault\.probability = 1.5: must be <= 1"):
        gym.make("HubEV-Random-v0", randomize={"fault": {"probability": 1.5}})
    with pytest.raises(ConfigError, match=r"randomize\.fault\.wheels\[0\] = 'left'"):
        gym.make("HubEV-Random-v0", randomize={"fault": {"wheels": ["left"]}})


def test_fault_criteria_are_finite_and_pass_on_the_reference():
    """The family's metrics on the announced high-μ fault with the reference: named ``fault_*``,
    finite, the window's energy below the episode's, ``fault_pass`` as documented."""
    from hubev_gym import make_policy

    loop = _loop("fault_dlc_high_mu")
    m = loop.run(make_policy("reference", loop))
    assert (m["fault_mode"], m["fault_wheel"], m["fault_time_s"]) == ("open", "rl", 2.5)
    for k, v in m.items():
        if k.startswith("fault_") and not isinstance(v, str):
            assert math.isfinite(float(v)), k
    assert 0.0 < m["fault_battery_energy_kj"] < m["battery_energy_kj"]
    assert 0.0 < m["fault_motor_loss_kj"] < m["motor_loss_kj"]
    assert m["fault_pass"] == (m["fault_completed"] and m["fault_max_abs_lateral_error_m"] <= 0.85)
    assert m["fault_completed"] and m["fault_pass"]
