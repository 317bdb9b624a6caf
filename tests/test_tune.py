"""hubev-tune: the search spaces (shipped ones load, samples stay in bounds, bad files are named
errors), the objective's order, a study shared by two runs through SQLite, pruning, and the best
trial's config reproducing the trial's numbers through hubev-train."""

from __future__ import annotations

import csv
import errno
import json
import math
import os
import sqlite3
import subprocess
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import pytest
import yaml

pytest.importorskip("stable_baselines3")
optuna = pytest.importorskip("optuna", reason="hubev-tune needs the scale extra (pip install -e '.[scale]')")

from agents.config import ALGOS, default_config_path, load_agent_config  # noqa: E402
from agents.tune import default_space_path, load_search_space, objective_value, sample, tune  # noqa: E402
from hubev_gym.cli.train import main as train_main  # noqa: E402
from hubev_gym.cli.tune import main  # noqa: E402
from hubev_gym.config import ConfigError  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ENV = "HubEV-DLC-HighMu-v0"   # the shortest paper episode: one validation episode is ~1 s
BASE = {"policy_kwargs": {"net_arch": {"pi": [16], "vf": [16]}}, "env_kwargs": {"action_mode": "nullspace"},
        "eval_freq": 128, "eval_episodes": 1, "save_freq": 128,
        "normalize": {"norm_obs": True, "norm_reward": False},
        "n_envs": 2, "n_steps": 64, "batch_size": 64, "n_epochs": 1}   # 128 steps per PPO rollout
SPACE = {"learning_rate": {"type": "float", "low": 1e-4, "high": 3e-3, "log": True},
         "gamma": {"type": "float", "low": 1e-3, "high": 0.05, "log": True, "one_minus": True},
         "n_epochs": {"type": "categorical", "choices": [1, 2]},
         "policy_kwargs.net_arch": {"type": "categorical",
                                    "choices": {"a": {"pi": [8], "vf": [8]}, "b": {"pi": [16], "vf": [16]}}}}


@pytest.fixture
def files(tmp_path):
    base, space = tmp_path / "base.yaml", tmp_path / "space.yaml"
    base.write_text(yaml.safe_dump({"default": BASE}))
    space.write_text(yaml.safe_dump(SPACE))
    return base, space


@pytest.mark.parametrize("algo", ALGOS)
def test_shipped_search_spaces_load_and_samples_stay_in_bounds(algo):
    config = default_config_path(algo)
    space = load_search_space(default_space_path(algo), algo, "HubEV-Random-v0", config)
    study = optuna.create_study(sampler=optuna.samplers.RandomSampler(seed=0))
    for _ in range(20):
        overrides = sample(study.ask(), space)
        block = load_agent_config(config, algo, "HubEV-Random-v0", overrides)
        for key, p in space.items():
            value = block
            for part in key.split("."):
                value = value[part]
            if p.same_as is not None:
                assert value == block[p.same_as], key
            elif p.type == "categorical":
                assert value in (list(p.choices.values()) if isinstance(p.choices, dict) else p.choices), key
            else:
                lo, hi = sorted(p.values())
                assert lo <= value <= hi, (key, value)
    assert "learning_rate" in space and "gamma" in space   # rl-zoo3's core keys are searched


