"""Hyper-parameter files of ``hubev-train`` (``configs/agents/<algo>.yaml``, shipped as
:func:`hubev_gym.config.files.config_dir` ``/ "agents"``), in the rl-zoo3 layout.

A file maps env ids to blocks; ``default`` applies to every env and an env id's block overrides
it key by key. A block holds the algorithm's constructor arguments plus these training keys:

=====================  ==========================================================================
key                    meaning
=====================  ==========================================================================
``policy``             SB3 policy class name (``MlpPolicy``)
``n_timesteps``        default budget (``--timesteps`` wins)
``n_envs``             number of training envs (``make_vec_env``)
``vec_env``            ``dummy`` (in-process), ``subproc`` (one process per env) or ``batched``
                       (the id's batched vector env through :mod:`agents.vec_env`)
``normalize``          ``false`` or VecNormalize options (``norm_obs``, ``norm_reward``, ``clip_obs``,
                       ``clip_reward``); saved with the model
``env_kwargs``         env options (:meth:`hubev_gym.envs.hubev_env.HubEVEnv.default_config`),
                       e.g. ``action_mode``
``policy_kwargs``      ``net_arch``, ``activation_fn`` (``relu``, ``tanh``, ``elu``, ``leaky_relu``),
                       ``log_std_init``, ``ortho_init``, ...
``noise_type``         off-policy exploration noise: ``normal`` or ``ornstein-uhlenbeck`` (TD3)
``noise_std``          its standard deviation, in action units
``eval_freq``          evaluate on the validation seeds every this many env steps and at the end
                       (0 = never)
``eval_episodes``      validation episodes per evaluation
``save_freq``          checkpoint every this many env steps (0 = only the one every run ends with)
``bc_epochs``          ``--init-from``: epochs of behaviour cloning (:mod:`agents.imitation`)
``bc_batch_size``      its minibatch size
``bc_learning_rate``   its Adam learning rate
``bc_validation_fraction``  share of the dataset's episodes held out for the validation loss
``bc_critic_warmup_steps``  TD3 / SAC: critic gradient steps on the dataset, actor frozen, before
                       fine-tuning (0 = none)
=====================  ==========================================================================

``learning_rate`` (and PPO's ``clip_range``) may be ``lin_<x>``: linear decay from x to 0, as in
rl-zoo3. Nothing in the file is evaluated as Python. The training keys are :class:`TrainingKeys`
(``normalize`` :class:`NormalizeOptions`, ``env_kwargs`` the env's
:class:`~hubev_gym.envs.options.EnvOptions`), validated by the parameter loader: an unknown key or
bad value is a :class:`~hubev_gym.config.errors.ConfigError` naming the file and the dotted key.
"""

from __future__ import annotations

import copy
import inspect
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from hubev_gym.config import (
    ConfigError,
    bounded,
    build,
    check_value,
    config_file,
    field_defaults,
    merge,
    parse_yaml,
    unknown_key,
)
from hubev_gym.envs.options import EnvOptions

ALGOS = ("ppo", "sac", "td3")
ACTIVATIONS = ("relu", "tanh", "elu", "leaky_relu")
VEC_ENVS = ("dummy", "subproc", "batched")


@dataclass(frozen=True)
class TrainingKeys:
    """The training keys of a block (the table above); every other key is the algorithm's."""

    policy: str = bounded(default="MlpPolicy")
    n_timesteps: int = bounded(ge=1, default=100_000)
    n_envs: int = bounded(ge=1, default=1)
    vec_env: str = bounded(choices=VEC_ENVS, default="dummy")
    normalize: Any = bounded(default=False)         # false or NormalizeOptions keys
    env_kwargs: dict = bounded(factory=dict)        # EnvOptions keys
    policy_kwargs: dict = bounded(factory=dict)
    noise_type: str | None = bounded(choices=("normal", "ornstein-uhlenbeck"), default=None)
    noise_std: float = bounded(gt=0, default=0.1)
    eval_freq: int = bounded(ge=0, default=10_000)
    eval_episodes: int = bounded(ge=1, default=5)
    save_freq: int = bounded(ge=0, default=50_000)
    bc_epochs: int = bounded(ge=1, default=30)
    bc_batch_size: int = bounded(ge=1, default=256)
    bc_learning_rate: float = bounded(gt=0, default=1e-3)
    bc_validation_fraction: float = bounded(ge=0, lt=1, default=0.2)
    bc_critic_warmup_steps: int = bounded(ge=0, default=5_000)


@dataclass(frozen=True)
class NormalizeOptions:
    """Keys of a ``normalize`` mapping (VecNormalize's arguments, its defaults)."""

    norm_obs: bool = bounded(default=True)
    norm_reward: bool = bounded(default=True)
    clip_obs: float = bounded(gt=0, default=10.0)
    clip_reward: float = bounded(gt=0, default=10.0)


