"""A hubev-dataset read as data: no Minari loader, no stored env spec, no pickle.

Minari's own loader (``minari.MinariDataset(path)``) makes the dataset's env with
``gym.make(EnvSpec)`` from the stored ``env_spec`` when ``metadata.json`` lacks a space, and that
spec's entry point is whatever the file says (``os:system`` runs a command). A dataset is data,
so :func:`load_dataset` reads it without Minari:

* ``DIR/data/metadata.json`` as plain JSON of at most :data:`MAX_METADATA_BYTES`
  (:func:`read_metadata`): ``data_format`` ``hdf5``; the :data:`METADATA_KEY` entry of
  :data:`DATASET_FORMAT`, whose ``env_id`` is one of HubEV-Gym's own ids
  (:data:`hubev_gym.envs.specs.SPECS`) and whose ``env_kwargs`` are valid env options
  (:class:`~hubev_gym.envs.options.EnvOptions`; no ``scenario``: the id names it). A stored
  ``env_spec`` is only checked (it must name that id and HubEV-Gym's entry point) and never made;
  stored spaces are not read.
* The env is made from the id and those options (:func:`replay_env`); its spaces are the
  dataset's.
* ``DIR/data/main_data.hdf5`` with h5py, episode by episode (:func:`read_episode`): each array a
  numeric dataset stored in the file itself (a hard link; not virtual, no external storage) of
  the shape the spaces give, :data:`MAX_DATASET_STEPS` steps at most in all; observations,
  actions and rewards finite, actions within the action space.

Every refusal is one :class:`~hubev_gym.config.ConfigError` line naming the dataset and the field
or array (an array's first bad index).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from hubev_gym.config import ConfigError
from hubev_gym.config.json_file import read_json

DATASET_FORMAT = "hubev-gym/dataset/1"
METADATA_KEY = "hubev"
DATA_DIR = "data"
METADATA_FILE = "metadata.json"
DATA_FILE = "main_data.hdf5"
MAX_METADATA_BYTES = 4 * 2**20
"""The largest ``metadata.json`` read [bytes] (the seeds list of 100 000 episodes is ~0.7 MB)."""
MAX_DATASET_STEPS = 5_000_000
"""The most steps read from a dataset (~1.4 GB of float32 observations and next observations
of 43 entries; hubev-dataset's default 30 episodes are ~10⁵ steps)."""
ARRAY_KINDS = {"observations": "fiu", "actions": "fiu", "rewards": "fiu", "terminations": "biu",
               "truncations": "biu"}
"""The numpy dtype kinds each array may be stored as (float, signed / unsigned integer, bool)."""


@dataclass
class Dataset:
    """A HubEV dataset as flat arrays (all episodes' steps, in order).

    ``obs`` (N, n_obs) float32 and ``next_obs`` (N, n_obs) the observations before and after each
    step, ``actions`` (N, n_act) float32, ``rewards`` (N,), ``terminations`` / ``truncations``
    (N,) bool, ``episode`` (N,) the episode index of each step; ``meta`` the
    :data:`METADATA_KEY` metadata, ``dataset_id`` Minari's id, ``path`` the ``data`` directory."""

    obs: np.ndarray
    next_obs: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    terminations: np.ndarray
    truncations: np.ndarray
    episode: np.ndarray
    meta: dict
    dataset_id: str
    path: Path

    @property
    def n_episodes(self) -> int:
        return int(self.episode.max()) + 1 if self.episode.size else 0

    @property
    def action_mode(self) -> str:
        return str(self.meta["env_kwargs"].get("action_mode", "absolute"))


def data_path(path: str | Path) -> Path:
    """The Minari ``data`` directory of a dataset given as ``DIR`` or ``DIR/data``
    (``ConfigError`` if neither holds a dataset)."""
    path = Path(path)
    for candidate in (path / DATA_DIR, path):
        if (candidate / METADATA_FILE).is_file():
            return candidate
    raise ConfigError(f"dataset {path}: no Minari dataset there (no {path / DATA_DIR / METADATA_FILE}; "
                      "write one with hubev-dataset)")


def _refuse(where: Path, field: str, why: str) -> ConfigError:
    return ConfigError(f"dataset {where}: {METADATA_FILE} {field}: {why}")


def _count(where: Path, data: dict, key: str, low: int, high: int) -> int:
    value = data.get(key)
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise _refuse(where, key, f"{str(value)[:40]}: an integer in [{low:,}, {high:,}]")
    return value


def _check_env_spec(where: Path, text: Any, env_id: str) -> None:
    """The stored spec, read as JSON only: it must be HubEV-Gym's spec of ``env_id``."""
    from hubev_gym.envs.specs import ENTRY_POINT

    try:
        spec = json.loads(text) if isinstance(text, str) else None
    except (json.JSONDecodeError, RecursionError):
        spec = None
    if not isinstance(spec, dict):
        raise _refuse(where, "env_spec", "not a JSON object of Gymnasium's EnvSpec")
    entry, spec_id = str(spec.get("entry_point"))[:80], str(spec.get("id"))[:80]
    if spec.get("entry_point") != ENTRY_POINT:
        raise _refuse(where, "env_spec.entry_point", f"{entry!r} is not HubEV-Gym's ({ENTRY_POINT}); the env "
                      f"is made from {METADATA_KEY}.env_id only, never from a stored spec")
    if spec.get("id") != env_id:
        raise _refuse(where, "env_spec.id", f"{spec_id!r} is not {METADATA_KEY}.env_id {env_id!r}")


def _check_env_kwargs(where: Path, env_id: str, kwargs: Any) -> dict:
    """The env options of the dataset: plain JSON, valid :class:`EnvOptions`, no scenario file
    but the id's own, a ``residual_base`` a registered name."""
    from hubev_gym.envs.options import EnvOptions
    from hubev_gym.envs.specs import SPECS
    from hubev_gym.registry import check_registered_name

    field = f"{METADATA_KEY}.env_kwargs"
    if not isinstance(kwargs, dict):
        raise _refuse(where, field, "must be an object of env options")
    if "scenario" in kwargs and kwargs["scenario"] != SPECS[env_id].scenario:
        raise _refuse(where, f"{field}.scenario", f"{str(kwargs['scenario'])[:80]!r}: a dataset's env is its "
                      f"id's ({env_id}: scenario {SPECS[env_id].scenario!r}); no other scenario file is read")
    try:
        if "residual_base" in kwargs:
            check_registered_name(kwargs["residual_base"], "residual_base")
        EnvOptions.from_mapping({**SPECS[env_id].kwargs, **kwargs})
    except ConfigError as exc:
        raise _refuse(where, field, str(exc)) from exc
    return kwargs


def _check_hubev(where: Path, meta: Any, episodes: int) -> dict:
    from hubev_gym.envs.specs import SPECS

    if not isinstance(meta, dict) or meta.get("format") != DATASET_FORMAT:
        raise ConfigError(f"dataset {where}: not a {DATASET_FORMAT} dataset (no {METADATA_KEY!r} metadata "
                          f"in {METADATA_FILE}; write one with hubev-dataset)")
    env_id = meta.get("env_id")
    if env_id not in SPECS:
        raise _refuse(where, f"{METADATA_KEY}.env_id", f"{str(env_id)[:80]!r} is not a HubEV-Gym env id "
                      "(hubev-eval --help lists them)")
    _check_env_kwargs(where, env_id, meta.get("env_kwargs"))
    for key, kind in (("policy", str), ("policy_kwargs", dict), ("seeds", list)):
        if not isinstance(meta.get(key), kind):
            raise _refuse(where, f"{METADATA_KEY}.{key}", f"must be a {kind.__name__}")
    seeds = meta["seeds"]
    if len(seeds) != episodes or not all(isinstance(s, int) and not isinstance(s, bool) for s in seeds):
        raise _refuse(where, f"{METADATA_KEY}.seeds", f"must be {episodes} integers (one per episode)")
    return meta


def read_metadata(path: str | Path) -> tuple[dict, dict]:
    """``metadata.json`` of the dataset at ``path`` (``DIR`` or ``DIR/data``), checked as the
    module docstring says: (Minari's metadata, its :data:`METADATA_KEY` entry)."""
    where = data_path(path)
    data = read_json(where / METADATA_FILE, MAX_METADATA_BYTES, "a dataset's metadata", mapping=True)
    if data.get("data_format") != "hdf5":
        raise _refuse(where, "data_format", f"{str(data.get('data_format'))[:40]!r}: only 'hdf5' (what "
                      "hubev-dataset writes) is read")
    dataset_id = data.get("dataset_id")
    if not isinstance(dataset_id, str) or not 0 < len(dataset_id) <= 256:
        raise _refuse(where, "dataset_id", "must be a string of 1 to 256 characters")
    episodes = _count(where, data, "total_episodes", 1, MAX_DATASET_STEPS)
    _count(where, data, "total_steps", 1, MAX_DATASET_STEPS)
    meta = _check_hubev(where, data.get(METADATA_KEY), episodes)
    if "env_spec" in data:
        _check_env_spec(where, data["env_spec"], meta["env_id"])
    return data, meta


def replay_env(meta: dict, **overrides: Any) -> gym.Env:
    """A fresh env of a dataset's metadata (:data:`METADATA_KEY`): its env id and options."""
    from hubev_gym.tools.evaluation import make_env

    return make_env(meta["env_id"], **{**meta["env_kwargs"], **overrides})


def _dataset(group: Any, name: str, where: str) -> Any:
    """The numeric h5py dataset ``name`` of an episode group, stored in the file itself."""
    import h5py

    link = group.get(name, getlink=True)
    if link is None:
        raise ConfigError(f"{where}: no {name} array")
    if not isinstance(link, h5py.HardLink):
        raise ConfigError(f"{where}: {name} is a link ({type(link).__name__}), not an array stored in "
                          "the file")
    obj = group[name]
    if not isinstance(obj, h5py.Dataset) or obj.is_virtual or obj.external:
        raise ConfigError(f"{where}: {name} is not an array stored in the file")
    if obj.dtype.kind not in ARRAY_KINDS[name] or obj.dtype.fields is not None:
        raise ConfigError(f"{where}: {name} has dtype {obj.dtype}, not a number")
    return obj


def _first_bad(where: str, name: str, values: np.ndarray, bad: np.ndarray, why: str) -> None:
    if bad.any():
        index = tuple(int(i) for i in np.argwhere(bad)[0])
        n = int(bad.sum())
        raise ConfigError(f"{where}: {name}[{', '.join(map(str, index))}] = {values[index]:.6g} {why} "
                          f"({n:,} bad {'entry' if n == 1 else 'entries'} in all)")


def read_episode(group: Any, where: str, space: tuple[gym.spaces.Box, gym.spaces.Box],
                 steps_left: int) -> dict[str, np.ndarray]:
    """One episode's arrays, checked (module docstring); ``space`` = (observation, action)."""
    obs_space, act_space = space
    arrays = {name: _dataset(group, name, where) for name in ARRAY_KINDS}
    steps = arrays["rewards"].shape[0] if arrays["rewards"].ndim == 1 else -1
    expected = {"observations": (steps + 1, *obs_space.shape), "actions": (steps, *act_space.shape),
                "rewards": (steps,), "terminations": (steps,), "truncations": (steps,)}
    for name, shape in expected.items():
        if steps < 1 or arrays[name].shape != shape:
            raise ConfigError(f"{where}: {name} has shape {arrays[name].shape}, not {shape} (the env's "
                              "spaces, one step more of observations than of actions)")
    if steps > steps_left:
        raise ConfigError(f"{where}: more than {MAX_DATASET_STEPS:,} steps in the dataset: not read")
    out = {"observations": np.asarray(arrays["observations"][()], np.float32),
           "actions": np.asarray(arrays["actions"][()], np.float32),
           "rewards": np.asarray(arrays["rewards"][()], np.float64),
           "terminations": np.asarray(arrays["terminations"][()]).astype(bool),
           "truncations": np.asarray(arrays["truncations"][()]).astype(bool)}
    for name in ("observations", "actions", "rewards"):
        _first_bad(where, name, out[name], ~np.isfinite(out[name]), "is not finite")
    low, high = np.broadcast_to(act_space.low, out["actions"].shape), np.broadcast_to(act_space.high,
                                                                                     out["actions"].shape)
    _first_bad(where, "actions", out["actions"], (out["actions"] < low) | (out["actions"] > high),
               f"is outside the env's action space [{act_space.low.min():g}, {act_space.high.max():g}]")
    return out


def _read_episodes(where: Path, episodes: int, space: tuple) -> list[dict[str, np.ndarray]]:
    import h5py

    file = where / DATA_FILE
    if not file.is_file():
        raise ConfigError(f"dataset {where}: no {DATA_FILE}")
    out, left = [], MAX_DATASET_STEPS
    try:
        with h5py.File(file, "r") as h5:
            for k in range(episodes):
                label = f"dataset {where}: episode_{k}"
                if not isinstance(h5.get(f"episode_{k}", getlink=True), h5py.HardLink):
                    raise ConfigError(f"{label}: no such group in {DATA_FILE} ({METADATA_FILE} says "
                                      f"total_episodes {episodes})")
                out.append(read_episode(h5[f"episode_{k}"], label, space, left))
                left -= len(out[-1]["rewards"])
    except (OSError, ValueError, TypeError, KeyError) as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(f"dataset {where}: {DATA_FILE} cannot be read ({exc})") from exc
    return out


def load_dataset(path: str | Path) -> Dataset:
    """A hubev-dataset as flat arrays (:class:`Dataset`), read and checked as the module
    docstring says."""
    where = data_path(path)
    data, meta = read_metadata(where)
    try:
        env = replay_env(meta)
    except (ConfigError, ValueError, gym.error.Error) as exc:
        raise _refuse(where, f"{METADATA_KEY}.env_kwargs", str(exc)) from exc
    space = (env.observation_space, env.action_space)
    env.close()
    episodes = _read_episodes(where, data["total_episodes"], space)
    parts: dict[str, list] = {k: [] for k in ("obs", "next_obs", "actions", "rewards", "terminations",
                                              "truncations", "episode")}
    for k, ep in enumerate(episodes):
        parts["obs"].append(ep["observations"][:-1])
        parts["next_obs"].append(ep["observations"][1:])
        for key in ("actions", "rewards", "terminations", "truncations"):
            parts[key].append(ep[key])
        parts["episode"].append(np.full(len(ep["rewards"]), k))
    flat = {k: np.concatenate(v) for k, v in parts.items()}
    return Dataset(**flat, meta=meta, dataset_id=data["dataset_id"], path=where)
