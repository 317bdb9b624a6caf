"""What an allocation policy is, for the env, the closed loop and the registry.

Two kinds, told apart by what they read:

* a **torque policy** (:class:`AllocationPolicy`): ``allocate(context) -> torques`` [N·m] (4,),
  fl, fr, rl, rr, from the :class:`~hubev_gym.context.AllocationContext` alone. It is built
  from a :class:`~hubev_gym.config.scenario.Setup` (vehicle, motor map, controller config), so the same
  policy class runs on a bare :class:`~hubev_gym.simulation.ClosedLoop`, on a single env and on
  every sub-env of a vector env; on an env, :meth:`AllocationPolicy.act` maps its torques into
  that env's action space. Model-based baselines, residual bases and ``hubev-sim``
  allocations are torque policies.
* an **observation policy**: SB3's ``predict(observation, state, episode_start,
  deterministic)`` (a saved model, :mod:`agents.sb3_policy`); it needs an env's observations.

Both have ``reset()``: the caller signals the start of every episode (``run_episode`` does, the
env does for its residual base, SB3's ``episode_start`` does); nothing is inferred from a clock.

A torque policy class may name its **batched form** (:attr:`AllocationPolicy.batched_form`, an
entry point ``"module:attribute"``): a :class:`BatchedPolicy` subclass holding N instances, one
per copy of a :class:`~hubev_gym.envs.vector_env.HubEVVectorEnv`, that allocates all N from the
vector env's batched ``info["context"]`` in one call per step
(:func:`~hubev_gym.registry.make_batched_policy`; the model-based ones are in
:mod:`baselines.batched`).
"""

from __future__ import annotations

import typing
from collections.abc import Sequence
from typing import Any

import numpy as np

from hubev_gym.actions import AbsoluteAction, ActionType
from hubev_gym.config import Setup
from hubev_gym.context import AllocationContext, ContextArray, split_context


class AllocationPolicy:
    """Base of the torque policies: torques from the context, optionally bound to an env.

    Parameters
    ----------
    setup:
        The vehicle setup the policy is built for (``env.unwrapped.setup``, ``loop.setup`` or
        :func:`~hubev_gym.config.files.load_scenario`).
    """

    name = "base"
    batched_form: str | None = None
    """Entry point ``"module:attribute"`` of this class's :class:`BatchedPolicy`, or None."""

    def __init__(self, setup: Setup):
        if not isinstance(setup, Setup):
            raise TypeError(f"{type(self).__name__} is built from a hubev_gym.config.scenario.Setup, "
                            f"got {type(setup).__name__} (use hubev_gym.make_policy(name, env))")
        self.setup = setup
        self.diagnostics: dict[str, Any] = {}
        self.action_type: ActionType = AbsoluteAction()
        self._env: Any = None

    # ---------------------------------------------------------------- the policy itself
    def reset(self) -> None:
        """Start of an episode: forget per-episode state."""

    def allocate(self, ctx: AllocationContext) -> np.ndarray:
        """Torque commands [N·m] (4,) for ``ctx``."""
        raise NotImplementedError

    def __call__(self, ctx: AllocationContext) -> np.ndarray:
        return self.allocate(ctx)

    # --------------------------------------------------------------------- on an env
    def attach(self, target: Any) -> None:
        """Called by :func:`~hubev_gym.registry.make_policy` with the env or closed loop the
        policy will drive: an env's action interface is taken for :meth:`act`. Subclasses check
        requirements here (e.g. an upper layer), before the first step."""
        if hasattr(target, "unwrapped") and hasattr(target.unwrapped, "action_type"):
            self._env = target.unwrapped
            self.action_type = self._env.action_type

    def act(self, observation: np.ndarray, info: dict) -> np.ndarray:
        """The action for ``info["context"]`` in the attached env's action space (``absolute``,
        T_i / T_lim,i, when none is attached); the observation is not used."""
        ctx = info["context"]
        return self.action_type.action_for(self.allocate(ctx), ctx)

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        """SB3-style, for the attached env (its current context); ``episode_start`` true resets."""
        if self._env is None:
            raise RuntimeError(f"{self.name}: predict() needs an env (make_policy(name, env)); "
                               "on a closed loop call allocate(context)")
        if episode_start is not None and bool(np.any(episode_start)):
            self.reset()
        return self.act(observation, {"context": self._env.context}), None


def _context_shapes() -> dict[str, tuple[int, ...]]:
    """Each :class:`AllocationContext` field's shape for one vehicle: () floats, (4,) wheel
    arrays, (2, 4) ``effectiveness``."""
    hints = typing.get_type_hints(AllocationContext)
    return {name: () if hint is float else (2, 4) if name == "effectiveness" else (4,)
            for name, hint in hints.items()}


