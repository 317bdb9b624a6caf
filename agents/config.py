"""Hyper-parameter files of ``hubev-train`` (``configs/agents/<algo>.yaml``), in the rl-zoo3 layout.

A file maps env ids to blocks; ``default`` applies to every env and an env id's block overrides
it key by key. A block holds the algorithm's constructor arguments plus these training keys:

=====================  ==========================================================================
key                    meaning
=====================  ==========================================================================
``policy``             SB3 policy class name (``MlpPolicy``)
``n_timesteps``        default budget (``--timesteps`` wins)
``n_envs``             number of training envs (``make_vec_env``)
``vec_env``            ``dummy`` (in-process) or ``subproc`` (one process per env)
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
=====================  ==========================================================================

``learning_rate`` (and PPO's ``clip_range``) may be ``lin_<x>``: linear decay from x to 0, as in
rl-zoo3. Unknown keys are errors naming the file; nothing in the file is evaluated as Python.
"""

from __future__ import annotations

import copy
import inspect
from pathlib import Path
from typing import Any

import yaml

from hubev_gym.params import CONFIG_DIR, ConfigError, merge

ALGOS = ("ppo", "sac", "td3")
TRAIN_KEYS = ("policy", "n_timesteps", "n_envs", "vec_env", "normalize", "env_kwargs", "policy_kwargs",
              "noise_type", "noise_std", "eval_freq", "eval_episodes", "save_freq")
TRAIN_DEFAULTS: dict[str, Any] = {"policy": "MlpPolicy", "n_timesteps": 100_000, "n_envs": 1,
                                  "vec_env": "dummy", "normalize": False, "env_kwargs": {},
                                  "policy_kwargs": {}, "noise_type": None, "noise_std": 0.1,
                                  "eval_freq": 10_000, "eval_episodes": 5, "save_freq": 50_000}
NORMALIZE_KEYS = ("norm_obs", "norm_reward", "clip_obs", "clip_reward")
ACTIVATIONS = ("relu", "tanh", "elu", "leaky_relu")


def default_config_path(algo: str) -> Path:
    return CONFIG_DIR / "agents" / f"{algo}.yaml"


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
    data = yaml.safe_load(path.read_text()) or {}
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise ConfigError(f"{path}: top level must map 'default' and env ids to blocks of keys")
    block = merge(copy.deepcopy(TRAIN_DEFAULTS), data.get("default", {}))
    block = merge(block, data.get(env_id, {}))
    block = merge(block, overrides or {})
    allowed = set(inspect.signature(algo_class(algo).__init__).parameters) - {
        "self", "policy", "env", "tensorboard_log", "verbose", "seed", "device", "_init_setup_model",
        "action_noise", "policy_kwargs"}
    unknown = sorted(set(block) - set(TRAIN_KEYS) - allowed)
    if unknown:
        raise ConfigError(f"{path}: unknown key {unknown[0]!r} for {algo.upper()} "
                          f"(training keys: {', '.join(TRAIN_KEYS)}; "
                          f"algorithm keys: {', '.join(sorted(allowed))})")
    _check(block, path)
    return block


def _check(block: dict, path: Path) -> None:
    def bad(key: str, why: str) -> ConfigError:
        return ConfigError(f"{path}: {key} = {block[key]!r}: {why}")

    for key in ("n_timesteps", "n_envs", "eval_episodes"):
        if isinstance(block[key], bool) or not isinstance(block[key], int) or block[key] < 1:
            raise bad(key, "must be an integer >= 1")
    for key in ("eval_freq", "save_freq"):
        if isinstance(block[key], bool) or not isinstance(block[key], int) or block[key] < 0:
            raise bad(key, "must be an integer >= 0")
    if block["vec_env"] not in ("dummy", "subproc"):
        raise bad("vec_env", "must be 'dummy' or 'subproc'")
    norm = block["normalize"]
    if norm is not False and not (isinstance(norm, dict) and set(norm) <= set(NORMALIZE_KEYS)):
        raise bad("normalize", f"must be false or a mapping of {', '.join(NORMALIZE_KEYS)}")
    for key in ("env_kwargs", "policy_kwargs"):
        if not isinstance(block[key], dict):
            raise bad(key, "must be a mapping")
    act = block["policy_kwargs"].get("activation_fn")
    if act is not None and act not in ACTIVATIONS:
        raise ConfigError(f"{path}: policy_kwargs.activation_fn = {act!r}: one of {', '.join(ACTIVATIONS)}")
    if block["noise_type"] not in (None, "normal", "ornstein-uhlenbeck"):
        raise bad("noise_type", "must be null, 'normal' or 'ornstein-uhlenbeck'")
    for key in ("learning_rate", "clip_range"):
        v = block.get(key)
        if isinstance(v, str) and not _is_linear(v):
            raise bad(key, "a number or 'lin_<x>' (linear decay from x to 0)")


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
