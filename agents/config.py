"""Hyper-parameter files of ``hubev-train`` (``configs/agents/<algo>.yaml``, shipped as
:func:`hubev_gym.config.files.config_dir` ``/ "agents"``). Laid out like rl-zoo3's
hyper-parameter files but **not** rl-zoo3's format: ``python -m rl_zoo3.train -conf`` refuses them
(the training keys below, such as ``vec_env``, ``eval_freq`` and the ``bc_*`` keys, are not SB3
arguments, and ``activation_fn`` is a name, not Python); ``hubev-train`` reads them.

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
:class:`~hubev_gym.envs.options.EnvOptions`), the algorithm's keys :class:`PPOKeys`,
:class:`SACKeys`, :class:`TD3Keys` and ``policy_kwargs`` :class:`PolicyKwargs` (the keys each
algorithm's policy takes, :data:`POLICY_KWARGS`), every number bounded (memory for the sizes:
:data:`MAX_WIDTH`, :data:`MAX_DEPTH`, :data:`MAX_BUFFER`, :data:`MAX_BATCH`, ...). One validator,
:func:`check_agent_config`, checks a block (``hubev-train`` on the file it reads, ``hubev-tune``
on the values it writes): an unknown key or bad value is a one-line
:class:`~hubev_gym.config.errors.ConfigError` naming the file and the dotted key.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from agents.seeds import VALIDATION_SEEDS
from hubev_gym.config import (
    ConfigError,
    bounded,
    build,
    check_value,
    config_file,
    field_defaults,
    merge,
    parse_yaml,
    short,
    unknown_key,
)
from hubev_gym.envs.options import EnvOptions

ALGOS = ("ppo", "sac", "td3")
ACTIVATIONS = ("relu", "tanh", "elu", "leaky_relu")
VEC_ENVS = ("dummy", "subproc", "batched")

MAX_TIMESTEPS = 1_000_000_000
"""Most env steps of a run (and of any step count: evaluation, checkpoint and warm-up periods):
500 times the shipped PPO budget (2e6)."""
MAX_ENVS = 64
"""Most training envs: ``subproc`` runs a process per env; 64 is more than any workstation's cores."""
MAX_WIDTH = 1024
"""Widest hidden layer. With :data:`MAX_DEPTH` layers a network has at most 8 x 1024² = 8.4 M
weights, 34 MB in float32 and ~0.13 GB with its gradient and Adam's two moments; SAC trains five
(actor, two critics, their targets): ~0.7 GB. rl-zoo3's largest is 400 x 300."""
MAX_DEPTH = 8
"""Most hidden layers of a network (as :data:`MAX_WIDTH`; rl-zoo3's deepest has 3)."""
MAX_BATCH = 8192
"""Largest minibatch: 8192 x 1024 x 8 layers of float32 activations = 0.27 GB, twice that with
the backward pass (rl-zoo3 searches up to 2048)."""
MAX_BUFFER = 2_000_000
"""Largest replay buffer: a transition is an observation and the next one (2 x 51 float32), the
action (4) and 3 scalars, ~440 B; 2 M of them are ~0.9 GB (rl-zoo3's default is 1 M)."""
MAX_ROLLOUT_STEPS = 16_384
"""Most PPO steps per env and rollout: 8 x rl-zoo3's largest (2048); with :data:`MAX_ENVS` envs
1 M transitions of ~250 B (observation, action, 6 scalars in float32), 0.25 GB."""
LEARNING_RATE = {"ge": 1e-7, "le": 1.0}
"""Bounds of every learning rate: below 1e-7 a million Adam updates move a weight by < 0.1
(nothing is learned); at 1 a step is as large as the weights themselves."""
GAMMA = {"ge": 0.5, "le": 1.0}
"""Bounds of the discount: 1/(1 − γ) >= 2 control steps (a shorter horizon sees no consequence of
an action); 1 is the undiscounted return (the tuners search 0.9 .. 0.9999)."""


