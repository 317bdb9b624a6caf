"""Outputs that survive interruption (hubev_gym/tools/outputs.py) and the commands' one-line errors
(hubev_gym/cli/): sets committed whole or not at all, --out checked before any episode, foreign
--out refused without --overwrite, exit codes, --debug, training's Ctrl-C."""

from __future__ import annotations

import errno
import importlib
import json
import os
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_cli_help import console_scripts

from hubev_gym.cli import evaluate as eval_cli
from hubev_gym.tools import evaluation
from hubev_gym.tools import outputs as outputs_mod
from hubev_gym.tools.outputs import (
    MANIFEST,
    STAGING_PREFIX,
    IncompleteOutputError,
    OutputDirError,
    OutputSet,
    atomic_write_text,
    check_output_dir,
    verify_output_set,
)

ENV = "HubEV-DLC-HighMu-v0"
ROOT = Path(__file__).resolve().parents[1]


def main_of(command: str):
    module, func = console_scripts()[command].split(":")
    return getattr(importlib.import_module(module), func)


def commit(out, files: dict[str, str]) -> None:
    with OutputSet(out, command="test") as staged:
        for rel, text in files.items():
            (staged.dir / rel).parent.mkdir(parents=True, exist_ok=True)
            (staged.dir / rel).write_text(text)
        staged.commit()


def contents(out) -> dict[str, str | bytes]:
    """The complete set in ``out`` (raises if it is not one), as {relative path: text, or bytes
    where it is not UTF-8}."""
    doc = verify_output_set(out)
    out_files = {}
    for rel in doc["files"]:
        data = (out / rel).read_bytes()
        try:
            out_files[rel] = data.decode()
        except UnicodeDecodeError:
            out_files[rel] = data
    return out_files


def no_staging_left(out) -> bool:
    return not any(p.name.startswith((STAGING_PREFIX, ".hubev-probe-")) for p in out.rglob("*"))


OLD = {"summary.json": '{"run": "old"}', "history_seed0.csv": "a,b\n1,2\n", "sub/fig.png": "old png",
       "history_seed9.csv": "only in the old set"}
NEW = {"summary.json": '{"run": "new"}', "history_seed0.csv": "a,b\n3,4\n", "sub/fig.png": "new png",
       "sub/extra.csv": "only in the new set"}


def test_a_set_is_committed_whole_with_sizes_and_hashes(tmp_path):
    commit(tmp_path, OLD)
    assert contents(tmp_path) == OLD
    doc = json.loads((tmp_path / MANIFEST).read_text())
    assert doc["command"] == "test" and doc["files"]["sub/fig.png"]["bytes"] == len("old png")
    commit(tmp_path, NEW)
    assert contents(tmp_path) == NEW
    assert not (tmp_path / "history_seed9.csv").exists()   # the old set's file, not in the new one
    assert no_staging_left(tmp_path)
    (tmp_path / "history_seed0.csv").write_text("a,b\n3")   # truncated behind the manifest's back
    with pytest.raises(IncompleteOutputError, match="history_seed0.csv differs"):
        verify_output_set(tmp_path)


def count_replaces(tmp_path, monkeypatch) -> int:
    calls = []
    real = os.replace
    monkeypatch.setattr(outputs_mod.os, "replace", lambda a, b: (calls.append(a), real(a, b))[1])
    probe = tmp_path / "probe"
    commit(probe, OLD)
    calls.clear()
    commit(probe, NEW)
    monkeypatch.setattr(outputs_mod.os, "replace", real)
    return len(calls)


@pytest.mark.parametrize("error", [KeyboardInterrupt, OSError])
def test_a_commit_interrupted_at_any_rename_leaves_the_previous_set(tmp_path, monkeypatch, error):
    n = count_replaces(tmp_path, monkeypatch)
    assert n >= len(NEW) + 2   # staged files, the old files set aside, both manifests
    real = os.replace
    for k in range(n):
        out = tmp_path / f"k{k}"
        commit(out, OLD)
        calls = []

        def failing(a, b, k=k, calls=calls):
            calls.append(a)
            if len(calls) == k + 1:
                raise error("injected")
            return real(a, b)

        monkeypatch.setattr(outputs_mod.os, "replace", failing)
        with pytest.raises(error):
            commit(out, NEW)
        monkeypatch.setattr(outputs_mod.os, "replace", real)
        assert contents(out) == OLD, f"failure at rename {k}"
        assert no_staging_left(out) and not (out / "sub" / "extra.csv").exists()
    commit(out, NEW)   # and then it goes through
    assert contents(out) == NEW


