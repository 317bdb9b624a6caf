"""The Gymnasium environments: API conformance, action modes, observation, reward, determinism."""

from __future__ import annotations

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import hubev_gym  # noqa: F401  (registers the ids)
from hubev_gym import make_policy
from hubev_gym.actions import ACTION_MODES, action_mode, nullspace_basis
from hubev_gym.config import ConfigError
from hubev_gym.envs import ENV_SCENARIOS

MODES = ("absolute", "residual", "nullspace", "axle_split", "pattern")


@pytest.mark.parametrize("env_id", list(ENV_SCENARIOS))
@pytest.mark.parametrize("mode", MODES)
def test_env_checkers_pass_without_warnings(env_id, mode):
    env = gym.make(env_id, action_mode=mode)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=True)
    assert [str(w.message) for w in caught] == []
    assert env.spec.max_episode_steps == env.unwrapped.max_episode_steps
    env.close()


@pytest.mark.parametrize("env_id", list(ENV_SCENARIOS))
@pytest.mark.parametrize("mode", MODES)
def test_sb3_env_checker_passes_without_warnings(env_id, mode):
    pytest.importorskip("stable_baselines3", reason="Stable-Baselines3's checker needs the rl extra")
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(env_id, action_mode=mode)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        sb3_check_env(env.unwrapped, warn=True)
    assert [str(w.message) for w in caught] == []
    env.close()


def test_registration_metadata():
    for env_id in ENV_SCENARIOS:
        spec = gym.spec(env_id)
        assert spec.max_episode_steps > 0
    env = gym.make("HubEV-DLC-LowMu-v0")
    assert set(env.metadata["render_modes"]) == {"human", "rgb_array"}
    assert env.metadata["render_fps"] > 0


def test_idle_loss_model_per_env_id():
    """The env-id table (docs/environments.md): the paper's ids (and their motor-fault twins, which
    must compare with them) run the paper's ideal-off reading, every other id the vehicle's pm motor;
    ``idle_loss=`` overrides the scenario, an explicit vehicle override wins over both; a bad name
    is refused naming the choices."""
    paper = {"HubEV-DLC-HighMu-v0", "HubEV-DLC-LowMu-v0", "HubEV-Fault-HighMu-v0", "HubEV-Fault-LowMu-v0",
             "HubEV-Fault-HighMu-Delayed-v0", "HubEV-Fault-LowMu-Delayed-v0"}
    for env_id in ENV_SCENARIOS:
        idle = gym.make(env_id).unwrapped.setup.vehicle.motor.idle_loss
        assert idle == ("ideal-off" if env_id in paper else "pm"), env_id
    assert gym.make("HubEV-DLC-HighMu-v0", idle_loss="induction").unwrapped.setup.vehicle.motor.idle_loss \
        == "induction"
    explicit = gym.make("HubEV-DLC-HighMu-v0", idle_loss="pm",
                        vehicle_overrides={"motor": {"idle_loss": "spinning"}})
    assert explicit.unwrapped.setup.vehicle.motor.idle_loss == "spinning"
    with pytest.raises(ValueError, match="idle_loss = 'de-energised': must be one of.*called 'ideal-off'"):
        gym.make("HubEV-DLC-HighMu-v0", idle_loss="de-energised")