@dataclass(frozen=True)
class TrainingKeys:
    """The training keys of a block (the table above); every other key is the algorithm's."""

    policy: str = bounded(choices=("MlpPolicy",), default="MlpPolicy")  # the observations are flat vectors
    n_timesteps: int = bounded(ge=1, le=MAX_TIMESTEPS, default=100_000)  # see MAX_TIMESTEPS
    n_envs: int = bounded(ge=1, le=MAX_ENVS, default=1)  # see MAX_ENVS
    vec_env: str = bounded(choices=VEC_ENVS, default="dummy")
    normalize: Any = bounded(default=False)         # false or NormalizeOptions keys
    env_kwargs: dict = bounded(factory=dict)        # EnvOptions keys
    policy_kwargs: dict = bounded(factory=dict)     # PolicyKwargs keys
    noise_type: str | None = bounded(choices=("normal", "ornstein-uhlenbeck"), default=None)
    # in action units (actions lie in [-1, 1]): 0.1 % .. 2, where every noisy action is clipped
    noise_std: float = bounded(ge=1e-3, le=2, default=0.1)
    eval_freq: int = bounded(ge=0, le=MAX_TIMESTEPS, default=10_000)  # 0: never
    # at most one episode per validation seed (agents/seeds.py)
    eval_episodes: int = bounded(ge=1, le=len(VALIDATION_SEEDS), default=5)
    save_freq: int = bounded(ge=0, le=MAX_TIMESTEPS, default=50_000)  # 0: only at the end
    bc_epochs: int = bounded(ge=1, le=1000, default=30)  # passes over the dataset (30 shipped)
    bc_batch_size: int = bounded(ge=1, le=MAX_BATCH, default=256)  # see MAX_BATCH
    bc_learning_rate: float = bounded(**LEARNING_RATE, default=1e-3)  # see LEARNING_RATE
    bc_validation_fraction: float = bounded(ge=0, lt=1, default=0.2)  # a share; 0: no validation loss
    bc_critic_warmup_steps: int = bounded(ge=0, le=1_000_000, default=5_000)  # 200 x the shipped 5000


@dataclass(frozen=True)
class NormalizeOptions:
    """Keys of a ``normalize`` mapping (VecNormalize's arguments, its defaults)."""

    norm_obs: bool = bounded(default=True)
    norm_reward: bool = bounded(default=True)
    # in standard deviations: below 0.1 every feature is clipped flat, 1000 never clips
    clip_obs: float = bounded(ge=0.1, le=1000, default=10.0)
    clip_reward: float = bounded(ge=0.1, le=1000, default=10.0)  # as clip_obs


@dataclass(frozen=True)
class PolicyKwargs:
    """Keys of ``policy_kwargs`` (the SB3 policy's arguments; a key left out keeps the policy's
    default); each algorithm's policy takes some of them (:data:`POLICY_KWARGS`)."""

    net_arch: Any = bounded(default=None)  # layer widths: a list, or per head (checked by _check_net_arch)
    activation_fn: str = bounded(choices=ACTIVATIONS, default="tanh")  # by name (algo_kwargs maps it)
    # log σ of the Gaussian policy: SB3's SAC clamps it to [-20, 2] (σ 2e-9 .. 7.4 action units)
    log_std_init: float = bounded(ge=-20, le=2, default=0.0)
    ortho_init: bool = bounded(default=True)
    full_std: bool = bounded(default=True)
    use_expln: bool = bounded(default=False)
    squash_output: bool = bounded(default=False)
    clip_mean: float = bounded(ge=0.1, le=100, default=2.0)  # SAC's pre-tanh mean clip (gSDE): 2 in SB3
    n_critics: int = bounded(ge=1, le=10, default=2)  # Q networks (2 in SB3), each as large as the actor
    share_features_extractor: bool = bounded(default=False)


POLICY_KWARGS = {
    "ppo": ("net_arch", "activation_fn", "log_std_init", "ortho_init", "full_std", "use_expln",
            "squash_output", "share_features_extractor"),
    "sac": ("net_arch", "activation_fn", "log_std_init", "use_expln", "clip_mean", "n_critics",
            "share_features_extractor"),
    "td3": ("net_arch", "activation_fn", "n_critics", "share_features_extractor"),
}
"""The ``policy_kwargs`` keys of each algorithm's policy (SB3's ActorCriticPolicy, SACPolicy,
TD3Policy; feature extractors and optimiser classes are Python objects, not file values)."""
NET_ARCH_HEADS = {"ppo": ("pi", "vf"), "sac": ("pi", "qf"), "td3": ("pi", "qf")}
"""The heads a ``net_arch`` mapping names (PPO: policy and value; SAC, TD3: actor and critic)."""