def test_ctrl_c_during_the_renames_waits_until_the_set_is_in_place(tmp_path, monkeypatch):
    commit(tmp_path, OLD)
    real = os.replace
    sent = []

    def replace_and_interrupt(a, b):
        if not sent and a == tmp_path / MANIFEST:   # the first rename of the swap
            sent.append(True)
            os.kill(os.getpid(), signal.SIGINT)
        return real(a, b)

    monkeypatch.setattr(outputs_mod.os, "replace", replace_and_interrupt)
    with pytest.raises(KeyboardInterrupt):
        commit(tmp_path, NEW)
    assert sent and contents(tmp_path) == NEW


def test_a_writer_failing_mid_file_leaves_the_previous_set(tmp_path):
    commit(tmp_path, OLD)
    with pytest.raises(RuntimeError), OutputSet(tmp_path) as staged:
        (staged.dir / "summary.json").write_text('{"run": "ne')
        raise RuntimeError("killed while writing")
    assert contents(tmp_path) == OLD and no_staging_left(tmp_path)
    target = tmp_path / "single.txt"
    atomic_write_text(target, "whole")
    with pytest.raises(RuntimeError), outputs_mod.atomic_path(target) as tmp:
        tmp.write_text("hal")
        raise RuntimeError("killed")
    assert target.read_text() == "whole" and not list(tmp_path.glob(".single.*"))


# ---------------------------------------------------------------- the commands' write phases
def fake_evaluate(*args, **kwargs):
    """Two recorded episodes without running the plant."""
    metrics = {"termination_reason": "completed", "completed": True, "battery_energy_kj": 1.0,
               "battery_wh_per_km": 1.0, "motor_loss_kj": 1.0, "idle_drag_kj": 0.0,
               "max_abs_yaw_rate_error": 0.0, "max_abs_sideslip_deg": 0.0, "max_slip_ratio": 0.0,
               "max_lateral_deviation_m": 0.0, "controller_ms_per_step": 0.1}
    history = {"t_s": np.arange(50) * 0.01, "x_m": np.arange(50) * 0.3}
    eps = [evaluation.Episode(s, dict(metrics), history, 1.0, 0.0, 50) for s in (0, 1)]
    return {"env_id": ENV, "policy": "reference", "env_kwargs": {}, "seed": 0,
            **evaluation.summarise(eps)}, eps