TRAIN_KEYS = tuple(f.name for f in fields(TrainingKeys))
TRAIN_DEFAULTS: dict[str, Any] = field_defaults(TrainingKeys)
NORMALIZE_KEYS = tuple(f.name for f in fields(NormalizeOptions))


def default_config_path(algo: str) -> Path:
    """The shipped (or ``$HUBEV_CONFIG_DIR``'s) ``agents/<algo>.yaml``."""
    return config_file("agents", algo)


def algo_class(algo: str) -> type:
    import stable_baselines3 as sb3

    if algo not in ALGOS:
        raise ConfigError(f"algorithm {algo!r}: one of {', '.join(ALGOS)}")
    return getattr(sb3, algo.upper())


def load_agent_config(path: str | Path, algo: str, env_id: str,
                      overrides: dict | None = None) -> dict[str, Any]:
    """The block for ``env_id`` (``default`` merged with the env's own, then ``overrides``), validated."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such agent config file")
    data = parse_yaml(path.read_text(encoding="utf-8"), str(path)) or {}  # safe, no aliases
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise ConfigError(f"{path}: top level must map 'default' and env ids to blocks of keys")
    block = merge(copy.deepcopy(TRAIN_DEFAULTS), data.get("default", {}))
    block = merge(block, data.get(env_id, {}))
    block = merge(block, overrides or {})
    allowed = set(inspect.signature(algo_class(algo).__init__).parameters) - {
        "self", "policy", "env", "tensorboard_log", "verbose", "seed", "device", "_init_setup_model",
        "action_noise", "policy_kwargs"}
    _validate(block, f"{path}:", allowed)
    return block


def _validate(block: dict, where: str, algo_keys: set[str]) -> None:
    """The training keys by :class:`TrainingKeys` (and the env options, the ``normalize`` mapping,
    the activation by name), the rest must be ``algo_keys``; ConfigError naming the key."""
    unknown = [k for k in block if k not in TRAIN_KEYS and k not in algo_keys]
    if unknown:
        raise unknown_key(where, unknown[0], [*TRAIN_KEYS, *sorted(algo_keys)])
    train = build(TrainingKeys, {k: v for k, v in block.items() if k in TRAIN_KEYS}, where=where)
    build(EnvOptions, train.env_kwargs, where=f"{where} env_kwargs")
    if train.normalize is not False:
        if not isinstance(train.normalize, dict):
            raise ConfigError(f"{where} normalize = {train.normalize!r}: must be false or a mapping of "
                              f"{', '.join(NORMALIZE_KEYS)}")
        build(NormalizeOptions, train.normalize, where=f"{where} normalize")
    if "activation_fn" in train.policy_kwargs:
        check_value(str, train.policy_kwargs["activation_fn"], f"{where} policy_kwargs.activation_fn",
                    choices=ACTIVATIONS)
    for key in ("learning_rate", "clip_range"):
        v = block.get(key)
        if isinstance(v, str) and not _is_linear(v):
            raise ConfigError(f"{where} {key} = {v!r}: must be a number or 'lin_<x>' (linear decay from "
                              "x to 0)")


def _is_linear(text: str) -> bool:
    try:
        return text.startswith("lin_") and float(text[4:]) > 0
    except ValueError:
        return False


def linear_schedule(initial: float):
    """x · progress_remaining: ``initial`` at the start, 0 at the end (rl-zoo3's ``lin_<x>``)."""

    def schedule(progress_remaining: float) -> float:
        return progress_remaining * initial

    return schedule


def algo_kwargs(block: dict, n_actions: int) -> dict[str, Any]:
    """Constructor arguments of the algorithm from a validated block (schedules, noise, policy kwargs)."""
    import numpy as np
    import torch
    from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

    kwargs = {k: v for k, v in block.items() if k not in TRAIN_KEYS}
    for key in ("learning_rate", "clip_range"):
        if isinstance(kwargs.get(key), str):
            kwargs[key] = linear_schedule(float(kwargs[key][4:]))
    if "train_freq" in kwargs and isinstance(kwargs["train_freq"], list):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])
    pk = dict(block["policy_kwargs"])
    if "activation_fn" in pk:
        pk["activation_fn"] = {"relu": torch.nn.ReLU, "tanh": torch.nn.Tanh, "elu": torch.nn.ELU,
                               "leaky_relu": torch.nn.LeakyReLU}[pk["activation_fn"]]
    kwargs["policy_kwargs"] = pk
    if block["noise_type"] is not None:
        mean, sigma = np.zeros(n_actions), block["noise_std"] * np.ones(n_actions)
        noise = NormalActionNoise if block["noise_type"] == "normal" else OrnsteinUhlenbeckActionNoise
        kwargs["action_noise"] = noise(mean, sigma)
    return kwargs