def _schedule_error(name: str, value: Any, bounds: dict[str, float]) -> list[str]:
    """The message for a ``name`` that must be a number or ``lin_<x>`` (x its initial value)
    within ``bounds``; none if it is."""
    shown = value
    if isinstance(value, str):
        if not _is_linear(value):
            return [f"{name} = {short(value)}: must be a number or 'lin_<x>' (linear decay from x to 0)"]
        value = float(value[4:])
    try:
        check_value(float, value, name, **bounds)
    except ConfigError as exc:
        text = str(exc)
        return [text if shown is value else f"{name} = {short(shown)}: {text.split(': ', 1)[1]} "
                "(the initial value)"]
    return []


def _train_freq_error(value: Any) -> list[str]:
    """``train_freq``: a number of steps, or [n, 'step' | 'episode']."""
    n = value
    if isinstance(value, (list, tuple)):
        if len(value) != 2 or value[1] not in ("step", "episode"):
            return [f"train_freq = {short(value)}: must be n or [n, 'step' | 'episode']"]
        n = value[0]
    try:
        check_value(int, n, "train_freq", ge=1, le=100_000)
    except ConfigError as exc:
        return [str(exc)]
    return []


@dataclass(frozen=True)
class PPOKeys:
    """PPO's keys (SB3's arguments and defaults; rl-zoo3's search ranges lie inside every bound)."""

    learning_rate: Any = bounded(default=3e-4)  # a number or lin_<x>, within LEARNING_RATE
    n_steps: int = bounded(ge=8, le=MAX_ROLLOUT_STEPS, default=2048)  # per env; 8: rl-zoo3's smallest
    batch_size: int = bounded(ge=2, le=MAX_BATCH, default=64)  # >= 2: the advantages are normalised over it
    n_epochs: int = bounded(ge=1, le=100, default=10)  # passes per rollout: rl-zoo3 1-20, more only overfit
    gamma: float = bounded(**GAMMA, default=0.99)  # see GAMMA
    gae_lambda: float = bounded(ge=0, le=1, default=0.95)  # 0: one-step TD .. 1: Monte Carlo
    clip_range: Any = bounded(default=0.2)  # a number or lin_<x>, 0.01 .. 1 (the ratio's 1 ± ε)
    # value clip in return units (normalised returns are O(1 .. 1000)); None: no clip
    clip_range_vf: float | None = bounded(ge=1e-3, le=1e4, default=None)
    normalize_advantage: bool = bounded(default=True)
    # entropy bonus in reward units per step (a HubEV step's reward is O(1))
    ent_coef: float = bounded(ge=0, le=10, default=0.0)
    vf_coef: float = bounded(ge=0, le=10, default=0.5)  # the value loss's weight (rl-zoo3 0-1)
    # gradient-norm clip: below 0.01 nothing moves, above 100 it never clips (rl-zoo3 0.3-5)
    max_grad_norm: float = bounded(ge=0.01, le=100, default=0.5)
    use_sde: bool = bounded(default=False)
    sde_sample_freq: int = bounded(ge=-1, le=MAX_TIMESTEPS, default=-1)  # -1: once per rollout
    target_kl: float | None = bounded(ge=1e-4, le=1, default=None)  # KL per update; None: no early stop
    stats_window_size: int = bounded(ge=1, le=10_000, default=100)  # episodes averaged in the logs

    def check(self) -> list[str]:
        return (_schedule_error("learning_rate", self.learning_rate, LEARNING_RATE)
                + _schedule_error("clip_range", self.clip_range, {"ge": 0.01, "le": 1}))


@dataclass(frozen=True)
class OffPolicyKeys:
    """The keys SAC and TD3 share (SB3's arguments and defaults)."""

    learning_rate: Any = bounded(default=3e-4)  # a number or lin_<x>, within LEARNING_RATE
    buffer_size: int = bounded(ge=100, le=MAX_BUFFER, default=1_000_000)  # >= 1 s of driving; see MAX_BUFFER
    learning_starts: int = bounded(ge=0, le=MAX_TIMESTEPS, default=100)  # env steps before the first update
    batch_size: int = bounded(ge=2, le=MAX_BATCH, default=256)  # as PPO's
    # Polyak factor: below 1e-4 a target takes 10^4 updates to follow; 1 copies every update
    tau: float = bounded(ge=1e-4, le=1, default=0.005)
    gamma: float = bounded(**GAMMA, default=0.99)  # see GAMMA
    train_freq: Any = bounded(default=1)  # n (1 .. 100000) or [n, 'step' | 'episode']
    # updates per rollout: -1 (as many as env steps) or 1 .. 1000 (0 would never train)
    gradient_steps: int = bounded(ge=-1, le=1000, default=1)
    n_steps: int = bounded(ge=1, le=100, default=1)  # n-step returns: 100 steps = 1 s of driving
    stats_window_size: int = bounded(ge=1, le=10_000, default=100)  # as PPO's

    def check(self) -> list[str]:
        errs = _schedule_error("learning_rate", self.learning_rate, LEARNING_RATE)
        errs += _train_freq_error(self.train_freq)
        if self.gradient_steps == 0:
            errs.append("gradient_steps = 0: must be -1 (as many as env steps) or >= 1 (0 never trains)")
        return errs


