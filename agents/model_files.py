"""Model files that cannot run code: a saved SB3 model read without unpickling anything.

A Stable-Baselines3 ``model.zip`` holds a ``data`` JSON in which everything that is not plain
JSON (the policy class, ``policy_kwargs`` with an activation class, the observation and action
spaces, schedules, buffers ...) is a base64 cloudpickle: SB3's ``load`` unpickles each of them,
and unpickling a file can run any code. This module never decodes them:

* the **policy description** — algorithm, ``policy_kwargs`` in plain JSON (classes by name from
  the short lists :data:`ACTIVATIONS`, :data:`OPTIMIZERS`, :data:`EXTRACTORS`), the observation
  and action spaces as shapes and bounds — is read from the zip's own entry
  :data:`DESCRIPTION_ENTRY` (``hubev_policy.json``, written by ``hubev-train``; SB3 ignores it),
  or, for a zip without one, from the *plain* parts of ``data`` (the ``policy_class`` module name,
  plain ``policy_kwargs`` or the first-level plain fields SB3 writes next to a pickled one);
* the network is the SB3 policy class of the algorithm (MLP policies only), built from that
  description and the env's spaces, its weights read from ``policy.pth`` with
  ``torch.load(weights_only=True)`` (tensors only); nothing else in the zip is read;
* the VecNormalize statistics are a plain-JSON file ``<stem>_vecnormalize.json``
  (:data:`STATS_FORMAT`: ``obs_rms`` / ``ret_rms`` mean, var, count; ``clip_obs``,
  ``clip_reward``, ``gamma``, ``epsilon``, ``norm_obs``, ``norm_reward``, ``norm_obs_keys``).

What still needs unpickling — a zip whose policy cannot be described in plain terms, statistics
only in SB3's pickle ``<stem>_vecnormalize.pkl`` — raises :class:`UnsafeModelError` (one line
naming the file and ``--trust-pickle``); with ``trust_pickle`` the caller loads it with SB3 and
prints :func:`warn_unpickling`. :func:`convert_model` rewrites an old model into this format.
"""

from __future__ import annotations

import io
import json
import math
import os
import re
import sys
import zipfile
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from hubev_gym.config.json_file import read_json

DESCRIPTION_ENTRY = "hubev_policy.json"
DESCRIPTION_FORMAT = "hubev-gym/sb3-policy/1"
STATS_FORMAT = "hubev-gym/vecnormalize/1"
STATS_SUFFIX = "_vecnormalize.json"
LEGACY_STATS_SUFFIX = "_vecnormalize.pkl"
TRUST_FLAG = "--trust-pickle"
MAX_JSON_BYTES = 16 * 2**20  # a data JSON or description larger than this is not read
MAX_ENTRY_BYTES = 128 * 2**20
"""The largest uncompressed entry of a model zip that is read [bytes]: about 70 times the largest
shipped ``policy.pth`` (1.9 MB, TD3 with its target networks), room for TD3 or SAC on three
1024-unit layers (~50 MB of weights with the targets) or on [2048, 2048] (~100 MB)."""
MAX_ZIP_BYTES = 4 * MAX_ENTRY_BYTES
"""The largest sum of a model zip's uncompressed entries [bytes] (weights, optimiser states, data)."""
JSON_ENTRIES = ("data", "hubev_policy.json")

ALGORITHMS = ("PPO", "SAC", "TD3", "A2C", "DDPG")
# algorithm -> (module, class) of its MLP policy: the only classes built
POLICY_CLASSES = {"PPO": ("stable_baselines3.common.policies", "ActorCriticPolicy"),
                  "A2C": ("stable_baselines3.common.policies", "ActorCriticPolicy"),
                  "SAC": ("stable_baselines3.sac.policies", "SACPolicy"),
                  "TD3": ("stable_baselines3.td3.policies", "TD3Policy"),
                  "DDPG": ("stable_baselines3.td3.policies", "TD3Policy")}
ACTIVATIONS = ("Tanh", "ReLU", "ELU", "LeakyReLU", "GELU", "SiLU", "Sigmoid", "Softplus", "Mish",
               "SELU", "CELU", "Identity")
