"""The deterministic action of an SB3 MLP policy, the same bits on every x86-64 CPU (no torch
call per step).

SB3's ``policy.predict`` of one observation costs ~0.2-0.4 ms on one thread, almost all of it
overhead around a network of ~80 k multiply-adds (tensor conversion, preprocessing, module and
distribution dispatch). :func:`numpy_actor` copies the weights out of the torch modules once and
returns a :class:`NumpyActor` computing what ``predict(obs, deterministic=True)`` returns:

* PPO / A2C (``ActorCriticPolicy``, diagonal Gaussian): ``mlp_extractor.policy_net`` then
  ``action_net`` (the Gaussian's mean), clipped to the action Box;
* SAC (``SACPolicy``, squashed Gaussian): ``actor.latent_pi`` then ``actor.mu``, ``tanh``, then
  unscaled from [-1, 1] to the Box (``low + 0.5 (a + 1) (high - low)``, SB3's ``unscale_action``);
* TD3 / DDPG (``TD3Policy``): ``actor.mu`` (its last module the ``tanh``), then unscaled.

**The arithmetic rule** (docs/design.md, "Numbers that reproduce"): the network runs in one
compiled kernel (:func:`mlp_forward`), never in BLAS. Inputs and float32 weights are widened to
float64 (exactly); each output unit of a layer is ``((0 + x_0 w_0j) + x_1 w_1j) + ... + b_j``,
summed in input order, with separate multiplies and adds (numba without ``fastmath``: no FMA
contraction, no reassociation; vector lanes run over output units, never inside one sum);
activations come from :mod:`hubev_gym.detmath` (only IEEE-exact operations, no libm); the
network's output is rounded to float32 once, and the Box map runs in float32 as SB3's does. So
the action is a function of the weights and the observation alone: the same for every BLAS
kernel (``OPENBLAS_CORETYPE``), thread count and instruction set. A matrix product in BLAS, by
contrast, sums in a blocking order that the kernel picks per CPU, and a policy that switches
motor patterns turns that last bit into a different episode.

Against SB3's ``predict`` (float32 torch) the result agrees to float32 round-off (torch's own
error: tests/test_fast_mlp.py derives the tolerance), not bit for bit; the kernel is the more
accurate of the two.

Supported: exactly these policy classes, a ``FlattenExtractor``, a Box observation that is not an
image, a Box action, ``nn.Linear`` (with or without bias) and the activations ReLU, Tanh, ELU,
LeakyReLU, Identity; gSDE, a subclass, another module (LayerNorm, Dropout, a custom activation, a
CNN) raise :class:`UnsupportedNetwork` naming it (the caller then keeps torch). The observation
normaliser (``normalize_obs`` of :class:`agents.model_files.ObsNormalizer`, element-wise float64
arithmetic, itself CPU-independent) runs first, in the same call.
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numba
import numpy as np

from hubev_gym import detmath

__all__ = ["Activation", "NumpyActor", "UnsupportedNetwork", "mlp_forward", "numpy_actor"]

IDENTITY, RELU, TANH, ELU, LEAKY_RELU = range(5)
"""Activation codes of :func:`mlp_forward`."""


class UnsupportedNetwork(ValueError):
    """A policy the compiled path cannot reproduce exactly (the message names the part)."""


@numba.njit(cache=True)
def _activate(v: float, code: int, param: float) -> float:
    """One activation of a float64 pre-activation ``v`` (``param``: ELU's alpha, the leaky slope)."""
    if code == RELU:
        return v if v > 0.0 else 0.0
    if code == TANH:
        return detmath.tanh(v)
    if code == ELU:
        return v if v > 0.0 else param * detmath.expm1(v)
    if code == LEAKY_RELU:
        return v if v > 0.0 else v * param
    return v


@numba.njit(cache=True)
def _activate_array(x: np.ndarray, code: int, param: float) -> np.ndarray:
    out = np.empty(x.size)
    flat = x.ravel()
    for i in range(flat.size):
        out[i] = _activate(float(flat[i]), code, param)
    return out.reshape(x.shape)


@numba.njit(cache=True)
def mlp_forward(x: np.ndarray, weights: np.ndarray, biases: np.ndarray, shape: np.ndarray,
                w_start: np.ndarray, b_start: np.ndarray, act_start: np.ndarray, act_code: np.ndarray,
                act_param: np.ndarray, out: np.ndarray) -> None:
    """The network on each row of ``x`` (n, n_in) float64, into ``out`` (n, n_out) float64.

    Layer k: ``shape[k] = (n_in, n_out, has_bias)``; its weights ``weights[w_start[k]:]``,
    (n_in, n_out) row-major; its bias ``biases[b_start[k]:]``; its activations
    ``act_code/act_param[act_start[k]:act_start[k + 1]]``. Unit j sums ``x_i w_ij`` over i in
    order from 0.0, then adds ``b_j`` (the module docstring's rule)."""
    n_layers = shape.shape[0]
    width = 1
    for k in range(n_layers):
        width = max(width, shape[k, 0], shape[k, 1])
    h = np.empty(width)
    acc = np.empty(width)
    for r in range(x.shape[0]):
        n = x.shape[1]
        for i in range(n):
            h[i] = x[r, i]
        for k in range(n_layers):
            n_in, n_out = shape[k, 0], shape[k, 1]
            s = acc[:n_out]
            s[:] = 0.0
            for i in range(n_in):
                hi = h[i]
                w_row = weights[w_start[k] + i * n_out:w_start[k] + (i + 1) * n_out]
                for j in range(n_out):   # independent sums: lanes over j, each sum in order
                    s[j] = s[j] + hi * w_row[j]
            if shape[k, 2]:
                b = biases[b_start[k]:b_start[k] + n_out]
                for j in range(n_out):
                    s[j] = s[j] + b[j]
            for j in range(n_out):
                v = s[j]
                for m in range(act_start[k], act_start[k + 1]):
                    v = _activate(v, act_code[m], act_param[m])
                h[j] = v
            n = n_out
        for j in range(n):
            out[r, j] = h[j]


class Activation(NamedTuple):
    """A torch activation as :func:`mlp_forward` runs it; callable on an array (float64 inside,
    the input's float dtype out) for inspection and the tests."""

    name: str      # "relu", "tanh", "elu", "leaky_relu"
    code: int      # RELU, TANH, ELU, LEAKY_RELU
    param: float   # ELU's alpha, LeakyReLU's negative slope, else 0

    def __call__(self, x: np.ndarray) -> np.ndarray:
        x = np.asarray(x)
        dtype = x.dtype if x.dtype.kind == "f" else np.float64
        return _activate_array(np.asarray(x, np.float64), self.code, float(self.param)).astype(dtype)


def _activation(module: Any) -> Activation | None:
    """The :class:`Activation` of a torch activation module (None for Identity);
    :class:`UnsupportedNetwork` for any other module."""
    from torch import nn

    kind = type(module)
    if kind is nn.ReLU:
        return Activation("relu", RELU, 0.0)
    if kind is nn.Tanh:
        return Activation("tanh", TANH, 0.0)
    if kind is nn.ELU:
        return Activation("elu", ELU, float(module.alpha))
    if kind is nn.LeakyReLU:
        return Activation("leaky_relu", LEAKY_RELU, float(module.negative_slope))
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


class _Program(NamedTuple):
    """The flat arrays :func:`mlp_forward` reads (its docstring names them)."""

    weights: np.ndarray
    biases: np.ndarray
    shape: np.ndarray
    w_start: np.ndarray
    b_start: np.ndarray
    act_start: np.ndarray
    act_code: np.ndarray
    act_param: np.ndarray


def _program(layers: list[Layer]) -> _Program:
    for (w, _, _), (nxt, _, _) in zip(layers, layers[1:], strict=False):
        if w.shape[1] != nxt.shape[0]:
            raise UnsupportedNetwork(f"layer widths {w.shape} then {nxt.shape} do not chain")
    acts = [a for _, _, layer_acts in layers for a in layer_acts]
    counts = np.cumsum([0] + [len(a) for _, _, a in layers])
    sizes = np.array([w.size for w, _, _ in layers])
    bias_sizes = np.array([0 if b is None else b.size for _, b, _ in layers])
    return _Program(
        weights=np.concatenate([w.astype(np.float64).ravel() for w, _, _ in layers]),
        biases=np.concatenate([np.zeros(0)] + [b.astype(np.float64) for _, b, _ in layers if b is not None]),
        shape=np.array([(w.shape[0], w.shape[1], b is not None) for w, b, _ in layers], np.int64),
        w_start=np.concatenate(([0], np.cumsum(sizes)[:-1])).astype(np.int64),
        b_start=np.concatenate(([0], np.cumsum(bias_sizes)[:-1])).astype(np.int64),
        act_start=counts.astype(np.int64),
        act_code=np.array([a.code for a in acts] or [IDENTITY], np.int64),
        act_param=np.array([a.param for a in acts] or [0.0], np.float64))


class NumpyActor:
    """``actor(obs) -> action``: normaliser, the network (:func:`mlp_forward`), tanh squash (SAC),
    then unscale or clip to the action Box in float32.

    Parameters
    ----------
    layers:
        ``(weight (n_in, n_out), bias (n_out,) or None, activations)`` per Linear layer, float32.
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
        self._n_out = int(layers[-1][0].shape[1])
        if layers[0][0].shape[0] != self._n_in or self._n_out != int(np.prod(self.action_shape)):
            raise UnsupportedNetwork(f"network {layers[0][0].shape[0]} -> {self._n_out} for observations "
                                     f"{self.obs_shape} and actions {self.action_shape}")
        self.normalizer = normalizer
        self.program = _program(layers)

    @property
    def layer_widths(self) -> list[int]:
        """The network's widths, input first: ``[n_in, n_out of layer 1, ..., n_out of the last]``."""
        return [int(self.layers[0][0].shape[0]), *(int(w.shape[1]) for w, _, _ in self.layers)]

    def network(self, x: np.ndarray) -> np.ndarray:
        """The network's float64 output (n, n_out) for inputs ``x`` (n, n_in), before rounding."""
        x = np.ascontiguousarray(x, np.float64)
        out = np.empty((x.shape[0], self._n_out))
        mlp_forward(x, *self.program, out)
        return out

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
        x = np.asarray(obs, np.float32).reshape((-1, self._n_in))
        y = self.network(x).astype(np.float32)
        if self.squash:  # SB3's unscale_action, in its order of operations
            y = self.low + (np.float32(0.5) * (y + np.float32(1.0)) * self._range)
        else:  # np.clip's arithmetic (maximum, then minimum), without its Python-level overhead
            y = np.minimum(np.maximum(y, self.low), self.high)
        return y.reshape((-1, *self.action_shape) if batched else self.action_shape)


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