def _auto_error(name: str, value: Any, bounds: dict[str, float]) -> list[str]:
    """The message for a ``name`` that must be ``auto``, ``auto_<x>`` (``ent_coef``: x the initial
    value) or a number within ``bounds``; none if it is."""
    if value == "auto":
        return []
    shown, number = value, value
    if name == "ent_coef" and isinstance(value, str) and value.startswith("auto_"):
        try:
            number = float(value[5:])
        except ValueError:
            pass
        bounds = {"ge": 1e-6, "le": bounds["le"]}  # an initial value: > 0 (it is learned in log)
    if isinstance(number, str):
        forms = "'auto', 'auto_<x>' or a number" if name == "ent_coef" else "'auto' or a number"
        return [f"{name} = {short(value)}: must be {forms}"]
    try:
        check_value(float, number, name, **bounds)
    except ConfigError as exc:
        text = str(exc)
        return [text if shown is number else f"{name} = {short(shown)}: {text.split(': ', 1)[1]}"]
    return []


@dataclass(frozen=True)
class SACKeys(OffPolicyKeys):
    """SAC's keys."""

    ent_coef: Any = bounded(default="auto")  # auto, auto_<x> or a number 0 .. 10 (as PPO's)
    target_update_interval: int = bounded(ge=1, le=100_000, default=1)  # gradient steps per target update
    target_entropy: Any = bounded(default="auto")  # auto (−dim A) or a number, ±100 (25 x dim A)
    use_sde: bool = bounded(default=False)
    sde_sample_freq: int = bounded(ge=-1, le=MAX_TIMESTEPS, default=-1)  # as PPO's
    use_sde_at_warmup: bool = bounded(default=False)

    def check(self) -> list[str]:
        return (super().check() + _auto_error("ent_coef", self.ent_coef, {"ge": 0, "le": 10})
                + _auto_error("target_entropy", self.target_entropy, {"ge": -100, "le": 100}))


@dataclass(frozen=True)
class TD3Keys(OffPolicyKeys):
    """TD3's keys."""

    policy_delay: int = bounded(ge=1, le=100, default=2)  # critic updates per actor update
    target_policy_noise: float = bounded(ge=0, le=1, default=0.2)  # σ in action units (actions in [-1, 1])
    target_noise_clip: float = bounded(ge=0, le=1, default=0.5)  # as target_policy_noise


ALGO_KEYS: dict[str, type] = {"ppo": PPOKeys, "sac": SACKeys, "td3": TD3Keys}
"""The schema of each algorithm's keys."""
TRAIN_KEYS = tuple(f.name for f in fields(TrainingKeys))
TRAIN_DEFAULTS: dict[str, Any] = field_defaults(TrainingKeys)
NORMALIZE_KEYS = tuple(f.name for f in fields(NormalizeOptions))


def default_config_path(algo: str) -> Path:
    """The shipped (or ``$HUBEV_CONFIG_DIR``'s) ``agents/<algo>.yaml``."""
    return config_file("agents", algo)


def _check_algo(algo: str) -> None:
    if algo not in ALGOS:
        raise ConfigError(f"algorithm {short(algo)}: one of {', '.join(ALGOS)}")


def algo_class(algo: str) -> type:
    import stable_baselines3 as sb3

    _check_algo(algo)
    return getattr(sb3, algo.upper())


def load_agent_config(path: str | Path, algo: str, env_id: str,
                      overrides: dict | None = None) -> dict[str, Any]:
    """The block for ``env_id`` (``default`` merged with the env's own, then ``overrides``),
    validated by :func:`check_agent_config`."""
    _check_algo(algo)
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such agent config file")
    data = parse_yaml(path.read_text(encoding="utf-8"), str(path)) or {}  # safe, no aliases
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise ConfigError(f"{path}: top level must map 'default' and env ids to blocks of keys")
    block = merge(copy.deepcopy(TRAIN_DEFAULTS), data.get("default", {}))
    block = merge(block, data.get(env_id, {}))
    block = merge(block, overrides or {})
    check_agent_config(block, f"{path}:", algo)
    return block