OPTIMIZERS = ("Adam", "AdamW", "RMSprop", "SGD")
EXTRACTORS = ("FlattenExtractor",)
# policy_kwargs keys with plain values (bool / number / list / dict of those)
PLAIN_KWARGS = ("net_arch", "ortho_init", "use_sde", "log_std_init", "full_std", "use_expln",
                "squash_output", "share_features_extractor", "normalize_images", "optimizer_kwargs",
                "features_extractor_kwargs", "n_critics", "clip_mean")
CLASS_KWARGS = {"activation_fn": ACTIVATIONS, "optimizer_class": OPTIMIZERS,
                "features_extractor_class": EXTRACTORS}
_CLASS_REPR = re.compile(r"^<class '([\w.]+)'>$")


class UnsafeModelError(ValueError):
    """A model file that can be loaded only by unpickling it (and the caller did not trust it)."""


def needs_trust(path: Path | str, why: str) -> UnsafeModelError:
    """The one-line refusal: the file, why it needs unpickling, and the flag that allows it."""
    return UnsafeModelError(f"{path}: {why}; unpickling can run code: pass {TRUST_FLAG} "
                            "(trust_pickle=True) only if you trust this file")


def warn_unpickling(path: Path | str, prog: str = "hubev") -> None:
    """The stderr warning printed whenever a file is unpickled because the user trusted it."""
    print(f"{prog}: warning: unpickling {path} ({TRUST_FLAG}): a pickle can run any code",
          file=sys.stderr)


def stats_path(model_path: str | os.PathLike) -> Path:
    """Where a model's VecNormalize statistics live: ``<stem>_vecnormalize.json`` next to it."""
    path = Path(model_path)
    return path.with_name(f"{path.stem}{STATS_SUFFIX}")


def legacy_stats_path(model_path: str | os.PathLike) -> Path:
    """The old, pickled statistics ``<stem>_vecnormalize.pkl`` (SB3's ``VecNormalize.save``)."""
    path = Path(model_path)
    return path.with_name(f"{path.stem}{LEGACY_STATS_SUFFIX}")


# ---------------------------------------------------------------- VecNormalize statistics
def _rms_state(rms: Any) -> dict:
    mean, var = np.asarray(rms.mean, np.float64), np.asarray(rms.var, np.float64)
    return {"shape": list(mean.shape), "mean": mean.ravel().tolist(), "var": var.ravel().tolist(),
            "count": float(rms.count)}


def vecnormalize_state(vecnorm: Any) -> dict:
    """A VecNormalize's statistics and settings as plain JSON (:data:`STATS_FORMAT`)."""
    if isinstance(vecnorm.obs_rms, dict):
        raise ValueError("VecNormalize of a Dict observation space: not supported")
    return {"format": STATS_FORMAT, "obs_rms": _rms_state(vecnorm.obs_rms),
            "ret_rms": _rms_state(vecnorm.ret_rms), "clip_obs": float(vecnorm.clip_obs),
            "clip_reward": float(vecnorm.clip_reward), "gamma": float(vecnorm.gamma),
            "epsilon": float(vecnorm.epsilon), "norm_obs": bool(vecnorm.norm_obs),
            "norm_reward": bool(vecnorm.norm_reward), "norm_obs_keys": vecnorm.norm_obs_keys}


def write_stats(vecnorm: Any, path: Path) -> None:
    """Write :func:`vecnormalize_state` to ``path`` (a temporary name, renamed into place).
    Python's JSON floats round-trip exactly, so the statistics read back are bit-identical."""
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(json.dumps(vecnormalize_state(vecnorm), indent=1))
    tmp.replace(path)


STATS_RANGES = {"clip_obs": (0.0, 1e6), "clip_reward": (0.0, 1e6), "gamma": (0.0, 1.0), "epsilon": (0.0, 1.0)}
"""The ranges of the VecNormalize settings: (low, high], ``gamma`` [0, 1]; an epsilon of 0 divides
by a zero variance, a clip of 0 zeroes every observation."""


def _rms(path: Path, key: str, data: Any) -> dict:
    if not isinstance(data, dict):
        raise ValueError(f"{path}: {key} must be an object with shape, mean, var, count")
    try:
        shape = tuple(int(n) for n in data["shape"])
        mean = np.asarray(data["mean"], np.float64).reshape(shape)
        var = np.asarray(data["var"], np.float64).reshape(shape)
        count = float(data["count"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{path}: {key}: {exc}") from exc
    if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(var)) and np.all(var >= 0)
            and math.isfinite(count) and count >= 0):
        raise ValueError(f"{path}: {key}: mean, var and count must be finite, var and count >= 0")
    return {"mean": mean, "var": var, "count": count}