BAD_SPACES = [  # (search space, error after "<file>: ")
    ({"n_stepz": {"type": "int", "low": 8, "high": 64}},
     r"n_stepz = 8: .*n_stepz: unknown key \(did you mean 'n_steps'"),
    ({"n_envs": {"type": "int", "low": 0, "high": 4}}, r"n_envs = 0: .*n_envs = 0: must be >= 1"),
    ({"learning_rate": {"type": "float", "low": 1e-3, "high": 1e-4}},
     r"learning_rate\.low = 0\.001: must be below high = 0\.0001"),
    ({"ent_coef": {"type": "float", "low": 0.0, "high": 0.1, "log": True}},
     r"ent_coef\.low = 0: must be > 0 with log: true"),
    ({"gamma": {"type": "float", "low": 0.9, "high": 1.0, "one_minus": True}},
     r"gamma\.low = 0\.9, high = 1: need 0 < low < high < 1"),
    ({"n_steps": {"type": "int", "low": 8.5, "high": 64}},
     r"n_steps\.low = 8\.5, high = 64: must be whole numbers"),
    ({"policy_kwargs.net_arch": {"type": "categorical", "choices": [[8], [16]]}},
     r"policy_kwargs\.net_arch: choices: \[8\] is not a scalar \(use a mapping"),
    ({"n_epochs": {"type": "categorical", "choices": [1, 2], "low": 1}},
     r"n_epochs: low: not for type categorical"),
    ({"n_epochs": {"choices": [1, 2]}}, r"n_epochs: type: missing"),
    ({"n_epochs": {"type": "uniform", "low": 1, "high": 2}}, r"n_epochs\.type = 'uniform': must be one of"),
    ({"n_epochs": {"same_as": "batch_size"}}, r"n_epochs: same_as = 'batch_size': must name a searched key"),
    ({"n_epochs": {"type": "int", "low": 1, "high": 4, "step": 2}}, r"n_epochs\.step: unknown key"),
]


@pytest.mark.parametrize("spec, message", BAD_SPACES)
def test_a_bad_search_space_names_the_file_and_the_key(files, spec, message):
    base, space = files
    space.write_text(yaml.safe_dump(spec))
    with pytest.raises(ConfigError, match=message) as info:
        load_search_space(space, "ppo", ENV, base)
    assert str(info.value).startswith(f"{space}: ")


def test_objective_ranks_completion_first_then_return():
    assert objective_value(1.0, -5000.0, 2) > objective_value(0.5, 5000.0, 2) > objective_value(0.0, 1e6, 2)
    assert objective_value(0.5, 10.0, 2) > objective_value(0.5, 9.0, 2)
    for rate, ret in ((0.0, -1e5), (0.5, 0.0), (1.0, 1e5)):
        assert 2 * rate < objective_value(rate, ret, 2) < 2 * rate + 1
    assert objective_value(1.0, 0.0, 4) == 4.5   # the tie-break's centre at zero return
    with pytest.raises(ValueError, match="must be finite"):
        objective_value(math.nan, 1.0, 2)


def read_trials(out) -> list[dict]:
    with (out / "trials.csv").open() as fh:
        return list(csv.DictReader(fh))


