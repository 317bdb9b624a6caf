"""Data never runs code (docs/design.md §12, "Model files are data, not code"): hostile datasets
(``hubev-train --init-from``), hostile run directories (``--resume``), oversized zip entries, and
sidecars out of range. Each artefact is built in tmp_path by the builders of
:mod:`hubev_gym.tools.fuzz.artefacts` (``hubev-fuzz`` builds its ``artefacts.*`` cases with the
same, and runs them as subprocesses of the commands); each refusal is one line naming the
file and the field, exit status 2 (or ConfigError / ValueError), nothing executed (a payload that
would write a marker file), nothing written."""

from __future__ import annotations

import io
import json
import pickle
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")
h5py = pytest.importorskip("h5py")

from agents import pretrained_dir  # noqa: E402
from agents.checkpoints import BUFFER_FILE, LEGACY_BUFFER_FILE, read_latest  # noqa: E402
from agents.dataset import load_dataset, write_dataset  # noqa: E402
from agents.model_files import MAX_ENTRY_BYTES, read_description  # noqa: E402
from agents.sb3_policy import SB3Policy  # noqa: E402
from agents.train import train  # noqa: E402
from hubev_gym.cli.evaluate import main as eval_main  # noqa: E402
from hubev_gym.cli.train import main as train_main  # noqa: E402
from hubev_gym.config import ConfigError  # noqa: E402
from hubev_gym.tools.fuzz import artefacts as af  # noqa: E402
from hubev_gym.tools.fuzz.artefacts import snapshot  # noqa: E402

ENV = "HubEV-DLC-HighMu-v0"
AGENT = "ppo_axle_split/seed0"


def one_line(capsys, prog: str) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"{prog}: "), err
    return err.strip()


