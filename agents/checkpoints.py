"""A run's checkpoints read as data: ``latest.json`` checked, and the model, its replay buffer and
statistics restored without unpickling anything.

``checkpoints/latest.json`` (:func:`read_latest`) names the newest checkpoint. It is read as plain
JSON of at most :data:`MAX_LATEST_BYTES` and checked: the keys ``model`` (a file name
``model_<N>_steps.zip``) and ``timesteps`` (= N), optionally ``scheduled`` (true / false, default
true) and ``env_rng`` (null or one NumPy bit-generator state per training env, of the generators
in :data:`BIT_GENERATORS`), and no other.
Every file a resume reads — the checkpoint, its statistics, the replay buffer — must resolve,
symlinks followed, to a file inside the checkpoint directory (:func:`inside`).

**Resuming unpickles nothing** (:func:`restore_checkpoint`): the model is made afresh from the
run's config (its hyper-parameters, schedules, noise and policy classes), then gets from the
checkpoint zip its weights and optimiser states (``*.pth`` with ``torch.load(weights_only=True)``,
:func:`agents.model_files.load_tensors`, sizes capped) and, from the plain fields of its ``data``
JSON, the progress SB3's ``load`` would restore: ``num_timesteps``, ``_n_updates``,
``_episode_num`` and ``learning_starts`` (0 after a warm start). A plain hyper-parameter of the
checkpoint that differs from the config's (``gamma``, ``batch_size``, ``seed`` ...) or a policy
that is not the config's refuses the resume in one line: the run continues only as it was
configured. What is not restored: SB3's window of recent episode returns (its logs' ``rollout/*``
start afresh) and an Ornstein-Uhlenbeck noise's state (it restarts, as at an episode's end).

The replay buffer is written as plain arrays (:func:`save_replay_buffer`, ``replay_buffer.npz``:
the filled rows of ``observations``, ``next_observations``, ``actions``, ``rewards``, ``dones``,
``timeouts``, and ``pos``, ``full``) and read back header first (:func:`load_replay_buffer`: each
array's dtype and shape must be the config's buffer's, before its bytes are read). What only a
pickle holds — the ``replay_buffer.pkl`` or ``*_vecnormalize.pkl`` of an older run — is unpickled
only with ``--trust-pickle`` (a warning first) and refused in one line without it.
"""

from __future__ import annotations

import io
import json
import re
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from agents.model_files import (
    check_zip,
    load_tensors,
    needs_trust,
    one_line_text,
    policy_description,
    read_entry,
)
from hubev_gym.config import ConfigError
from hubev_gym.config.json_file import read_json

LATEST_FILE = "latest.json"
BUFFER_FILE = "replay_buffer.npz"
LEGACY_BUFFER_FILE = "replay_buffer.pkl"
MAX_LATEST_BYTES = 2**20
LATEST_KEYS = ("model", "timesteps", "scheduled", "env_rng")
BIT_GENERATORS = ("PCG64", "PCG64DXSM", "MT19937", "Philox", "SFC64")
"""The NumPy bit generators an ``env_rng`` state may name (Gymnasium seeds PCG64)."""
CHECKPOINT_NAME = re.compile(r"^model_(\d{1,18})_steps\.zip$")
BUFFER_ARRAYS = ("observations", "next_observations", "actions", "rewards", "dones", "timeouts")
PROGRESS = ("num_timesteps", "_n_updates", "_episode_num", "learning_starts")
"""What the checkpoint's ``data`` gives the fresh model: the run's progress (and its
``learning_starts``, which a warm start sets to 0)."""
NOT_COMPARED = frozenset({"verbose", "tensorboard_log", "n_envs", "start_time", "device"})
"""Plain fields of ``data`` that may differ from the config's (logging, the envs' count)."""
NPY_HEADER_BYTES = 4096


def _bad(path: Path, field: str, why: str) -> ConfigError:
    return ConfigError(f"{path}: {field}: {why}")


def inside(directory: Path, path: Path, what: str) -> Path:
    """``path`` resolved (symlinks followed); ConfigError unless it is a file in ``directory``."""
    root = Path(directory).resolve()
    try:
        real = Path(path).resolve(strict=True)
    except (OSError, RuntimeError) as exc:
        raise ConfigError(f"{path}: {what}: cannot be read ({exc})") from exc
    if real.parent != root or not real.is_file():
        raise ConfigError(f"{path}: {what} resolves to {real}, not a file in {root}: a run's checkpoint "
                          "files must lie in its checkpoint directory")
    return real