@pytest.mark.slow
def test_two_runs_share_one_sqlite_study_and_the_best_config_gives_the_same_numbers(files, tmp_path, capsys):
    base, space = files
    storage = f"sqlite:///{tmp_path / 'shared.db'}"
    args = ["--algo", "ppo", "--env", ENV, "--config", str(base), "--space", str(space), "--timesteps", "256",
            "--n-evaluations", "2", "--storage", storage, "--study-name", "tiny"]
    assert main([*args, "--n-trials", "2", "--sampler-seed", "1", "--out", str(tmp_path / "a")]) == 0
    assert main([*args, "--n-trials", "1", "--sampler-seed", "2", "--out", str(tmp_path / "b")]) == 0
    out = capsys.readouterr().out
    assert "study 'tiny': 3 trials (3 complete, 0 pruned, 0 failed)" in out
    rows = read_trials(tmp_path / "b")
    assert [r["number"] for r in rows] == ["0", "1", "2"] and {r["state"] for r in rows} == {"COMPLETE"}
    assert sorted(p.name for p in (tmp_path / "b" / "trials").iterdir()) == ["trial_0002"]
    assert not (tmp_path / "b" / "trials" / "trial_0002" / "checkpoints").exists()
    best = max(rows, key=lambda r: float(r["value"]))
    doc = json.loads((tmp_path / "b" / "tune.json").read_text())
    assert doc["best"]["number"] == int(best["number"]) and doc["trials"]["COMPLETE"] == 3
    # the best config: the base block with the best trial's values, read as hubev-train reads it
    config = tmp_path / "b" / "best_config.yaml"
    block = load_agent_config(config, "ppo", ENV)
    assert block["learning_rate"] == float(best["learning_rate"])
    assert block["gamma"] == pytest.approx(1 - float(best["one_minus_gamma"]), rel=1e-15)
    arch = SPACE["policy_kwargs.net_arch"]["choices"][best["policy_kwargs.net_arch"]]
    assert block["policy_kwargs"]["net_arch"] == arch
    assert block["n_steps"] == BASE["n_steps"] and block["n_timesteps"] == 100_000   # the base's budget
    # trained again by hubev-train at the trial's budget and seed: the trial's numbers
    run = tmp_path / "again"
    assert train_main(["--algo", "ppo", "--env", ENV, "--config", str(config), "--timesteps", "256",
                       "--out", str(run), "--no-progress"]) == 0
    rate, ret = json.loads((run / "training.json").read_text())["best_validation"]
    assert (rate, ret) == (float(best["completion_rate"]), float(best["mean_return"]))
    assert objective_value(rate, ret, 1) == float(best["value"])
    # joining the study with another budget: one line, nothing run
    other = ["512" if a == "256" else a for a in args]
    assert main([*other, "--n-trials", "1", "--out", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[-1].startswith("hubev-tune: study 'tiny' at sqlite:///")
    assert "was made with timesteps = 256, this run has 512" in err[-1]


def test_a_pruned_trial_stops_training_at_that_validation(files, tmp_path):
    base, space = files
    never_good_enough = optuna.pruners.ThresholdPruner(lower=1e9)   # prunes at the first report
    result = tune("ppo", ENV, 512, tmp_path / "out", base, space, n_trials=1, n_evaluations=4,
                  pruner=never_good_enough, sampler_seed=0)
    (trial,) = result.study.trials
    assert trial.state == optuna.trial.TrialState.PRUNED and trial.user_attrs["pruned_at_validation"] == 1
    assert list(trial.intermediate_values) == [1]
    run = tmp_path / "out" / "trials" / "trial_0000"
    with (run / "evaluations.csv").open() as fh:
        assert [int(r["timesteps"]) for r in csv.DictReader(fh)] == [128]   # eval_freq = 512 / 4
    assert json.loads((run / "training.json").read_text())["timesteps"] < 256   # stopped within a rollout
    assert result.best_config is None and read_trials(tmp_path / "out")[0]["state"] == "PRUNED"


def test_without_the_extra_or_with_a_used_out_one_line(files, tmp_path, monkeypatch, capsys):
    base, space = files
    args = ["--algo", "ppo", "--env", ENV, "--config", str(base), "--space", str(space), "--timesteps", "64"]
    (tmp_path / "used").mkdir()
    (tmp_path / "used" / "notes.txt").write_text("mine")
    assert main([*args, "--out", str(tmp_path / "used")]) == 2
    assert "not empty (holds notes.txt): a new study needs an empty --out" in capsys.readouterr().err
    assert main([*args, "--storage", "nosuch://db", "--out", str(tmp_path / "bad")]) == 2
    assert capsys.readouterr().err.splitlines() == [
        "hubev-tune: --storage nosuch://db: Can't load plugin: sqlalchemy.dialects:nosuch"]
    monkeypatch.setitem(sys.modules, "optuna", None)
    assert main([*args, "--out", str(tmp_path / "new")]) == 2
    assert capsys.readouterr().err.splitlines() == [
        "hubev-tune: tuning needs the `scale` extra: pip install 'hubev-gym[scale]' (no module 'optuna')"]
    assert not (tmp_path / "new").exists()


# ---------------------------------------------------------------- failing cleanly
TUNE_ARGS = ["--algo", "ppo", "--env", ENV, "--timesteps", "256", "--n-evaluations", "2", "--study-name", "s"]


def tune_args(files, out, *extra: str) -> list[str]:
    base, space = files
    return [*TUNE_ARGS, "--config", str(base), "--space", str(space), "--out", str(out), *extra]


def fake_train(*args, **kwargs):
    """A trial's training, instantly: a run whose best validation completed every episode."""
    return SimpleNamespace(summary={"best_validation": (1.0, 500.0), "timesteps": 256})


def validator_refuses(tmp_path, override: dict) -> bool:
    """Whether a hand-written config with ``override`` is refused (agents.config's bounds)."""
    path = tmp_path / "hand_written.yaml"
    path.write_text(yaml.safe_dump({"default": {**BASE, **override}}))
    try:
        load_agent_config(path, "ppo", ENV)
    except ConfigError:
        return True
    return False


@pytest.mark.parametrize("tampered", [{"n_envs": 0}, {"learning_rate": -5}])
def test_a_tampered_study_is_refused_before_best_config_is_written(files, tmp_path, monkeypatch, capsys,
                                                                   tampered):
    if not validator_refuses(tmp_path, tampered):
        pytest.skip(f"agents.config does not bound {list(tampered)} (yet)")
    import agents.train

    monkeypatch.setattr(agents.train, "train", fake_train)
    out = tmp_path / "out"
    assert main(tune_args(files, out, "--n-trials", "1")) == 0
    before = (out / "best_config.yaml").read_text()
    db = sqlite3.connect(out / "study.db")   # the best trial's values, changed behind the study's back
    with db:
        db.execute("UPDATE trial_user_attributes SET value_json = ? WHERE key = 'overrides'",
                   (json.dumps(tampered),))
    db.close()
    capsys.readouterr()
    assert main(tune_args(files, out, "--n-trials", "1")) == 2
    err = capsys.readouterr().err.splitlines()
    key = next(iter(tampered))
    assert len(err) == 1 and err[0].startswith("hubev-tune: study 's': the best trial (0): its values are "
                                               f"not a valid config (best_config.yaml: {key} = ")
    assert err[0].endswith(f"{out / 'best_config.yaml'} not written")
    assert (out / "best_config.yaml").read_text() == before and not list(out.glob(".best_config.*"))
    assert len(optuna.load_study(study_name="s", storage=f"sqlite:///{out / 'study.db'}").trials) == 1


@pytest.mark.parametrize(("key", "value", "says"), [
    ("overrides", "not a mapping", "overrides = 'not a mapping': must be a mapping"),
    ("completion_rate", None, "completion_rate = None: must be a number")])
def test_a_study_whose_records_are_tampered_is_one_line(files, tmp_path, monkeypatch, capsys, key, value,
                                                         says):
    import agents.train

    monkeypatch.setattr(agents.train, "train", fake_train)
    out = tmp_path / "out"
    assert main(tune_args(files, out, "--n-trials", "1")) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file() and p.suffix != ".db"}
    db = sqlite3.connect(out / "study.db")
    with db:
        if value is None:
            db.execute("DELETE FROM trial_user_attributes WHERE key = ?", (key,))
        else:
            db.execute("UPDATE trial_user_attributes SET value_json = ? WHERE key = ?",
                       (json.dumps(value), key))
    db.close()
    capsys.readouterr()
    assert main(tune_args(files, out, "--n-trials", "1")) == 2
    assert capsys.readouterr().err.splitlines() == [
        f"hubev-tune: study 's': the best trial (0): its values are not a valid config ({says}); "
        f"{out / 'best_config.yaml'} not written"]
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file() and p.suffix != ".db"} == before