def read_stats(path: Path) -> dict:
    """The statistics of a :data:`STATS_FORMAT` file, validated (arrays as float64)."""
    data = read_json(path, MAX_JSON_BYTES, "VecNormalize statistics")
    if not isinstance(data, dict) or data.get("format") != STATS_FORMAT:
        raise ValueError(f"{path}: not a {STATS_FORMAT} file")
    out = {"obs_rms": _rms(path, "obs_rms", data.get("obs_rms")),
           "ret_rms": _rms(path, "ret_rms", data.get("ret_rms"))}
    for key, (low, high) in STATS_RANGES.items():
        value = data.get(key)
        closed = key == "gamma"  # a discount of 0 is a return of one step; the others must be > 0
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                or value > high or value < low or (value == low and not closed):
            raise ValueError(f"{path}: {key} = {str(value)[:40]}: a number in "
                             f"{'[' if closed else '('}{low:g}, {high:g}]")
        out[key] = float(value)
    for key in ("norm_obs", "norm_reward"):
        if not isinstance(data.get(key), bool):
            raise ValueError(f"{path}: {key} must be true or false")
        out[key] = data[key]
    if data.get("norm_obs_keys") is not None:
        raise ValueError(f"{path}: norm_obs_keys (Dict observations) is not supported")
    out["norm_obs_keys"] = None
    return out


class ObsNormalizer:
    """``normalize_obs`` of a VecNormalize, from plain statistics: the same arithmetic
    (``clip((obs - mean) / sqrt(var + epsilon), ±clip_obs)`` in float64, then float32), bit for
    bit; ``sqrt(var + epsilon)`` is computed once (the statistics are frozen: read-only arrays)."""

    def __init__(self, stats: dict):
        self.mean = np.array(stats["obs_rms"]["mean"], np.float64)
        self.var = np.array(stats["obs_rms"]["var"], np.float64)
        self.epsilon = stats["epsilon"]
        self.clip_obs = stats["clip_obs"]
        self.norm_obs = stats["norm_obs"]
        self._std = np.sqrt(self.var + self.epsilon)
        for a in (self.mean, self.var, self._std):
            a.flags.writeable = False

    def normalize_obs(self, obs: np.ndarray) -> np.ndarray:
        if not self.norm_obs:
            return np.array(obs, copy=True)
        z = (obs - self.mean) / self._std  # a new float64 array: clipped in place (np.clip is slower)
        np.minimum(z, self.clip_obs, out=z)
        np.maximum(z, -self.clip_obs, out=z)
        return z.astype(np.float32)


def vecnormalize_from_stats(stats: dict, venv: Any,
                            where: str | os.PathLike = "VecNormalize statistics") -> Any:
    """A training VecNormalize on ``venv`` holding ``stats`` (what ``VecNormalize.load`` restores);
    ``where`` (the file they came from) names them in the error for a shape that is not the env's."""
    from stable_baselines3.common.vec_env import VecNormalize

    vecnorm = VecNormalize(venv, training=True, norm_obs=stats["norm_obs"], norm_reward=stats["norm_reward"],
                           clip_obs=stats["clip_obs"], clip_reward=stats["clip_reward"],
                           gamma=stats["gamma"], epsilon=stats["epsilon"])
    for key in ("obs_rms", "ret_rms"):
        rms, saved = getattr(vecnorm, key), stats[key]
        if np.shape(rms.mean) != saved["mean"].shape:
            raise ValueError(f"{where}: {key} of shape {saved['mean'].shape} for an env of "
                             f"{np.shape(rms.mean)}")
        rms.mean, rms.var, rms.count = saved["mean"].copy(), saved["var"].copy(), saved["count"]
    return vecnorm


# ---------------------------------------------------------------- the policy description
def _space(space: Any) -> dict:
    return {"shape": list(space.shape), "dtype": str(space.dtype),
            "low": np.asarray(space.low, np.float64).ravel().tolist(),
            "high": np.asarray(space.high, np.float64).ravel().tolist()}


def _class_name(value: Any) -> str:
    return value if isinstance(value, str) else value.__name__


