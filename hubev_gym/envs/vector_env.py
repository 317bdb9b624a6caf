"""HubEVVectorEnv: N copies of a HubEV environment stepped as one Gymnasium ``VectorEnv``.

Every id is registered with this class as its ``vector_entry_point``, so::

    envs = gym.make_vec("HubEV-Random-v0", num_envs=64, vectorization_mode="vector_entry_point")
    obs, info = envs.reset(seed=0)            # copy i seeded 0 + i
    obs, reward, terminated, truncated, info = envs.step(actions)   # actions (64, *action shape)

or directly ``HubEVVectorEnv(num_envs, **env_kwargs)`` with the :meth:`HubEVEnv.default_config
<hubev_gym.envs.hubev_env.HubEVEnv.default_config>` keys of the single env (plus gymnasium's
``max_episode_steps``, a time limit in control steps as ``gym.make``'s ``TimeLimit``, and
``autoreset_mode``).

## What is batched

Copy i is a :class:`~hubev_gym.envs.hubev_env.HubEVEnv` (its action mapping, safety layer,
closed loop, observation, reward, costs, metrics): a step runs the single env's own
:meth:`~hubev_gym.envs.hubev_env.HubEVEnv.begin_step` for every copy, then advances **all the
plants in one compiled call** (:class:`~hubev_gym.plant.vehicle.PlantBatch`: the plant is most of
a step's arithmetic), then :meth:`~hubev_gym.envs.hubev_env.HubEVEnv.finish_step` for every copy
(driver, 2-DOF reference, MPC — its unconstrained shortcut or piqp per vehicle, as the single env —,
context, observation, reward). The same code as the single env, not a copy of it, so copy i reset
with seed s runs **bit for bit** the episode of ``gym.make(id).reset(seed=s)`` under the same
actions (tests/test_vector_env.py checks every action mode and every id).

## Autoreset, seeding, info

``metadata["autoreset_mode"]`` is :attr:`autoreset_mode` (``next_step``, the default, as
Gymnasium's own vector envs; ``same_step`` and ``disabled`` on request, with
``reset(options={"reset_mask": mask})`` as in ``SyncVectorEnv``). ``next_step``: the step after a
copy's episode ended resets that copy (reward 0, not terminated or truncated, the reset's
observation and info) and ignores its action; ``same_step``: the ending step returns the reset
observation, the last one in ``info["final_obs"]`` and its info in ``info["final_info"]``.

``reset(seed=s)`` seeds copy i with s + i (a list: one seed per copy; None: fresh entropy), and
an autoreset continues each copy's own generator, as the single env's ``reset()`` without a seed.

``info`` follows Gymnasium's vector convention: every key of the copies' infos holds an array
over the copies with a boolean mask ``info["_key"]`` (nested dicts recurse). ``info["context"]``
is one :class:`~hubev_gym.simulation.AllocationContext` whose fields are batched arrays: floats
(N,), wheel arrays (N, 4), ``effectiveness`` (N, 2, 4), for model-based policies.
"""

from __future__ import annotations

from collections.abc import Sequence
from operator import itemgetter
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from hubev_gym.envs.actions import as_action, clip_actions
from hubev_gym.envs.hubev_env import HubEVEnv
from hubev_gym.params import ConfigError, short
from hubev_gym.plant.vehicle import PlantBatch
from hubev_gym.simulation import AllocationContext