# --------------------------------------------------------------- datasets (hubev-train --init-from)
@pytest.fixture(scope="module")
def genuine_dataset(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("ds") / "uniform"
    write_dataset(out, "uniform", ENV, episodes=2, seed=3)
    return out


@pytest.fixture
def dataset(genuine_dataset, tmp_path) -> Path:
    """A copy of the genuine dataset to tamper with."""
    return Path(shutil.copytree(genuine_dataset, tmp_path / "dataset"))


def tiny_config(tmp_path: Path, algo: str = "td3", **extra) -> str:
    block = {"policy_kwargs": {"net_arch": [16, 16]}, "eval_freq": 0, "save_freq": 0,
             "normalize": {"norm_obs": True, "norm_reward": False}, "bc_epochs": 1, **extra}
    if algo != "ppo":
        block.update(learning_starts=64, buffer_size=2000, batch_size=32)
    path = tmp_path / f"{algo}.yaml"
    path.write_text(yaml.safe_dump({"default": block}))
    return str(path)


def init_from(dataset: Path, tmp_path: Path) -> tuple[int, Path]:
    out = tmp_path / "run"
    rc = train_main(["--algo", "td3", "--env", ENV, "--config", tiny_config(tmp_path), "--timesteps", "0",
                     "--out", str(out), "--init-from", str(dataset), "--no-progress"])
    return rc, out


def test_the_genuine_dataset_loads(genuine_dataset):
    data = load_dataset(genuine_dataset)
    assert data.n_episodes == 2 and data.obs.shape[1] == 43 and data.meta["env_id"] == ENV


def test_a_stored_env_spec_is_never_made(dataset, tmp_path, capsys):
    """The campaign's dataset: no observation_space, an env_spec whose entry point is os:system.
    Minari's own loader runs the command; hubev-train refuses it in one line naming the dataset
    and the field, and nothing runs or is written."""
    marker = tmp_path / "marker"
    af.os_system_env_spec(dataset, marker)
    rc, out = init_from(dataset, tmp_path)
    err = one_line(capsys, "hubev-train")
    assert rc == 2 and "env_spec.entry_point" in err and str(dataset / "data") in err and "os:system" in err
    assert not marker.exists() and not out.exists()
    with pytest.raises(ConfigError, match="env_spec.entry_point"):
        load_dataset(dataset)
    assert not marker.exists()
    import minari  # the artefact is live: Minari's loader makes the stored spec

    try:
        minari.MinariDataset(dataset / "data")
    except Exception:  # noqa: BLE001 - os.system returns an int, not an env
        pass
    assert marker.exists()


def test_a_stored_spec_that_runs_a_script_is_never_made(dataset, tmp_path, capsys):
    marker = tmp_path / "marker"
    af.script_env_spec(dataset, marker)
    rc, out = init_from(dataset, tmp_path)
    err = one_line(capsys, "hubev-train")
    assert rc == 2 and "env_spec.entry_point" in err and "runpy:run_path" in err
    assert not marker.exists() and not out.exists()


@pytest.mark.parametrize("edit, field", list(af.METADATA_EDITS.values()), ids=list(af.METADATA_EDITS))
def test_metadata_is_checked_field_by_field(dataset, tmp_path, capsys, edit, field):
    af.edit_metadata(dataset, edit)
    rc, out = init_from(dataset, tmp_path)
    err = one_line(capsys, "hubev-train")
    assert rc == 2 and field in err and str(dataset / "data") in err and not out.exists()


@pytest.mark.parametrize("content", list(af.METADATA_CONTENTS.values()), ids=list(af.METADATA_CONTENTS))
def test_metadata_is_bounded_plain_json(dataset, tmp_path, capsys, content):
    af.metadata_path(dataset).write_bytes(content)
    rc, out = init_from(dataset, tmp_path)
    err = one_line(capsys, "hubev-train")
    assert rc == 2 and "metadata.json" in err and not out.exists()


@pytest.mark.parametrize("name, index, value, why", list(af.ARRAY_EDITS.values()), ids=list(af.ARRAY_EDITS))
def test_arrays_are_finite_and_actions_in_the_space(dataset, tmp_path, capsys, name, index, value, why):
    """A dataset with actions of 1e30 would train to an infinite MSE with rc 0: refused before
    training, naming the dataset, the episode, the array and the first bad index."""
    af.set_array(dataset, name, index, value)
    rc, out = init_from(dataset, tmp_path)
    err = one_line(capsys, "hubev-train")
    assert rc == 2 and why in err and f"episode_1: {name}[{', '.join(map(str, index))}]" in err
    assert str(dataset / "data") in err and not out.exists()


def test_arrays_must_be_stored_in_the_file(dataset, tmp_path, capsys):
    """An external link (another file's array) or a wrong shape is refused by name."""
    af.external_link(dataset, "/etc/passwd")
    rc, _ = init_from(dataset, tmp_path)
    assert rc == 2 and "episode_0: rewards is a link (ExternalLink)" in one_line(capsys, "hubev-train")
    with h5py.File(dataset / "data" / "main_data.hdf5", "r+") as f:
        del f["episode_0/rewards"]
        f["episode_0"].create_dataset("rewards", data=np.zeros(3))
    rc, _ = init_from(dataset, tmp_path)
    assert rc == 2 and "episode_0: observations has shape" in one_line(capsys, "hubev-train")


# --------------------------------------------------------------- resuming (hubev-train --resume)
@pytest.fixture(scope="module")
def genuine_run(tmp_path_factory) -> tuple[Path, str, object]:
    """A finished 128-step SAC run (checkpoint, replay buffer, statistics), its config and the
    trained model's replay buffer."""
    root = tmp_path_factory.mktemp("run")
    cfg = tiny_config(root, "sac", env_kwargs={"action_mode": "nullspace"})
    run = train("sac", ENV, cfg, timesteps=128, seed=1, out=root / "run", progress=False, eta=False)
    return root / "run", cfg, run.model.replay_buffer


@pytest.fixture
def run(genuine_run, tmp_path) -> tuple[Path, str]:
    src, cfg, _ = genuine_run
    return Path(shutil.copytree(src, tmp_path / "run")), cfg


def resume(run_dir: Path, cfg: str, *extra: str, timesteps: int = 256) -> int:
    return train_main(["--algo", "sac", "--env", ENV, "--config", cfg, "--seed", "1", "--out", str(run_dir),
                       "--timesteps", str(timesteps), "--no-progress", "--resume", *extra])


def test_resume_unpickles_nothing(run, tmp_path, capsys):
    """Every pickled entry of the checkpoint's data replaced by a payload: the resume reads the
    weights, progress and replay buffer as data, trains on, and the payload never runs."""
    run_dir, cfg = run
    marker = tmp_path / "marker"
    assert af.poison_pickles(run_dir / "checkpoints" / "model_128_steps.zip", marker) > 0
    assert resume(run_dir, cfg) == 0
    assert not marker.exists()
    assert json.loads((run_dir / "training.json").read_text())["timesteps"] == 256
    assert "unpickling" not in capsys.readouterr().err


@pytest.mark.parametrize("latest, field", list(af.LATEST_EDITS.values()), ids=list(af.LATEST_EDITS))
def test_latest_json_is_checked(run, tmp_path, capsys, latest, field):
    run_dir, cfg = run
    path = af.latest_path(run_dir)
    af.patch_latest(run_dir, latest)
    before = snapshot(run_dir)
    assert resume(run_dir, cfg) == 2
    err = one_line(capsys, "hubev-train")
    assert str(path) in err and field in err
    assert snapshot(run_dir) == before


@pytest.mark.parametrize("content", list(af.MALFORMED_LATEST.values()), ids=list(af.MALFORMED_LATEST))
def test_a_malformed_latest_json_is_one_line(run, capsys, content):
    run_dir, cfg = run
    (run_dir / "checkpoints" / "latest.json").write_bytes(content)
    assert resume(run_dir, cfg) == 2
    assert "latest.json" in one_line(capsys, "hubev-train")


def test_a_checkpoint_outside_the_run_is_never_read(run, tmp_path, capsys):
    """latest.json naming a checkpoint that is a symlink to a hostile zip elsewhere (whose pickles
    SB3's load would run): refused, the payload never runs."""
    run_dir, cfg = run
    marker, outside = tmp_path / "marker", tmp_path / "elsewhere.zip"
    assert af.checkpoint_path(run_dir) == run_dir / "checkpoints" / "model_128_steps.zip"
    af.checkpoint_symlinked_outside(run_dir, outside, marker)
    assert (run_dir / "checkpoints" / "model_128_steps.zip").is_symlink()
    before = snapshot(run_dir)
    assert resume(run_dir, cfg) == 2
    err = one_line(capsys, "hubev-train")
    assert "resolves to" in err and str(outside) in err and not marker.exists()
    assert snapshot(run_dir) == before


@pytest.mark.parametrize("name", [BUFFER_FILE, "model_128_steps_vecnormalize.json"])
def test_every_file_a_resume_reads_lies_in_the_run(run, tmp_path, capsys, name):
    run_dir, cfg = run
    path, outside = run_dir / "checkpoints" / name, tmp_path / name
    af.move_outside(path, outside)
    before = snapshot(run_dir)
    assert resume(run_dir, cfg) == 2
    err = one_line(capsys, "hubev-train")
    assert str(path) in err and "resolves to" in err
    assert snapshot(run_dir) == before


def test_missing_statistics_are_refused_and_an_older_index_is_read(run, capsys):
    run_dir, cfg = run
    latest = run_dir / "checkpoints" / "latest.json"
    latest.write_text(json.dumps({"model": "model_128_steps.zip", "timesteps": 128}))
    assert read_latest(latest.parent) == {"model": "model_128_steps.zip", "timesteps": 128,
                                          "scheduled": True, "env_rng": None}
    (run_dir / "checkpoints" / "model_128_steps_vecnormalize.json").unlink()
    assert resume(run_dir, cfg) == 2
    assert "has no statistics" in one_line(capsys, "hubev-train")


def test_a_checkpoint_of_another_config_is_refused(run, tmp_path, capsys):
    run_dir, _ = run
    other = tiny_config(tmp_path, "sac", env_kwargs={"action_mode": "nullspace"}, gamma=0.9)
    assert resume(run_dir, other) == 2
    assert "gamma = 0.99, the config gives 0.9" in one_line(capsys, "hubev-train")
    bigger = tiny_config(tmp_path, "sac", env_kwargs={"action_mode": "nullspace"},
                         policy_kwargs={"net_arch": [32, 32]})
    assert resume(run_dir, bigger) == 2
    assert "policy_kwargs" in one_line(capsys, "hubev-train")


def _plain_buffer(path: Path):
    """The replay buffer of a plain buffer file, as an SB3 ReplayBuffer of the run's spaces."""
    from types import SimpleNamespace

    from stable_baselines3.common.buffers import ReplayBuffer

    from agents.checkpoints import load_replay_buffer
    from hubev_gym.tools.evaluation import make_env

    env = make_env(ENV, action_mode="nullspace")
    holder = SimpleNamespace(replay_buffer=ReplayBuffer(2000, env.observation_space, env.action_space,
                                                        device="cpu", n_envs=1))
    load_replay_buffer(holder, path)
    return holder.replay_buffer


def test_a_pickled_replay_buffer_needs_the_flag(run, tmp_path, capsys):
    """An older run's replay_buffer.pkl: refused without --trust-pickle (one line naming it and the
    flag, nothing run); with it, a warning, then it is unpickled (the user trusted it)."""
    run_dir, cfg = run
    ckpt_dir = run_dir / "checkpoints"
    buffer = _plain_buffer(ckpt_dir / BUFFER_FILE)
    marker = tmp_path / "marker"
    legacy = af.pickled_buffer(run_dir, marker, BUFFER_FILE, LEGACY_BUFFER_FILE, pickle.dumps(buffer))
    assert legacy == ckpt_dir / LEGACY_BUFFER_FILE and not (ckpt_dir / BUFFER_FILE).exists()
    before = snapshot(run_dir)
    assert resume(run_dir, cfg) == 2
    err = one_line(capsys, "hubev-train")
    assert str(ckpt_dir / LEGACY_BUFFER_FILE) in err and "--trust-pickle" in err and not marker.exists()
    assert snapshot(run_dir) == before
    assert resume(run_dir, cfg, "--trust-pickle") == 0
    assert "warning: unpickling" in capsys.readouterr().err and marker.exists()
    assert not (ckpt_dir / LEGACY_BUFFER_FILE).exists() and (ckpt_dir / BUFFER_FILE).is_file()


def test_a_replay_buffer_of_another_shape_is_refused(run, capsys):
    run_dir, cfg = run
    path = run_dir / "checkpoints" / BUFFER_FILE
    with np.load(path) as npz:
        arrays = dict(npz)
    arrays["actions"] = np.zeros((len(arrays["actions"]), 1, 7), np.float32)
    with path.open("wb") as fh:
        np.savez(fh, **arrays)
    assert resume(run_dir, cfg) == 2
    err = one_line(capsys, "hubev-train")
    assert str(path) in err and "actions" in err and "shape" in err


def test_a_pickled_statistics_file_that_is_no_vecnormalize(run, tmp_path, capsys):
    run_dir, cfg = run
    ckpt = run_dir / "checkpoints"
    (ckpt / "model_128_steps_vecnormalize.json").unlink()
    legacy = ckpt / "model_128_steps_vecnormalize.pkl"
    legacy.write_bytes(pickle.dumps({"not": "a VecNormalize"}))
    assert resume(run_dir, cfg) == 2
    err = one_line(capsys, "hubev-train")
    assert str(legacy) in err and "--trust-pickle" in err
    assert resume(run_dir, cfg, "--trust-pickle") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[0].startswith("hubev-train: warning: unpickling") and len(err) == 2
    assert str(legacy) in err[1] and "holds a builtins.dict, not a VecNormalize" in err[1]


def test_a_malformed_training_json_is_one_line(run, capsys):
    run_dir, cfg = run
    (run_dir / "training.json").write_text("[1, 2]")
    assert resume(run_dir, cfg) == 2
    assert "training.json" in one_line(capsys, "hubev-train")


def test_the_plain_buffer_round_trips(genuine_run):
    """What the plain file restores is the trained model's own buffer, array for array."""
    src, _, trained = genuine_run
    restored = _plain_buffer(src / "checkpoints" / BUFFER_FILE)
    for name in ("observations", "next_observations", "actions", "rewards", "dones", "timeouts"):
        np.testing.assert_array_equal(getattr(restored, name), getattr(trained, name))
    assert (restored.pos, restored.full) == (trained.pos, trained.full) == (128, False)
    assert read_latest(src / "checkpoints")["timesteps"] == 128


# --------------------------------------------------------------- zip entries: sizes capped
def _copy_agent(tmp_path: Path) -> Path:
    return af.copy_agent(pretrained_dir() / AGENT, tmp_path / "agent")


def test_an_entry_larger_than_the_cap_is_never_read(tmp_path, capsys):
    """policy.pth of 129 MiB (zeros: a 130 kB zip) is refused from the zip directory, naming the
    file, the entry and both sizes; so is one whose directory claims 3 GiB."""
    model = _copy_agent(tmp_path)
    size = MAX_ENTRY_BYTES + 2**20
    af.replace_entry(model, "policy.pth", size, zipfile.ZIP_DEFLATED)  # zeros, written in chunks
    assert model.stat().st_size < 2**20
    assert eval_main(["--env", ENV, "--policy", str(model), "--no-progress"]) == 2
    err = one_line(capsys, "hubev-eval")
    assert str(model) in err and "entry policy.pth" in err
    assert f"holds {size:,} bytes uncompressed, more than the {MAX_ENTRY_BYTES:,}" in err
    af.declare_size(model, "policy.pth", 3 * 2**30)
    with pytest.raises(ValueError, match=f"entry policy.pth holds {3 * 2**30:,} bytes"):
        read_description(model)
    assert eval_main(["--env", ENV, "--policy", str(model), "--no-progress", "--trust-pickle"]) == 2
    assert "entry policy.pth" in one_line(capsys, "hubev-eval")


def test_a_header_that_understates_an_entry_does_not_bypass_the_cap(tmp_path, capsys):
    """The directory says 1000 bytes, the entry inflates to 129 MiB: at most the declared bytes are
    decompressed, and zipfile's CRC check refuses what was cut short."""
    model = _copy_agent(tmp_path)
    af.replace_entry(model, "policy.pth", MAX_ENTRY_BYTES + 2**20, zipfile.ZIP_DEFLATED)
    af.declare_size(model, "policy.pth", 1000)
    assert eval_main(["--env", ENV, "--policy", str(model), "--no-progress"]) == 2
    err = one_line(capsys, "hubev-eval")
    assert str(model) in err and "policy.pth" in err


def test_a_torch_file_cannot_unpack_past_the_cap(tmp_path, capsys):
    """policy.pth is a zip of its own that torch inflates: a small member declaring 129 MiB inside
    it is refused before torch reads it."""
    import torch

    model = _copy_agent(tmp_path)
    buf = io.BytesIO()
    torch.save({"w": torch.zeros(4)}, buf)
    af.replace_entry(model, "policy.pth", af.torch_file_past_cap(buf.getvalue(), MAX_ENTRY_BYTES + 2**20))
    assert eval_main(["--env", ENV, "--policy", str(model), "--no-progress"]) == 2
    err = one_line(capsys, "hubev-eval")
    assert str(model) in err and "policy.pth (its members)" in err


# --------------------------------------------------------------- sidecars
def test_a_trusted_pickle_that_is_no_vecnormalize(tmp_path, capsys):
    model = _copy_agent(tmp_path)
    model.with_name("model_vecnormalize.json").unlink()
    legacy = model.with_name("model_vecnormalize.pkl")
    legacy.write_bytes(pickle.dumps([1, 2, 3]))
    assert eval_main(["--env", ENV, "--policy", str(model), "--no-progress", "--trust-pickle"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert "warning: unpickling" in lines[0] and len(lines) == 2
    assert str(legacy) in lines[1] and "holds a builtins.list, not a VecNormalize" in lines[1]


@pytest.mark.parametrize("sidecar, edit, match", list(af.SIDECAR_EDITS.values()), ids=list(af.SIDECAR_EDITS))
def test_a_sidecar_out_of_range_names_the_file(tmp_path, capsys, sidecar, edit, match):
    model = _copy_agent(tmp_path)
    path = model.with_name(sidecar)
    af.patch_json(path, edit)
    assert eval_main(["--env", ENV, "--policy", str(model), "--no-progress"]) == 2
    err = one_line(capsys, "hubev-eval")
    assert str(path) in err and match in err
    with pytest.raises(ValueError, match=match):
        from hubev_gym.tools.evaluation import make_env, policy_env_kwargs

        SB3Policy(model, make_env(ENV, **policy_env_kwargs(str(model))))