def policy_description(model: Any) -> dict:
    """The plain-JSON description of a live SB3 model (what :data:`DESCRIPTION_ENTRY` holds)."""
    from gymnasium import spaces

    algo = type(model).__name__
    if algo not in ALGORITHMS:
        raise ValueError(f"{algo}: not one of {ALGORITHMS}")
    kwargs = dict(model.policy_kwargs)
    kwargs.pop("device", None)
    for key in CLASS_KWARGS:
        if key in kwargs:
            kwargs[key] = _class_name(kwargs[key])
    if algo in ("PPO", "A2C"):
        kwargs["use_sde"] = bool(model.use_sde)
    for space in (model.observation_space, model.action_space):
        if not isinstance(space, spaces.Box):
            raise ValueError(f"{type(space).__name__} space: only Box spaces are described")
    desc = {"format": DESCRIPTION_FORMAT, "algorithm": algo,
            "policy_class": ".".join(POLICY_CLASSES[algo]), "policy_kwargs": kwargs,
            "observation_space": _space(model.observation_space), "action_space": _space(model.action_space)}
    return _checked(desc, "the model")


def write_description(zip_path: Path, model: Any) -> None:
    """Add :func:`policy_description` to a saved SB3 zip as :data:`DESCRIPTION_ENTRY`."""
    text = json.dumps(policy_description(model), indent=2)
    with zipfile.ZipFile(zip_path, "a") as archive:
        if DESCRIPTION_ENTRY in archive.namelist():
            raise ValueError(f"{zip_path}: already holds {DESCRIPTION_ENTRY}")
        archive.writestr(DESCRIPTION_ENTRY, text)


def _plain(value: Any) -> bool:
    if value is None or isinstance(value, (bool, int, float, str)):
        return True
    if isinstance(value, list):
        return all(_plain(v) for v in value)
    if isinstance(value, dict):
        return all(isinstance(k, str) and _plain(v) for k, v in value.items())
    return False


def _checked(desc: Any, where: str) -> dict:
    """``desc`` if it is a description this module can build (ValueError naming the key if not)."""
    if not isinstance(desc, dict) or desc.get("format") != DESCRIPTION_FORMAT:
        raise ValueError(f"{where}: not a {DESCRIPTION_FORMAT} description")
    algo = desc.get("algorithm")
    if algo not in ALGORITHMS:
        raise ValueError(f"{where}: algorithm {algo!r}: one of {ALGORITHMS}")
    kwargs = desc.get("policy_kwargs")
    if not isinstance(kwargs, dict):
        raise ValueError(f"{where}: policy_kwargs must be an object")
    for key, value in kwargs.items():
        if key in CLASS_KWARGS:
            if value not in CLASS_KWARGS[key]:
                raise ValueError(f"{where}: policy_kwargs.{key} = {value!r}: one of {CLASS_KWARGS[key]}")
        elif key not in PLAIN_KWARGS or not _plain(value):
            raise ValueError(f"{where}: policy_kwargs.{key} cannot be rebuilt from plain JSON")
    for name in ("observation_space", "action_space"):
        space = desc.get(name)
        if space is None:
            continue
        if not isinstance(space, dict) or not _plain(space):
            raise ValueError(f"{where}: {name} must be an object of shape, dtype, low, high")
    return desc


def _class_of(entry: Any) -> str | None:
    """The class name in SB3's plain note ``"<class 'torch.nn.modules.activation.Tanh'>"``."""
    match = _CLASS_REPR.match(entry) if isinstance(entry, str) else None
    return match.group(1).rsplit(".", 1)[-1] if match else None


def _numbers(text: Any) -> list[float] | None:
    """The numbers of a numpy array's ``str`` (SB3's plain note of a space's bounds)."""
    if not isinstance(text, str) or "..." in text:
        return None
    try:
        return [float(t) for t in text.replace("[", " ").replace("]", " ").split()]
    except ValueError:
        return None


def _space_from_note(note: Any) -> dict | None:
    """A Box space from the plain fields SB3 writes next to its pickle (``_shape``, ``dtype``,
    ``low``, ``high``), or None where they do not say it."""
    if not isinstance(note, dict) or "gymnasium.spaces.box.Box" not in str(note.get(":type:")):
        return None
    shape, dtype = note.get("_shape"), note.get("dtype")
    low, high = _numbers(note.get("low")), _numbers(note.get("high"))
    if not isinstance(shape, list) or not isinstance(dtype, str) or low is None or high is None:
        return None
    return {"shape": shape, "dtype": dtype, "low": low, "high": high}


