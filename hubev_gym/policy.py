"""What an allocation policy is, for the env, the closed loop and the registry.

Two kinds, told apart by what they read:

* a **torque policy** (:class:`AllocationPolicy`): ``allocate(context) -> torques`` [N·m] (4,),
  fl, fr, rl, rr, from the :class:`~hubev_gym.simulation.AllocationContext` alone. It is built
  from a :class:`~hubev_gym.params.Setup` (vehicle, motor map, controller config), so the same
  policy class runs on a bare :class:`~hubev_gym.simulation.ClosedLoop`, on a single env and on
  every sub-env of a vector env; on an env, :meth:`AllocationPolicy.act` maps its torques into
  that env's action space. Model-based baselines, residual bases and ``hubev-sim``
  allocations are torque policies.
* an **observation policy**: SB3's ``predict(observation, state, episode_start,
  deterministic)`` (a saved model, :mod:`agents.sb3_policy`); it needs an env's observations.

Both have ``reset()``: the caller signals the start of every episode (``run_episode`` does, the
env does for its residual base, SB3's ``episode_start`` does); nothing is inferred from a clock.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hubev_gym.envs.actions import AbsoluteAction, ActionType
from hubev_gym.params import Setup
from hubev_gym.simulation import AllocationContext


class AllocationPolicy:
    """Base of the torque policies: torques from the context, optionally bound to an env.

    Parameters
    ----------
    setup:
        The vehicle setup the policy is built for (``env.unwrapped.setup``, ``loop.setup`` or
        :func:`~hubev_gym.params.load_scenario`).
    """

    name = "base"

    def __init__(self, setup: Setup):
        if not isinstance(setup, Setup):
            raise TypeError(f"{type(self).__name__} is built from a hubev_gym.params.Setup, "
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
