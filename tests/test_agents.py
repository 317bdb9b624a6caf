"""hubev-train: config files, smoke training of every algorithm, save / reload / evaluate, resume."""

from __future__ import annotations

import csv
import json

import gymnasium as gym
import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402

from agents.callbacks import EtaCallback, ValidationCallback, format_duration  # noqa: E402
from agents.config import ALGOS, algo_kwargs, default_config_path, linear_schedule, load_agent_config  # noqa: E402
from agents.sb3_policy import SB3Policy  # noqa: E402
from agents.train import VALIDATION_SEEDS, EnvTimer, train  # noqa: E402
from hubev_gym.actions import ACTION_MODES  # noqa: E402
from hubev_gym.cli.evaluate import main as eval_main
from hubev_gym.cli.train import main as train_main
from hubev_gym.config import ConfigError  # noqa: E402
from hubev_gym.envs import HELD_OUT_SEEDS  # noqa: E402
from hubev_gym.tools.evaluation import evaluate  # noqa: E402
from hubev_gym.tools.leaderboard import leaderboard  # noqa: E402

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


@pytest.mark.parametrize("algo", [a if a == "td3" else pytest.param(a, marks=pytest.mark.slow)
                                  for a in ALGOS])
def test_train_save_reload_evaluate(tmp_path, algo):
    out = tmp_path / "run"
    run = train(algo, ENV, tiny_config(tmp_path, algo), timesteps=256, seed=3, out=out, progress=False)
    for name in ("model.zip", "model_vecnormalize.json", "model_env.json", "config.yaml", "training.json",
                 "evaluations.csv", "best/model.zip", "checkpoints/latest.json"):
        assert (out / name).is_file(), name
    assert run.summary["timesteps"] >= 256
    assert 0.0 < run.summary["env_share_of_wall_time"] < 1.0
    assert json.loads((out / "model_env.json").read_text()) == {"action_mode": "nullspace"}

    # the reloaded model acts exactly like the trained one for the same observations (through
    # SB3's predict: the default NumPy path is equal to float32 round-off, tests/test_fast_mlp.py)
    policy = SB3Policy(out / "model.zip", inference="torch")
    assert policy.algorithm == algo.upper()
    assert SB3Policy(out / "model.zip").inference == "numpy"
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
    assert entry["motor_loss_kj_mean"] == pytest.approx(summary["mean"]["motor_loss_kj"], rel=1e-12)
    assert entry["completed_mean"] == 100.0 * summary["mean"]["completed"]


def test_resume_continues_from_the_newest_checkpoint(tmp_path):
    cfg = tiny_config(tmp_path, "sac", save_freq=64, eval_freq=0)
    out = tmp_path / "run"
    train("sac", ENV, cfg, timesteps=128, seed=1, out=out, progress=False)
    assert (out / "checkpoints" / "replay_buffer.npz").is_file()
    with pytest.raises(ConfigError, match="--resume"):
        train("sac", ENV, cfg, timesteps=256, seed=1, out=out, progress=False)
    run = train("sac", ENV, cfg, timesteps=256, seed=1, out=out, progress=False, resume=True)
    assert run.model.num_timesteps == 256
    assert run.summary["resumed_from"].endswith("model_128_steps.zip")
    # the buffer came back with the final checkpoint, which (unlike the scheduled ones, written
    # before SB3 stores the step's transition) holds all 128 transitions; then 128 more
    assert run.model.replay_buffer.size() == 128 + 128


class InterruptAt(BaseCallback):
    """Ctrl-C once the model has made ``steps`` env steps."""

    def __init__(self, steps: int):
        super().__init__()
        self.steps = steps

    def _on_step(self) -> bool:
        if self.model.num_timesteps >= self.steps:
            raise KeyboardInterrupt
        return True


def validation_rows(out) -> list[int]:
    with (out / "evaluations.csv").open() as fh:
        return [int(r["timesteps"]) for r in csv.DictReader(fh)]


def checkpoint_files(out) -> list[str]:
    return sorted(p.name for p in (out / "checkpoints").glob("model_*"))