def _check_rng(path: Path, states: Any) -> None:
    from agents.vec_env import generator_from_state

    if states is None:
        return
    if not isinstance(states, list) or not 0 < len(states) <= 4096:
        raise _bad(path, "env_rng", "must be null or a list of generator states, one per training env")
    for i, state in enumerate(states):
        if not isinstance(state, dict) or state.get("bit_generator") not in BIT_GENERATORS:
            raise _bad(path, f"env_rng[{i}]", f"not a bit-generator state of {', '.join(BIT_GENERATORS)}")
        try:
            generator_from_state(state)
        except (TypeError, ValueError, KeyError, OverflowError) as exc:
            raise _bad(path, f"env_rng[{i}]", f"not a {state['bit_generator']} state ({exc})") from exc


def read_latest(directory: Path) -> dict | None:
    """``latest.json`` of a checkpoint directory, checked (module docstring); ``None`` if there is
    none; ConfigError naming the file and the field otherwise."""
    path = Path(directory) / LATEST_FILE
    if not path.is_file():
        return None
    latest = read_json(path, MAX_LATEST_BYTES, "a checkpoint index")
    if (not isinstance(latest, dict) or not {"model", "timesteps"} <= set(latest)
            or not set(latest) <= set(LATEST_KEYS)):
        keys = sorted(latest) if isinstance(latest, dict) else type(latest).__name__
        raise ConfigError(f"{path}: must be an object of model, timesteps and optionally scheduled, "
                          f"env_rng (holds {keys})")
    latest = {"scheduled": True, "env_rng": None, **latest}  # an older run's index has only the first two
    model, steps = latest["model"], latest["timesteps"]
    match = CHECKPOINT_NAME.match(model) if isinstance(model, str) else None
    if match is None:
        raise _bad(path, "model", f"{str(model)[:80]!r} is not a checkpoint file name model_<N>_steps.zip")
    if isinstance(steps, bool) or not isinstance(steps, int) or steps != int(match.group(1)):
        raise _bad(path, "timesteps", f"{str(steps)[:40]} is not the N of {model}")
    if not isinstance(latest["scheduled"], bool):
        raise _bad(path, "scheduled", "must be true or false")
    _check_rng(path, latest["env_rng"])
    return latest


# ---------------------------------------------------------------- the model
def _plain(value: Any) -> Any:
    """``value`` as JSON would give it back, or a marker for what JSON cannot hold."""
    try:
        return json.loads(json.dumps(value))
    except (TypeError, ValueError):
        return NotImplemented


def _progress(model: Any, path: Path, data: dict, steps: int) -> dict:
    out = {}
    for key in (k for k in PROGRESS if k in vars(model)):  # PPO has no learning_starts
        value = data.get(key)
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise _bad(path, f"data.{key}", f"{str(value)[:40]}: must be an integer >= 0")
        out[key] = value
    if out["num_timesteps"] != steps:
        raise _bad(path, "data.num_timesteps", f"{out['num_timesteps']} but latest.json says {steps}")
    return out


def _check_config(model: Any, path: Path, data: dict, archive: zipfile.ZipFile) -> None:
    """Refuse a checkpoint whose plain hyper-parameters or policy are not the fresh model's."""
    ours = vars(model)
    for key, theirs in data.items():
        if key.startswith("_") or key in NOT_COMPARED or key in PROGRESS or key not in ours:
            continue
        if isinstance(theirs, dict) and ":serialized:" in theirs:
            continue  # a pickled value (a schedule, a class): the config's is used
        mine = _plain(ours[key])
        if mine is not NotImplemented and mine != theirs:
            raise ConfigError(f"{path}: the checkpoint was trained with {key} = {str(theirs)[:60]}, the "
                              f"config gives {str(mine)[:60]}: resume with the run's own config "
                              "(its config.yaml) and --seed")
    if "hubev_policy.json" in archive.namelist():
        try:
            desc = json.loads(read_entry(archive, "hubev_policy.json", path))
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise _bad(path, "hubev_policy.json", f"not valid JSON ({exc})") from exc
        try:
            mine = policy_description(model)
        except ValueError:
            return  # a policy only SB3's pickle describes: the weights' shapes are checked
        for key in ("algorithm", "policy_kwargs"):
            if not isinstance(desc, dict) or _plain(mine[key]) != desc.get(key):
                theirs = desc.get(key) if isinstance(desc, dict) else desc
                raise ConfigError(f"{path}: the checkpoint's {key} {str(theirs)[:80]} is not the config's "
                                  f"{str(_plain(mine[key]))[:80]}: resume with the run's own config")


