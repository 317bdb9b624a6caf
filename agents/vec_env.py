"""A Gymnasium ``VectorEnv`` as a Stable-Baselines3 ``VecEnv`` (``vec_env: batched``).

    venv = gym.make_vec("HubEV-Random-v0", num_envs=64, vectorization_mode="vector_entry_point")
    model = PPO("MlpPolicy", VecNormalize(VecMonitor(GymVectorAdapter(venv))))

:class:`GymVectorAdapter` gives SB3 what its ``DummyVecEnv`` gives, over any Gymnasium vector env
(the batched env of an id's ``vector_entry_point``, ``SyncVectorEnv``, ``AsyncVectorEnv``):

* ``step_wait`` returns ``(obs, rewards float32, dones, infos)`` with one info dict per env
  (Gymnasium's dict of arrays split per env by :func:`split_infos`, as
  :class:`gymnasium.wrappers.vector.DictInfoToList` does, batched NamedTuples such as
  ``info["context"]`` included); an env
  that finished is reset in the same call: ``infos[i]["terminal_observation"]`` is its last
  observation, ``obs[i]`` the first of the next episode, ``reset_infos[i]`` that reset's info;
  every info has ``"TimeLimit.truncated"`` (truncated and not terminated).
* Both autoreset modes of ``metadata["autoreset_mode"]``: ``SAME_STEP`` (the vector env resets
  itself and reports ``final_obs`` / ``final_info``: these become ``terminal_observation`` and the
  env's info) and ``NEXT_STEP`` (or ``DISABLED``: the adapter resets the finished envs at once with
  ``reset(options={"reset_mask": dones})``, so the vector env never takes its reset step).
* ``seed(s)`` / ``set_options`` apply at the next ``reset`` (env ``i`` seeded ``s + i``), as in SB3.
* ``get_attr`` / ``set_attr`` / ``env_method`` reach the sub-envs through the vector env's
  ``get_attr`` / ``set_attr`` / ``call``; only a ``SyncVectorEnv`` can call a method on some of
  its envs (``indices``); other vector envs call it on all of them or refuse.
* ``env_time_s``: wall time spent inside the vector env's ``step`` and ``reset`` [s].

The adapter has no per-env Gymnasium wrappers (a batched env has no single envs to wrap):
``hubev-train`` adds episode statistics with SB3's ``VecMonitor`` instead of ``Monitor``, and
continues saved generators with :meth:`GymVectorAdapter.resume_rng` instead of
:class:`agents.train.EnvTimer` (:func:`make_batched_env`).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, SyncVectorEnv, VectorEnv
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from hubev_gym.config import ConfigError

BATCHED_VECTORIZATION = "vector_entry_point"
"""How :func:`make_batched_env` vectorises (``gym.make_vec``'s ``vectorization_mode``). Tests
set it to ``"sync"`` to run the ``batched`` training path over a ``SyncVectorEnv``."""
_FINAL_KEYS = ("final_obs", "final_info")


def generator_from_state(state: dict) -> np.random.Generator:
    """A NumPy generator continuing from a saved ``bit_generator.state`` (a JSON-able dict)."""
    gen = np.random.Generator(getattr(np.random, state["bit_generator"])())
    gen.bit_generator.state = state
    return gen


def split_infos(infos: dict, n: int) -> list[dict[str, Any]]:
    """Gymnasium's batched infos (``key`` → values over the envs, ``_key`` → which envs have it;
    dicts nested) as one dict per env, like ``DictInfoToList``; a NamedTuple of batched arrays (the
    HubEV vector env's ``info["context"]``, an :class:`~hubev_gym.context.AllocationContext`
    with a leading axis N) becomes each env's own NamedTuple."""
    out: list[dict[str, Any]] = [{} for _ in range(n)]
    for key, value in infos.items():
        if key.startswith("_"):
            continue
        mask = infos.get(f"_{key}")
        if isinstance(value, dict):
            parts = split_infos(value, n)
        elif isinstance(value, tuple) and hasattr(value, "_fields"):
            parts = [type(value)(*(field[i] for field in value)) for i in range(n)]
        else:
            parts = list(value)
        for i in range(n):
            if mask is None or mask[i]:
                out[i][key] = parts[i]
    return out


