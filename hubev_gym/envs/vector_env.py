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
closed loop, observation, reward, costs, metrics), and a step runs the single env's own stages
for all copies in a few compiled calls, each stage one kernel per vehicle that the single env
calls for itself and a batch loops over its copies: the action mapping (each mode's row kernel,
:class:`~hubev_gym.actions.registry.ActionMode`), the safety layer, energy signal and
residual (:class:`~hubev_gym.envs.batch_actions.BatchedActions`; the modes without a row kernel,
``residual`` and ``nullspace``, and a copy's first step after a reset, go through the copy's own
:meth:`~hubev_gym.envs.hubev_env.HubEVEnv.begin_step`), the plants
(:class:`~hubev_gym.plant.vehicle.PlantBatch`), the road, driver, 2-DOF reference, MPC (its
unconstrained optimum in the batch; piqp per vehicle where a constraint binds, as the single
env), sensing, metrics and termination (:class:`~hubev_gym.loop_batch.LoopBatch`), the reward,
costs and observation (:class:`~hubev_gym.envs.batch_outputs.EnvOutputs`), and the infos, from
the step's arrays by the copies' one key spec (:class:`~hubev_gym.envs.step_info.StepInfo`). A
copy whose loop cannot be batched (a handwheel program, a recorded history,
``render_mode="human"``) steps through its own :meth:`~hubev_gym.envs.hubev_env.HubEVEnv.finish_step`.
The same code as the single env, not a copy of it, so copy i reset with seed s runs **bit for
bit** the episode of ``gym.make(id).reset(seed=s)`` under the same actions
(tests/test_vector_env.py checks every action mode and every id). ``batched_step=False`` steps
every copy through its own halves (the plants still in one call); ``threaded=True`` runs the
plants and upper layers on numba's threads (for a machine with idle cores: busy cores make
OpenMP's workers wait on each other).

## Autoreset, seeding, info

``metadata["autoreset_mode"]`` is :attr:`autoreset_mode` (``next_step``, the default, as
Gymnasium's own vector envs; ``same_step`` and ``disabled`` on request, with
``reset(options={"reset_mask": mask})`` as in ``SyncVectorEnv``). ``next_step``: the step after a
copy's episode ended resets that copy (reward 0, not terminated or truncated, the reset's
observation and info) and ignores its action; ``same_step``: the ending step returns the reset
observation, the last one in ``info["final_obs"]`` and its info in ``info["final_info"]``.

``reset(seed=s)`` seeds copy i with s + i (a list: one seed per copy; None: fresh entropy), and
an autoreset continues each copy's own generator, as the single env's ``reset()`` without a seed.

``info`` follows Gymnasium's vector convention, as ``SyncVectorEnv`` batches the copies' infos
(:mod:`hubev_gym.envs.step_info`): every key holds a NumPy array over the copies (numbers and
arrays stacked, anything else an object array) with a boolean mask ``info["_key"]`` (nested dicts
recurse), so ``gymnasium.wrappers.vector.DictInfoToList`` gives each copy's own info.
``info["context"]`` is a :class:`~hubev_gym.context.ContextArray`: element k is copy k's
:class:`~hubev_gym.context.AllocationContext`, and ``info["context"].batch`` (or a field as an
attribute, ``info["context"].slip_ratio``) the N contexts as one of batched arrays: floats
(N,), wheel arrays (N, 4), ``effectiveness`` (N, 2, 4), for model-based policies. The episode
summary of copy k is ``envs.call("episode_metrics")[k]`` after its ending step (``next_step``
autoreset: before the step that resets it) or ``info["final_info"]``'s step keys (``same_step``).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from operator import itemgetter
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from hubev_gym.actions import checked_actions
from hubev_gym.config import ConfigError, short
from hubev_gym.context import (
    C_DELTA,
    R_TORQUE_MAX,
    R_TORQUE_MIN,
    WHEEL_FIELDS,
    AllocationContext,
    ContextArray,
)
from hubev_gym.envs.batch_actions import BatchedActions
from hubev_gym.envs.batch_outputs import EnvOutputs
from hubev_gym.envs.hubev_env import HubEVEnv
from hubev_gym.envs.step_info import StepArrays, step_arrays
from hubev_gym.loop_batch import FAILED, TRUNCATED, LoopBatch, batchable
from hubev_gym.plant.vehicle import PlantBatch


