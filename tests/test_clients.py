"""The RL libraries people already use, unchanged, on the envs (the ``clients`` extra; each test
is skipped when its library is absent): TorchRL's ``GymEnv`` / ``GymWrapper`` with
``check_env_specs``, Tianshou's collector and replay buffer (the check its trainer makes after
each collection), rl-zoo3's ``train`` and ``enjoy``, Minari's ``load_dataset`` on a
``hubev-dataset``. Gymnasium's ``DictInfoToList`` on the batched
env is in tests/test_vector_env.py."""

import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import hubev_gym  # noqa: F401  (registers the ids)

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_torchrl_gym_env_probes_frameskip_and_passes_check_env_specs():
    pytest.importorskip("torchrl")
    from torchrl.envs import GymEnv
    from torchrl.envs.utils import check_env_specs

    # GymEnv passes frameskip=1 to gym.make and drops it on Python's own "unexpected keyword" TypeError
    env = GymEnv("HubEV-DLC-LowMu-v0")
    check_env_specs(env)
    rollout = env.rollout(5)
    assert rollout["next", "observation"].shape == (5, 43)


@pytest.mark.slow
def test_torchrl_gym_wrapper_on_the_vector_env():
    # TorchRL takes a same-step vector env (it refuses next_step autoreset, whoever's env it is)
    pytest.importorskip("torchrl")
    from torchrl.envs import GymWrapper
    from torchrl.envs.utils import check_env_specs

    venv = gym.make_vec("HubEV-DLC-HighMu-v0", num_envs=2, vectorization_mode="vector_entry_point",
                        autoreset_mode="same_step", max_episode_steps=4, numeric_info=True)
    env = GymWrapper(venv)
    check_env_specs(env)
    data = env.rollout(8, break_when_any_done=False)
    assert data.batch_size == (2, 8)
    # the info's numbers reach the tensordict: the torques sent to the plant, per copy and step
    torque = data["next", "torque_cmd_nm"]
    assert torque.shape == (2, 8, 4) and bool(torque.abs().sum() > 0)
    assert data["next", "context/slip_ratio"].shape == (2, 8, 4)


@pytest.mark.slow
def test_tianshou_collector_fills_a_buffer_without_nulls():
    pytest.importorskip("tianshou")
    from tianshou.algorithm.algorithm_base import RandomActionPolicy
    from tianshou.data import Collector, VectorReplayBuffer
    from tianshou.env import DummyVectorEnv

    envs = DummyVectorEnv([lambda: gym.make("HubEV-Random-v0", max_episode_steps=25) for _ in range(2)])
    buffer = VectorReplayBuffer(200, 2)
    collector = Collector(RandomActionPolicy(envs.action_space[0]), envs, buffer)
    collector.reset()
    stats = collector.collect(n_step=80)
    assert stats.n_collected_episodes >= 2  # steps on both sides of episode ends
    # the trainer's check after each collection (MalformedBufferError): infos with one set of keys
    assert not buffer.hasnull()
    assert set(buffer.info.keys()) >= {"termination_code", "torque_cmd_nm", "scenario_draw"}


@pytest.mark.slow
def test_rl_zoo3_trains_and_enjoys(tmp_path):
    pytest.importorskip("rl_zoo3")
    conf = tmp_path / "ppo.yml"
    conf.write_text("HubEV-DLC-LowMu-v0:\n  n_timesteps: 128\n  policy: 'MlpPolicy'\n  n_steps: 64\n"
                    "  batch_size: 32\n  n_epochs: 1\n")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    common = ["--algo", "ppo", "--env", "HubEV-DLC-LowMu-v0", "--gym-packages", "hubev_gym", "-f",
              str(tmp_path / "logs")]
    train = subprocess.run([sys.executable, "-m", "rl_zoo3.train", *common, "-conf", str(conf), "--seed", "0",
                            "--eval-freq", "-1"], capture_output=True, text=True, env=env, timeout=900)
    assert train.returncode == 0, train.stderr[-2000:]
    assert list((tmp_path / "logs" / "ppo").glob("HubEV-DLC-LowMu-v0_1/HubEV-DLC-LowMu-v0.zip"))
    enjoy = subprocess.run([sys.executable, "-m", "rl_zoo3.enjoy", *common, "-n", "50", "--no-render"],
                           capture_output=True, text=True, env=env, timeout=600)
    assert enjoy.returncode == 0, enjoy.stderr[-2000:]