def batch_contexts(contexts: Sequence[AllocationContext],
                   rows: Sequence[np.ndarray] | None = None) -> AllocationContext:
    """The contexts of N copies as one :class:`AllocationContext` of arrays with a leading axis N
    (floats (N,), wheel arrays (N, 4), ``effectiveness`` (N, 2, 4)); fresh, writeable arrays,
    gathered with one call per kind of field (floats, wheel rows, the rest). ``rows``: each
    context's :attr:`ClosedLoop.context_rows <hubev_gym.simulation.ClosedLoop.context_rows>` (its
    wheel arrays as one array), stacked in one call where each context's arrays are views of it."""
    first, n = contexts[0], len(contexts)
    scalar = [i for i, v in enumerate(first) if not isinstance(v, np.ndarray)]
    wheel = [i for i, v in enumerate(first) if isinstance(v, np.ndarray) and v.shape == (4,)]
    fields: list[Any] = [None] * len(first)
    get = itemgetter(*scalar)
    block = np.fromiter((x for c in contexts for x in get(c)), float, n * len(scalar))
    block = block.reshape(n, len(scalar)).T.copy()  # each field contiguous
    for j, i in enumerate(scalar):
        fields[i] = block[j]
    w0 = wheel[0]
    if rows is not None and all(c[w0].base is r for c, r in zip(contexts, rows, strict=True)):
        block = np.stack(rows, axis=1)  # (fields, N, 4), each field contiguous
    else:
        get = itemgetter(*wheel)
        block = np.concatenate([a for c in contexts for a in get(c)]).reshape(n, len(wheel), 4)
        block = block.transpose(1, 0, 2).copy()
    for j, i in enumerate(wheel):
        fields[i] = block[j]
    for i, v in enumerate(fields):
        if v is None:
            fields[i] = np.array([c[i] for c in contexts])
    return AllocationContext(*fields)


def _batch_value(values: list, present: Sequence[int], n: int) -> np.ndarray:
    """One info key's values of the copies ``present`` as Gymnasium's ``VectorEnv._add_info``
    batches them: numbers into an array of their type, arrays stacked, anything else an object
    array (zeros / None for the copies without the key)."""
    first = values[0]
    if type(first) in (int, float, bool) or isinstance(first, np.number):
        dtype, shape = type(first), (n,)
    elif isinstance(first, np.ndarray):
        dtype, shape = first.dtype, (n, *first.shape)
    else:
        dtype, shape = object, (n,)
    if len(present) == n and dtype is not object:
        return np.array(values, dtype=dtype)
    out = np.zeros(shape, dtype=dtype) if dtype is not object else np.full(n, None, dtype=object)
    for k, v in zip(present, values, strict=False):
        out[k] = v
    return out


def _object_array(values: list, present: Sequence[int], n: int) -> np.ndarray:
    """An object array (N,) holding the ``values`` of the copies ``present`` (None elsewhere)."""
    arr = np.full(n, None, dtype=object)
    for k, v in zip(present, values, strict=False):
        arr[k] = v
    return arr


_NUMBER_TYPES = (float, bool, int)
"""Value types whose keys :func:`batch_infos` gathers together, one array per type."""


def _same_keys_infos(infos: Sequence[dict], n: int, context_rows: Sequence[np.ndarray] | None) -> dict:
    """:func:`batch_infos` of the usual step: every copy has an info with the same keys. The keys
    whose first value is a Python float (bool, int) are gathered together, one (N, keys) array of
    that type, each key a contiguous row of its transpose: the same values and dtype as one array
    per key, in one pass over the copies."""
    first = infos[0]
    keys = tuple(first)
    by_type: dict[type, list[str]] = {}
    for key, v in first.items():
        if type(v) in _NUMBER_TYPES:
            by_type.setdefault(type(v), []).append(key)
    gathered: dict[str, np.ndarray] = {}
    for kind, group in by_type.items():
        get = itemgetter(*group)
        flat = (x for info in infos for x in get(info)) if len(group) > 1 else map(get, infos)
        block = np.fromiter(flat, kind, n * len(group)).reshape(n, len(group)).T.copy()
        gathered.update(zip(group, block, strict=True))
    mask = np.ones((len(keys), n), np.bool_)  # one allocation, a row (own mask) per key
    out: dict[str, Any] = {}
    for j, key in enumerate(keys):
        if key in gathered:
            out[key] = gathered[key]
        else:
            values = [info[key] for info in infos]
            if isinstance(values[0], dict):
                out[key] = batch_infos(values, n)
            elif key == "context":
                out[key] = batch_contexts(values, context_rows)
            elif key == "final_obs":
                out[key] = _object_array(values, range(n), n)
            else:
                out[key] = _batch_value(values, range(n), n)
        out[f"_{key}"] = mask[j]
    return out


