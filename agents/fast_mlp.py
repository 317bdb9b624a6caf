"""The deterministic action of an SB3 MLP policy in NumPy float32 (no torch call per step).

SB3's ``policy.predict`` of one observation costs ~0.2-0.4 ms on one thread, almost all of it
overhead around a network of ~80 k multiply-adds (tensor conversion, preprocessing, module and
distribution dispatch). :func:`numpy_actor` copies the weights out of the torch modules once and
returns a :class:`NumpyActor` computing what ``predict(obs, deterministic=True)`` returns:

* PPO / A2C (``ActorCriticPolicy``, diagonal Gaussian): ``mlp_extractor.policy_net`` then
  ``action_net`` (the Gaussian's mean), clipped to the action Box;
* SAC (``SACPolicy``, squashed Gaussian): ``actor.latent_pi`` then ``actor.mu``, ``tanh``, then
  unscaled from [-1, 1] to the Box (``low + 0.5 (a + 1) (high - low)``, SB3's ``unscale_action``);
* TD3 / DDPG (``TD3Policy``): ``actor.mu`` (its last module the ``tanh``), then unscaled.

Supported: exactly these policy classes, a ``FlattenExtractor``, a Box observation that is not an
image, a Box action, ``nn.Linear`` (with or without bias) and the activations ReLU, Tanh, ELU,
LeakyReLU, Identity; gSDE, a subclass, another module (LayerNorm, Dropout, a custom activation, a
CNN) raise :class:`UnsupportedNetwork` naming it (the caller then keeps torch). The observation
normaliser (``normalize_obs`` of :class:`agents.model_files.ObsNormalizer`) runs first, in the
same call. Results equal torch's to float32 round-off (a different summation order in the matrix
products), not bit for bit. One thread: matrices up to 256 x 256 stay below OpenBLAS's
threading threshold (checked on numpy's OpenBLAS 0.3.31: its worker thread stays idle).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

__all__ = ["NumpyActor", "UnsupportedNetwork", "numpy_actor"]

Activation = Callable[[np.ndarray], np.ndarray]


class UnsupportedNetwork(ValueError):
    """A policy the NumPy path cannot reproduce exactly (the message names the part)."""


def _relu(x: np.ndarray) -> np.ndarray:
    return np.maximum(x, 0.0, out=x)


def _tanh(x: np.ndarray) -> np.ndarray:
    return np.tanh(x, out=x)


def _elu(alpha: float) -> Activation:
    a = np.float32(alpha)
    return lambda x: np.where(x > 0.0, x, a * np.expm1(np.minimum(x, 0.0)))  # no overflow for x > 88


def _leaky_relu(slope: float) -> Activation:
    s = np.float32(slope)
    return lambda x: np.where(x > 0.0, x, x * s)


def _activation(module: Any) -> Activation | None:
    """The NumPy twin of a torch activation module (None for Identity); UnsupportedNetwork else."""
    from torch import nn

    kind = type(module)
    if kind is nn.ReLU:
        return _relu
    if kind is nn.Tanh:
        return _tanh
    if kind is nn.ELU:
        return _elu(module.alpha)
    if kind is nn.LeakyReLU:
        return _leaky_relu(module.negative_slope)
    if kind is nn.Identity:
        return None
    raise UnsupportedNetwork(f"module {module!r} (supported: Linear, ReLU, Tanh, ELU, LeakyReLU, Identity)")


Layer = tuple[np.ndarray, "np.ndarray | None", "list[Activation]"]


def _layers(*modules: Any) -> list[Layer]:
    """``(weight (n_in, n_out), bias (n_out,) or None, activations after it)`` per ``nn.Linear``
    of ``modules`` (nested ``nn.Sequential`` flattened), float32 copies."""
    from torch import nn

    flat: list[Any] = []

    def walk(m: Any) -> None:
        if type(m) is nn.Sequential:
            for child in m:
                walk(child)
        else:
            flat.append(m)

    for m in modules:
        walk(m)
    layers: list[Layer] = []
    for m in flat:
        if type(m) is nn.Linear:
            w = np.ascontiguousarray(m.weight.detach().cpu().numpy().T, dtype=np.float32)
            b = None if m.bias is None else m.bias.detach().cpu().numpy().astype(np.float32)
            layers.append((w, b, []))
            continue
        act = _activation(m)
        if not layers:
            raise UnsupportedNetwork(f"module {m!r} before the first Linear layer")
        if act is not None:
            layers[-1][2].append(act)
    if not layers:
        raise UnsupportedNetwork("no Linear layer")
    return layers


class NumpyActor:
    """``actor(obs) -> action``: normaliser, MLP, tanh squash (SAC), then unscale or clip to the
    action Box, in float32.

    Parameters
    ----------
    layers:
        ``(weight (n_in, n_out), bias (n_out,) or None, activations)`` per Linear layer.
    low, high:
        The action Box bounds, shape ``action_shape``, in the space's dtype (as SB3 uses them).
    squash:
        True: the network's output lies in [-1, 1] (tanh) and is mapped onto ``[low, high]``
        (SB3's ``unscale_action``); False: it is clipped to ``[low, high]``.
    obs_shape, action_shape:
        The policy's observation and action shapes.
    normalizer:
        ``normalize_obs(obs) -> obs`` applied first (None: observations go in as they are).
    """

    def __init__(self, layers: list[Layer], low: np.ndarray, high: np.ndarray, squash: bool,
                 obs_shape: tuple[int, ...], action_shape: tuple[int, ...], normalizer: Any = None):
        self.layers = layers
        self.low, self.high = low, high
        self.squash = bool(squash)
        self._range = high - low
        self.obs_shape, self.action_shape = tuple(obs_shape), tuple(action_shape)
        self._n_in = int(np.prod(self.obs_shape))
        self.normalizer = normalizer

    def __call__(self, observation: np.ndarray) -> np.ndarray:
        """The action (``action_shape``, float32) of one observation (``obs_shape``), or of a batch
        (``(n, *obs_shape)`` -> ``(n, *action_shape)``), as ``predict(deterministic=True)``."""
        obs = np.asarray(observation)
        batched = obs.shape != self.obs_shape
        if batched and obs.shape[1:] != self.obs_shape:
            raise ValueError(f"observation of shape {obs.shape}: the policy takes {self.obs_shape} "
                             f"or a batch (n, {', '.join(map(str, self.obs_shape))})")
        if self.normalizer is not None:
            obs = self.normalizer.normalize_obs(np.asarray(obs, np.float32))
        x = np.asarray(obs, np.float32).reshape((-1, self._n_in) if batched else (self._n_in,))
        for w, b, acts in self.layers:
            x = x @ w
            if b is not None:
                x += b
            for act in acts:
                x = act(x)
        if self.squash:  # SB3's unscale_action, in its order of operations
            x = self.low + (np.float32(0.5) * (x + np.float32(1.0)) * self._range)
        else:  # np.clip's arithmetic (maximum, then minimum), without its Python-level overhead
            x = np.minimum(np.maximum(x, self.low), self.high)
        return x.reshape((-1, *self.action_shape) if batched else self.action_shape)


def _box_or_raise(space: Any, what: str) -> None:
    from gymnasium import spaces
    from stable_baselines3.common.preprocessing import is_image_space

    if type(space) is not spaces.Box:
        raise UnsupportedNetwork(f"{what} space {space} is not a Box")
    if what == "observation" and is_image_space(space):
        raise UnsupportedNetwork(f"image observation space {space} (a CNN policy)")


def _flatten_or_raise(extractor: Any) -> None:
    from stable_baselines3.common.torch_layers import FlattenExtractor

    if type(extractor) is not FlattenExtractor:
        raise UnsupportedNetwork(f"features extractor {type(extractor).__name__} (only FlattenExtractor)")


def numpy_actor(policy: Any, normalizer: Any = None) -> NumpyActor:
    """The :class:`NumpyActor` of an SB3 policy network (``model.policy``), weights copied now;
    :class:`UnsupportedNetwork` for anything but the plain MLP policies of PPO, A2C, SAC, TD3, DDPG."""
    from stable_baselines3.common.distributions import DiagGaussianDistribution
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.common.torch_layers import MlpExtractor
    from stable_baselines3.sac.policies import SACPolicy
    from stable_baselines3.td3.policies import TD3Policy
    from torch import nn

    kind = type(policy)
    _box_or_raise(policy.observation_space, "observation")
    _box_or_raise(policy.action_space, "action")
    if kind is ActorCriticPolicy:
        if type(policy.action_dist) is not DiagGaussianDistribution:
            raise UnsupportedNetwork(f"action distribution {type(policy.action_dist).__name__} "
                                     "(only DiagGaussianDistribution: no gSDE)")
        if type(policy.mlp_extractor) is not MlpExtractor:
            raise UnsupportedNetwork(f"mlp_extractor {type(policy.mlp_extractor).__name__}")
        _flatten_or_raise(policy.pi_features_extractor)
        layers, squash = _layers(policy.mlp_extractor.policy_net, policy.action_net), policy.squash_output
    elif kind is SACPolicy:
        actor = policy.actor
        if actor.use_sde:
            raise UnsupportedNetwork("SAC with gSDE")
        _flatten_or_raise(actor.features_extractor)
        layers = _layers(actor.latent_pi, actor.mu, nn.Tanh())  # the squashed Gaussian's mode
        squash = True
    elif kind is TD3Policy:
        _flatten_or_raise(policy.actor.features_extractor)
        layers, squash = _layers(policy.actor.mu), True
    else:
        raise UnsupportedNetwork(f"policy class {kind.__module__}.{kind.__name__}")
    if squash != policy.squash_output:
        raise UnsupportedNetwork(f"{kind.__name__} with squash_output={policy.squash_output}")
    space = policy.action_space
    return NumpyActor(layers, space.low.copy(), space.high.copy(), squash,
                      policy.observation_space.shape, space.shape, normalizer)