def batch_contexts(contexts: Sequence[AllocationContext],
                   rows: Sequence[np.ndarray] | None = None) -> ContextArray:
    """The contexts of N copies as a :class:`~hubev_gym.context.ContextArray`: the contexts
    themselves, and as its batch one :class:`AllocationContext` of arrays with a leading axis N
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
    return ContextArray(list(contexts), AllocationContext(*fields))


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


class _BatchStep:
    """The copies ``ks`` a step finished in one batch (:meth:`HubEVVectorEnv._finish_batch`) and
    the blocks of their next contexts: their infos, per copy (:meth:`infos`) or, on the usual step
    where every copy was batched and none ended, batched directly (:meth:`batched_info`), both
    from the step's arrays by the copies' :class:`~hubev_gym.envs.step_info.StepInfo`."""

    def __init__(self, venv: HubEVVectorEnv, ks: np.ndarray, blocks: tuple, arrays: StepArrays):
        self.venv, self.ks, self.blocks, self.arrays = venv, ks, blocks, arrays

    def infos(self) -> list[dict]:
        """Each copy's info dict, in ``ks`` order."""
        envs = self.venv.envs
        return [envs[k].step_info(self.arrays, k) for k in self.ks.tolist()]

    def batched_info(self) -> dict:
        """The vector info of a step where every copy was batched (``ks`` = all, in order) and
        none ended: the keys, values, dtypes and masks :func:`batch_infos` gives."""
        scalars, rows, b_d, _ = self.blocks
        wr = rows.transpose(1, 0, 2).copy()
        n_wheel = WHEEL_FIELDS.index("motor_on") + 1  # the wheel fields before B_d
        context = AllocationContext(*scalars.T.copy(), *wr[:n_wheel], b_d.copy(), wr[R_TORQUE_MIN],
                                    wr[R_TORQUE_MAX])
        envs = self.venv.envs
        spec = envs[0].info_spec
        draws = [e.scenario_draw for e in envs] if spec.scenario_draw else None
        return spec.batched(self.arrays, context, draws)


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
    ``disabled``; ``batched_step`` (default True) the step in compiled calls over the copies, else
    each copy's own; ``threaded`` (default False) those calls on numba's threads. The copies are
    :attr:`envs` (stepped by this env only: a batched copy's state lives in the batch between
    steps)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 100, "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, config: dict | None = None, render_mode: str | None = None,
                 max_episode_steps: int | None = None,
                 autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP, batched_step: bool = True,
                 threaded: bool = False, **kwargs: Any):
        if isinstance(num_envs, bool) or not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ConfigError(f"HubEVVectorEnv num_envs = {short(num_envs)}: must be an integer >= 1")
        if max_episode_steps is not None and (
                isinstance(max_episode_steps, bool) or not isinstance(max_episode_steps, (int, np.integer))
                or max_episode_steps < 1):
            raise ConfigError(f"HubEVVectorEnv max_episode_steps = {short(max_episode_steps)}: must be "
                              "an integer >= 1 or None")
        self.autoreset_mode = _autoreset_mode(autoreset_mode)
        if not isinstance(batched_step, bool):
            raise ConfigError(f"HubEVVectorEnv batched_step = {short(batched_step)}: must be True or False")
        self.batched_step = batched_step
        if not isinstance(threaded, bool):
            raise ConfigError(f"HubEVVectorEnv threaded = {short(threaded)}: must be True or False")
        self.threaded = threaded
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
        self.action_names = first.action_names
        self.action_units = first.action_units
        self._n_sub = first.loop.n_sub
        self._plants = PlantBatch(self.num_envs, threaded=threaded)
        self._loops = LoopBatch(self.num_envs, threaded=threaded)
        self._outputs = EnvOutputs(self.num_envs)
        self._fast = np.zeros(self.num_envs, np.bool_)  # the copies whose step is batched
        self._actions = BatchedActions(self.num_envs)
        self._in_blocks = np.zeros(self.num_envs, np.bool_)  # present context in the last batch's blocks
        self._blocks: tuple | None = None
        for k in range(self.num_envs):
            self._sync_plant(k)
        self._cmd = np.zeros((self.num_envs, 4))
        self._delta = np.zeros(self.num_envs)
        self._arrays = step_arrays(self.num_envs)  # the step's torques, residuals, outputs, flags
        self._alloc_s = np.zeros(self.num_envs)
        self._signal = np.zeros(self.num_envs)
        self._use_signal = np.array([env.reward_fn.counterfactual for env in self.envs], np.bool_)
        self._elapsed = np.zeros(self.num_envs, np.int64)
        self._done = np.zeros(self.num_envs, np.bool_)  # episode ended on the last step
        self._reset_once = False

    # ----------------------------------------------------------------------------- helpers
    def _sync_plant(self, k: int) -> None:
        """Put copy ``k``'s present plant (a randomised reset builds a new one) into the batch, and
        its loop and env constants into the batched step (after every reset)."""
        env = self.envs[k]
        loop = env.loop
        if self._plants.plants[k] is not loop.plant:
            if loop.n_sub != self._n_sub:  # every copy has the same simulation section
                raise ConfigError(f"HubEVVectorEnv: copy {k} runs {loop.n_sub} plant sub-steps per control "
                                  f"step, copy 0 {self._n_sub}")
            self._plants.set(k, loop.plant, loop.plant_mu)
        self._fast[k] = self.batched_step and batchable(loop) and env.render_mode != "human"
        self._in_blocks[k] = False  # a reset context is the loop's own
        if self._fast[k]:
            self._loops.set(k, loop)
            self._outputs.set(k, env)
            self._actions.set(k, env)
        else:
            self._actions.usable[k] = False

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
    def batched_copies(self) -> np.ndarray:
        """Which copies step in the compiled batch (bool (N,), a copy; the others step through
        their own halves, module docstring)."""
        return self._fast.copy()

    @property
    def batched_mapping(self) -> np.ndarray:
        """Which copies' action mapping runs in the batch (bool (N,), a copy;
        :class:`~hubev_gym.envs.batch_actions.BatchedActions`)."""
        return self._actions.usable.copy()

    @property
    def plant_batch(self) -> PlantBatch:
        """The copies' plants, stepped in one call."""
        return self._plants

    @property
    def loop_batch(self) -> LoopBatch:
        """The copies' closed loops, finished in one batch."""
        return self._loops

    @property
    def plant_substeps(self) -> int:
        """Plant sub-steps per control step (the same for every copy)."""
        return self._n_sub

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
        a, clipped = checked_actions(actions, (self.num_envs, *self.single_action_space.shape))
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
        self._arrays.clipped[:] = clipped
        together = np.flatnonzero(self._actions.usable & self._in_blocks & active)
        if together.size:  # the copies whose present context is in the last batch's blocks
            self._begin_batch(together, a)
            if together.size < n:
                stepping = np.flatnonzero(active & ~(self._actions.usable & self._in_blocks)).tolist()
            else:
                stepping = ()
        pending: list = [None] * n
        for k in stepping:
            pending[k] = self._begin_copy(k, a[k], clipped[k])
        self._plants.step(self._cmd, self._delta, active, self._n_sub)
        obs = np.zeros((n, *self.single_observation_space.shape), np.float32)
        rewards = np.zeros(n)
        terminated, truncated = np.zeros(n, np.bool_), np.zeros(n, np.bool_)
        infos: list[dict | None] = [None] * n
        fast = np.flatnonzero(self._fast & active)
        batch = None
        if fast.size:
            batch = self._finish_batch(fast, obs, rewards, terminated, truncated)
        slow = np.flatnonzero(~self._fast & active).tolist()
        for k in slow:
            obs[k], rewards[k], terminated[k], truncated[k], infos[k] = envs[k].finish_step(pending[k])
        if any_reset:
            for k in np.flatnonzero(resetting).tolist():
                obs[k], infos[k] = self._reset_copy(k, None, None)
        self._elapsed += active  # a reset copy's count restarts at 0
        if self.max_episode_steps is not None:
            truncated |= active & (self._elapsed >= self.max_episode_steps)  # gym.make's TimeLimit
        self._done = terminated | truncated
        if batch is not None and (slow or any_reset or self._done.any()):
            for k, info in zip(fast.tolist(), batch.infos(), strict=True):
                infos[k] = info  # an irregular step: per-copy infos, batched below
            batch = None
        if self.autoreset_mode == AutoresetMode.SAME_STEP:
            for k in np.flatnonzero(self._done):
                final_obs, final_info = obs[k].copy(), infos[k]
                obs[k], info = self._reset_copy(k, None, None)
                infos[k] = {**info, "final_obs": final_obs, "final_info": final_info}
        if batch is not None:  # the usual step: every copy batched, none ended
            return obs, rewards, terminated, truncated, batch.batched_info()
        return obs, rewards, terminated, truncated, batch_infos(infos, n, [e.loop.context_rows for e in envs])

    def _begin_copy(self, k: int, action: np.ndarray, clipped: bool):
        """Copy ``k``'s first half step through its own :meth:`HubEVEnv.begin_step
        <hubev_gym.envs.hubev_env.HubEVEnv.begin_step>`, recorded in the batch's arrays."""
        env = self.envs[k]
        p = env.begin_step(action, clipped)
        env.record_step(self._arrays, k, p)
        lp = p.loop
        self._cmd[k] = lp.torque_cmd_nm
        self._delta[k] = lp.delta_rad
        self._alloc_s[k] = p.allocation_time_s
        if p.signal_w is not None:
            self._signal[k] = p.signal_w
        return p

    def _begin_batch(self, ks: np.ndarray, a: np.ndarray) -> None:
        """:meth:`HubEVEnv.begin_step <hubev_gym.envs.hubev_env.HubEVEnv.begin_step>` of the
        copies ``ks`` in compiled calls (:class:`~hubev_gym.envs.batch_actions.BatchedActions`),
        from the contexts of the last batch; each copy's action type and safety-layer counts are
        updated as its own step would."""
        t0 = time.perf_counter()
        arrays, acts = self._arrays, self._actions
        reach, aux, acted = acts.begin(ks, a, self._blocks, arrays.torque_nm, self._cmd, arrays.residual)
        self._delta[ks] = self._blocks[0][ks, C_DELTA]
        map_s = (time.perf_counter() - t0) / ks.size
        arrays.safety_acted[ks] = acted[ks]
        arrays.reachable[ks] = reach[ks]
        arrays.counterfactual_w[ks] = acts.counterfactual_w[ks]
        self._signal[ks] = acts.signal_w[ks]
        envs, alloc_s = self.envs, self._alloc_s
        for k, ok, code, hit in zip(ks.tolist(), reach[ks].tolist(), aux[ks].tolist(), acted[ks].tolist(),
                                    strict=True):
            env = envs[k]
            alloc_s[k] = env.allocation_time_s + map_s
            env.action_type.record_outcome(ok, code)
            if env.safety is not None:
                env.safety.count(hit)

    def _finish_batch(self, ks: np.ndarray, obs: np.ndarray, rewards: np.ndarray, terminated: np.ndarray,
                      truncated: np.ndarray) -> _BatchStep:
        """:meth:`HubEVEnv.finish_step <hubev_gym.envs.hubev_env.HubEVEnv.finish_step>` of the
        copies ``ks`` in compiled calls (:class:`~hubev_gym.loop_batch.LoopBatch`,
        :class:`~hubev_gym.envs.batch_outputs.EnvOutputs`): fills their rows of ``obs``,
        ``rewards``, ``terminated``, ``truncated``; returns what their infos are made of."""
        arrays = self._arrays
        blocks, codes = self._loops.finish(ks, self._cmd, arrays.residual, self._alloc_s)
        self._blocks = blocks
        self._in_blocks[:] = False
        self._in_blocks[ks] = True
        terminated[ks] = FAILED[codes[ks]]
        truncated[ks] = TRUNCATED[codes[ks]]
        self._outputs.compute(ks, blocks, arrays.residual, self._signal, self._use_signal, terminated, obs,
                              rewards, arrays)
        envs = self.envs
        for k in ks.tolist():
            envs[k].set_allocation_time(0.0)
        return _BatchStep(self, ks, blocks, arrays)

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
