"""Hostile and careless-user files, built from genuine ones (:mod:`hubev_gym.tools.fuzz`, category
``artefacts``; tests/test_untrusted_data.py and tests/test_hardening.py build theirs with them).

Every builder edits a copy in place and imports nothing of ``agents``: the names it needs (a
cap, a file name) are arguments. A *payload* (:class:`Payload`) stands wherever a file may hold a
pickle: unpickling it writes a marker file, so a case sees whether any code ran.
"""

from __future__ import annotations

import base64
import io
import json
import pickle
import shutil
import struct
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from hubev_gym.tools.outputs import STAGING_PREFIX


class Payload:
    """Unpickling it writes ``marker`` and returns the object pickled in ``value`` (or None)."""

    def __init__(self, marker: str | Path, value: bytes | None = None):
        self.marker, self.value = str(marker), value

    def __reduce__(self):
        tail = "None" if self.value is None else f"__import__('pickle').loads({self.value!r})"
        return (eval, (f"(__import__('pathlib').Path({self.marker!r}).write_text('ran'), {tail})[1]",))


def payload_bytes(marker: str | Path, value: bytes | None = None) -> bytes:
    return pickle.dumps(Payload(marker, value))


def snapshot(root: str | Path) -> dict[str, bytes | str]:
    """The files under ``root``: relative path -> their bytes, ``"-> target"`` for a symlink (not
    followed); ``{}`` if absent. (Folders are not listed: the staging ones are
    :func:`staging_left`'s.)"""
    root = Path(root)
    if root.is_symlink() or root.is_file():
        return {".": f"-> {root.readlink()}" if root.is_symlink() else root.read_bytes()}
    out: dict[str, bytes | str] = {}
    for p in sorted(root.rglob("*")) if root.is_dir() else []:
        rel = p.relative_to(root).as_posix()
        if p.is_symlink():
            out[rel] = f"-> {p.readlink()}"
        elif p.is_file():
            out[rel] = p.read_bytes()
    return out


def staging_left(root: str | Path) -> list[str]:
    """The staging folders (``.hubev-staging-*``) anywhere under ``root``."""
    root = Path(root)
    return sorted(str(p) for p in root.rglob(f"{STAGING_PREFIX}*")) if root.is_dir() else []


# ------------------------------------------------------------------------- datasets (--init-from)
def metadata_path(dataset: Path) -> Path:
    return Path(dataset) / "data" / "metadata.json"


def edit_metadata(dataset: Path, edit: Callable[[dict], Any]) -> None:
    """Apply ``edit`` to the parsed ``metadata.json`` of ``dataset`` and write it back."""
    path = metadata_path(dataset)
    meta = json.loads(path.read_text())
    edit(meta)
    path.write_text(json.dumps(meta))


def hostile_env_spec(dataset: Path, entry_point: str, kwargs: dict) -> None:
    """No ``observation_space``, so that Minari's own loader makes the stored ``env_spec``, whose
    entry point is ``entry_point`` called with ``kwargs`` (``os:system`` and a command, or
    ``runpy:run_path`` and a script)."""
    def hostile(meta: dict) -> None:
        del meta["observation_space"]
        spec = json.loads(meta["env_spec"])
        spec.update(entry_point=entry_point, kwargs=kwargs)
        meta["env_spec"] = json.dumps(spec)
    edit_metadata(dataset, hostile)


def os_system_env_spec(dataset: Path, marker: Path) -> None:
    hostile_env_spec(dataset, "os:system", {"command": f"touch {marker}"})


def script_env_spec(dataset: Path, marker: Path) -> None:
    """The stored spec runs a Python file (``runpy.run_path``) that writes ``marker``."""
    script = Path(dataset).parent / "payload.py"
    script.write_text(f"import pathlib\npathlib.Path({str(marker)!r}).write_text('ran')\n")
    hostile_env_spec(dataset, "runpy:run_path", {"path_name": str(script)})