def test_numeric_info_is_flat_numbers_with_the_same_keys_on_every_step():
    env = gym.make("HubEV-DLC-LowMu-v0", numeric_info=True)
    _, first = env.reset(seed=0)
    a = np.zeros(4, np.float32)
    for _ in range(3):
        _, _, _, _, info = env.step(a)
        assert info.keys() == first.keys()
    assert "termination_reason" not in info and info["termination_code"] == 0
    assert all(isinstance(v, (int, float, bool, np.ndarray)) for v in info.values())
    ctx = env.unwrapped.context
    assert np.array_equal(info["context/slip_ratio"], ctx.slip_ratio)
    assert info["context/speed_mps"] == ctx.speed_mps


def test_the_module_prefixed_id_makes_without_importing_hubev_gym():
    # gym.make("hubev_gym:HubEV-...") imports the package (which registers the ids) itself
    code = ("import gymnasium as gym, sys; env = gym.make('hubev_gym:HubEV-DLC-LowMu-v0'); "
            "assert 'hubev_gym' in sys.modules; print(env.spec.id)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=300)
    assert out.returncode == 0 and out.stdout.strip() == "HubEV-DLC-LowMu-v0", out.stderr[-1000:]


def test_every_action_mode_names_its_entries():
    from hubev_gym.actions import ACTION_MODES

    for mode in ACTION_MODES:
        env = gym.make("HubEV-DLC-LowMu-v0", action_mode=mode).unwrapped
        n = env.action_space.shape[0]
        assert len(env.action_names) == len(env.action_units) == n, mode
        assert len(set(env.action_names)) == n and all(env.action_units), mode


def test_a_training_seeds_model_is_named_by_its_configuration_and_seed():
    from hubev_gym.cli.evaluate import seed_set
    from hubev_gym.envs import HELD_OUT_SEEDS
    from hubev_gym.tools.evaluation import policy_label
    from hubev_gym.tools.leaderboard import default_seed

    assert policy_label("agents/pretrained/ppo_axle_split/seed1000/model.zip") == "ppo_axle_split/seed1000"
    assert policy_label("runs/a/best/model.zip") == "best/model"
    assert default_seed("HubEV-Random-v0") == HELD_OUT_SEEDS[0] and default_seed("HubEV-DLC-LowMu-v0") == 0
    assert seed_set("HubEV-Random-v0", HELD_OUT_SEEDS[0], 3) == " (held-out test seeds)"
    assert seed_set("HubEV-Random-v0", 0, 3) == " (training seeds)"
    assert seed_set("HubEV-DLC-LowMu-v0", 0, 3) == ""


@pytest.mark.slow
def test_minari_load_dataset_reads_a_hubev_dataset(tmp_path, monkeypatch):
    """``hubev-dataset``'s writer (two episodes of ``uniform`` on the 1-2 s DLC scenario) under
    ``$MINARI_DATASETS_PATH/<id>``, loaded by Minari's own ``load_dataset(id)``: Minari's
    convention (T actions, T + 1 observations), shapes of the env's spaces, every action inside
    the action space, finite rewards, the reset seeds, and the env Minari recovers from the
    stored spec is the dataset's env. The stored spaces are JSON, the arrays HDF5: nothing is
    unpickled (the stored spec is the project's own id, so making it runs no foreign code)."""
    minari = pytest.importorskip("minari")
    from agents.dataset import write_dataset

    env_id, dataset_id = "HubEV-DLC-HighMu-v0", "hubev/uniform-absolute-v0"
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path))
    summary = write_dataset(tmp_path / dataset_id, "uniform", env_id=env_id, episodes=2, seed=0)
    env = gym.make(env_id)
    data = minari.load_dataset(dataset_id)
    assert data.total_episodes == 2 and data.total_steps == summary["steps"]
    assert data.observation_space == env.observation_space and data.action_space == env.action_space
    episodes = list(data.iterate_episodes())
    assert [int(e.id) for e in episodes] == [0, 1]
    for ep in episodes:
        steps = len(ep.actions)
        assert steps > 0 and ep.observations.shape == (steps + 1, *env.observation_space.shape)
        assert ep.actions.shape == (steps, *env.action_space.shape) and ep.rewards.shape == (steps,)
        assert all(env.action_space.contains(a) for a in ep.actions)
        assert all(env.observation_space.contains(o) for o in ep.observations)
        assert np.isfinite(ep.rewards).all()
        assert ep.terminations[-1] or ep.truncations[-1]   # each stored episode ended
    first, _ = env.reset(seed=0)
    np.testing.assert_array_equal(episodes[0].observations[0], first)   # episode 0 is seed 0's
    sampled = data.sample_episodes(1)
    assert len(sampled) == 1 and sampled[0].id in (0, 1)
    recovered = data.recover_environment()
    assert recovered.spec.id == env_id and recovered.observation_space == env.observation_space
    recovered.close()
    env.close()