def batch_infos(infos: Sequence[dict | None], n: int,
                context_rows: Sequence[np.ndarray] | None = None) -> dict:
    """The per-copy ``infos`` (None: that copy has none) as one vector-env info dict: ``key`` →
    array over the copies, ``_key`` → mask of the copies that have it; dicts recurse, ``context``
    becomes a batched :class:`AllocationContext` (:func:`batch_contexts`, with ``context_rows``)
    where every copy has one, ``final_obs`` an object array of observations."""
    first = infos[0]
    if first is not None and all(info is not None and info.keys() == first.keys() for info in infos):
        return _same_keys_infos(infos, n, context_rows)  # the usual step
    keys = tuple(dict.fromkeys(k for info in infos if info for k in info))
    out: dict[str, Any] = {}
    for key in keys:
        present = [k for k, info in enumerate(infos) if info is not None and key in info]
        values = [infos[k][key] for k in present]
        mask = np.zeros(n, np.bool_)
        mask[present] = True
        if isinstance(values[0], dict):
            sub: list[dict | None] = [None] * n
            for k, v in zip(present, values, strict=False):
                sub[k] = v
            out[key] = batch_infos(sub, n)
        elif key == "context" and len(present) == n:
            out[key] = batch_contexts(values, context_rows)
        elif key == "final_obs":
            out[key] = _object_array(values, present, n)
        else:
            out[key] = _batch_value(values, present, n)
        out[f"_{key}"] = mask
    return out


def _autoreset_mode(mode: str | AutoresetMode) -> AutoresetMode:
    """An :class:`AutoresetMode`, its value (``"NextStep"``) or its snake-case name (``"next_step"``)."""
    if isinstance(mode, AutoresetMode):
        return mode
    for m in AutoresetMode:
        if mode in (m.value, m.name.lower()):
            return m
    raise ConfigError(f"HubEVVectorEnv autoreset_mode = {short(mode)}: must be one of "
                      f"{[m.name.lower() for m in AutoresetMode]} (or an AutoresetMode)")