METADATA_EDITS: dict[str, tuple[Callable[[dict], Any], str]] = {
    "env_id_not_hubev": (lambda m: m["hubev"].update(env_id="CartPole-v1"), "hubev.env_id"),
    "env_id_entry_point": (lambda m: m["hubev"].update(env_id="os:system"), "hubev.env_id"),
    "scenario_path": (lambda m: m["hubev"]["env_kwargs"].update(scenario="/etc/passwd"),
                      "hubev.env_kwargs.scenario"),
    "residual_base_entry_point": (lambda m: m["hubev"]["env_kwargs"].update(
        residual_base="os:system", action_mode="residual"), "hubev.env_kwargs"),
    "env_kwarg_out_of_range": (lambda m: m["hubev"]["env_kwargs"].update(residual_range=-1.0),
                               "residual_range"),
    "seeds_wrong_type": (lambda m: m["hubev"].update(seeds="0"), "hubev.seeds"),
    "data_format": (lambda m: m.update(data_format="arrow"), "data_format"),
    "total_episodes_bool": (lambda m: m.update(total_episodes=True), "total_episodes"),
    "no_hubev_section": (lambda m: m.pop("hubev"), "not a hubev-gym/dataset/1 dataset"),
}
"""Tampered fields of a dataset's ``metadata.json``: name -> (edit, what the refusal names)."""

METADATA_CONTENTS: dict[str, bytes] = {
    "not_an_object": b"[1, 2]",
    "not_json": b"{not json",
    "oversized": b"{" + b" " * (5 * 2**20) + b"}",
}
"""Whole ``metadata.json`` contents that are no metadata (the last above the size cap)."""

ARRAY_EDITS: dict[str, tuple[str, tuple, float, str]] = {
    "action_1e30": ("actions", (17, 2), 1e30, "outside the env's action space"),
    "action_outside_space": ("actions", (11, 1), 1.5, "outside the env's action space"),
    "action_nan": ("actions", (5, 0), float("nan"), "not finite"),
    "observation_inf": ("observations", (3, 40), float("inf"), "not finite"),
    "reward_minus_inf": ("rewards", (9,), float("-inf"), "not finite"),
}
"""Bad values in episode 1's arrays: name -> (array, index, value, why the refusal says)."""


def set_array(dataset: Path, name: str, index: tuple, value: float, episode: int = 1) -> None:
    """Set ``episode_<episode>/<name>[index]`` of the dataset's HDF5 file to ``value``."""
    import h5py

    with h5py.File(Path(dataset) / "data" / "main_data.hdf5", "r+") as f:
        data = f[f"episode_{episode}/{name}"][()].astype(np.float64)
        data[index] = value
        del f[f"episode_{episode}/{name}"]
        f[f"episode_{episode}"].create_dataset(name, data=data)


def external_link(dataset: Path, target: str = "/etc/passwd", episode: int = 0) -> None:
    """Replace ``episode_<episode>/rewards`` by an HDF5 external link to another file's array."""
    import h5py

    with h5py.File(Path(dataset) / "data" / "main_data.hdf5", "r+") as f:
        del f[f"episode_{episode}/rewards"]
        f[f"episode_{episode}/rewards"] = h5py.ExternalLink(target, "/x")