def _set_tensors(model: Any, path: Path, tensors: dict) -> None:
    """Weights and optimiser states (names exactly the model's), then the saved variables
    (SAC's entropy coefficient: names the model has, tensors of its shapes)."""
    import torch

    variables = tensors.pop("pytorch_variables", None) or {}
    expected = set(model.get_parameters())
    if set(tensors) != expected:
        raise ConfigError(f"{path}: holds the state of {sorted(tensors)}, the config's "
                          f"{type(model).__name__} has {sorted(expected)}")
    try:
        model.set_parameters(tensors, exact_match=True, device="cpu")
    except (RuntimeError, ValueError, KeyError, TypeError) as exc:
        raise ConfigError(f"{path}: its weights do not fit the config's {type(model).__name__} "
                          f"({one_line_text(exc)})") from exc
    if not isinstance(variables, dict):
        raise _bad(path, "pytorch_variables.pth", "must hold a dict of tensors")
    for name, value in variables.items():
        current = getattr(model, name, None) if name in ("log_ent_coef", "ent_coef_tensor") else None
        if not (isinstance(current, torch.Tensor) and isinstance(value, torch.Tensor)
                and value.shape == current.shape):
            raise _bad(path, "pytorch_variables.pth", f"{str(name)[:40]} is not a variable of the config's "
                       f"{type(model).__name__}")
        current.data = value.data.to(current.dtype)


def restore_checkpoint(model: Any, path: Path, steps: int) -> None:
    """Give the fresh ``model`` (made from the run's config) the checkpoint's state (module
    docstring): ConfigError naming the file for anything that does not fit."""
    try:
        with zipfile.ZipFile(path) as archive:
            check_zip(archive, path)
            try:
                data = json.loads(read_entry(archive, "data", path))
            except (UnicodeDecodeError, json.JSONDecodeError) as exc:
                raise _bad(path, "data", f"not valid JSON ({exc})") from exc
            if not isinstance(data, dict):
                raise _bad(path, "data", "not a JSON object")
            progress = _progress(model, path, data, steps)
            _check_config(model, path, data, archive)
            tensors = {name[:-len(".pth")]: load_tensors(archive, name, path)
                       for name in archive.namelist() if name.endswith(".pth")}
    except zipfile.BadZipFile as exc:
        raise ConfigError(f"{path}: not a zip file ({exc})") from exc
    _set_tensors(model, path, tensors)
    vars(model).update(progress)  # as SB3's load restores its attributes
    if getattr(model, "use_sde", False):
        model.policy.reset_noise()


# ---------------------------------------------------------------- the replay buffer
def save_replay_buffer(buffer: Any, path: Path) -> bool:
    """Write the filled rows of an SB3 ``ReplayBuffer`` as plain arrays (module docstring) to
    ``path`` (via a temporary name); False (nothing written) for another buffer class."""
    from stable_baselines3.common.buffers import ReplayBuffer

    if type(buffer) is not ReplayBuffer:
        return False
    rows = buffer.buffer_size if buffer.full or buffer.optimize_memory_usage else buffer.pos
    arrays = {name: getattr(buffer, name)[:rows] for name in BUFFER_ARRAYS
              if getattr(buffer, name, None) is not None}
    arrays["pos"], arrays["full"] = np.asarray(buffer.pos, np.int64), np.asarray(buffer.full, bool)
    tmp = path.with_name(f".{path.name}.tmp")
    with tmp.open("wb") as fh:
        np.savez(fh, **arrays)
    tmp.replace(path)
    return True


