"""The policy registry: register, make, suggestions, entry-point plugins, refusal of non-policies,
and one policy class on a single env, a vector sub-env and a bare closed loop."""

from __future__ import annotations

import textwrap

import gymnasium as gym
import numpy as np
import pytest

import hubev_gym  # noqa: F401  (registers the envs)
from baselines.policies import POLICY_NAMES
from hubev_gym import make_policy, policy_registry, register_policy
from hubev_gym.config import ConfigError, load_scenario
from hubev_gym.policy import AllocationPolicy
from hubev_gym.registry import find_spec, load_plugins, policy_names
from hubev_gym.simulation import ClosedLoop
from hubev_gym.tools.evaluation import run_episode

ENV = "HubEV-DLC-HighMu-v0"


class RearOnly(AllocationPolicy):
    """Test policy: F_x on the rear axle, ΔM_z ignored (scaled by ``share``)."""

    name = "rear_only"

    def __init__(self, setup, share: float = 1.0):
        super().__init__(setup)
        self.share = share
        self.resets = 0

    def reset(self) -> None:
        self.resets += 1

    def allocate(self, ctx):
        t = 0.5 * self.share * ctx.fx_demand_n * self.setup.vehicle.chassis.wheel_radius_m
        return np.array([0.0, 0.0, t, t])


@pytest.fixture(scope="module")
def setup():
    return load_scenario("dlc_high_mu")


@pytest.fixture(autouse=True)
def _registry_restored():
    """Each test's registrations are gone after it (the registry is process-wide)."""
    list(policy_registry)  # plugins loaded before the snapshot
    saved = dict(policy_registry)
    yield
    for name in list(policy_registry):
        policy_registry.remove(name)
    for spec in saved.values():
        policy_registry.store(spec)


def test_baselines_register_through_the_entry_point():
    from baselines import make_policy as from_baselines

    assert from_baselines is make_policy
    assert set(POLICY_NAMES) <= set(policy_names())
    assert find_spec("any/dir/model.zip").name == "sb3"  # the file loader of agents
    assert "reference" in repr(policy_registry)


def test_register_and_make_with_kwargs(setup):
    register_policy("test_rear_only", RearOnly, {"share": 0.5}, override=True)
    pol = make_policy("test_rear_only", setup)
    assert isinstance(pol, RearOnly) and pol.share == 0.5
    assert make_policy("test_rear_only", setup, share=0.25).share == 0.25  # call kwargs win
    register_policy("test_rear_only", RearOnly, {"share": 0.5})  # the same spec again: accepted
    with pytest.raises(ConfigError, match="already registered"):
        register_policy("test_rear_only", RearOnly, {"share": 0.9})
    with pytest.raises(TypeError):
        policy_registry["x"] = None  # read-only mapping


def test_unknown_name_suggests_close_matches(setup):
    with pytest.raises(ConfigError, match=r"unknown policy 'referense'; did you mean 'reference'"):
        make_policy("referense", setup)
    with pytest.raises(ConfigError, match=r"registered: .*uniform.*\*\.zip"):
        make_policy("zzz", setup)


def test_registration_rejects_malformed_specs():
    with pytest.raises(ConfigError, match="entry_point"):
        register_policy("bad_format", "no_colon_here")
    with pytest.raises(ConfigError, match="name"):
        register_policy("has space", RearOnly)
    with pytest.raises(ConfigError, match="kwargs must be a mapping"):
        register_policy("bad_kwargs", RearOnly, kwargs=[1, 2])


def test_entry_point_refused_when_it_does_not_build_a_policy(setup, capsys):
    register_policy("test_printer", "builtins:print", override=True)
    with pytest.raises(ConfigError, match=r"'builtins:print' returned NoneType, not an allocation policy"):
        make_policy("test_printer", setup)
    register_policy("test_dict_class", "collections:OrderedDict", override=True)
    with pytest.raises(ConfigError, match="is the class OrderedDict, not an allocation policy"):
        make_policy("test_dict_class", setup)
    register_policy("test_no_module", "no_such_module_xyz:Policy", override=True)
    with pytest.raises(ConfigError, match="cannot import 'no_such_module_xyz'"):
        make_policy("test_no_module", setup)
    register_policy("test_no_attr", "baselines.policies:NoSuchPolicy", override=True)
    with pytest.raises(ConfigError, match="has no attribute 'NoSuchPolicy'"):
        make_policy("test_no_attr", setup)


def test_env_refuses_a_bad_residual_base_at_construction():
    register_policy("test_printer", "builtins:print", override=True)
    with pytest.raises(ConfigError, match="residual_base: .*not an allocation policy"):
        gym.make(ENV, action_mode="residual", residual_base="test_printer")
    with pytest.raises(ConfigError, match="residual_base: unknown policy 'builtins:print'"):
        gym.make(ENV, action_mode="residual", residual_base="builtins:print")
    with pytest.raises(ConfigError, match="residual_base = 3"):
        gym.make(ENV, action_mode="residual", residual_base=3)
    env = gym.make(ENV, action_mode="residual", residual_base="reference")
    assert env.unwrapped.action_type.base.name == "reference"