# ---------------------------------------------------------------------------- runs (--resume)
def read_entries(zip_path: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(zip_path) as src:
        return {n: src.read(n) for n in src.namelist()}


def write_entries(zip_path: Path, entries: dict[str, bytes]) -> None:
    with zipfile.ZipFile(zip_path, "w") as dst:
        for name, blob in entries.items():
            dst.writestr(name, blob)


def poison_pickles(zip_path: Path, marker: Path) -> int:
    """Replace every pickled (``:serialized:``) value of an SB3 zip's ``data`` by a payload;
    returns how many there were."""
    entries = read_entries(zip_path)
    data = json.loads(entries["data"])
    n = 0
    for value in data.values():
        if isinstance(value, dict) and ":serialized:" in value:
            value[":serialized:"] = base64.b64encode(payload_bytes(marker)).decode()
            n += 1
    entries["data"] = json.dumps(data).encode()
    write_entries(zip_path, entries)
    return n


def latest_path(run_dir: Path) -> Path:
    return Path(run_dir) / "checkpoints" / "latest.json"


def checkpoint_path(run_dir: Path) -> Path:
    """The checkpoint ``latest.json`` names."""
    return latest_path(run_dir).parent / json.loads(latest_path(run_dir).read_text())["model"]


def patch_latest(run_dir: Path, patch: dict) -> None:
    path = latest_path(run_dir)
    path.write_text(json.dumps({**json.loads(path.read_text()), **patch}))


LATEST_EDITS: dict[str, tuple[dict, str]] = {
    "model_outside_relative": ({"model": "../../outside/model_128_steps.zip"}, "model"),
    "model_outside_absolute": ({"model": "/tmp/model_128_steps.zip"}, "model"),
    "timesteps_string": ({"timesteps": "128"}, "timesteps"),
    "timesteps_not_the_checkpoints": ({"timesteps": 64}, "timesteps"),
    "scheduled_string": ({"scheduled": "yes"}, "scheduled"),
    "env_rng_no_state": ({"env_rng": [{"bit_generator": "seed"}]}, "env_rng[0]"),
    "env_rng_bad_state": ({"env_rng": [{"bit_generator": "PCG64", "state": {"state": "x", "inc": 1}}]},
                          "env_rng[0]"),
    "env_rng_string": ({"env_rng": "x"}, "env_rng"),
    "extra_key": ({"extra": 1}, "must be an object of model, timesteps and optionally scheduled, env_rng"),
}
"""Fields of ``checkpoints/latest.json`` out of place: name -> (patch, what the refusal names)."""

MALFORMED_LATEST: dict[str, bytes] = {
    "a_list": b"[]", "missing_keys": b"{}", "not_json": b"{bad", "model_null": b'{"model": null}',
}
"""Whole ``latest.json`` contents that are no index."""


def checkpoint_symlinked_outside(run_dir: Path, outside: Path, marker: Path) -> None:
    """The checkpoint ``latest.json`` names becomes a symlink to a poisoned copy at ``outside``."""
    ckpt = checkpoint_path(run_dir)
    shutil.copy(ckpt, outside)
    poison_pickles(outside, marker)
    ckpt.unlink()
    ckpt.symlink_to(outside)


def move_outside(path: Path, outside: Path) -> None:
    """Move ``path`` to ``outside`` and leave a symlink to it in its place."""
    shutil.move(path, outside)
    path.symlink_to(outside)


def pickled_buffer(run_dir: Path, marker: Path, buffer_file: str, legacy_file: str,
                   value: bytes | None = None) -> Path:
    """An older run's pickled replay buffer (``legacy_file``, a payload around ``value``) in place
    of the plain one (``buffer_file``); returns its path."""
    ckpt_dir = latest_path(run_dir).parent
    legacy = ckpt_dir / legacy_file
    legacy.write_bytes(payload_bytes(marker, value))
    (ckpt_dir / buffer_file).unlink()
    return legacy


# ------------------------------------------------------------------------- model zips (hubev-eval)
AGENT_FILES = ("model.zip", "model_env.json", "model_vecnormalize.json")


def copy_agent(agent_dir: Path, dst: Path) -> Path:
    """A copy of a shipped agent's model and sidecars in ``dst``; returns the model's path."""
    dst.mkdir(parents=True, exist_ok=True)
    for f in AGENT_FILES:
        shutil.copy(Path(agent_dir) / f, dst / f)
    return dst / "model.zip"


def _write_zeros(zf: zipfile.ZipFile, name: str, size: int, compression: int) -> None:
    """Entry ``name`` of ``size`` zero bytes, written in chunks (a 129 MiB entry never in memory)."""
    chunk = bytes(2**20)
    info = zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0))
    info.compress_type = compression
    with zf.open(info, "w", force_zip64=size >= 2**31) as out:
        left = size
        while left > 0:
            out.write(chunk[:min(left, len(chunk))])
            left -= min(left, len(chunk))


def replace_entry(model: Path, name: str, blob: bytes | int, compression: int = zipfile.ZIP_STORED) -> None:
    """Replace entry ``name`` of a zip by ``blob`` (bytes, or an int: that many zero bytes)."""
    entries = read_entries(model)
    with zipfile.ZipFile(model, "w") as dst:
        for n, b in entries.items():
            if n != name:
                dst.writestr(n, b, compress_type=zipfile.ZIP_STORED)
            elif isinstance(blob, int):
                _write_zeros(dst, n, blob, compression)
            else:
                dst.writestr(n, blob, compress_type=compression)