class HubEVVectorEnv(VectorEnv):
    """``num_envs`` copies of the HubEV env of ``config`` / ``kwargs`` (the
    :meth:`HubEVEnv.default_config <hubev_gym.envs.hubev_env.HubEVEnv.default_config>` keys),
    stepped together (module docstring). ``max_episode_steps`` truncates an episode after that
    many steps (``gym.make``'s ``TimeLimit``; the ids' limits equal the scenario's own
    ``time_limit``); ``autoreset_mode`` one of ``next_step`` (default), ``same_step``,
    ``disabled``. The copies are :attr:`envs`."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 100, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, config: dict | None = None, render_mode: str | None = None,
                 max_episode_steps: int | None = None,
                 autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP, **kwargs: Any):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ConfigError(f"HubEVVectorEnv num_envs = {short(num_envs)}: must be an integer >= 1")
        if max_episode_steps is not None and (
                isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, (int, np.integer))
                or max_episode_steps < 1):
            raise ConfigError(f"HubEVVectorEnv max_episode_steps = {short(max_episode_steps)}: must be "
                              "an integer >= 1 or None")
        self.autoreset_mode = _autoreset_mode(autoreset_mode)
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ConfigError(f"HubEVVectorEnv render_mode = {short(render_mode)}: must be one of "
                              f"{self.metadata['render_modes']}")
        self.num_envs = int(num_envs)
        self.render_mode = render_mode
        self.metadata = dict(self.metadata, autoreset_mode=self.autoreset_mode)
        self.max_episode_steps = None if max_episode_steps is None else int(max_episode_steps)
        self.envs: list[HubEVEnv] = [HubEVEnv(config, render_mode=render_mode, **kwargs)
                                     for _ in range(self.num_envs)]
        first = self.envs[0]
        self.config = first.config
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_names = first.observation_names
        self._n_sub = first.loop.n_sub
        self._plants = PlantBatch(self.num_envs)
        for k in range(self.num_envs):
            self._sync_plant(k)
        self._cmd = np.zeros((self.num_envs, 4))
        self._delta = np.zeros(self.num_envs)
        self._elapsed = np.zeros(self.num_envs, np.int64)
        self._done = np.zeros(self.num_envs, np.bool_)  # episode ended on the last step
        self._reset_once = False

    # ----------------------------------------------------------------------------- helpers
    def _sync_plant(self, k: int) -> None:
        """Put copy ``k``'s present plant (a randomised reset builds a new one) into the batch."""
        loop = self.envs[k].loop
        if self._plants.plants[k] is loop.plant:
            return
        if loop.n_sub != self._n_sub:  # every copy has the same simulation section
            raise ConfigError(f"HubEVVectorEnv: copy {k} runs {loop.n_sub} plant sub-steps per control "
                              f"step, copy 0 {self._n_sub}")
        self._plants.set(k, loop.plant, loop.plant_mu)

    def _reset_copy(self, k: int, seed: int | None, options: dict | None) -> tuple[np.ndarray, dict]:
        obs, info = self.envs[k].reset(seed=seed, options=options)
        self._sync_plant(k)
        self._elapsed[k] = 0
        self._done[k] = False
        return obs, info

    def _seeds(self, seed: int | Sequence[int | None] | None) -> list[int | None]:
        if seed is None:
            return [None] * self.num_envs
        if isinstance(seed, (int, np.integer)) and not isinstance(seed, bool):
            return [int(seed) + k for k in range(self.num_envs)]
        seeds = list(seed)
        if len(seeds) != self.num_envs:
            raise ValueError(f"reset seed: {len(seeds)} seeds for num_envs = {self.num_envs}")
        return seeds

    @staticmethod
    def _reset_mask(options: dict | None, n: int) -> tuple[np.ndarray | None, dict | None]:
        if not options or "reset_mask" not in options:
            return None, options
        options = dict(options)
        mask = options.pop("reset_mask")
        if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_ or mask.shape != (n,):
            raise ValueError(f"options['reset_mask'] = {short(mask)}: must be a bool numpy array of shape "
                             f"({n},)")
        if not mask.any():
            raise ValueError("options['reset_mask'] selects no copy")
        return mask, options or None

    # --------------------------------------------------------------------------------- API
    @property
    def np_random_seed(self) -> tuple[int | None, ...]:
        """The copies' seeds (``np_random_seed`` of each)."""
        return tuple(env.np_random_seed for env in self.envs)

    @property
    def np_random(self) -> tuple[np.random.Generator, ...]:
        """The copies' generators (each draws its own randomisation and speed noise)."""
        return tuple(env.np_random for env in self.envs)

    def reset(self, *, seed: int | Sequence[int | None] | None = None, options: dict | None = None):
        """Reset every copy (or those of ``options["reset_mask"]``): ``(obs (N, n_obs), info)``."""
        seeds = self._seeds(seed)
        mask, options = self._reset_mask(options, self.num_envs)
        ks = range(self.num_envs) if mask is None else np.flatnonzero(mask)
        obs = np.zeros((self.num_envs, *self.single_observation_space.shape), np.float32)
        if mask is not None:
            for k in range(self.num_envs):
                obs[k] = self.envs[k].obs_builder(self.envs[k].context)
        infos: list[dict | None] = [None] * self.num_envs
        for k in ks:
            obs[k], infos[k] = self._reset_copy(k, seeds[k], options)
        self._reset_once = True
        return obs, batch_infos(infos, self.num_envs, [env.loop.context_rows for env in self.envs])

    def step(self, actions):
        """Step every copy with its row of ``actions`` ((N, *single action shape), real, finite;
        a bad batch raises ``ValueError`` before any copy moves)."""
        if not self._reset_once:
            raise RuntimeError("HubEVVectorEnv.step before reset(): call reset() first")
        a, clipped = clip_actions(as_action(actions, (self.num_envs, *self.single_action_space.shape)))
        clipped = clipped.tolist()  # Python bools, as the single env's info
        n, envs = self.num_envs, self.envs
        resetting = self._done.copy() if self.autoreset_mode == AutoresetMode.NEXT_STEP else np.zeros(n, bool)
        if self.autoreset_mode == AutoresetMode.DISABLED and self._done.any():
            raise RuntimeError(f"HubEVVectorEnv (autoreset_mode disabled): copies "
                               f"{np.flatnonzero(self._done).tolist()} ended; reset them first "
                               "(reset(options={'reset_mask': mask}))")
        active = ~resetting
        any_reset = bool(resetting.any())
        stepping = np.flatnonzero(active).tolist() if any_reset else range(n)
        pending: list = [None] * n
        cmd, delta = self._cmd, self._delta
        for k in stepping:
            p = pending[k] = envs[k].begin_step(a[k], clipped[k])
            cmd[k] = p.loop.torque_cmd_nm
            delta[k] = p.loop.delta_rad
        self._plants.step(cmd, delta, active, self._n_sub)
        # per copy into lists, into arrays once
        obs_l: list = [None] * n
        rewards_l, terminated_l, truncated_l = [0.0] * n, [False] * n, [False] * n
        infos: list[dict | None] = [None] * n
        for k in stepping:
            obs_l[k], rewards_l[k], terminated_l[k], truncated_l[k], infos[k] = envs[k].finish_step(
                pending[k])
        if any_reset:
            for k in np.flatnonzero(resetting).tolist():
                obs_l[k], infos[k] = self._reset_copy(k, None, None)
        obs = np.stack(obs_l)
        rewards = np.array(rewards_l)
        terminated = np.array(terminated_l, np.bool_)
        truncated = np.array(truncated_l, np.bool_)
        self._elapsed += active  # a reset copy's count restarts at 0
        if self.max_episode_steps is not None:
            truncated |= active & (self._elapsed >= self.max_episode_steps)  # gym.make's TimeLimit
        self._done = terminated | truncated
        if self.autoreset_mode == AutoresetMode.SAME_STEP:
            for k in np.flatnonzero(self._done):
                final_obs, final_info = obs[k].copy(), infos[k]
                obs[k], info = self._reset_copy(k, None, None)
                infos[k] = {**info, "final_obs": final_obs, "final_info": final_info}
        return obs, rewards, terminated, truncated, batch_infos(infos, n, [e.loop.context_rows for e in envs])

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """Each copy's method ``name`` called with the arguments (or its attribute), as
        ``SyncVectorEnv.call``."""
        out = []
        for env in self.envs:
            attr = env.get_wrapper_attr(name)
            out.append(attr(*args, **kwargs) if callable(attr) else attr)
        return tuple(out)

    def get_attr(self, name: str) -> tuple[Any, ...]:
        """Each copy's attribute ``name`` (e.g. ``np_random`` for a resumed training run)."""
        return self.call(name)

    def set_attr(self, name: str, values: Any) -> None:
        """Set attribute ``name`` of the copies: one value each (a list or tuple of N) or the same
        for all, as ``SyncVectorEnv.set_attr``."""
        if not isinstance(values, (list, tuple)):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(f"set_attr({name!r}): {len(values)} values for {self.num_envs} copies")
        for env, value in zip(self.envs, values, strict=True):
            env.set_wrapper_attr(name, value)

    def render(self) -> tuple[Any, ...] | None:
        """The copies' frames (``render_mode="rgb_array"``), as ``SyncVectorEnv``."""
        if self.render_mode is None:
            gym.logger.warn("HubEVVectorEnv.render() called without a render_mode (use 'rgb_array')")
            return None
        return tuple(env.render() for env in self.envs)

    def close_extras(self, **kwargs: Any) -> None:
        for env in self.envs:
            env.close()
