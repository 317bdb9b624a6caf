"""Without the `rl` extra (stable-baselines3, torch, ...) the commands that need it print one line
naming the extra and exit 2; no ModuleNotFoundError traceback."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from agents.extras import RL_INSTALL, MissingExtraError, require_rl

ROOT = Path(__file__).resolve().parents[1]
ENV = "HubEV-DLC-HighMu-v0"
HIDE_RL = "import sys; sys.modules['stable_baselines3'] = sys.modules['torch'] = None; "


def one_line_naming_the_extra(err: str, command: str) -> None:
    """The error is one line (after the progress lines a command may print)."""
    assert "Traceback" not in err and err.endswith("\n"), err
    error = [line for line in err.splitlines() if line.startswith(f"{command}: ")]
    assert len(error) == 1 and error == err.splitlines()[-1:], err
    assert "needs the `rl` extra: pip install 'hubev-gym[rl]'" in error[0]


def test_require_rl_names_the_extra_and_the_missing_module(monkeypatch):
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)
    with pytest.raises(MissingExtraError) as info:
        require_rl("training")
    assert str(info.value) == f"training needs the `rl` extra: {RL_INSTALL} (no module 'stable_baselines3')"
    assert isinstance(info.value, ImportError) and isinstance(info.value, ValueError)


def test_hubev_dataset_without_the_extra(tmp_path, monkeypatch, capsys):
    from hubev_gym.cli.dataset import main as dataset_main

    monkeypatch.setitem(sys.modules, "minari", None)
    out = tmp_path / "data"
    assert dataset_main(["--policy", "uniform", "--env", ENV, "--episodes", "1", "--no-progress",
                         "--out", str(out)]) == 2
    one_line_naming_the_extra(capsys.readouterr().err, "hubev-dataset")
    assert not out.exists()


def test_model_commands_without_the_extra(tmp_path, monkeypatch, capsys):
    from hubev_gym.cli.evaluate import main as eval_main
    from hubev_gym.cli.leaderboard import main as board_main
    from hubev_gym.cli.report import main as report_main

    model = tmp_path / "model.zip"
    model.write_bytes(b"")  # never opened: the check comes first
    monkeypatch.setitem(sys.modules, "stable_baselines3", None)
    monkeypatch.setitem(sys.modules, "torch", None)
    runs = {"hubev-eval": lambda: eval_main(["--env", ENV, "--policy", str(model), "--no-progress"]),
            "hubev-leaderboard": lambda: board_main(["--policies", str(model), "--envs", ENV,
                                                     "--episodes", "1", "--out", str(tmp_path / "board")]),
            "hubev-report": lambda: report_main(["--env", ENV, "--policies", str(model),
                                                 "--out", str(tmp_path / "fig")])}
    for command, run in runs.items():
        assert run() == 2, command
        one_line_naming_the_extra(capsys.readouterr().err, command)


@pytest.mark.parametrize("command, call", [
    pytest.param("hubev-train", "from hubev_gym.cli.train import main; "
                 "sys.exit(main(['--algo=sac', '--out', OUT]))", id="train"),
    pytest.param("hubev-bench-train", "from hubev_gym.cli.bench_train import main; "
                 "sys.exit(main(['--algos', 'sac']))", id="bench-train"),
    pytest.param("hubev-tune", "from hubev_gym.cli.tune import main; "
                 "sys.exit(main(['--algo=ppo', '--timesteps=100', '--out', OUT]))", id="tune"),
])
def test_training_commands_without_the_extra(tmp_path, command, call):
    """In a fresh interpreter where the extra's modules cannot be imported."""
    script = HIDE_RL + f"OUT = {str(tmp_path / 'run')!r}; " + call
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, env=env,
                          cwd=tmp_path, timeout=120)
    assert proc.returncode == 2, proc.stderr
    one_line_naming_the_extra(proc.stderr, command)
    assert not (tmp_path / "run").exists()