def _algorithm_of(data: dict, where: str) -> str:
    note = data.get("policy_class")
    module = note.get("__module__", "") if isinstance(note, dict) else ""
    if not isinstance(module, str):
        module = ""
    if module == "stable_baselines3.sac.policies":
        return "SAC"
    if module == "stable_baselines3.td3.policies":  # DDPG: TD3's policy, one critic, no delay
        return "DDPG" if data.get("policy_delay") == 1 and data.get("target_noise_clip") == 0.0 else "TD3"
    if module == "stable_baselines3.common.policies":  # on-policy actor-critic: PPO has a clip range
        return "PPO" if "clip_range" in data else "A2C"
    raise ValueError(f"{where}: policy class of module {module!r} is not one of SB3's MLP policies")


def description_from_data(data: dict, where: str) -> dict:
    """A description from the plain parts of an SB3 ``data`` JSON (never its pickles)."""
    algo = _algorithm_of(data, where)
    raw = data.get("policy_kwargs", {})
    if isinstance(raw, dict) and ":serialized:" in raw:  # a pickled dict: its plain notes
        raw = {k: v for k, v in raw.items() if not k.startswith(":")}
        for key in CLASS_KWARGS:
            if key in raw:
                name = _class_of(raw[key])
                if name is None:
                    raise ValueError(f"{where}: policy_kwargs.{key} = {raw[key]!r} is not a class name")
                raw[key] = name
    if not isinstance(raw, dict):
        raise ValueError(f"{where}: policy_kwargs is not an object")
    kwargs = dict(raw)
    kwargs.pop("device", None)
    if algo in ("PPO", "A2C"):
        if not isinstance(data.get("use_sde", False), bool):
            raise ValueError(f"{where}: use_sde is not true or false")
        kwargs["use_sde"] = data.get("use_sde", False)
    desc = {"format": DESCRIPTION_FORMAT, "algorithm": algo, "policy_class": ".".join(POLICY_CLASSES[algo]),
            "policy_kwargs": kwargs, "observation_space": _space_from_note(data.get("observation_space")),
            "action_space": _space_from_note(data.get("action_space"))}
    return _checked(desc, where)


def entry_cap(name: str) -> int:
    """The uncompressed size [bytes] an entry of a model zip may have: :data:`MAX_JSON_BYTES` for
    the JSON entries, :data:`MAX_ENTRY_BYTES` for the rest."""
    return MAX_JSON_BYTES if name in JSON_ENTRIES else MAX_ENTRY_BYTES


def _too_large(path: Path | str, name: str, size: int, cap: int) -> ValueError:
    return ValueError(f"{path}: entry {name} holds {size:,} bytes uncompressed, more than the {cap:,} "
                      "a model file's entry may hold: not read")


def check_zip(archive: zipfile.ZipFile, path: Path | str) -> None:
    """Refuse a zip whose directory declares an entry above its cap (:func:`entry_cap`) or entries
    above :data:`MAX_ZIP_BYTES` in all, before any entry is read."""
    total = 0
    for info in archive.infolist():
        if info.file_size > entry_cap(info.filename):
            raise _too_large(path, info.filename, info.file_size, entry_cap(info.filename))
        total += info.file_size
    if total > MAX_ZIP_BYTES:
        raise ValueError(f"{path}: its entries hold {total:,} bytes uncompressed, more than the "
                         f"{MAX_ZIP_BYTES:,} a model file may hold: not read")


def check_zip_file(path: Path | str) -> None:
    """:func:`check_zip` of the file at ``path`` (ValueError for a file that is not a zip)."""
    try:
        with zipfile.ZipFile(path) as archive:
            check_zip(archive, path)
    except zipfile.BadZipFile as exc:
        raise ValueError(f"{path}: not a zip file ({exc})") from exc


def read_entry(archive: zipfile.ZipFile, name: str, path: Path | str, cap: int | None = None) -> bytes:
    """The bytes of entry ``name``, at most ``cap`` (default :func:`entry_cap`) of them: the size
    is checked in the zip's directory and again while decompressing, so an entry whose header
    understates it is refused (or fails zipfile's CRC check) instead of being read whole."""
    cap = entry_cap(name) if cap is None else cap
    try:
        info = archive.getinfo(name)
    except KeyError as exc:
        raise ValueError(f"{path}: no entry {name} in the zip") from exc
    if info.file_size > cap:
        raise _too_large(path, name, info.file_size, cap)
    try:
        with archive.open(info) as fh:
            blob = fh.read(cap + 1)
    except (zipfile.BadZipFile, zlib.error, EOFError, NotImplementedError, RuntimeError) as exc:
        raise ValueError(f"{path}: cannot read entry {name} ({exc})") from exc
    if len(blob) > cap:
        raise _too_large(path, name, len(blob), cap)
    return blob