CONTEXT_SHAPES = _context_shapes()


def check_batched_context(ctx: Any, n: int) -> None:
    """``ValueError`` naming the field unless ``ctx`` is an :class:`AllocationContext` of N = ``n``
    rows (floats (N,), wheel arrays (N, 4), ``effectiveness`` (N, 2, 4), real dtypes): the
    ``info["context"]`` of a :class:`~hubev_gym.envs.vector_env.HubEVVectorEnv` with ``n`` copies."""
    if isinstance(ctx, ContextArray):
        ctx = ctx.batch
    if not isinstance(ctx, AllocationContext):
        raise ValueError(f"batched context: got {type(ctx).__name__}, expected the AllocationContext of a "
                         "HubEVVectorEnv's info['context']")
    for name, shape in CONTEXT_SHAPES.items():
        v = getattr(ctx, name)
        if not isinstance(v, np.ndarray):
            raise ValueError(f"batched context field {name!r}: a {type(v).__name__}, not an array of shape "
                             f"{(n, *shape)} (a single env's context? use the vector env's info['context'])")
        if v.shape != (n, *shape):
            rows = f"{v.shape[0]} rows for {n} copies" if v.ndim == len(shape) + 1 and v.shape[1:] == shape \
                else f"expected {(n, *shape)}"
            raise ValueError(f"batched context field {name!r}: shape {v.shape}, {rows}")
        if v.dtype.kind not in "fiu":
            raise ValueError(f"batched context field {name!r}: dtype {v.dtype}, expected real numbers")


class BatchedPolicy:
    """N instances of one torque policy, one per copy of a vector env, allocated in one call.

    Row k of :meth:`allocate_batch` is ``policies[k].allocate`` of row k of the batched context,
    bit for bit; each instance keeps its own per-episode state. Subclasses implement
    :meth:`_allocate` (the batched steps; :mod:`baselines.batched`).

    **Resetting with the vector env's autoreset.** With ``autoreset_mode="next_step"`` (the
    default) the step *after* copy k's episode ended returns copy k's reset observation and info
    (its action is ignored); that copy's policy must be reset before it allocates from the reset
    context, so reset the copies that ended on the previous step, after the step::

        obs, info = envs.reset(seed=0)
        policy.reset()
        autoreset = np.zeros(envs.num_envs, bool)
        while ...:
            obs, reward, terminated, truncated, info = envs.step(policy.act(obs, info))
            policy.reset(mask=autoreset)   # these copies were just reset by the env
            autoreset = terminated | truncated

    (the allocation for an ended copy's ignored action runs on its last context and is wiped by
    that reset). With ``same_step`` reset ``mask=terminated | truncated`` right after the step.
    """

    policy_class: type = object
    """The per-copy policy class this batched form runs (subclasses set it)."""

    def __init__(self, policies: Sequence[AllocationPolicy]):
        policies = list(policies)
        if not policies:
            raise ValueError(f"{type(self).__name__}: no policies (one per copy)")
        first = policies[0]
        if len({id(p) for p in policies}) != len(policies):
            raise ValueError(f"{type(self).__name__}: an instance appears twice (one policy per copy)")
        for k, p in enumerate(policies):
            if not isinstance(p, self.policy_class):
                raise ValueError(f"{type(self).__name__}: policy {k} is a {type(p).__name__}, expected "
                                 f"{self.policy_class.__name__}")
        self.policies = policies
        self.n = len(policies)
        self.name = first.name
        self.action_type: AbsoluteAction = AbsoluteAction()

    # ------------------------------------------------------------------ the policies
    def reset(self, mask: np.ndarray | None = None) -> None:
        """Reset every copy's policy, or those where ``mask`` (bool (N,)) is true."""
        if mask is None:
            ks: Any = range(self.n)
        else:
            if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_ or mask.shape != (self.n,):
                raise ValueError(f"{self.name} reset: mask must be a bool array of shape ({self.n},), got "
                                 f"{type(mask).__name__} {getattr(mask, 'dtype', '')} "
                                 f"{getattr(mask, 'shape', '')}")
            ks = np.flatnonzero(mask).tolist()
        for k in ks:
            self.policies[k].reset()

    def allocate_batch(self, ctx: AllocationContext) -> np.ndarray:
        """Torque commands [N·m] (N, 4) for the batched context ``ctx`` (a vector env's
        ``info["context"]``); ``ValueError`` for a context of another N or shape."""
        check_batched_context(ctx, self.n)
        return self._allocate(batched_context(ctx))

    def _allocate(self, ctx: AllocationContext) -> np.ndarray:
        raise NotImplementedError

    @property
    def diagnostics(self) -> list[dict[str, Any]]:
        """Each copy's policy's :attr:`AllocationPolicy.diagnostics` of the last step."""
        return [p.diagnostics for p in self.policies]

    # ------------------------------------------------------------------ on a vector env
    def attach(self, target: Any) -> None:
        """Bind to a :class:`~hubev_gym.envs.vector_env.HubEVVectorEnv` of N copies: each policy is
        attached to its copy (its own checks), and :meth:`act` maps into the copies' action space,
        which must be ``absolute`` (a model-based policy's torques are exact there)."""
        venv = getattr(target, "unwrapped", target)
        envs = getattr(venv, "envs", None)
        if not isinstance(envs, list) or getattr(venv, "num_envs", None) != self.n:
            raise ValueError(f"{self.name}: attach needs a HubEVVectorEnv with num_envs = {self.n}, got "
                             f"{type(venv).__name__} (num_envs = {getattr(venv, 'num_envs', None)})")
        for p, env in zip(self.policies, envs, strict=True):
            p.attach(env)
            if not isinstance(p.action_type, AbsoluteAction):
                raise ValueError(f"{self.name}: the batched form maps torques into the 'absolute' action "
                                 f"mode; this vector env's is {type(p.action_type).__name__} (make it with "
                                 "action_mode='absolute', or drive each copy with its own policy's act)")
        self.action_type = self.policies[0].action_type

    def action_for_batch(self, torque_nm: np.ndarray, ctx: AllocationContext) -> np.ndarray:
        """The actions (N, 4) float32 of torques (N, 4) [N·m] in the ``absolute`` action mode
        (T_i / T_lim,i, :meth:`AbsoluteAction.action_for_rows`): row k is the single policy's
        ``act`` for copy k, bit for bit."""
        t = np.asarray(torque_nm)
        if t.shape != (self.n, 4):
            raise ValueError(f"{self.name} action_for_batch: torques of shape {t.shape}, "
                             f"expected ({self.n}, 4)")
        check_batched_context(ctx, self.n)
        return self.action_type.action_for_rows(t, batched_context(ctx).torque_limit_nm)

    def act(self, observation: Any, info: dict) -> np.ndarray:
        """The vector env's actions (N, 4) for ``info["context"]`` (the observation is not used)."""
        ctx = batched_context(info["context"])
        check_batched_context(ctx, self.n)
        return self.action_type.action_for_rows(self._allocate(ctx), ctx.torque_limit_nm)