class GymVectorAdapter(VecEnv):
    """SB3 ``VecEnv`` over a Gymnasium ``VectorEnv`` (module docstring). Box observations only
    (every HubEV id); observations shaped ``(num_envs, *single_observation_space.shape)``."""

    def __init__(self, venv: VectorEnv):
        if not isinstance(venv, (VectorEnv, gym.vector.VectorWrapper)):
            raise TypeError(f"GymVectorAdapter needs a gymnasium VectorEnv, not {type(venv).__name__}")
        if not isinstance(venv.single_observation_space, spaces.Box):
            raise TypeError(f"GymVectorAdapter supports Box observation spaces, not "
                            f"{venv.single_observation_space}")
        mode = venv.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP)  # gymnasium's default
        self.autoreset_mode = mode if isinstance(mode, AutoresetMode) else AutoresetMode(mode)
        self.venv = venv
        self._actions: np.ndarray | None = None
        self._rng_states: list[dict] | None = None
        self.env_time_s = 0.0
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)

    def _infos(self, infos: dict) -> list[dict[str, Any]]:
        return split_infos(infos, self.num_envs)

    def _timed(self, fn, *args, **kwargs):
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            self.env_time_s += time.perf_counter() - t0

    def reset(self) -> np.ndarray:
        """Reset every env with the seeds of :meth:`seed` and the options of :meth:`set_options`
        (used once), or continuing the generators of :meth:`resume_rng`."""
        seeds = list(self._seeds)
        if self._rng_states is not None:
            self.venv.set_attr("np_random", [generator_from_state(s) for s in self._rng_states])
            seeds, self._rng_states = [None] * self.num_envs, None
        options = self._options
        if any(o != options[0] for o in options):
            raise ValueError(f"{type(self.venv).__name__} resets every env with one options dict; "
                             f"set_options gave different ones per env: {options}")
        obs, infos = self._timed(self.venv.reset, seed=None if all(s is None for s in seeds) else seeds,
                                 options=dict(options[0]) or None)
        self.reset_infos = self._infos(infos)
        self._reset_seeds()
        self._reset_options()
        return np.array(obs)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, terminated, truncated, raw = self._timed(self.venv.step, self._actions)
        obs, infos = np.array(obs), self._infos(raw)
        dones = np.logical_or(terminated, truncated)
        if dones.any():
            if self.autoreset_mode == AutoresetMode.SAME_STEP:
                self._finish_same_step(dones, infos)
            else:
                self._finish_next_step(dones, obs, infos)
        for i, info in enumerate(infos):
            info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        return obs, np.asarray(rewards, dtype=np.float32), dones, infos

    def _finish_same_step(self, dones: np.ndarray, infos: list[dict]) -> None:
        """The vector env already reset env i: its info is the reset's, ``final_*`` the end's."""
        for i in np.flatnonzero(dones):
            reset_info = infos[i]
            if "final_obs" not in reset_info:
                raise RuntimeError(f"{type(self.venv).__name__} (autoreset SAME_STEP) reported env {i} "
                                   "done without its final_obs")
            infos[i] = dict(reset_info.get("final_info", {}))
            infos[i]["terminal_observation"] = np.array(reset_info["final_obs"])
            self.reset_infos[i] = {k: v for k, v in reset_info.items() if k not in _FINAL_KEYS}

    def _finish_next_step(self, dones: np.ndarray, obs: np.ndarray, infos: list[dict]) -> None:
        """Reset the finished envs now (their generators continue), so the vector env never
        takes its reset step; ``obs`` rows of those envs become the new episodes' first."""
        first, raw = self._timed(self.venv.reset, options={"reset_mask": dones.copy()})
        reset_infos = self._infos(raw)
        for i in np.flatnonzero(dones):
            infos[i]["terminal_observation"] = obs[i].copy()
            self.reset_infos[i] = reset_infos[i]
        obs[dones] = np.asarray(first)[dones]

    def resume_rng(self, states: Sequence[dict]) -> None:
        """At the next :meth:`reset`, continue env ``i``'s ``np_random`` from ``states[i]`` (saved
        bit-generator states, :func:`agents.callbacks.save_checkpoint`) instead of seeding it."""
        if len(states) != self.num_envs:
            raise ValueError(f"resume_rng: {len(states)} generator states for {self.num_envs} envs")
        self._rng_states = list(states)

    def close(self) -> None:
        self.venv.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.render_mode != "rgb_array":
            return [None] * self.num_envs
        return list(self.venv.render())

    def _sync_envs(self) -> list[gym.Env] | None:
        """The sub-envs of a ``SyncVectorEnv`` (possibly under vector wrappers), else None."""
        unwrapped = self.venv.unwrapped
        return list(unwrapped.envs) if isinstance(unwrapped, SyncVectorEnv) else None

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        values = self.venv.get_attr(attr_name)
        return [values[i] for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        idx = list(self._get_indices(indices))
        if len(idx) == self.num_envs and sorted(idx) == list(range(self.num_envs)):
            self.venv.set_attr(attr_name, [value] * self.num_envs)
            return
        values = list(self.venv.get_attr(attr_name))  # set the others to what they hold
        for i in idx:
            values[i] = value
        self.venv.set_attr(attr_name, values)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None,
                   **method_kwargs) -> list[Any]:
        idx = list(self._get_indices(indices))
        if sorted(idx) == list(range(self.num_envs)):
            out = self.venv.call(method_name, *method_args, **method_kwargs)
            return [out[i] for i in idx]
        envs = self._sync_envs()
        if envs is None:
            raise NotImplementedError(f"env_method({method_name!r}, indices={idx}): "
                                      f"{type(self.venv).__name__} calls a method on every env at once "
                                      "(gymnasium VectorEnv.call), not on some of them")
        return [envs[i].get_wrapper_attr(method_name)(*method_args, **method_kwargs) for i in idx]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        """Per env: is it wrapped in ``wrapper_class``; a vector env other than ``SyncVectorEnv``
        shows no per-env wrappers (False)."""
        from stable_baselines3.common.env_util import is_wrapped

        envs = self._sync_envs()
        return [envs is not None and is_wrapped(envs[i], wrapper_class) for i in self._get_indices(indices)]


def check_batched(env_id: str) -> None:
    """ConfigError unless ``env_id`` registers a batched vector env (``vector_entry_point``), when
    :data:`BATCHED_VECTORIZATION` asks for it."""
    if BATCHED_VECTORIZATION == "vector_entry_point" and gym.spec(env_id).vector_entry_point is None:
        raise ConfigError(f"vec_env: batched: {env_id} has no batched vector env (no vector_entry_point "
                          "registered for it); use vec_env dummy or subproc")


def make_batched_env(env_id: str, n_envs: int, env_kwargs: dict, seed: int) -> VecEnv:
    """``gym.make_vec(env_id, n_envs, vectorization_mode=BATCHED_VECTORIZATION, **env_kwargs)`` as
    an SB3 ``VecEnv``: :class:`GymVectorAdapter` seeded ``seed + i`` at its first reset, inside
    ``VecMonitor`` (episode returns and lengths in ``infos[i]["episode"]``, as Monitor gives)."""
    from stable_baselines3.common.vec_env import VecMonitor

    check_batched(env_id)
    venv = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode=BATCHED_VECTORIZATION, **env_kwargs)
    adapter = GymVectorAdapter(venv)
    adapter.seed(seed)
    return VecMonitor(adapter)