def test_hubev_eval_interrupted_while_writing_keeps_the_previous_run(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(eval_cli, "evaluate", fake_evaluate)
    out = tmp_path / "eval"
    args = ["--env", ENV, "--out", str(out), "--no-progress"]
    assert eval_cli.main(args) == 0
    before = contents(out)
    assert set(before) == {"summary.json", "history_seed0.csv", "history_seed1.csv"}
    real = evaluation.write_columns_csv
    calls = []

    def killed_in_the_second_csv(columns, path):
        calls.append(path)
        if len(calls) == 2:
            path.write_text("t_s,x_m\n0,0\n0.01")   # half a file, then Ctrl-C
            raise KeyboardInterrupt
        return real(columns, path)

    monkeypatch.setattr(evaluation, "write_columns_csv", killed_in_the_second_csv)
    capsys.readouterr()
    assert eval_cli.main([*args, "--overwrite"]) == 130
    assert capsys.readouterr().err == "hubev-eval: interrupted\n"
    assert contents(out) == before and no_staging_left(out)


def test_leaderboard_failing_between_its_files_keeps_the_previous_board(tmp_path, monkeypatch):
    from hubev_gym.tools import leaderboard as lb

    board = lb.leaderboard(["uniform"], [ENV], episodes=1, seed=0)
    out = tmp_path / "board"
    lb.write_outputs(board, out, "first")
    before = contents(out)
    assert set(before) == {"leaderboard.md", "leaderboard.csv", "leaderboard.json"}
    monkeypatch.setattr(lb, "_finite", lambda doc: (_ for _ in ()).throw(OSError("disk full")))
    with pytest.raises(OSError, match="disk full"):   # after .md and .csv, before .json
        lb.write_outputs(board, out, "second")
    assert contents(out) == before and no_staging_left(out)


# ---------------------------------------------------------------- --out checked first
@pytest.fixture
def no_episodes(monkeypatch):
    """Every way a command runs an episode or trains, recorded instead."""
    import agents.dataset
    from hubev_gym.simulation import ClosedLoop

    sb3 = importlib.util.find_spec("stable_baselines3") is not None
    if sb3:  # imported now, so it keeps the real run_episode it imports by name
        import agents.callbacks  # noqa: F401
        import agents.train
    ran: list[str] = []

    def spy(name):
        def record(*args, **kwargs):
            ran.append(name)
            raise AssertionError(f"{name} ran before --out was checked")
        return record

    monkeypatch.setattr(evaluation, "run_episode", spy("run_episode"))
    monkeypatch.setattr(evaluation, "warm_up", spy("warm_up"))
    monkeypatch.setattr(ClosedLoop, "run", spy("ClosedLoop.run"))
    monkeypatch.setattr(agents.dataset, "rollout", spy("agents.dataset.rollout"))
    if sb3:
        monkeypatch.setattr(agents.train, "make_training_env", spy("make_training_env"))
    return ran


OUT_COMMANDS = {
    "hubev-eval": ["--env", ENV, "--no-progress"],
    "hubev-leaderboard": ["--envs", ENV, "--policies", "uniform", "--episodes", "1"],
    "hubev-report": ["--env", ENV, "--policies", "uniform"],
    "hubev-paper": ["--no-sweep", "--no-figures"],
    "hubev-sim": ["--scenario", "dlc_high_mu", "--no-progress"],
    "hubev-train": ["--algo", "sac", "--env", ENV, "--timesteps", "64", "--no-progress"],
    "hubev-dataset": ["--policy", "uniform", "--env", ENV, "--episodes", "1", "--no-progress"],
}


NEEDS_RL = {"hubev-train": "stable_baselines3", "hubev-dataset": "minari"}


def one_line_error(err: str, command: str) -> str:
    assert err.endswith("\n") and err.count("\n") == 1, err
    assert err.startswith(f"{command}: "), err
    return err


@pytest.mark.parametrize("command", sorted(OUT_COMMANDS))
def test_an_unwritable_out_is_refused_before_any_episode(command, tmp_path, no_episodes, capsys):
    if command in NEEDS_RL:
        pytest.importorskip(NEEDS_RL[command], reason=f"{command} needs the rl extra")
    blocker = tmp_path / "a_file"
    blocker.write_text("not a directory")
    out = blocker / "out"
    assert main_of(command)([*OUT_COMMANDS[command], "--out", str(out)]) == 2
    err = one_line_error(capsys.readouterr().err, command)
    assert f"--out {out}: cannot write there" in err
    assert no_episodes == []


@pytest.mark.parametrize("command", sorted(OUT_COMMANDS))
def test_a_non_empty_out_is_refused_without_overwrite(command, tmp_path, no_episodes, capsys):
    if command in NEEDS_RL:
        pytest.importorskip(NEEDS_RL[command], reason=f"{command} needs the rl extra")
    (tmp_path / "notes.txt").write_text("someone else's")
    assert main_of(command)([*OUT_COMMANDS[command], "--out", str(tmp_path)]) == 2
    err = one_line_error(capsys.readouterr().err, command)
    assert "not empty (holds notes.txt)" in err and "--overwrite" in err
    assert no_episodes == [] and (tmp_path / "notes.txt").read_text() == "someone else's"


def test_overwrite_replaces_the_run_and_leaves_other_files(tmp_path, monkeypatch):
    monkeypatch.setattr(eval_cli, "evaluate", fake_evaluate)
    (tmp_path / "notes.txt").write_text("mine")
    args = ["--env", ENV, "--out", str(tmp_path), "--no-progress", "--overwrite"]
    assert eval_cli.main(args) == 0
    assert set(contents(tmp_path)) == {"summary.json", "history_seed0.csv", "history_seed1.csv"}
    assert (tmp_path / "notes.txt").read_text() == "mine"
    assert eval_cli.main(args[:-1]) == 2   # a second run without --overwrite


def test_check_output_dir_creates_and_probes(tmp_path):
    out = tmp_path / "a" / "b"
    assert check_output_dir(out) == out and out.is_dir() and no_staging_left(out)
    (out / "x").write_text("")
    with pytest.raises(OutputDirError, match="not empty"):
        check_output_dir(out)
    check_output_dir(out, overwrite=True)


# ---------------------------------------------------------------- one-line errors
REQUIRED = {"hubev-train": ["--algo", "sac", "--out", "unused"],
            "hubev-tune": ["--algo", "sac", "--timesteps", "100", "--out", "unused"],
            "hubev-dataset": ["--policy", "uniform", "--out", "unused"],
            "hubev-limits": ["table"]}


@pytest.mark.parametrize("command", sorted(console_scripts()))
def test_every_command_reports_a_bad_argument_in_one_line(command, capsys):
    main = main_of(command)
    bad = [*REQUIRED.get(command, []), "--no-such-option"]
    assert main(bad) == 2
    err = one_line_error(capsys.readouterr().err, command)
    assert "unrecognized arguments: --no-such-option" in err and "--help" in err
    assert main([*bad, "--debug"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("Traceback (most recent call last)") and "UsageError" in err
    assert err.splitlines()[-1].startswith(f"{command}: unrecognized arguments")


BAD_VALUES = {
    "hubev-eval": (["--episodes", "0"], "episodes = 0: must be >= 1"),
    "hubev-leaderboard": (["--envs", ENV, "--episodes", "0", "--out", "{tmp}"], "episodes = 0"),
    "hubev-report": (["--env", "HubEV-Nope-v0", "--out", "{tmp}"], "unknown env id 'HubEV-Nope-v0'"),
    "hubev-sim": (["--scenario", "no_such_scenario"], "no_such_scenario"),
    "hubev-train": (["--algo", "sac", "--env", "HubEV-Nope-v0", "--out", "{tmp}"], "unknown env id"),
    "hubev-bench-train": (["--algos", "sac", "--timesteps", "0"], "--timesteps 0: must be >= 1"),
}


@pytest.mark.parametrize("command", sorted(BAD_VALUES))
def test_a_bad_value_is_one_line_and_a_traceback_with_debug(command, tmp_path, capsys):
    if command in ("hubev-train", "hubev-bench-train"):
        pytest.importorskip("stable_baselines3")
    args, expected = BAD_VALUES[command]
    args = [a.replace("{tmp}", str(tmp_path / "out")) for a in args]
    assert main_of(command)(args) == 2
    assert expected in one_line_error(capsys.readouterr().err, command)
    assert main_of(command)([*args, "--debug"]) == 2
    err = capsys.readouterr().err
    assert "Traceback (most recent call last)" in err and err.splitlines()[-1].startswith(f"{command}: ")


@pytest.mark.parametrize("command", ["hubev-eval", "hubev-leaderboard", "hubev-report"])
def test_a_non_hubev_env_is_named_as_such(command, tmp_path, capsys):
    flag = "--envs" if command == "hubev-leaderboard" else "--env"
    assert main_of(command)([flag, "CartPole-v1", "--out", str(tmp_path / "o")]) == 2
    err = one_line_error(capsys.readouterr().err, command)
    assert "'CartPole-v1' is not a HubEV env" in err and "record_history" not in err


def test_a_kwarg_of_the_wrong_type_is_named(capsys):
    assert eval_cli.main(["--env", ENV, "--env-kwarg", "max_episode_steps=abc", "--no-progress"]) == 2
    err = one_line_error(capsys.readouterr().err, "hubev-eval")
    assert "env option max_episode_steps" in err


def test_a_huge_message_is_cut(capsys):
    from hubev_gym.cli import MAX_MESSAGE, cli

    @cli("hubev-x")
    def main(argv=None):
        raise ValueError("value " + "x" * 100_000 + "\nsecond line")

    assert main([]) == 2
    err = one_line_error(capsys.readouterr().err, "hubev-x")
    assert len(err) < MAX_MESSAGE + 100 and "100," in err


# ---------------------------------------------------------------- training
def test_training_leaves_a_checkpoint_and_training_json_on_every_ctrl_c(tmp_path, monkeypatch, capsys):
    pytest.importorskip("stable_baselines3")
    from test_agents import InterruptAt, tiny_config

    import agents.train as tr
    import hubev_gym.cli.train as train_cli

    cfg = tiny_config(tmp_path, "sac", save_freq=10_000, eval_freq=10_000)
    out = tmp_path / "run"
    args = ["--algo", "sac", "--env", ENV, "--config", cfg, "--seed", "1", "--out", str(out), "--no-progress"]

    # Ctrl-C inside learn(): a checkpoint at that step and an unfinished training.json
    with pytest.raises(KeyboardInterrupt):
        tr.train("sac", ENV, cfg, timesteps=120, seed=1, out=out, progress=False, callbacks=[InterruptAt(70)])
    summary = json.loads((out / "training.json").read_text())
    assert summary["finished"] is False and summary["interrupted"] == "learn" and summary["timesteps"] == 70
    assert json.loads((out / "checkpoints" / "latest.json").read_text())["timesteps"] == 70
    assert not (out / MANIFEST).exists()

    # Ctrl-C after learn() returned, as the last file is written: resumable, not finished
    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(tr, "write_manifest", interrupted)
    capsys.readouterr()
    assert train_cli.main([*args, "--timesteps", "120", "--resume"]) == 130
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "interrupted after training" in err
    summary = json.loads((out / "training.json").read_text())
    assert summary["interrupted"] == "outputs" and summary["timesteps"] == 120
    assert json.loads((out / "checkpoints" / "latest.json").read_text())["timesteps"] == 120
    monkeypatch.undo()

    assert train_cli.main([*args, "--timesteps", "120", "--resume"]) == 0   # finishes it
    files = contents(out)
    assert json.loads(files["training.json"])["finished"] is True and "model.zip" in files
    capsys.readouterr()
    assert train_cli.main([*args, "--timesteps", "120", "--resume"]) == 2   # finished: says so, exit 2
    assert "is finished" in one_line_error(capsys.readouterr().err, "hubev-train")

    # a new run into it: refused, unless --overwrite, which replaces the run and keeps other files
    (out / "notes.txt").write_text("mine")
    assert train_cli.main([*args, "--timesteps", "64"]) == 2
    assert "--overwrite" in capsys.readouterr().err
    assert train_cli.main([*args, "--timesteps", "64", "--overwrite"]) == 0
    assert json.loads(contents(out)["training.json"])["timesteps"] == 64
    assert (out / "notes.txt").read_text() == "mine"
    assert train_cli.main([*args, "--timesteps", "64", "--overwrite", "--resume"]) == 2
    assert "choose one" in capsys.readouterr().err


# ---------------------------------------------------------------- full device, killed writers
def enospc(*args, **kwargs):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def test_a_full_device_is_one_line_naming_out_and_nothing_is_left(tmp_path, monkeypatch, capsys):
    commit(tmp_path / "set", OLD)
    with pytest.raises(OutputDirError) as info, OutputSet(tmp_path / "set") as staged:
        (staged.dir / "summary.json").write_text("{")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(staged.dir / "summary.json"))
    assert str(info.value) == (f"--out {tmp_path / 'set'}: no space left on the device (No space left on "
                               "device, writing summary.json)")
    assert contents(tmp_path / "set") == OLD and no_staging_left(tmp_path / "set")
    # a command: one line, exit 2, the staged files removed
    monkeypatch.setattr(eval_cli, "evaluate", fake_evaluate)
    monkeypatch.setattr(evaluation, "write_columns_csv", enospc)
    out = tmp_path / "eval"
    assert eval_cli.main(["--env", ENV, "--out", str(out), "--no-progress"]) == 2
    err = one_line_error(capsys.readouterr().err, "hubev-eval")
    assert err == f"hubev-eval: --out {out}: no space left on the device (No space left on device)\n"
    assert list(out.iterdir()) == []
    # full before the first episode: the probe file does not fit
    monkeypatch.setattr(outputs_mod.os, "write", enospc)
    with pytest.raises(OutputDirError, match="no space left on the device"):
        check_output_dir(tmp_path / "full")


KILLED_IN_THE_COMMIT = """
import os, sys
from pathlib import Path
from hubev_gym.tools import outputs
out = Path(sys.argv[1])
calls = []
real = os.replace
def replace(a, b):
    calls.append(a)
    if len(calls) == 3:   # the old manifest and a file set aside, one new file in place
        os.kill(os.getpid(), 9)
    return real(a, b)
outputs.os.replace = replace
with outputs.OutputSet(out, command="killed", replaces=("summary.json", "history_seed*.csv")) as staged:
    for name in ("summary.json", "history_seed0.csv", "history_seed1.csv"):
        (staged.dir / name).write_text("new " + name)
    staged.commit()
"""


def test_a_writer_killed_mid_commit_leaves_nothing_stale_for_the_next_run(tmp_path, monkeypatch):
    out = tmp_path / "eval"
    files = {"summary.json": "old", **{f"history_seed{s}.csv": f"old {s}" for s in range(5)}}
    commit(out, files)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    run = subprocess.run([sys.executable, "-c", KILLED_IN_THE_COMMIT, str(out)], env=env, timeout=120)
    assert run.returncode == -signal.SIGKILL
    staging = [p.name for p in out.iterdir() if p.name.startswith(STAGING_PREFIX)]
    assert len(staging) == 2 and not (out / MANIFEST).exists()   # the new set's and the old one's
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:   # a running writer's folder, another host's and an unnamed one are left alone
        live = out / f"{STAGING_PREFIX}{sleeper.pid}-{outputs_mod._host()}-abc"
        other = out / f"{STAGING_PREFIX}4194999-elsewhere.example-abc"
        unnamed = out / f"{STAGING_PREFIX}abcdef"
        for d in (live, other, unnamed):
            d.mkdir()
        # the next run into the same --out, with --overwrite: two episodes instead of five
        monkeypatch.setattr(evaluation, "write_columns_csv", lambda cols, path: path.write_text("csv"))
        check_output_dir(out, overwrite=True)
        assert sorted(p.name for p in out.iterdir() if p.name.startswith(STAGING_PREFIX)) == sorted(
            d.name for d in (live, other, unnamed))
        summary, episodes = fake_evaluate()
        evaluation.write_eval_outputs(summary, episodes, out, "again")
    finally:
        sleeper.kill()
        sleeper.wait()
    assert set(contents(out)) == {"summary.json", "history_seed0.csv", "history_seed1.csv"}
    assert sorted(p.name for p in out.iterdir() if not p.name.startswith(STAGING_PREFIX)) == [
        "history_seed0.csv", "history_seed1.csv", MANIFEST, "summary.json"]   # seeds 2-4 gone


def test_overwrite_removes_every_file_the_command_writes_and_only_those(tmp_path, monkeypatch):
    monkeypatch.setattr(eval_cli, "evaluate", fake_evaluate)
    for name in ("history_seed7.csv", "history_seed12.csv", "summary.json", "notes.txt", "history.txt"):
        (tmp_path / name).write_text("from before, no manifest")
    args = ["--env", ENV, "--out", str(tmp_path), "--no-progress", "--overwrite"]
    assert eval_cli.main(args) == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "history.txt", "history_seed0.csv", "history_seed1.csv", MANIFEST, "notes.txt", "summary.json"]


def test_a_broken_scenario_file_is_named_by_hubev_eval(tmp_path, monkeypatch, capsys):
    root = tmp_path / "configs"
    shutil.copytree(ROOT / "configs", root)
    bad = root / "scenarios" / "dlc_high_mu.yaml"
    bad.write_text("name: dlc_high_mu\nmu_typo: 0.3\n")
    monkeypatch.setenv("HUBEV_CONFIG_DIR", str(root))
    assert main_of("hubev-eval")(["--env", ENV, "--no-progress"]) == 2
    err = one_line_error(capsys.readouterr().err, "hubev-eval")
    assert err.startswith(f"hubev-eval: {bad}: mu_typo: unknown key") and "not a HubEV env" not in err


def test_atomic_files_get_the_mode_of_every_other_output_file(tmp_path):
    # mkstemp makes 0600 files: manifest.json, model.zip, config.yaml, training.json were -rw-------
    old = os.umask(0o022)
    try:
        plain = tmp_path / "plain.txt"
        plain.write_text("x")
        atomic = outputs_mod.atomic_write_text(tmp_path / "atomic.txt", "x")
    finally:
        os.umask(old)
    assert (atomic.stat().st_mode & 0o777) == (plain.stat().st_mode & 0o777) == 0o644


def test_an_out_made_by_a_run_that_fails_before_writing_is_removed(tmp_path):
    made, kept = tmp_path / "new", tmp_path / "old"
    kept.mkdir()
    for out in (made, kept):
        with pytest.raises(KeyboardInterrupt), outputs_mod.removed_if_left_empty(out):
            outputs_mod.check_output_dir(out)
            raise KeyboardInterrupt
    assert not made.exists() and kept.is_dir()  # a folder that was there before stays
    with pytest.raises(RuntimeError), outputs_mod.removed_if_left_empty(made):
        outputs_mod.check_output_dir(made)
        (made / "partial.txt").write_text("x")
        raise RuntimeError("late")
    assert (made / "partial.txt").is_file()  # one that holds something stays