KILLED_TRIAL = """
import sys, time
import agents.train, agents.tune
from hubev_gym.cli.tune import main
agents.tune.HEARTBEAT_S, agents.tune.GRACE_S = 1, 2
agents.train.train = lambda *a, **k: time.sleep(600)   # a trial that runs until it is killed
sys.exit(main(sys.argv[1:]))
"""


def test_a_killed_trial_is_failed_by_the_next_run_not_running_for_ever(files, tmp_path, monkeypatch, capsys):
    import agents.train
    import agents.tune as tune_mod

    out = tmp_path / "out"
    storage = f"sqlite:///{tmp_path / 'study.db'}"
    args = tune_args(files, out, "--n-trials", "1", "--storage", storage)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.Popen([sys.executable, "-c", KILLED_TRIAL, *args], env=env, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline:
            if (tmp_path / "study.db").exists() and [t.state.name for t in trials_of(storage)] == ["RUNNING"]:
                break
            time.sleep(0.5)
        else:
            raise AssertionError("the trial never started")
    finally:
        proc.kill()
        proc.wait()
    time.sleep(3)   # > GRACE_S without a heartbeat
    monkeypatch.setattr(tune_mod, "HEARTBEAT_S", 1)
    monkeypatch.setattr(tune_mod, "GRACE_S", 2)
    monkeypatch.setattr(agents.train, "train", fake_train)
    assert main(args) == 0
    captured = capsys.readouterr()
    assert "hubev-tune: trial 0: failed: its process stopped (no heartbeat for 2 s)" in captured.err
    assert "study 's': 2 trials (1 complete, 0 pruned, 1 failed)" in captured.out
    assert [t.state.name for t in trials_of(storage)] == ["FAIL", "COMPLETE"]
    assert [r["state"] for r in read_trials(out)] == ["FAIL", "COMPLETE"]


def trials_of(storage: str) -> list:
    """The study's trials, or none while the other process is still creating the study (the
    storage's schema is stamped by whichever process gets there first: the other one sees an
    integrity error)."""
    import sqlalchemy.exc

    try:
        return optuna.load_study(study_name="s", storage=storage).trials
    except (KeyError, ValueError, optuna.exceptions.StorageInternalError, sqlalchemy.exc.SQLAlchemyError):
        return []


def test_a_storage_that_cannot_record_a_trial_is_one_line(files, tmp_path, monkeypatch, capsys):
    from sqlalchemy.exc import OperationalError

    import agents.train

    def full(self, trial_id, state, values=None):
        try:
            raise OperationalError("COMMIT", {}, sqlite3.OperationalError("database or disk is full"))
        except OperationalError as exc:
            raise optuna.exceptions.StorageInternalError("An exception is raised during the commit.") from exc

    monkeypatch.setattr(agents.train, "train", fake_train)
    monkeypatch.setattr(optuna.storages.RDBStorage, "set_trial_state_values", full)
    out = tmp_path / "out"
    assert main(tune_args(files, out, "--n-trials", "1")) == 2   # Optuna: "AssertionError: Should not reach."
    assert capsys.readouterr().err.splitlines()[-1] == (
        f"hubev-tune: --storage sqlite:///{(out / 'study.db').resolve()}: cannot record a trial: database or "
        "disk is full")
    assert not (out / "study.db").exists()   # made by this run, no trial finished in it


def test_a_study_that_cannot_be_made_is_one_line_and_leaves_no_database(files, tmp_path, monkeypatch, capsys):
    from sqlalchemy.exc import OperationalError

    def full(*args, **kwargs):
        try:
            raise OperationalError("INSERT", {}, sqlite3.OperationalError("database or disk is full"))
        except OperationalError as exc:
            raise optuna.exceptions.StorageInternalError("An exception is raised during the commit.") from exc

    monkeypatch.setattr(optuna, "create_study", full)   # after RDBStorage made the tables in study.db
    out = tmp_path / "out"
    assert main(tune_args(files, out, "--n-trials", "1")) == 2
    assert capsys.readouterr().err.splitlines() == [
        f"hubev-tune: --storage sqlite:///{(out / 'study.db').resolve()}: database or disk is full"]
    assert list(out.iterdir()) == []
    storage = tmp_path / "new.db"   # named by --storage, made by this run: removed as well
    args = tune_args(files, tmp_path / "out2", "--n-trials", "1", "--storage", f"sqlite:///{storage}")
    assert main(args) == 2
    assert not storage.exists()
    storage = tmp_path / "mine.db"   # a database that was there before the run: never removed
    storage.write_bytes(b"")   # SQLite reads an empty file as an empty database
    args = tune_args(files, tmp_path / "out3", "--n-trials", "1", "--storage", f"sqlite:///{storage}")
    assert main(args) == 2
    assert storage.exists()


@pytest.mark.parametrize("raised", ["os", "config"])
def test_a_full_device_under_out_ends_the_study_in_one_line(files, tmp_path, monkeypatch, capsys, raised):
    import agents.train
    from hubev_gym.tools.outputs import OutputDirError

    def no_space(*args, **kwargs):
        exc = OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        if raised == "os":   # a file of the trial's run
            raise exc
        raise OutputDirError(f"--out {args[5]}: no space left on the device") from exc   # its --out check

    monkeypatch.setattr(agents.train, "train", no_space)
    out = tmp_path / "out"
    assert main(tune_args(files, out, "--n-trials", "3")) == 2
    err = capsys.readouterr().err.splitlines()
    assert err[-1] == f"hubev-tune: --out {out}: no space left on the device (No space left on device)"
    assert len([line for line in err if ": trial " in line]) <= 1   # not one failed trial after another