# Ctrl-C at 200 env steps, off both schedules. SAC checks its schedules after every env step;
# PPO (2 envs x 64 steps = rollouts of 128) at each rollout start, and its Ctrl-C checkpoint is
# the model of the last update (128 steps).
RESUME_CASES = {"sac": {"save_freq": 64, "eval_freq": 96, "timesteps": 320},
                "ppo": {"save_freq": 96, "eval_freq": 160, "timesteps": 320}}


@pytest.mark.parametrize("algo", ["ppo", pytest.param("sac", marks=pytest.mark.slow)])
def test_resume_after_ctrl_c_writes_what_an_uninterrupted_run_writes(tmp_path, algo, capsys):
    case = RESUME_CASES[algo]
    cfg = tiny_config(tmp_path, algo, save_freq=case["save_freq"], eval_freq=case["eval_freq"])
    whole, parts = tmp_path / "whole", tmp_path / "parts"
    train(algo, ENV, cfg, timesteps=case["timesteps"], seed=2, out=whole, progress=False)
    with pytest.raises(KeyboardInterrupt):
        train(algo, ENV, cfg, timesteps=case["timesteps"], seed=2, out=parts, progress=False,
              callbacks=[InterruptAt(200)])
    interrupted = json.loads((parts / "checkpoints" / "latest.json").read_text())
    assert interrupted["timesteps"] == (200 if algo == "sac" else 128)
    assert "interrupted at" in capsys.readouterr().err
    # a row past the checkpoint (a run killed after a validation) belongs to a future the resume replaces
    log = parts / "evaluations.csv"
    header = "" if log.is_file() else ",".join(ValidationCallback.FIELDS) + "\n"
    with log.open("a") as fh:
        fh.write(header + "250,0.0,0.0,0.0,0.0,\n")
    run = train(algo, ENV, cfg, timesteps=case["timesteps"], seed=2, out=parts, progress=False, resume=True)

    assert validation_rows(parts) == validation_rows(whole)
    assert checkpoint_files(parts) == checkpoint_files(whole)
    assert run.model.num_timesteps == json.loads((whole / "training.json").read_text())["timesteps"]
    expected = {"sac": ([96, 192, 288, 320], [192, 256, 320]), "ppo": ([256, 384], [128, 256, 384])}[algo]
    assert validation_rows(whole) == expected[0]
    assert checkpoint_files(whole) == sorted(f"model_{n}_steps{end}" for n in expected[1]
                                             for end in (".zip", "_env.json", "_vecnormalize.json"))