def batched_context(ctx: AllocationContext | ContextArray) -> AllocationContext:
    """The batched :class:`AllocationContext` of a vector env's ``info["context"]`` (a
    :class:`~hubev_gym.context.ContextArray`'s :attr:`~hubev_gym.context.ContextArray.batch`, or
    already one)."""
    return ctx.batch if isinstance(ctx, ContextArray) else ctx


def context_rows(ctx: AllocationContext) -> list[AllocationContext]:
    """The N single-vehicle contexts of a batched one (checked by the caller): floats as Python
    floats, as a single env's, arrays as row views."""
    return split_context(batched_context(ctx))


class RowwisePolicy(BatchedPolicy):
    """The batched form of a cheap stateless policy (``uniform``, ``no_control``): each copy's own
    ``allocate`` on its row of the context (:func:`context_rows`), nothing compiled over the rows."""

    policy_class = AllocationPolicy

    def _allocate(self, ctx: AllocationContext) -> np.ndarray:
        out = np.empty((self.n, 4))
        for k, (p, row) in enumerate(zip(self.policies, context_rows(ctx), strict=True)):
            out[k] = p.allocate(row)
        return out


def is_torque_policy(obj: Any) -> bool:
    """``obj`` has callable ``reset`` and ``allocate`` (runs on a bare closed loop)."""
    return callable(getattr(obj, "reset", None)) and callable(getattr(obj, "allocate", None))


def is_policy(obj: Any) -> bool:
    """``obj`` is a torque policy or an observation policy (callable ``reset`` and ``predict``)."""
    return is_torque_policy(obj) or (callable(getattr(obj, "reset", None))
                                     and callable(getattr(obj, "predict", None)))


class FunctionPolicy(AllocationPolicy):
    """A stateless ``function(context) -> torques`` as a torque policy (residual bases, tests)."""

    def __init__(self, setup: Setup, function: Any, name: str | None = None):
        if not callable(function):
            raise TypeError(f"FunctionPolicy needs a callable(context) -> torques, got {function!r}")
        super().__init__(setup)
        self.function = function
        self.name = name or getattr(function, "__name__", "function")

    def allocate(self, ctx: AllocationContext) -> np.ndarray:
        return np.asarray(self.function(ctx), float)
