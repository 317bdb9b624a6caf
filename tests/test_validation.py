"""One validation path (hubev_gym.config.fields.build) for every configuration: env options, reward weights,
cost bounds, randomisation ranges, agent hyper-parameter files, parameter files. Each rejects one
bad value of each kind with a ConfigError naming the dotted field."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
import yaml

from hubev_gym.config import ConfigError, bounded, build, load_vehicle
from hubev_gym.envs.hubev_env import HubEVEnv
from hubev_gym.envs.options import EnvOptions
from hubev_gym.envs.randomization import Randomization
from hubev_gym.envs.reward import Reward


def _raises(call, *texts: str) -> str:
    with pytest.raises(ConfigError) as err:
        call()
    message = str(err.value)
    for text in texts:
        assert text in message, (text, message)
    return message


# ------------------------------------------------------------------------------ env options
@pytest.mark.parametrize(("given", "texts"), [
    ({"residual_range": "wide"}, ("HubEVEnv option residual_range = 'wide': expected a number",)),
    ({"end_on_boundary": 1}, ("HubEVEnv option end_on_boundary = 1: expected true or false",)),
    ({"nullspace_range": True}, ("HubEVEnv option nullspace_range = True: expected a number",)),
    ({"mu": "icy"}, ("HubEVEnv option mu = 'icy': expected a number",)),
    ({"reward": [1.0]}, ("HubEVEnv option reward = [1.0]: expected a mapping",)),
    ({"residual_range": 3}, ("HubEVEnv option residual_range = 3: must be <= 2",)),
    ({"initial_speed_noise_kmh": -1.0}, ("HubEVEnv option initial_speed_noise_kmh = -1.0: must be >= 0",)),
    ({"residual_rang": 0.1}, ("HubEVEnv() got an unexpected keyword argument 'residual_rang'",
                              "did you mean 'residual_range'", "known options: scenario, mu,")),
    ({"action_mode": "torque"}, ("HubEVEnv option action_mode = 'torque': must be one of",)),
    ({"action_mode": "nullspce"}, ("HubEVEnv option action_mode = 'nullspce': must be one of",
                                   "(did you mean 'nullspace'?)")),
    ({"idle_loss": "de-energised"}, ("HubEVEnv option idle_loss", "'de-energised' is called 'ideal-off'")),
])
def test_env_options(given, texts):
    _raises(lambda: EnvOptions.from_mapping(given), *texts)


def test_env_options_defaults_and_none():
    opts = EnvOptions.from_mapping({"mu": None, "speed_kmh": 50, "residual_base": print,
                                    "randomize": {"x": 1}})
    assert opts.mu is None and opts.speed_kmh == 50.0 and opts.residual_base is print
    assert opts.randomize == {"x": 1}          # "anything": checked by Randomization
    cfg = opts.as_config()
    assert cfg.keys() == EnvOptions.defaults().keys()
    a, b = EnvOptions.defaults(), EnvOptions.defaults()
    assert a == b and a["reward"] is not b["reward"]   # fresh mappings each call


def test_the_env_uses_the_options():
    _raises(lambda: gym.make("HubEV-DLC-LowMu-v0", residual_range=3),
            "HubEVEnv option residual_range = 3: must be <= 2")
    _raises(lambda: HubEVEnv(scenario="dlc_low_mu", render_mode="video"), "render_mode = 'video'")
    assert gym.make("HubEV-DLC-LowMu-v0").unwrapped.default_config() == EnvOptions.defaults()


# ------------------------------------------------------------------------------ reward, cost
@pytest.mark.parametrize(("reward", "cost", "texts"), [
    ({"loss": "high"}, {}, ("reward.loss = 'high': expected a number",)),
    ({"alive": True}, {}, ("reward.alive = True: expected a number",)),
    ({"loss_ref_w": -1}, {}, ("reward.loss_ref_w = -1: must be >= 1",)),
    ({"loss_ref_w": 0.0}, {}, ("reward.loss_ref_w = 0.0: must be >= 1",)),
    ({"yaw_rate": -0.5}, {}, ("reward.yaw_rate = -0.5: must be >= 0",)),
    ({"term_cap": float("inf")}, {}, ("reward.term_cap = inf: must be finite",)),
    ({"los": 1.0}, {}, ("reward.los: unknown key", "did you mean 'loss'", "known: alive, loss,")),
    ([], {}, ("reward: expected a mapping",)),
    ({}, {"slip_ratio": "x"}, ("cost.slip_ratio = 'x': expected a number",)),
    ({}, {"sideslip_deg": 0}, ("cost.sideslip_deg = 0: must be >= 0.001",)),
    ({}, {"sideslip": 8.0}, ("cost.sideslip: unknown key", "did you mean 'sideslip_deg'")),
])
def test_reward_and_cost(reward, cost, texts):
    _raises(lambda: Reward(reward, cost), *texts)


def test_reward_weights_and_cost_bounds_are_fields():
    fn = Reward({"loss": 1}, {"sideslip_deg": 5})
    assert fn.w.loss == 1.0 and isinstance(fn.w.loss, float)
    assert fn.bounds.sideslip_deg == 5.0
    with pytest.raises(TypeError):
        fn.w["loss"]  # a record, not a mapping


# ---------------------------------------------------------------------------- randomisation
@pytest.mark.parametrize(("ranges", "texts"), [
    ({"mu": "low"}, ("randomize.mu = 'low': expected a list",)),
    ({"mu": [0.2, "high"]}, ("randomize.mu[1] = 'high': expected a number",)),
    ({"mu": [0.2, 0.5, 0.9]}, ("randomize.mu = [0.2, 0.5, 0.9]: expected a list of 2",)),
    ({"mirror": "yes"}, ("randomize.mirror = 'yes': expected true or false",)),
    ({"mu": [0.9, 0.2]}, ("randomize.mu = [0.9, 0.2]: must be [low, high] with low <= high",)),
    ({"mu": [0.2, 2.0]}, ("randomize.mu[1] = 2.0: must be <= 1.5",)),
    ({"offset_m": [0.0, 3.0]}, ("randomize.offset_m[0] = 0.0: must be >= 0.01",)),
    ({"min_speed_kmh": 150.0}, ("randomize.min_speed_kmh = 150.0: must be <= max_speed_kmh",)),
    ({"mass": [1400, 1500]}, ("randomize.mass: unknown key", "did you mean 'mass_kg'")),
    ("yes", ("randomize = 'yes': use false, true or a mapping",)),
])
def test_randomization(ranges, texts):
    _raises(lambda: Randomization.from_config(ranges), *texts)


def test_randomization_converts_lists():
    r = Randomization.from_config({"mu": [0.3, 0.4], "mass_kg": [1500, 1600]})
    assert r.mu == (0.3, 0.4) and r.mass_kg == (1500.0, 1600.0)
    assert Randomization.from_config(True) == Randomization()


# --------------------------------------------------------------------------- agent configs
@pytest.mark.parametrize(("block", "texts"), [
    ({"n_envs": 1.5}, ("n_envs = 1.5: expected an integer",)),
    ({"normalize": "yes"}, ("normalize = 'yes': must be false or a mapping",)),
    ({"normalize": {"clip_obs": "ten"}}, ("normalize.clip_obs = 'ten': expected a number",)),
    ({"n_timesteps": 0}, ("n_timesteps = 0: must be >= 1",)),
    ({"env_kwargs": {"residual_range": 3}}, ("env_kwargs.residual_range = 3: must be <= 2",)),
    ({"learning_rat": 1e-3}, ("learning_rat: unknown key", "did you mean 'learning_rate'", "known: policy,")),
    ({"normalize": {"norm_ob": True}}, ("normalize.norm_ob: unknown key", "did you mean 'norm_obs'")),
    ({"vec_env": "threads"}, ("vec_env = 'threads': must be one of ['dummy', 'subproc', 'batched']",)),
    ({"policy_kwargs": {"activation_fn": "gelu"}}, ("policy_kwargs.activation_fn = 'gelu': must be one of",)),
    ({"noise_type": "pink"}, ("noise_type = 'pink': must be one of",)),
])
def test_agent_configs(tmp_path, block, texts):
    pytest.importorskip("stable_baselines3")
    from agents.config import load_agent_config

    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({"default": block}))
    _raises(lambda: load_agent_config(path, "ppo", "HubEV-Random-v0"), f"{path}: ", *texts)


@pytest.mark.parametrize(("algo", "block", "texts"), [
    ("ppo", {"gamma": 5.0}, ("gamma = 5.0: must be <= 1.0",)),               # would end in NaN
    ("ppo", {"gamma": 0.0}, ("gamma = 0.0: must be >= 0.5",)),
    ("sac", {"gamma": 1.5}, ("gamma = 1.5: must be <= 1.0",)),
    ("ppo", {"policy_kwargs": {"net_arch": [100_000_000]}},                   # would allocate 17 GB
     ("policy_kwargs.net_arch[0] = 100000000: must be <= 1024",)),
    ("ppo", {"policy_kwargs": {"net_arch": {"pi": [64] * 9, "vf": [64]}}},
     ("policy_kwargs.net_arch.pi: 9 layers, at most 8",)),
    ("ppo", {"policy_kwargs": {"net_arch": [64, 0]}}, ("policy_kwargs.net_arch[1] = 0: must be >= 1",)),
    ("ppo", {"policy_kwargs": {"net_arch": "big"}}, ("policy_kwargs.net_arch = 'big': expected a list",)),
    ("sac", {"policy_kwargs": {"net_arch": {"pi": [64]}}}, ("policy_kwargs.net_arch: missing 'qf'",)),
    ("td3", {"policy_kwargs": {"net_arch": {"pi": [64], "vf": [64]}}},
     ("policy_kwargs.net_arch.vf: unknown key", "known: pi, qf")),
    ("td3", {"policy_kwargs": {"log_std_init": -2.0}}, ("policy_kwargs.log_std_init: unknown key",)),
    ("ppo", {"policy_kwargs": {"log_std_init": 50.0}}, ("policy_kwargs.log_std_init = 50.0: must be <= 2",)),
    ("ppo", {"n_epochs": "1e12"}, ("n_epochs = '1e12': expected an integer",)),   # SB3 would raise
    ("ppo", {"n_epochs": 10**12}, ("n_epochs = 1000000000000: must be <= 100",)),
    ("ppo", {"n_steps": 1}, ("n_steps = 1: must be >= 8",)),
    ("ppo", {"batch_size": 1}, ("batch_size = 1: must be >= 2",)),
    ("ppo", {"learning_rate": 5.0}, ("learning_rate = 5.0: must be <= 1.0",)),
    ("ppo", {"learning_rate": "lin_5"}, ("learning_rate = 'lin_5': must be <= 1.0 (the initial value)",)),
    ("ppo", {"learning_rate": "1e-3"}, ("learning_rate = '1e-3': must be a number or 'lin_<x>'",)),
    ("ppo", {"clip_range": 0.0}, ("clip_range = 0.0: must be >= 0.01",)),
    ("ppo", {"noise_type": "normal"}, ("noise_type = 'normal': action noise is SAC's and TD3's",)),
    ("ppo", {"policy": "CnnPolicy"}, ("policy = 'CnnPolicy': must be one of ['MlpPolicy']",)),
    ("ppo", {"n_envs": 1000}, ("n_envs = 1000: must be <= 64",)),
    ("ppo", {"eval_episodes": 1000}, ("eval_episodes = 1000: must be <= 100",)),
    ("sac", {"buffer_size": 10**9}, ("buffer_size = 1000000000: must be <= 2000000",)),
    ("sac", {"tau": 2.0}, ("tau = 2.0: must be <= 1",)),
    ("sac", {"train_freq": [4, "week"]}, ("train_freq = [4, 'week']: must be n or [n, 'step' | 'episode']",)),
    ("sac", {"train_freq": 0}, ("train_freq = 0: must be >= 1",)),
    ("sac", {"gradient_steps": 0}, ("gradient_steps = 0: must be -1",)),
    ("sac", {"ent_coef": "auto_x"}, ("ent_coef = 'auto_x': must be 'auto', 'auto_<x>' or a number",)),
    ("sac", {"ent_coef": "auto_0"}, ("ent_coef = 'auto_0': must be >= 1e-06",)),
    ("sac", {"target_entropy": "high"}, ("target_entropy = 'high': must be 'auto' or a number",)),
    ("sac", {"optimize_memory_usage": True}, ("optimize_memory_usage: unknown key",)),
    ("td3", {"policy_delay": 0}, ("policy_delay = 0: must be >= 1",)),
    ("td3", {"noise_std": 0.0}, ("noise_std = 0.0: must be >= 0.001",)),
    ("td3", {"normalize": {"clip_obs": 0.0}}, ("normalize.clip_obs = 0.0: must be >= 0.1",)),
])
def test_agent_hyper_parameters_are_bounded(tmp_path, algo, block, texts):
    from agents.config import load_agent_config

    path = tmp_path / "best_config.yaml"
    path.write_text(yaml.safe_dump({"default": block}))
    message = _raises(lambda: load_agent_config(path, algo, "HubEV-Random-v0"), f"{path}: ", *texts)
    assert "\n" not in message and len(message) < 700, message   # an unknown key lists the known


def test_check_agent_config_checks_a_block_before_it_is_written():
    from agents.config import TRAIN_DEFAULTS, check_agent_config, default_config_path, load_agent_config

    for algo in ("ppo", "sac", "td3"):
        block = load_agent_config(default_config_path(algo), algo, "HubEV-Random-v0")
        check_agent_config(block, "best_config.yaml:", algo)     # a loaded block passes
    check_agent_config({"gamma": 0.98}, "tuned:", "ppo")           # missing keys: the defaults
    check_agent_config({**TRAIN_DEFAULTS, "gamma": np.float64(0.98), "n_epochs": np.int64(5)}, "t:", "ppo")
    _raises(lambda: check_agent_config({"gamma": 5.0}, "out/best_config.yaml:", "ppo"),
            "out/best_config.yaml: gamma = 5.0: must be <= 1.0")
    _raises(lambda: check_agent_config({"gamma": 0.9}, "x:", "a2c"), "algorithm 'a2c': one of ppo, sac, td3")
    _raises(lambda: check_agent_config([1], "x:", "ppo"), "x: expected a mapping of keys, got list")


def test_the_algorithm_keys_are_the_installed_sb3_arguments():
    sb3 = pytest.importorskip("stable_baselines3")
    import inspect

    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.sac.policies import SACPolicy
    from stable_baselines3.td3.policies import TD3Policy

    from agents.config import ALGO_KEYS, POLICY_KWARGS

    for algo, schema in ALGO_KEYS.items():
        known = set(inspect.signature(getattr(sb3, algo.upper()).__init__).parameters)
        assert {f.name for f in dataclasses.fields(schema)} <= known, algo
    for algo, policy in (("ppo", ActorCriticPolicy), ("sac", SACPolicy), ("td3", TD3Policy)):
        assert set(POLICY_KWARGS[algo]) <= set(inspect.signature(policy.__init__).parameters), algo


# ---------------------------------------------------------------------------- numpy scalars
@pytest.mark.parametrize("value", [np.float32(0.3), np.float64(0.3), np.float16(0.25), np.int64(1)])
def test_numpy_numbers_are_numbers(value):
    opts = EnvOptions.from_mapping({"mu": value, "residual_range": value})
    assert type(opts.mu) is float and opts.mu == float(value) and type(opts.residual_range) is float
    r = Randomization.from_config({"mu": [value, np.float32(1.0)]})
    assert r.mu == (float(value), 1.0) and all(type(x) is float for x in r.mu)


def test_numpy_integers_are_integers_and_the_env_runs_as_with_python_numbers():
    from hubev_gym.config import load_controller

    mpc = load_controller(overrides={"mpc": {"prediction_horizon": np.int32(20)}}).mpc
    assert type(mpc.prediction_horizon) is int and mpc.prediction_horizon == 20
    a = gym.make("HubEV-DLC-LowMu-v0", mu=np.float32(0.3), speed_kmh=np.int64(40))
    b = gym.make("HubEV-DLC-LowMu-v0", mu=float(np.float32(0.3)), speed_kmh=40.0)
    assert a.unwrapped.config["mu"] == b.unwrapped.config["mu"] and type(a.unwrapped.config["mu"]) is float
    oa, _ = a.reset(seed=1)
    ob, _ = b.reset(seed=1)
    for _ in range(3):
        oa, ra, *_ = a.step(np.full(4, 0.2))
        ob, rb, *_ = b.step(np.full(4, 0.2))
    assert np.array_equal(oa, ob) and ra == rb


@pytest.mark.parametrize(("value", "text"), [
    (np.bool_(True), "expected a number"),            # a bool is not a number, NumPy's neither
    (np.complex128(0.3), "expected a number"),
    (np.array([0.3]), "expected a number"),           # an array, not a scalar
    (np.float32("nan"), "must be finite"),
    (np.float64(2.0), "must be <= 1.5"),
])
def test_numpy_values_that_are_not_numbers_or_out_of_range_are_refused(value, text):
    _raises(lambda: EnvOptions.from_mapping({"mu": value}), "HubEVEnv option mu = ", text)


def test_an_integer_field_refuses_a_numpy_float_and_a_numpy_bool():
    from hubev_gym.config import load_controller

    for value in (np.float64(20.0), np.bool_(True)):
        _raises(lambda v=value: load_controller(overrides={"mpc": {"prediction_horizon": v}}),
                "mpc.prediction_horizon = ", "expected an integer")


# --------------------------------------------------------------------- parameter files, loader
@pytest.mark.parametrize(("overrides", "texts"), [
    ({"chassis": {"mass_kg": "heavy"}}, ("chassis.mass_kg = 'heavy': expected a number",)),
    ({"chassis": {"mass_kg": -1.0}}, ("chassis.mass_kg = -1.0: must be >= 200",)),
    ({"chassis": {"mass": 1500.0}}, ("chassis.mass: unknown key", "did you mean 'mass_kg'")),
    ({"motor": {"idle_loss": "off"}}, ("motor.idle_loss = 'off': must be one of",)),
])
def test_parameter_files(overrides, texts):
    _raises(lambda: load_vehicle(overrides=overrides), "default.yaml: ", *texts)


@dataclasses.dataclass(frozen=True)
class _Kinds:
    flag: bool = bounded(default=False)
    count: int = bounded(ge=0, default=0)
    ratio: float | None = bounded(gt=0, lt=1, default=None)
    pair: tuple[float, float] = bounded(ge=0, default=(0.0, 1.0))
    table: dict = bounded(factory=dict)


@pytest.mark.parametrize(("data", "texts"), [
    ({"flag": 1}, ("thing.flag = 1: expected true or false",)),        # a number is not a bool
    ({"count": True}, ("thing.count = True: expected an integer",)),    # a bool is not a number
    ({"ratio": 1.0}, ("thing.ratio = 1.0: must be < 1",)),
    ({"pair": [-1, 2]}, ("thing.pair[0] = -1: must be >= 0",)),
    ({"table": "x"}, ("thing.table = 'x': expected a mapping",)),
])
def test_loader_field_kinds(data, texts):
    _raises(lambda: build(_Kinds, data, where="thing"), *texts)


def test_loader_labels():
    assert build(_Kinds, {"ratio": None, "pair": [1, 2]}).pair == (1.0, 2.0)
    _raises(lambda: build(_Kinds, {"count": -1}, where="file.yaml:"), "file.yaml: count = -1: must be >= 0")
    _raises(lambda: build(_Kinds, {"count": -1}, where="A phrase "), "A phrase count = -1: must be >= 0")
    _raises(lambda: build(_Kinds, {"count": -1}), "count = -1: must be >= 0")