def test_kwargs_override_and_validate():
    env = gym.make("HubEV-DLC-LowMu-v0", mu=0.3, speed_kmh=50, upper_layer="none", mass_kg=1700.0)
    u = env.unwrapped
    assert u.setup.scenario.road.mu == 0.3 and u.setup.scenario.road.kind == "uniform"
    assert u.setup.scenario.speed.initial_kmh == 50 and u.setup.scenario.speed.target_kmh == 70
    assert u.setup.vehicle.chassis.mass_kg == 1700.0 and u.loop.mpc is None
    _, info = env.reset(seed=0)
    assert info["context"].speed_mps == pytest.approx(50 / 3.6)
    with pytest.raises(ConfigError, match="HubEVEnv option mu = -0.1: must be >= 0.05"):
        gym.make("HubEV-DLC-LowMu-v0", mu=-0.1)
    with pytest.raises(ConfigError, match="HubEVEnv.. got an unexpected keyword argument 'friction'"):
        gym.make("HubEV-DLC-LowMu-v0", friction=0.3)
    # Python's own error for an unknown keyword, so that wrappers probing one (TorchRL's frameskip) work
    with pytest.raises(TypeError, match="unexpected keyword argument 'frameskip'"):
        gym.make("HubEV-DLC-LowMu-v0", frameskip=1)
    with pytest.raises(TypeError, match="unexpected keyword argument 'frameskip'"):
        gym.make_vec("HubEV-DLC-LowMu-v0", num_envs=2, vectorization_mode="vector_entry_point", frameskip=1)
    with pytest.raises(ValueError, match="action_mode"):
        gym.make("HubEV-DLC-LowMu-v0", action_mode="torque")
    with pytest.raises(ValueError, match="reward.loss = -1"):
        gym.make("HubEV-DLC-LowMu-v0", reward={"loss": -1})
    with pytest.raises(ValueError, match="end_on_boundary = 'no'"):
        gym.make("HubEV-DLC-LowMu-v0", end_on_boundary="no")
    with pytest.raises(ConfigError, match=r"scenario_overrides = \[1\]: expected a mapping"):
        gym.make("HubEV-DLC-LowMu-v0", scenario_overrides=[1])
    with pytest.raises(ValueError, match="residual_base"):
        gym.make("HubEV-DLC-LowMu-v0", action_mode="residual", residual_base="greedy")
    with pytest.raises(ConfigError, match="speed_kmh = nan: must be finite"):
        gym.make("HubEV-DLC-LowMu-v0", speed_kmh=float("nan"))


def test_observation_names_scales_and_context():
    env = gym.make("HubEV-DLC-HighMu-v0")
    u = env.unwrapped
    obs, info = env.reset(seed=0)
    assert len(u.observation_names) == obs.shape[0] == len(set(u.observation_names))
    ctx = info["context"]
    # the observation is the context divided by the documented scales
    raw = obs * u.observation_scales
    names = u.observation_names
    assert raw[names.index("speed_mps")] == pytest.approx(ctx.speed_mps, rel=1e-6)
    assert raw[names.index("fx_demand_n")] == pytest.approx(ctx.fx_demand_n, rel=1e-5)
    k = names.index("adhesion_torque_rl")
    r = u.setup.vehicle.chassis.wheel_radius_m
    assert raw[k] == pytest.approx(ctx.mu_hat[2] * r * ctx.wheel_load_n[2], rel=1e-5)
    assert raw[names.index("loss_coefficient_fl")] == pytest.approx(ctx.loss_coefficient[0], rel=1e-5)
    assert np.all(np.isfinite(obs)) and obs.dtype == np.float32
    with pytest.raises((AttributeError, TypeError)):
        ctx.speed_mps = 3.0  # immutable


def test_nan_action_raises_and_out_of_range_is_clipped():
    env = gym.make("HubEV-DLC-HighMu-v0")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="NaN or inf"):
        env.step(np.array([0.1, np.nan, 0.0, 0.0], np.float32))
    with pytest.raises(ValueError, match="inf"):
        env.step(np.array([0.1, np.inf, 0.0, 0.0], np.float32))
    lim = env.unwrapped.context.torque_limit_nm  # limits at the step about to be taken
    _, _, _, _, info = env.step(np.array([3.0, -2.0, 0.5, 0.5], np.float32))
    assert info["action_clipped"]
    np.testing.assert_allclose(info["torque_cmd_nm"], lim * [1.0, -1.0, 0.5, 0.5], rtol=1e-6)
    _, _, _, _, info = env.step(np.array([0.1, 0.1, 0.1, 0.1], np.float32))
    assert not info["action_clipped"]


def _rollout(env, seed, steps=300, action=None):
    obs, _ = env.reset(seed=seed)
    out = [obs]
    rng = np.random.default_rng(123)
    for _ in range(steps):
        a = action if action is not None else rng.uniform(-0.1, 0.3, env.action_space.shape)
        a = np.asarray(a, np.float32)
        obs, r, te, tr, info = env.step(a)
        out.append(np.append(obs, r))
        if te or tr:
            break
    return np.concatenate(out)