def test_entry_point_group_discovers_a_third_party_package(tmp_path, monkeypatch, setup):
    """A package installed with a ``hubev_gym.policies`` entry point (here a dist-info on
    sys.path) registers its policies when the group is read."""
    pkg = tmp_path / "hubev_test_plugin"
    pkg.mkdir()
    (pkg / "__init__.py").write_text(textwrap.dedent('''
        import numpy as np
        from hubev_gym.policy import AllocationPolicy
        from hubev_gym.registry import register_policy

        class FrontOnly(AllocationPolicy):
            name = "front_only"
            def allocate(self, ctx):
                t = 0.5 * ctx.fx_demand_n * self.setup.vehicle.chassis.wheel_radius_m
                return np.array([t, t, 0.0, 0.0])

        def register():
            register_policy("plugin_front_only", "hubev_test_plugin:FrontOnly", override=True)
    '''))
    info = tmp_path / "hubev_test_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: hubev-test-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[hubev_gym.policies]\nplugin = hubev_test_plugin:register\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    load_plugins()
    assert "plugin_front_only" in policy_names()
    pol = make_policy("plugin_front_only", ClosedLoop(setup, record=False))
    assert pol.name == "front_only"


def test_a_broken_plugin_warns_and_the_others_stay(tmp_path, monkeypatch):
    info = tmp_path / "hubev_broken_plugin-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: hubev-broken-plugin\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[hubev_gym.policies]\nbroken = no_such_plugin_module:register\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.warns(RuntimeWarning, match="plugin 'broken'"):
        load_plugins()
    assert "reference" in policy_names()


def test_a_vector_env_gets_a_clear_error():
    vec = gym.vector.SyncVectorEnv([lambda: gym.make(ENV)])
    with pytest.raises(ConfigError, match="one per sub-env"):
        make_policy("reference", vec)
    vec.close()


def test_observation_policies_are_refused_on_a_closed_loop(setup):
    class Observer:
        def reset(self):
            pass

        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            return np.zeros(4), None

    register_policy("test_observer", lambda s: Observer(), override=True)
    assert isinstance(make_policy("test_observer", setup), Observer)
    with pytest.raises(ConfigError, match="needs a torque policy"):
        make_policy("test_observer", ClosedLoop(setup, record=False))


def test_mpc_uniform_checks_the_upper_layer_of_env_and_loop(setup):
    with pytest.raises(ConfigError, match="needs the upper layer 'mpc'"):
        make_policy("mpc_uniform", ClosedLoop(setup, upper_layer="none", record=False))
    with pytest.raises(ConfigError, match="needs the upper layer 'mpc'"):
        make_policy("mpc_uniform", gym.make(ENV, upper_layer="none"))
    assert make_policy("mpc_uniform", gym.make(ENV)).name == "mpc_uniform"


@pytest.mark.parametrize("name", ["reference", "uniform", "stability_only"])
def test_same_torques_on_an_env_a_vector_sub_env_and_a_bare_closed_loop(name):
    """One policy, built for a single env, for a vector env's sub-env and for a bare closed loop,
    gives the same torques for the same sequence of contexts (150 steps of one episode). Equal to
    1e-9 N·m: the QP's interior-point solver may round differently (≈1e-17 N·m seen) depending on
    how its input arrays happen to be aligned in memory."""
    env = gym.make(ENV)
    vec = gym.vector.SyncVectorEnv([lambda: gym.make(ENV)])
    loop = ClosedLoop(env.unwrapped.setup, record=False)
    p_env, p_sub, p_loop = (make_policy(name, t) for t in (env, vec.envs[0], loop))
    _, info = env.reset(seed=0)
    _, vinfo = vec.reset(seed=0)
    assert vinfo["context"][0].fx_demand_n == info["context"].fx_demand_n
    for p in (p_env, p_sub, p_loop):
        p.reset()
    for _ in range(150):
        ctx = info["context"]
        t_env = p_env.allocate(ctx)
        np.testing.assert_allclose(p_sub.allocate(ctx), t_env, rtol=0, atol=1e-9)
        np.testing.assert_allclose(p_loop.allocate(ctx), t_env, rtol=0, atol=1e-9)
        _, _, term, trunc, info = env.step(p_env.action_type.action_for(t_env, ctx))
        assert not (term or trunc)
    vec.close()


def test_run_episode_signals_each_episode_start(setup):
    register_policy("test_rear_only", RearOnly, {"share": 0.5}, override=True)
    env = gym.make(ENV, speed_kmh=40.0)
    pol = make_policy("test_rear_only", env)
    run_episode(env, pol, seed=0, record=False)
    run_episode(env, pol, seed=1, record=False)
    assert pol.resets == 2
    loop = ClosedLoop(setup, record=False)
    pol_loop = make_policy("test_rear_only", loop)
    loop.run(pol_loop)
    assert pol_loop.resets == 1


def test_hubev_sim_runs_any_registered_torque_policy(capsys):
    from hubev_gym.cli.sim import main
    from hubev_gym.tools.sim import allocation_names

    register_policy("test_rear_only", RearOnly, {"share": 0.5}, override=True)
    assert "test_rear_only" in allocation_names() and "sb3" not in allocation_names()
    assert main(["--scenario", "dlc_high_mu", "--allocation", "test_rear_only", "--no-progress"]) == 0
    assert "allocation test_rear_only" in capsys.readouterr().out
    assert main(["--allocation", "referense", "--no-progress"]) == 2
    assert "did you mean 'reference'" in capsys.readouterr().err