def _read_npy(blob: bytes, path: Path, name: str, dtype: np.dtype, shape: tuple) -> np.ndarray:
    """A ``.npy`` member whose header must say ``dtype`` and ``shape`` (checked before the data)."""
    from numpy.lib import format as npy

    fh = io.BytesIO(blob)
    try:
        version = npy.read_magic(fh)
        read = npy.read_array_header_1_0 if version == (1, 0) else npy.read_array_header_2_0
        got_shape, fortran, got_dtype = read(fh)
    except ValueError as exc:
        raise _bad(path, name, f"not a .npy array ({exc})") from exc
    if got_dtype != dtype or tuple(got_shape) != shape or fortran:
        raise _bad(path, name, f"{got_dtype} of shape {tuple(got_shape)}, the config's buffer holds {dtype} "
                   f"of shape {shape}")
    data = blob[fh.tell():]
    if len(data) != dtype.itemsize * int(np.prod(shape)):
        raise _bad(path, name, f"{len(data):,} bytes of data for {shape}")
    return np.frombuffer(data, dtype).reshape(shape)


def _buffer_rows(path: Path, archive: zipfile.ZipFile, buffer: Any) -> tuple[int, bool, int]:
    """(pos, full, rows saved) of a plain buffer file, checked against ``buffer``'s size."""
    pos = int(_read_npy(read_entry(archive, "pos.npy", path, NPY_HEADER_BYTES), path, "pos",
                        np.dtype(np.int64), ()))
    full = bool(_read_npy(read_entry(archive, "full.npy", path, NPY_HEADER_BYTES), path, "full",
                          np.dtype(bool), ()))
    size = buffer.buffer_size
    rows = size if full or buffer.optimize_memory_usage else pos
    if not 0 <= pos < size:
        raise _bad(path, "pos", f"{pos} is not a row of a buffer of {size:,} (buffer_size / n_envs)")
    return pos, full, rows


def load_replay_buffer(model: Any, path: Path) -> int:
    """Fill the fresh model's replay buffer from a :func:`save_replay_buffer` file; returns the
    transitions restored. Each array is checked header first (module docstring)."""
    buffer = model.replay_buffer
    names = [n for n in BUFFER_ARRAYS if getattr(buffer, n, None) is not None]
    try:
        with zipfile.ZipFile(path) as archive:
            members = sorted(archive.namelist())
            if members != sorted(f"{n}.npy" for n in (*names, "pos", "full")):
                raise _bad(path, "arrays", f"holds {members[:10]}, not the arrays of a replay buffer "
                           f"({', '.join(names)}, pos, full)")
            pos, full, rows = _buffer_rows(path, archive, buffer)
            for name in names:
                target = getattr(buffer, name)
                shape = (rows, *target.shape[1:])
                cap = target.dtype.itemsize * int(np.prod(shape)) + NPY_HEADER_BYTES
                target[:rows] = _read_npy(read_entry(archive, f"{name}.npy", path, cap), path, name,
                                          target.dtype, shape)
    except zipfile.BadZipFile as exc:
        raise ConfigError(f"{path}: not a replay buffer file ({exc})") from exc
    except ValueError as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(str(exc)) from exc
    buffer.pos, buffer.full = pos, full
    return buffer.size() * buffer.n_envs


def restore_replay_buffer(model: Any, directory: Path, trust_pickle: bool) -> None:
    """The checkpoint directory's replay buffer into ``model`` (off-policy algorithms): the plain
    :data:`BUFFER_FILE`, else an older run's :data:`LEGACY_BUFFER_FILE` (only with
    ``trust_pickle``: unpickled after a warning; refused in one line without it); none: empty."""
    from agents.model_files import warn_unpickling

    plain, legacy = Path(directory) / BUFFER_FILE, Path(directory) / LEGACY_BUFFER_FILE
    if plain.exists() or plain.is_symlink():
        load_replay_buffer(model, inside(directory, plain, "the replay buffer"))
    elif legacy.exists() or legacy.is_symlink():
        real = inside(directory, legacy, "the replay buffer")
        if not trust_pickle:
            raise needs_trust(real, "the replay buffer of an older run is a pickle")
        warn_unpickling(real, "hubev-train")
        try:
            model.load_replay_buffer(real)
        except Exception as exc:  # a pickle can raise anything: the file is broken, say which
            raise ValueError(f"{real}: not a pickled replay buffer ({type(exc).__name__}: "
                             f"{one_line_text(exc)})") from exc