def test_same_seed_same_episode_and_reset_restores():
    env = gym.make("HubEV-DLC-LowMu-v0", initial_speed_noise_kmh=2.0)
    a = _rollout(env, 7)
    b = _rollout(env, 7)          # same env, reset: MPC, filters, lags restart
    c = _rollout(gym.make("HubEV-DLC-LowMu-v0", initial_speed_noise_kmh=2.0), 7)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(a, c)
    d = _rollout(env, 8)
    assert not np.array_equal(a[:40], d[:40])   # the seed matters when there is randomness


def test_env_pickles():
    env = gym.make("HubEV-DLC-LowMu-v0", action_mode="nullspace", mu=0.25)
    env.reset(seed=3)
    clone = pickle.loads(pickle.dumps(env))
    assert clone.unwrapped.config == env.unwrapped.config
    a = np.array([0.2, -0.1], np.float32)
    np.testing.assert_array_equal(_rollout(env, 3, 100, a), _rollout(clone, 3, 100, a))


def assert_demand_met(info: dict, ctx) -> None:
    """B_d T = [F_x, ΔM_z] to 1e-6 relative, and the step says the demand was reachable."""
    assert info["demand_reachable"]
    fx_res, mz_res = info["allocation_residual"]
    assert abs(fx_res) <= 1e-6 * max(abs(ctx.fx_demand_n), 1.0) + 1e-6
    assert abs(mz_res) <= 1e-6 * max(abs(ctx.yaw_moment_demand_nm), 1.0) + 1e-6


def test_action_modes_come_from_the_registry():
    # one record per mode: the option's choices, the env's action type and space, whether the info
    # reports demand_reachable, and which modes the vector env maps in its batch
    assert ACTION_MODES == MODES
    for name in ACTION_MODES:
        mode = action_mode(name)
        u = gym.make("HubEV-DLC-HighMu-v0", action_mode=name).unwrapped
        assert u.action_mode is mode and u.action_space.shape == mode.shape and mode.doc
        assert u.reports_demand_reachable == mode.reports_demand_reachable
        _, info = u.reset(seed=0)
        info = u.step(np.zeros(mode.shape, np.float32))[4]
        assert ("demand_reachable" in info) == mode.reports_demand_reachable
        assert (mode.rows is None) == (name in ("residual", "nullspace"))  # these map per copy
    with pytest.raises(KeyError, match="action mode 'bogus'"):
        action_mode("bogus")


def test_nullspace_actions_always_meet_the_demand():
    env = gym.make("HubEV-DLC-HighMu-v0", action_mode="nullspace")
    u = env.unwrapped
    ch = u.setup.vehicle.chassis
    rng = np.random.default_rng(0)
    _, info = env.reset(seed=0)
    for _ in range(400):
        ctx = info["context"]
        a = rng.uniform(-1.5, 1.5, 2).astype(np.float32)
        _, _, te, tr, info = env.step(a)
        t = info["torque_cmd_nm"]
        assert_demand_met(info, ctx)
        assert np.all(np.abs(t) <= ctx.torque_limit_nm + 1e-9)
        if te or tr:
            break
    # the basis spans B_d's null space at any steer angle
    b_d = np.empty((2, 4))
    from hubev_gym.control.effectiveness import effectiveness_matrix

    for delta in (-0.3, 0.0, 0.2):
        effectiveness_matrix(delta, ch.cg_to_front_axle_m, ch.track_width_m, ch.wheel_radius_m, b_d)
        n = nullspace_basis(delta, ch.cg_to_front_axle_m, 0.5 * ch.track_width_m)
        np.testing.assert_allclose(b_d @ n, 0.0, atol=1e-12)
        assert np.linalg.matrix_rank(n) == 2