def test_every_run_ends_resumable_and_a_finished_run_says_so(tmp_path, capsys, monkeypatch):
    cfg = tiny_config(tmp_path, "sac", save_freq=10_000, eval_freq=10_000)
    out = tmp_path / "run"
    args = ["--algo", "sac", "--env", ENV, "--config", cfg, "--seed", "1", "--out", str(out), "--no-progress"]
    assert train_main([*args, "--timesteps", "100"]) == 0
    assert json.loads((out / "checkpoints" / "latest.json").read_text())["timesteps"] == 100
    assert validation_rows(out) == [100]  # the final model is validated

    capsys.readouterr()
    assert train_main([*args, "--timesteps", "100", "--resume"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "is finished" in err and "larger --timesteps" in err
    assert train_main([*args, "--timesteps", "100"]) == 2  # a new run would overwrite it
    assert "--resume" in capsys.readouterr().err

    # Ctrl-C after learn() returned: the final checkpoint is there, --resume writes the rest
    def interrupted(self):
        raise KeyboardInterrupt

    monkeypatch.setattr(ValidationCallback, "validate", interrupted)
    assert train_main([*args, "--timesteps", "150", "--resume"]) == 130
    assert "interrupted after training" in capsys.readouterr().err
    assert json.loads((out / "checkpoints" / "latest.json").read_text())["timesteps"] == 150
    monkeypatch.undo()
    assert train_main([*args, "--timesteps", "150", "--resume"]) == 0
    assert json.loads((out / "training.json").read_text())["timesteps"] == 150
    assert validation_rows(out) == [100, 150]
    assert train_main([*args, "--timesteps", "150", "--resume"]) == 2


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


@pytest.mark.slow
def test_training_benchmark_prints_its_figures(capsys):
    from hubev_gym.cli.bench_train import main as bench_main

    assert bench_main(["--algos", "sac", "--timesteps", "600", "--learning-starts", "400"]) == 0
    out = capsys.readouterr().out
    row = out.splitlines()[1].split()
    assert row[0] == "sac" and int(row[1]) == 600 and float(row[3]) > 0
    assert 0.0 < float(row[4].rstrip("%")) < 100.0


def test_short_budgets_warn_once(tmp_path, capsys):
    cfg = tiny_config(tmp_path, "sac", eval_freq=0, save_freq=0)
    train("sac", ENV, cfg, timesteps=50, out=tmp_path / "sac", progress=False)
    err = capsys.readouterr().err
    assert err.count("warning") == 1
    assert "--timesteps 50 is not above learning_starts 64: SAC makes no gradient step" in err

    cfg = tiny_config(tmp_path, "ppo", eval_freq=0, save_freq=0)
    run = train("ppo", ENV, cfg, timesteps=200, out=tmp_path / "ppo", progress=False)
    err = capsys.readouterr().err
    assert err.count("warning") == 1
    assert "n_steps × n_envs = 64 × 2 = 128 steps: it trains 256 steps, not --timesteps 200" in err
    assert run.summary["timesteps"] == 256 and run.summary["timesteps_requested"] == 200

    train("ppo", ENV, cfg, timesteps=256, out=tmp_path / "ppo256", progress=False)
    assert "warning" not in capsys.readouterr().err


def test_eta_line_from_the_measured_rate(tmp_path, capsys):
    eta = EtaCallback(total=300, start_steps=64, after_s=0.0)
    cfg = tiny_config(tmp_path, "sac", eval_freq=0, save_freq=0)
    train("sac", ENV, cfg, timesteps=300, out=tmp_path / "run", progress=False, eta=False, callbacks=[eta])
    err = capsys.readouterr().err
    assert err.count("env steps/s over") == 1 and eta.printed in err
    assert "the remaining 234 of 300 steps take about" in eta.printed  # first measured at step 66
    assert format_duration(42) == "42 s" and format_duration(754) == "13 min"
    assert format_duration(3 * 3600 + 5 * 60) == "3 h 05 min"


def test_a_run_that_logs_nothing_still_writes_tensorboard_scalars(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    # 100 SAC steps: no episode ends, so SB3 itself would log nothing
    cfg = tiny_config(tmp_path, "sac", eval_freq=0, save_freq=0)
    train("sac", ENV, cfg, timesteps=100, out=tmp_path / "run", progress=False)
    (events,) = (tmp_path / "run" / "tb").rglob("events.out.tfevents.*")
    acc = EventAccumulator(str(events))
    acc.Reload()
    assert "time/total_timesteps" in acc.Tags()["scalars"]
    assert acc.Scalars("time/total_timesteps")[-1].value == 100


def test_a_resumed_env_continues_its_generator(tmp_path):
    env = EnvTimer(gym.make("HubEV-Random-v0"))
    env.reset(seed=7)
    state = env.np_random.bit_generator.state
    _, expected = env.reset()
    resumed = EnvTimer(gym.make("HubEV-Random-v0"))
    resumed.resume_rng(state)
    _, info = resumed.reset(seed=7)  # the seed of the first reset gives way to the saved state
    assert info["scenario_draw"] == expected["scenario_draw"]
    # and checkpoints record the generator of every training env
    cfg = tiny_config(tmp_path, "ppo", eval_freq=0, save_freq=0)
    train("ppo", ENV, cfg, timesteps=128, out=tmp_path / "run", progress=False)
    latest = json.loads((tmp_path / "run" / "checkpoints" / "latest.json").read_text())
    assert len(latest["env_rng"]) == 2 and latest["env_rng"][0]["bit_generator"] == "PCG64"
