"""One validation path (hubev_gym.config.fields.build) for every configuration: env options, reward weights,
cost bounds, randomisation ranges, agent hyper-parameter files, parameter files. Each rejects one
bad value of each kind with a ConfigError naming the dotted field."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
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
    ({"residual_rang": 0.1}, ("HubEVEnv option residual_rang: unknown key", "did you mean 'residual_range'",
                              "known: scenario, mu,")),
    ({"action_mode": "torque"}, ("HubEVEnv option action_mode = 'torque': must be one of",)),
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
    ({"offset_m": [0.0, 3.0]}, ("randomize.offset_m[0] = 0.0: must be > 0",)),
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