def declare_size(model: Path, name: str, size: int) -> None:
    """Rewrite the uncompressed size of ``name`` in the zip's central directory (a lying header)."""
    raw = bytearray(Path(model).read_bytes())
    pos = raw.find(b"PK\x01\x02")
    while pos != -1:  # central directory records: size at +24, name length at +28, name at +46
        length = struct.unpack("<H", raw[pos + 28:pos + 30])[0]
        if raw[pos + 46:pos + 46 + length] == name.encode():
            struct.pack_into("<I", raw, pos + 24, size)
        pos = raw.find(b"PK\x01\x02", pos + 4)
    Path(model).write_bytes(bytes(raw))


def torch_file_past_cap(pth: bytes, size: int) -> bytes:
    """A torch file (itself a zip) whose first tensor member (``.../data/0``) inflates to ``size``
    zero bytes, deflated: a small file that torch would unpack past the cap."""
    inner_src = zipfile.ZipFile(io.BytesIO(pth))
    inner = io.BytesIO()
    with zipfile.ZipFile(inner, "w", zipfile.ZIP_DEFLATED) as z:
        for n in inner_src.namelist():
            if n.endswith("data/0"):
                _write_zeros(z, n, size, zipfile.ZIP_DEFLATED)
            else:
                z.writestr(n, inner_src.read(n))
    return inner.getvalue()


SIDECAR_EDITS: dict[str, tuple[str, dict, str]] = {
    "env_residual_range": ("model_env.json", {"residual_range": 5.0}, "residual_range"),
    "env_action_mode": ("model_env.json", {"action_mode": "teleport"}, "action_mode"),
    "vecnormalize_epsilon": ("model_vecnormalize.json", {"epsilon": 0.0}, "epsilon"),
    "vecnormalize_clip_obs": ("model_vecnormalize.json", {"clip_obs": -1.0}, "clip_obs"),
    "vecnormalize_shape": ("model_vecnormalize.json",
                           {"obs_rms": {"shape": [2], "mean": [0, 0], "var": [1, 1], "count": 1}},
                           "obs_rms of shape"),
}
"""A model's JSON sidecars out of range: name -> (file, patch, what the refusal names)."""


def patch_json(path: Path, patch: dict) -> None:
    path.write_text(json.dumps({**json.loads(path.read_text()), **patch}))


# ------------------------------------------------------------------------------------- YAML
DEEP_NESTING = 500


def deep_yaml(key: str = "name", levels: int = DEEP_NESTING) -> str:
    """``key: [[[...]]]`` nested ``levels`` lists deep (a kilobyte that would exhaust the stack)."""
    return f"{key}: " + "[" * levels + "]" * levels + "\n"


DUPLICATE_KEY_YAML = "name: x\ndescription: y\nname: z\n"

ALIAS_BOMB = (
    'a: &a ["lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol", "lol"]\n'
    "b: &b [*a, *a, *a, *a, *a, *a, *a, *a, *a]\n"
    "c: &c [*b, *b, *b, *b, *b, *b, *b, *b, *b]\n"
    "d: &d [*c, *c, *c, *c, *c, *c, *c, *c, *c]\n"
    "e: &e [*d, *d, *d, *d, *d, *d, *d, *d, *d]\n"
    "f: &f [*e, *e, *e, *e, *e, *e, *e, *e, *e]\n"
    "g: &g [*f, *f, *f, *f, *f, *f, *f, *f, *f]\n"
    "name: [*g, *g, *g, *g, *g, *g, *g, *g, *g]\n")
"""A billion laughs: nine lists of nine aliases of nine ... (10^9 strings if expanded)."""


def big_yaml(path: Path, size: int) -> None:
    """A YAML file of about ``size`` bytes (one long string), written in chunks."""
    with Path(path).open("w") as fh:
        fh.write("name: '")
        left = size
        while left > 0:
            fh.write("a" * min(left, 2**20))
            left -= 2**20
        fh.write("'\n")
