"""hubev-train: config files, smoke training of every algorithm, save / reload / evaluate, resume."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

from agents.config import ALGOS, algo_kwargs, default_config_path, linear_schedule, load_agent_config  # noqa: E402
from agents.sb3_policy import SB3Policy  # noqa: E402
from agents.train import VALIDATION_SEEDS, train  # noqa: E402
from agents.train import main as train_main
from hubev_gym.envs import HELD_OUT_SEEDS  # noqa: E402
from hubev_gym.envs.actions import ACTION_MODES  # noqa: E402
from hubev_gym.evaluation import evaluate  # noqa: E402
from hubev_gym.evaluation import main as eval_main
from hubev_gym.leaderboard import leaderboard  # noqa: E402
from hubev_gym.params import ConfigError  # noqa: E402

ENV = "HubEV-DLC-HighMu-v0"   # the shortest paper episode (932 steps)
TINY = {  # a few hundred steps on small networks: exercises every path, learns nothing
    "ppo": {"n_envs": 2, "n_steps": 64, "batch_size": 64, "n_epochs": 1},
    "sac": {"learning_starts": 64, "buffer_size": 2000, "batch_size": 32},
    "td3": {"learning_starts": 64, "buffer_size": 2000, "batch_size": 32},
}


def tiny_config(tmp_path, algo: str, **extra) -> str:
    block = {"policy_kwargs": {"net_arch": [16, 16]}, "env_kwargs": {"action_mode": "nullspace"},
             "eval_freq": 128, "eval_episodes": 1, "save_freq": 128,
             "normalize": {"norm_obs": True, "norm_reward": False}, **TINY[algo], **extra}
    path = tmp_path / f"{algo}.yaml"
    path.write_text(yaml.safe_dump({"default": block}))
    return str(path)


@pytest.mark.parametrize("algo", ALGOS)
def test_shipped_configs_load(algo):
    block = load_agent_config(default_config_path(algo), algo, "HubEV-Random-v0")
    assert block["env_kwargs"]["action_mode"] in ACTION_MODES
    kwargs = algo_kwargs(block, 2)
    assert "policy_kwargs" in kwargs and "n_timesteps" not in kwargs


def test_config_errors_name_the_key(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"default": {"learning_rat": 1e-3}}))
    with pytest.raises(ConfigError, match="learning_rat"):
        load_agent_config(bad, "sac", ENV)
    bad.write_text(yaml.safe_dump({"default": {"n_envs": 0}}))
    with pytest.raises(ConfigError, match="n_envs"):
        load_agent_config(bad, "ppo", ENV)
    bad.write_text(yaml.safe_dump({"default": {"learning_rate": "cos_1e-3"}}))
    with pytest.raises(ConfigError, match="learning_rate"):
        load_agent_config(bad, "ppo", ENV)


def test_env_block_overrides_default(tmp_path):
    path = tmp_path / "c.yaml"
    path.write_text(yaml.safe_dump({"default": {"batch_size": 64, "n_envs": 2}, ENV: {"batch_size": 128}}))
    assert load_agent_config(path, "ppo", ENV)["batch_size"] == 128
    assert load_agent_config(path, "ppo", "HubEV-DLC-LowMu-v0")["batch_size"] == 64
    assert linear_schedule(3e-4)(0.5) == pytest.approx(1.5e-4)


@pytest.mark.parametrize("algo", ALGOS)
def test_train_save_reload_evaluate(tmp_path, algo):
    out = tmp_path / "run"
    run = train(algo, ENV, tiny_config(tmp_path, algo), timesteps=256, seed=3, out=out, progress=False)
    for name in ("model.zip", "model_vecnormalize.pkl", "model_env.json", "config.yaml", "training.json",
                 "evaluations.csv", "best/model.zip", "checkpoints/latest.json"):
        assert (out / name).is_file(), name
    assert run.summary["timesteps"] >= 256
    assert 0.0 < run.summary["env_share_of_wall_time"] < 1.0
    assert json.loads((out / "model_env.json").read_text()) == {"action_mode": "nullspace"}

    # the reloaded model acts exactly like the trained one for the same observations
    policy = SB3Policy(out / "model.zip")
    assert policy.algorithm == algo.upper()
    env = gym.make(ENV, action_mode="nullspace")
    obs, _ = env.reset(seed=0)
    observations = [obs]
    for _ in range(30):
        obs, *_ = env.step(env.action_space.sample())
        observations.append(obs)
    vecnorm = run.model.get_vec_normalize_env()
    for o in observations:
        expected, _ = run.model.predict(vecnorm.normalize_obs(o), deterministic=True)
        np.testing.assert_array_equal(policy.predict(o)[0], expected)

    # hubev-eval builds the env with the model's action interface, and the leaderboard agrees with it
    ev = tmp_path / "eval"
    args = ["--env", ENV, "--policy", str(out / "model.zip"), "--out", str(ev), "--no-progress"]
    assert eval_main(args) == 0
    summary = json.loads((ev / "summary.json").read_text())
    assert summary["env_kwargs"]["action_mode"] == "nullspace"
    board = leaderboard([str(out / "model.zip")], [ENV], episodes=1, seed=0)
    entry = board[ENV][0]
    assert entry["energy_loss_kj_mean"] == pytest.approx(summary["mean"]["energy_loss_kj"], rel=1e-12)
    assert entry["completed_mean"] == 100.0 * summary["mean"]["completed"]


def test_resume_continues_from_the_newest_checkpoint(tmp_path):
    cfg = tiny_config(tmp_path, "sac", save_freq=64, eval_freq=0)
    out = tmp_path / "run"
    train("sac", ENV, cfg, timesteps=128, seed=1, out=out, progress=False)
    assert (out / "checkpoints" / "replay_buffer.pkl").is_file()
    with pytest.raises(ConfigError, match="--resume"):
        train("sac", ENV, cfg, timesteps=256, seed=1, out=out, progress=False)
    run = train("sac", ENV, cfg, timesteps=256, seed=1, out=out, progress=False, resume=True)
    assert run.model.num_timesteps == 256
    assert run.summary["resumed_from"].endswith("model_128_steps.zip")
    # the buffer came back with the checkpoint: SB3 calls callbacks before it stores the step's
    # transition, so a checkpoint taken at step 128 holds 127 of them; then 128 more
    assert run.model.replay_buffer.size() == 127 + 128


def test_training_seeds_never_reach_the_test_or_validation_seeds(tmp_path):
    cfg = tiny_config(tmp_path, "ppo")
    for seed in (HELD_OUT_SEEDS[0] - 1, VALIDATION_SEEDS[0]):
        with pytest.raises(ConfigError, match="overlap"):
            train("ppo", ENV, cfg, timesteps=64, seed=seed, out=tmp_path / f"s{seed}", progress=False)


def test_cli_reports_bad_input(tmp_path, capsys):
    assert train_main(["--algo", "sac", "--env", "HubEV-Nope-v0", "--out", str(tmp_path / "x")]) == 2
    assert "unknown env id" in capsys.readouterr().err
    missing = str(tmp_path / "missing.yaml")
    assert train_main(["--algo", "ppo", "--config", missing, "--out", str(tmp_path)]) == 2
    assert "no such agent config" in capsys.readouterr().err


def test_residual_mode_trains_on_the_reference(tmp_path):
    out = tmp_path / "res"
    train("td3", ENV, tiny_config(tmp_path, "td3", eval_freq=0, save_freq=0), timesteps=96, seed=0, out=out,
          action_mode="residual", progress=False)
    assert json.loads((out / "model_env.json").read_text()) == {"action_mode": "residual",
                                                                "residual_base": "reference"}
    summary, _ = evaluate(ENV, str(out / "model.zip"), record=False)
    assert summary["env_kwargs"]["residual_base"] == "reference"


def test_training_benchmark_prints_its_figures(capsys):
    from agents.bench import main as bench_main

    assert bench_main(["--algos", "sac", "--timesteps", "600", "--learning-starts", "400"]) == 0
    out = capsys.readouterr().out
    row = out.splitlines()[1].split()
    assert row[0] == "sac" and int(row[1]) == 600 and float(row[3]) > 0
    assert 0.0 < float(row[4].rstrip("%")) < 100.0
