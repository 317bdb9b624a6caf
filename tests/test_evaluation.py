"""hubev-eval and hubev-paper: outputs, formats, errors."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hubev_gym.cli.evaluate import main as eval_main
from hubev_gym.cli.paper import main as paper_main


def test_hubev_eval_writes_summary_and_history(tmp_path, capsys):
    out = tmp_path / "ref"
    rc = eval_main(["--env", "HubEV-DLC-HighMu-v0", "--policy", "reference", "--episodes", "2",
                    "--seed", "5", "--out", str(out), "--no-progress"])
    assert rc == 0
    s = json.loads((out / "summary.json").read_text())
    assert [e["seed"] for e in s["episodes"]] == [5, 6]
    assert s["mean"]["motor_loss_kj"] == pytest.approx(np.mean([e["motor_loss_kj"] for e in s["episodes"]]))
    csv = out / "history_seed5.csv"
    header = csv.read_text().splitlines()[0].split(",")
    for col in ("t_s", "beta_rad", "torque_cmd_fl_nm", "kappa_c", "qp_status", "asr_active_rr"):
        assert col in header
    data = np.loadtxt(csv, delimiter=",", skiprows=1)
    assert data.shape[0] == s["episodes"][0]["steps"]
    text = capsys.readouterr().out
    rows = text.splitlines()
    assert any(r.lstrip().startswith("mean ") for r in rows) and "energy" not in rows[0]
    assert "\\|" not in text and "| mean |" not in text  # a plain-text table on the terminal


def test_hubev_eval_errors(capsys):
    assert eval_main(["--policy", "greedy", "--no-progress"]) == 2
    assert "unknown policy 'greedy'" in capsys.readouterr().err
    assert eval_main(["--policy", "missing_model.zip", "--no-progress"]) == 2
    assert "'missing_model.zip': no such file" in capsys.readouterr().err
    assert eval_main(["--env-kwarg", "mu=-1", "--no-progress"]) == 2
    assert "HubEVEnv option mu = -1: must be >= 0.05" in capsys.readouterr().err


@pytest.mark.slow
def test_hubev_paper_outputs(tmp_path):
    assert paper_main(["--out", str(tmp_path), "--no-sweep"]) == 0
    doc = json.loads((tmp_path / "paper.json").read_text())
    assert set(doc["results"]) == {"scenario1", "scenario2"}
    assert {c["claim"] for c in doc["claims"]} >= {"S2: reference completes"}
    assert "| reference |" in (tmp_path / "paper.md").read_text()
    for scenario in ("scenario1", "scenario2"):
        pngs = sorted(p.name for p in (tmp_path / scenario).glob("*.png"))
        assert pngs == sorted(["trajectory.png", "yaw_rate.png", "sideslip.png", "phase_plane.png",
                               "wheel_torques.png", "slip_ratios.png", "power_loss.png"])


def test_hubev_eval_runs_a_saved_sb3_model(tmp_path):
    """A model path is a policy: the algorithm is read from the file, actions come from predict."""
    pytest.importorskip("stable_baselines3", reason="a saved SB3 model needs the rl extra")
    import gymnasium as gym
    from stable_baselines3 import PPO

    from agents.sb3_policy import SB3Policy

    env = gym.make("HubEV-DLC-HighMu-v0")
    model = PPO("MlpPolicy", env, n_steps=64, batch_size=32, n_epochs=1, seed=0, device="cpu")
    model.learn(64)
    path = tmp_path / "tiny_ppo.zip"
    model.save(path)
    pol = SB3Policy(path, env, inference="torch")  # SB3's predict (the NumPy path: tests/test_fast_mlp.py)
    assert pol.algorithm == "PPO"
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(pol.predict(obs)[0], model.predict(obs, deterministic=True)[0])
    out = tmp_path / "eval"
    assert eval_main(["--env", "HubEV-DLC-HighMu-v0", "--policy", str(path), "--out", str(out),
                      "--no-progress"]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["episodes"][0]["steps"] > 0
    with pytest.raises(ValueError, match="action shape"):
        SB3Policy(path, gym.make("HubEV-DLC-HighMu-v0", action_mode="nullspace"))