def read_description(path: Path) -> dict:
    """The plain description of the model in ``path`` (:data:`DESCRIPTION_ENTRY`, else derived
    from ``data`` by :func:`description_from_data`). :class:`UnsafeModelError` if neither
    describes it without unpickling; ValueError for a file that is not an SB3 zip."""
    try:
        with zipfile.ZipFile(path) as archive:
            check_zip(archive, path)
            names = archive.namelist()
            if "policy.pth" not in names:
                raise ValueError(f"{path}: not a Stable-Baselines3 model (no policy.pth in the zip)")
            if DESCRIPTION_ENTRY in names:
                text, where = read_entry(archive, DESCRIPTION_ENTRY, path), f"{path}: {DESCRIPTION_ENTRY}"
                try:
                    return _checked(json.loads(text), where)
                except (UnicodeDecodeError, json.JSONDecodeError) as exc:
                    raise ValueError(f"{where}: not valid JSON ({exc})") from exc
            if "data" not in names:
                raise ValueError(f"{path}: not a Stable-Baselines3 model (no data in the zip)")
            raw = read_entry(archive, "data", path)
    except zipfile.BadZipFile as exc:
        raise ValueError(f"{path}: not a zip file ({exc})") from exc
    try:
        data = json.loads(raw)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: its data entry is not valid JSON ({exc})") from exc
    if not isinstance(data, dict):
        raise ValueError(f"{path}: its data entry is not a JSON object")
    try:
        return description_from_data(data, str(path))
    except ValueError as exc:
        raise needs_trust(path, f"the policy cannot be rebuilt without its pickled entries ({exc})") from exc


def _box(spec: dict, where: str) -> Any:
    from gymnasium import spaces

    try:
        shape, dtype = tuple(int(n) for n in spec["shape"]), np.dtype(spec["dtype"])
        low = np.asarray(spec["low"], dtype).reshape(shape)
        high = np.asarray(spec["high"], dtype).reshape(shape)
        return spaces.Box(low, high, shape, dtype=dtype)
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"{where}: cannot build the space ({exc})") from exc


def _check_torch_archive(blob: bytes, path: Path | str, name: str) -> None:
    """A ``torch.save`` file is itself a zip (torch reads deflated members too): its members must
    not declare more than :data:`MAX_ENTRY_BYTES` in all, so a small entry cannot unpack to a
    huge one inside torch."""
    if not zipfile.is_zipfile(io.BytesIO(blob)):
        return  # torch's older format: read from the bytes in memory, bounded by them
    try:
        with zipfile.ZipFile(io.BytesIO(blob)) as inner:
            total = sum(info.file_size for info in inner.infolist())
    except zipfile.BadZipFile as exc:
        raise ValueError(f"{path}: {name} is not a torch file ({exc})") from exc
    if total > MAX_ENTRY_BYTES:
        raise _too_large(path, f"{name} (its members)", total, MAX_ENTRY_BYTES)


