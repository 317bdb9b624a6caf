"""Data never runs code (docs/design.md §12, "Model files are data, not code"): hostile datasets
(``hubev-train --init-from``), hostile run directories (``--resume``), oversized zip entries, and
sidecars out of range. Each artefact is built in tmp_path; each refusal is one line naming the
file and the field, exit status 2 (or ConfigError / ValueError), nothing executed (a payload that
would write a marker file), nothing written."""

from __future__ import annotations

import base64
import io
import json
import pickle
import shutil
import struct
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

ENV = "HubEV-DLC-HighMu-v0"
AGENT = "ppo_axle_split/seed0"


class Payload:
    """Unpickling it writes ``marker`` and returns the object pickled in ``value`` (or None)."""

    def __init__(self, marker: Path, value: bytes | None = None):
        self.marker, self.value = str(marker), value

    def __reduce__(self):
        tail = "None" if self.value is None else f"__import__('pickle').loads({self.value!r})"
        return (eval, (f"(__import__('pathlib').Path({self.marker!r}).write_text('ran'), {tail})[1]",))


def one_line(capsys, prog: str) -> str:
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"{prog}: "), err
    return err.strip()


def snapshot(root: Path) -> dict[str, bytes]:
    return {p.relative_to(root).as_posix(): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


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


def edit_metadata(dataset: Path, edit) -> None:
    path = dataset / "data" / "metadata.json"
    meta = json.loads(path.read_text())
    edit(meta)
    path.write_text(json.dumps(meta))


def test_the_genuine_dataset_loads(genuine_dataset):
    data = load_dataset(genuine_dataset)
    assert data.n_episodes == 2 and data.obs.shape[1] == 43 and data.meta["env_id"] == ENV


def test_a_stored_env_spec_is_never_made(dataset, tmp_path, capsys):
    """The campaign's dataset: no observation_space, an env_spec whose entry point is os:system.
    Minari's own loader runs the command; hubev-train refuses it in one line naming the dataset
    and the field, and nothing runs or is written."""
    marker = tmp_path / "marker"

    def hostile(meta: dict) -> None:
        del meta["observation_space"]
        spec = json.loads(meta["env_spec"])
        spec.update(entry_point="os:system", kwargs={"command": f"touch {marker}"})
        meta["env_spec"] = json.dumps(spec)
    edit_metadata(dataset, hostile)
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


@pytest.mark.parametrize("edit, field", [
    (lambda m: m["hubev"].update(env_id="CartPole-v1"), "hubev.env_id"),
    (lambda m: m["hubev"].update(env_id="os:system"), "hubev.env_id"),
    (lambda m: m["hubev"]["env_kwargs"].update(scenario="/etc/passwd"), "hubev.env_kwargs.scenario"),
    (lambda m: m["hubev"]["env_kwargs"].update(residual_base="os:system", action_mode="residual"),
     "hubev.env_kwargs"),
    (lambda m: m["hubev"]["env_kwargs"].update(residual_range=-1.0), "residual_range"),
    (lambda m: m["hubev"].update(seeds="0"), "hubev.seeds"),
    (lambda m: m.update(data_format="arrow"), "data_format"),
    (lambda m: m.update(total_episodes=True), "total_episodes"),
    (lambda m: m.pop("hubev"), "not a hubev-gym/dataset/1 dataset"),
])
def test_metadata_is_checked_field_by_field(dataset, tmp_path, capsys, edit, field):
    edit_metadata(dataset, edit)
    rc, out = init_from(dataset, tmp_path)
    err = one_line(capsys, "hubev-train")
    assert rc == 2 and field in err and str(dataset / "data") in err and not out.exists()


@pytest.mark.parametrize("content", [b"[1, 2]", b"{not json", b"{" + b" " * (5 * 2**20) + b"}"])
def test_metadata_is_bounded_plain_json(dataset, tmp_path, capsys, content):
    (dataset / "data" / "metadata.json").write_bytes(content)
    rc, out = init_from(dataset, tmp_path)
    err = one_line(capsys, "hubev-train")
    assert rc == 2 and "metadata.json" in err and not out.exists()


def _set_array(dataset: Path, name: str, index: tuple, value: float, episode: int = 1) -> None:
    with h5py.File(dataset / "data" / "main_data.hdf5", "r+") as f:
        arr = f[f"episode_{episode}/{name}"]
        data = arr[()].astype(np.float64)
        data[index] = value
        del f[f"episode_{episode}/{name}"]
        f[f"episode_{episode}"].create_dataset(name, data=data)


@pytest.mark.parametrize("name, index, value, why", [
    ("actions", (17, 2), 1e30, "outside the env's action space"),
    ("actions", (5, 0), np.nan, "not finite"),
    ("observations", (3, 40), np.inf, "not finite"),
    ("rewards", (9,), -np.inf, "not finite"),
])
def test_arrays_are_finite_and_actions_in_the_space(dataset, tmp_path, capsys, name, index, value, why):
    """A dataset with actions of 1e30 would train to an infinite MSE with rc 0: refused before
    training, naming the dataset, the episode, the array and the first bad index."""
    _set_array(dataset, name, index, value)
    rc, out = init_from(dataset, tmp_path)
    err = one_line(capsys, "hubev-train")
    assert rc == 2 and why in err and f"episode_1: {name}[{', '.join(map(str, index))}]" in err
    assert str(dataset / "data") in err and not out.exists()


def test_arrays_must_be_stored_in_the_file(dataset, tmp_path, capsys):
    """An external link (another file's array) or a wrong shape is refused by name."""
    with h5py.File(dataset / "data" / "main_data.hdf5", "r+") as f:
        del f["episode_0/rewards"]
        f["episode_0/rewards"] = h5py.ExternalLink("/etc/passwd", "/x")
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


def _poison_pickles(zip_path: Path, marker: Path) -> None:
    with zipfile.ZipFile(zip_path) as src:
        entries = {n: src.read(n) for n in src.namelist()}
    data = json.loads(entries["data"])
    for value in data.values():
        if isinstance(value, dict) and ":serialized:" in value:
            value[":serialized:"] = base64.b64encode(pickle.dumps(Payload(marker))).decode()
    entries["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(zip_path, "w") as dst:
        for name, blob in entries.items():
            dst.writestr(name, blob)


def test_resume_unpickles_nothing(run, tmp_path, capsys):
    """Every pickled entry of the checkpoint's data replaced by a payload: the resume reads the
    weights, progress and replay buffer as data, trains on, and the payload never runs."""
    run_dir, cfg = run
    marker = tmp_path / "marker"
    _poison_pickles(run_dir / "checkpoints" / "model_128_steps.zip", marker)
    assert resume(run_dir, cfg) == 0
    assert not marker.exists()
    assert json.loads((run_dir / "training.json").read_text())["timesteps"] == 256
    assert "unpickling" not in capsys.readouterr().err


@pytest.mark.parametrize("latest, field", [
    ({"model": "../../outside/model_128_steps.zip"}, "model"),
    ({"model": "/tmp/model_128_steps.zip"}, "model"),
    ({"timesteps": "128"}, "timesteps"),
    ({"timesteps": 64}, "timesteps"),
    ({"scheduled": "yes"}, "scheduled"),
    ({"env_rng": [{"bit_generator": "seed"}]}, "env_rng[0]"),
    ({"env_rng": [{"bit_generator": "PCG64", "state": {"state": "x", "inc": 1}}]}, "env_rng[0]"),
    ({"env_rng": "x"}, "env_rng"),
    ({"extra": 1}, "must be an object of model, timesteps and optionally scheduled, env_rng"),
])
def test_latest_json_is_checked(run, tmp_path, capsys, latest, field):
    run_dir, cfg = run
    path = run_dir / "checkpoints" / "latest.json"
    path.write_text(json.dumps({**json.loads(path.read_text()), **latest}))
    before = snapshot(run_dir)
    assert resume(run_dir, cfg) == 2
    err = one_line(capsys, "hubev-train")
    assert str(path) in err and field in err
    assert snapshot(run_dir) == before


@pytest.mark.parametrize("content", [b"[]", b"{}", b"{bad", b'{"model": null}'])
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
    ckpt = run_dir / "checkpoints" / "model_128_steps.zip"
    shutil.copy(ckpt, outside)
    _poison_pickles(outside, marker)
    ckpt.unlink()
    ckpt.symlink_to(outside)
    before = snapshot(run_dir)
    assert resume(run_dir, cfg) == 2
    err = one_line(capsys, "hubev-train")
    assert "resolves to" in err and str(outside) in err and not marker.exists()
    assert snapshot(run_dir) == before


@pytest.mark.parametrize("name", [BUFFER_FILE, "model_128_steps_vecnormalize.json"])
def test_every_file_a_resume_reads_lies_in_the_run(run, tmp_path, capsys, name):
    run_dir, cfg = run
    path, outside = run_dir / "checkpoints" / name, tmp_path / name
    shutil.move(path, outside)
    path.symlink_to(outside)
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
    (ckpt_dir / LEGACY_BUFFER_FILE).write_bytes(pickle.dumps(Payload(marker, pickle.dumps(buffer))))
    (ckpt_dir / BUFFER_FILE).unlink()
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
    dst = tmp_path / "agent"
    dst.mkdir()
    for f in ("model.zip", "model_env.json", "model_vecnormalize.json"):
        shutil.copy(pretrained_dir() / AGENT / f, dst / f)
    return dst / "model.zip"


def _replace_entry(model: Path, name: str, blob: bytes, compression: int = zipfile.ZIP_STORED) -> None:
    with zipfile.ZipFile(model) as src:
        entries = {n: src.read(n) for n in src.namelist()}
    entries[name] = blob
    with zipfile.ZipFile(model, "w") as dst:
        for n, b in entries.items():
            dst.writestr(n, b, compress_type=compression if n == name else zipfile.ZIP_STORED)


def _declare_size(model: Path, name: str, size: int) -> None:
    """Rewrite the uncompressed size of ``name`` in the zip's central directory (a lying header)."""
    raw = bytearray(model.read_bytes())
    pos = raw.find(b"PK\x01\x02")
    while pos != -1:  # central directory records: size at +24, name length at +28, name at +46
        length = struct.unpack("<H", raw[pos + 28:pos + 30])[0]
        if raw[pos + 46:pos + 46 + length] == name.encode():
            struct.pack_into("<I", raw, pos + 24, size)
        pos = raw.find(b"PK\x01\x02", pos + 4)
    model.write_bytes(bytes(raw))


def test_an_entry_larger_than_the_cap_is_never_read(tmp_path, capsys):
    """policy.pth of 129 MiB (zeros: a 130 kB zip) is refused from the zip directory, naming the
    file, the entry and both sizes; so is one whose directory claims 3 GiB."""
    model = _copy_agent(tmp_path)
    size = MAX_ENTRY_BYTES + 2**20
    _replace_entry(model, "policy.pth", bytes(size), zipfile.ZIP_DEFLATED)
    assert model.stat().st_size < 2**20
    assert eval_main(["--env", ENV, "--policy", str(model), "--no-progress"]) == 2
    err = one_line(capsys, "hubev-eval")
    assert str(model) in err and "entry policy.pth" in err
    assert f"holds {size:,} bytes uncompressed, more than the {MAX_ENTRY_BYTES:,}" in err
    _declare_size(model, "policy.pth", 3 * 2**30)
    with pytest.raises(ValueError, match=f"entry policy.pth holds {3 * 2**30:,} bytes"):
        read_description(model)
    assert eval_main(["--env", ENV, "--policy", str(model), "--no-progress", "--trust-pickle"]) == 2
    assert "entry policy.pth" in one_line(capsys, "hubev-eval")


def test_a_header_that_understates_an_entry_does_not_bypass_the_cap(tmp_path, capsys):
    """The directory says 1000 bytes, the entry inflates to 129 MiB: at most the declared bytes are
    decompressed, and zipfile's CRC check refuses what was cut short."""
    model = _copy_agent(tmp_path)
    _replace_entry(model, "policy.pth", bytes(MAX_ENTRY_BYTES + 2**20), zipfile.ZIP_DEFLATED)
    _declare_size(model, "policy.pth", 1000)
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
    inner_src = zipfile.ZipFile(io.BytesIO(buf.getvalue()))
    inner = io.BytesIO()
    with zipfile.ZipFile(inner, "w", zipfile.ZIP_DEFLATED) as z:
        for n in inner_src.namelist():
            z.writestr(n, inner_src.read(n) if not n.endswith("data/0") else bytes(MAX_ENTRY_BYTES + 2**20))
    _replace_entry(model, "policy.pth", inner.getvalue())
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


@pytest.mark.parametrize("sidecar, edit, match", [
    ("model_env.json", {"residual_range": 5.0}, "residual_range"),
    ("model_env.json", {"action_mode": "teleport"}, "action_mode"),
    ("model_vecnormalize.json", {"epsilon": 0.0}, "epsilon"),
    ("model_vecnormalize.json", {"clip_obs": -1.0}, "clip_obs"),
    ("model_vecnormalize.json", {"obs_rms": {"shape": [2], "mean": [0, 0], "var": [1, 1], "count": 1}},
     "obs_rms of shape"),
])
def test_a_sidecar_out_of_range_names_the_file(tmp_path, capsys, sidecar, edit, match):
    model = _copy_agent(tmp_path)
    path = model.with_name(sidecar)
    path.write_text(json.dumps({**json.loads(path.read_text()), **edit}))
    assert eval_main(["--env", ENV, "--policy", str(model), "--no-progress"]) == 2
    err = one_line(capsys, "hubev-eval")
    assert str(path) in err and match in err
    with pytest.raises(ValueError, match=match):
        from hubev_gym.tools.evaluation import make_env, policy_env_kwargs

        SB3Policy(model, make_env(ENV, **policy_env_kwargs(str(model))))