def test_axle_split_meets_the_demand_and_reaches_the_rear_only_vertex():
    env = gym.make("HubEV-DLC-HighMu-v0", action_mode="axle_split")
    act = env.unwrapped.action_type
    rng = np.random.default_rng(1)
    _, info = env.reset(seed=0)
    n_turning = 0
    for k in range(600):
        ctx = info["context"]
        a = np.ones(2, np.float32) if k % 3 == 0 else rng.uniform(-1, 1, 2).astype(np.float32)
        _, _, te, tr, info = env.step(a)
        t = info["torque_cmd_nm"]
        assert_demand_met(info, ctx)
        if k % 3 == 0:   # everything on the rear axle: front motors at exactly zero (switched off)
            assert t[0] == 0.0 and t[1] == 0.0
        else:            # the shares are recovered from the torques (where the demand is not ~0)
            seen = np.abs([ctx.fx_demand_n, ctx.yaw_moment_demand_nm]) > 1.0
            np.testing.assert_allclose(act.action_for(t, ctx)[seen], a[seen], atol=1e-5)
        n_turning += abs(ctx.delta_rad) > 0.01
        if te or tr:
            break
    assert n_turning > 100   # the check covered steered front wheels (δ_f enters B_d)


def test_residual_mode_zero_action_is_the_base():
    env = gym.make("HubEV-DLC-HighMu-v0", action_mode="residual")
    _, info = env.reset(seed=0)
    for _ in range(50):
        ctx = info["context"]
        _, _, _, _, info = env.step(np.zeros(4, np.float32))
        fx_res, mz_res = info["allocation_residual"]
        assert abs(fx_res) < 1e-6 * max(abs(ctx.fx_demand_n), 1.0)  # even split meets the demand


def test_reward_and_costs_follow_the_documented_terms():
    env = gym.make("HubEV-DLC-LowMu-v0", upper_layer="none")
    _, info = env.reset(seed=0)
    total_cost = 0.0
    while True:
        _, r, te, tr, info = env.step(np.full(4, 0.9, np.float32))  # far too much torque on ice
        terms = info["reward_terms"]
        assert set(info["costs"]) == {"yaw_rate", "sideslip", "slip"}
        assert info["cost"] == sum(info["costs"].values())
        total_cost += info["cost"]
        expect = 1.0 - sum(terms.values()) - (100.0 if te else 0.0)
        assert r == pytest.approx(expect)
        if te or tr:
            break
    assert te and info["termination_reason"] in ("spin_out", "boundary", "off_road")
    assert terms["slip"] > 0 and total_cost > 0
    assert "episode_metrics" not in info  # the summary is the env's method, not an info key
    m = env.unwrapped.episode_metrics()
    assert not m["completed"] and m["max_slip_ratio"] > 0.12


def test_completion_truncates_with_metrics():
    env = gym.make("HubEV-DLC-HighMu-v0")
    pol = make_policy("uniform", env)
    obs, info = env.reset(seed=0)
    keys = info.keys()
    while True:
        obs, r, te, tr, info = env.step(pol.act(obs, info))
        assert info.keys() == keys  # one set of keys, the last step's too
        if te or tr:
            break
    assert tr and not te and info["termination_reason"] == "completed" and info["termination_code"] == 4
    for key in ("motor_loss_kj", "battery_energy_kj", "max_abs_yaw_rate_error", "rms_yaw_rate_error",
                "max_abs_sideslip_deg", "max_slip_ratio", "max_lateral_deviation_m", "completed",
                "termination_reason", "max_allocation_residual", "controller_ms_per_step"):
        assert key in env.unwrapped.episode_metrics()


def test_rgb_render():
    env = gym.make("HubEV-DLC-LowMu-v0", render_mode="rgb_array")
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.zeros(4, np.float32))
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    env.close()


def test_runs_in_subprocess_vector_env():
    """Two workers (the env is built in, and its observations pickled back from, subprocesses)
    give the same observations as the env in this process."""
    venv = gym.vector.AsyncVectorEnv([lambda: gym.make("HubEV-DLC-LowMu-v0")] * 2)
    try:
        obs, _ = venv.reset(seed=[0, 0])
        single, _ = gym.make("HubEV-DLC-LowMu-v0").reset(seed=0)
        np.testing.assert_array_equal(obs[0], single)
        np.testing.assert_array_equal(obs[0], obs[1])
        for _ in range(5):
            obs, rew, term, trunc, info = venv.step(np.zeros((2, 4), np.float32))
        assert obs.shape == (2, 43) and np.all(np.isfinite(rew))
    finally:
        venv.close()