def load_tensors(archive: zipfile.ZipFile, name: str, path: Path | str) -> Any:
    """A ``.pth`` entry read with ``torch.load(weights_only=True)`` (tensors and plain types
    only, never an arbitrary object), its size capped (:func:`read_entry`); ValueError naming
    the file and the entry if it holds more or cannot be read."""
    import pickle

    import torch

    blob = read_entry(archive, name, path)
    _check_torch_archive(blob, path, name)
    try:
        return torch.load(io.BytesIO(blob), map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:  # torch's weights-only unpickler: tensors and plain types only
        raise ValueError(f"{path}: {name} holds more than tensors ({str(exc).splitlines()[0]})") from exc
    except (RuntimeError, EOFError, OSError, ValueError, KeyError) as exc:
        raise ValueError(f"{path}: cannot read {name} ({one_line_text(exc)})") from exc


def one_line_text(exc: BaseException) -> str:
    """The first line of an exception's text (torch's messages run over many lines)."""
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__


def build_policy(path: Path, desc: dict, observation_space: Any = None, action_space: Any = None) -> Any:
    """The SB3 policy network of ``desc`` with the weights of ``path``'s ``policy.pth``, read with
    ``torch.load(weights_only=True)``, in evaluation mode. The spaces are the env's when given,
    else the description's."""
    import importlib

    import torch

    module, cls_name = POLICY_CLASSES[desc["algorithm"]]
    policy_cls = getattr(importlib.import_module(module), cls_name)
    from stable_baselines3.common import torch_layers

    kwargs = dict(desc["policy_kwargs"])
    namespaces = {"activation_fn": torch.nn, "optimizer_class": torch.optim,
                  "features_extractor_class": torch_layers}
    for key, namespace in namespaces.items():
        if key in kwargs:  # a name of CLASS_KWARGS (checked): the class of that name
            kwargs[key] = getattr(namespace, kwargs[key])
    spaces_ = []
    for name, given in (("observation_space", observation_space), ("action_space", action_space)):
        if given is None:
            if desc.get(name) is None:
                raise ValueError(f"{path}: the model does not say its {name} in plain terms: pass an env")
            given = _box(desc[name], f"{path}: {name}")
        spaces_.append(given)
    try:
        policy = policy_cls(spaces_[0], spaces_[1], lambda _: 0.0, **kwargs)
    except (TypeError, ValueError, KeyError) as exc:
        raise ValueError(f"{path}: cannot build its {cls_name} ({exc})") from exc
    try:
        with zipfile.ZipFile(path) as archive:
            check_zip(archive, path)
            state = load_tensors(archive, "policy.pth", path)
    except zipfile.BadZipFile as exc:
        raise ValueError(f"{path}: cannot read policy.pth ({exc})") from exc
    try:
        policy.load_state_dict(state)
    except (RuntimeError, TypeError, AttributeError) as exc:
        raise ValueError(f"{path}: the weights in policy.pth do not fit the described {cls_name} "
                         f"({str(exc).splitlines()[0]})") from exc
    policy.set_training_mode(False)
    return policy


def convert_model(path: str | os.PathLike, trust_pickle: bool = False) -> list[Path]:
    """Rewrite an old model into the safe format: add :data:`DESCRIPTION_ENTRY` to the zip (SB3
    still loads it) and write ``<stem>_vecnormalize.json`` from ``<stem>_vecnormalize.pkl``
    (the pickle is left in place: remove it once the conversion is checked). Loading the old
    files unpickles them: ``trust_pickle`` must say so. Returns the files written."""
    import stable_baselines3 as sb3

    path = Path(path)
    if not trust_pickle:
        raise needs_trust(path, "converting an old model loads it with SB3")
    written = []
    with zipfile.ZipFile(path) as archive:
        check_zip(archive, path)
        described = DESCRIPTION_ENTRY in archive.namelist()
        data = None if described else json.loads(read_entry(archive, "data", path))
    if data is not None:
        warn_unpickling(path)
        algo = _algorithm_of(data, str(path))
        model = getattr(sb3, algo).load(path, device="cpu")
        write_description(path, model)
        written.append(path)
    legacy = legacy_stats_path(path)
    if legacy.is_file() and not stats_path(path).is_file():
        write_stats(unpickle_vecnormalize(legacy), stats_path(path))
        written.append(stats_path(path))
    return written


def unpickle_vecnormalize(path: Path, prog: str = "hubev") -> Any:
    """The VecNormalize pickled in ``path`` (SB3's ``VecNormalize.save``), for a caller the user
    told to trust it (:data:`TRUST_FLAG`): the warning first, then ValueError naming the file and
    the type found if it holds anything else."""
    import pickle

    from stable_baselines3.common.vec_env import VecNormalize

    warn_unpickling(path, prog)
    try:
        with Path(path).open("rb") as fh:
            obj = pickle.load(fh)  # noqa: S301 - the user passed --trust-pickle
    except Exception as exc:  # a pickle can raise anything: the file is broken, say which
        raise ValueError(f"{path}: not a pickled VecNormalize ({type(exc).__name__}: "
                         f"{one_line_text(exc)})") from exc
    if not isinstance(obj, VecNormalize):
        raise ValueError(f"{path}: holds a {type(obj).__module__}.{type(obj).__qualname__}, not a "
                         "VecNormalize (SB3's VecNormalize.save)")
    return obj