def check_agent_config(block: dict, where: str, algo: str) -> None:
    """Check one block of ``algo``'s hyper-parameters (training keys and the algorithm's, any of
    them missing: the defaults); ConfigError naming ``where`` (as :func:`~hubev_gym.config.build`:
    a file ``x.yaml:``) and the dotted key, on one line. What ``hubev-train`` runs on a file, and
    what ``hubev-tune`` runs on the values it writes."""
    _check_algo(algo)
    if not isinstance(block, dict):
        raise ConfigError(f"{where.rstrip(': ') or 'agent config'}: expected a mapping of keys, got "
                          f"{type(block).__name__}")
    schema = ALGO_KEYS[algo]
    algo_keys = tuple(f.name for f in fields(schema))
    unknown = [k for k in block if k not in TRAIN_KEYS and k not in algo_keys]
    if unknown:
        raise unknown_key(where, unknown[0], [*TRAIN_KEYS, *algo_keys])
    train = build(TrainingKeys, {k: v for k, v in block.items() if k in TRAIN_KEYS}, where=where)
    build(schema, {k: v for k, v in block.items() if k in algo_keys}, where=where)
    build(EnvOptions, train.env_kwargs, where=f"{where} env_kwargs")
    if train.normalize is not False:
        if not isinstance(train.normalize, dict):
            raise ConfigError(f"{where} normalize = {short(train.normalize)}: must be false or a mapping "
                              f"of {', '.join(NORMALIZE_KEYS)}")
        build(NormalizeOptions, train.normalize, where=f"{where} normalize")
    _check_policy_kwargs(train.policy_kwargs, f"{where} policy_kwargs", algo)
    if algo == "ppo" and train.noise_type is not None:
        raise ConfigError(f"{where} noise_type = {train.noise_type!r}: action noise is SAC's and TD3's "
                          "exploration; PPO explores with its policy's σ (policy_kwargs.log_std_init)")


def _check_policy_kwargs(kwargs: dict, where: str, algo: str) -> None:
    """``policy_kwargs``: the keys :data:`POLICY_KWARGS` gives ``algo``, by :class:`PolicyKwargs`,
    and the ``net_arch`` (:func:`_check_net_arch`)."""
    allowed = POLICY_KWARGS[algo]
    unknown = [k for k in kwargs if k not in allowed]
    if unknown:
        raise unknown_key(where, unknown[0], allowed)
    build(PolicyKwargs, kwargs, where=where)
    if kwargs.get("net_arch") is not None:
        _check_net_arch(kwargs["net_arch"], f"{where}.net_arch", NET_ARCH_HEADS[algo], algo)


def _check_net_arch(arch: Any, where: str, heads: tuple[str, str], algo: str) -> None:
    """A list of layer widths (every head the same), or a mapping of ``heads`` to lists (SAC and
    TD3 need both); each list at most :data:`MAX_DEPTH` long, each width 1 .. :data:`MAX_WIDTH`."""
    if isinstance(arch, dict):
        unknown = [k for k in arch if k not in heads]
        if unknown:
            raise unknown_key(where, unknown[0], heads)
        missing = [h for h in heads if h not in arch]
        if missing and algo != "ppo":
            raise ConfigError(f"{where}: missing {missing[0]!r} ({algo.upper()} needs both {heads[0]} "
                              f"and {heads[1]}, or one list for both)")
        for head, layers in arch.items():
            _check_layers(layers, f"{where}.{head}")
        return
    _check_layers(arch, where)


def _check_layers(layers: Any, where: str) -> None:
    if not isinstance(layers, (list, tuple)):
        raise ConfigError(f"{where} = {short(layers)}: expected a list of layer widths (or a mapping of "
                          "heads to lists)")
    if len(layers) > MAX_DEPTH:
        raise ConfigError(f"{where}: {len(layers)} layers, at most {MAX_DEPTH} (MAX_DEPTH: memory)")
    for i, width in enumerate(layers):
        check_value(int, width, f"{where}[{i}]", ge=1, le=MAX_WIDTH)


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
