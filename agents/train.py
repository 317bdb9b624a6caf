"""Training of learned allocators with Stable-Baselines3: the ``hubev-train`` command.

    hubev-train --algo sac --env HubEV-Random-v0 --config configs/agents/sac.yaml \\
        --timesteps 200000 --seed 0 --out runs/sac

Writes into ``--out``:

==============================  ==================================================================
``model.zip``                   the final model (SB3 format)
``model_vecnormalize.json``     its observation / reward normalisation (if ``normalize`` is on),
                                plain JSON (:mod:`agents.model_files`)
``model_env.json``              the env options of its action space (``action_mode`` ...)
``best/model.zip`` (+ stats)    the best model on the validation seeds (:mod:`agents.callbacks`)
``evaluations.csv``             every validation: completion rate, return, energy loss, slip
``checkpoints/``                the newest three checkpoints, the newest always of the final
                                model (+ replay buffer as plain arrays, env generators), for
                                ``--resume`` (:mod:`agents.checkpoints`)
``tb/``                         tensorboard logs (``tensorboard --logdir DIR/tb``)
``config.yaml``                 the resolved hyper-parameters and env options
``training.json``               command, versions, wall time, env steps/s, env share of wall time;
                                ``"finished": false`` and ``"interrupted": <stage>`` after Ctrl-C
``manifest.json``               the finished run's files with sizes and SHA-256 (not the
                                checkpoints or tb/), written last (:mod:`hubev_gym.tools.outputs`)
==============================  ==================================================================

Every file is written to a temporary name and renamed. A new run needs an empty ``--out``:
``--resume`` continues the run there, ``--overwrite`` removes its files (:data:`RUN_FILES`)
first. Ctrl-C (also after ``learn`` returned) leaves a checkpoint of what was trained and a
``training.json`` saying where it stopped; ``--resume`` finishes it. ``--resume`` on a finished
run says so and exits with 2 (nothing to do at that ``--timesteps``). Resuming unpickles nothing:
the model is made from the config again and gets the checkpoint's weights, optimiser states,
progress and replay buffer as data (:mod:`agents.checkpoints`; a checkpoint trained with other
hyper-parameters than the config's is refused); an older run's pickled replay buffer or
statistics need ``--trust-pickle``.

Warm start (``--init-from DATASET``, a ``hubev-dataset`` directory, :mod:`agents.imitation`): the
actor is behaviour-cloned on the dataset's (observation, action) pairs before ``learn``; the
training VecNormalize starts from the dataset's observation statistics; TD3 / SAC get the
dataset's transitions in their replay buffer, ``learning_starts`` 0 (no random-action warm-up:
the buffer is full of the expert's) and ``bc_critic_warmup_steps`` critic updates with the actor
frozen (all three only when it fine-tunes: ``--timesteps`` > 0). The env's action interface
(``action_mode`` and the options that mode reads, ``upper_layer``, ``safety_layer``; set them
with ``--action-mode`` and ``--env-kwarg``) must be the dataset's, and so must the observation
shape (``ConfigError`` otherwise). ``--timesteps 0`` trains nothing after the cloning: the supervised
allocator, saved as any run's ``model.zip`` (its VecNormalize statistics exactly the dataset's).
``training.json`` records the dataset (path, id, episodes, steps) and the cloning losses.

Seeds: training env ``i`` is first reset with ``seed + i`` (later resets continue its generator,
also across ``--resume``: the checkpoint holds it);
validation uses :data:`~agents.seeds.VALIDATION_SEEDS`, the leaderboard's test set
:data:`hubev_gym.envs.HELD_OUT_SEEDS`; a training seed range that reaches either is refused
(:func:`agents.seeds.check_training_seeds`).
"""

from __future__ import annotations

import math
import platform
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple

import gymnasium as gym
import yaml

from agents.config import algo_class, algo_kwargs, default_config_path, load_agent_config
from agents.extras import TRAINING_MODULES, require_rl
from agents.seeds import VALIDATION_SEEDS, check_training_seeds
from hubev_gym.actions import ACTION_MODES
from hubev_gym.config import ConfigError
from hubev_gym.config.json_file import read_json
from hubev_gym.tools.evaluation import make_env, require_hubev_env
from hubev_gym.tools.outputs import (
    MANIFEST,
    OutputDirError,
    atomic_write_json,
    atomic_write_text,
    check_output_dir,
    remove_manifest,
    write_manifest,
)

RUN_FILES = ("model.zip", "model_vecnormalize.pkl", "model_env.json", "best", "checkpoints",
             "evaluations.csv", "tb", "config.yaml", "training.json", MANIFEST)
"""What a run writes into ``--out`` (module docstring); ``--overwrite`` removes these, nothing else."""
MANIFEST_FILES = ("model.zip", "model_vecnormalize.pkl", "model_env.json", "evaluations.csv", "config.yaml",
                  "training.json")
"""The files of a finished run listed in its manifest (with every file under ``best/``)."""
IN_PROCESS = ("dummy", "batched")
"""The ``vec_env`` values whose envs step in the trainer's process (env share of wall time)."""


class TrainingInterrupted(KeyboardInterrupt):
    """Ctrl-C during a run, after its checkpoint was written; ``stage`` = where it stopped."""

    def __init__(self, stage: str):
        super().__init__(stage)
        self.stage = stage


class EnvTimer(gym.Wrapper):
    """Accumulates the wall time spent inside the env's ``step`` and ``reset`` (``env_time_s``);
    :meth:`resume_rng` lets the next ``reset`` continue a saved generator instead of reseeding."""

    def __init__(self, env: gym.Env):
        super().__init__(env)
        self.env_time_s = 0.0
        self._rng_state: dict | None = None

    def resume_rng(self, state: dict) -> None:
        """At the next ``reset``, ignore its seed and continue ``np_random`` from ``state`` (a
        bit-generator state saved with a checkpoint): a resumed run draws the episodes an
        uninterrupted run would draw next, instead of replaying its first ones."""
        self._rng_state = state

    def step(self, action):
        t0 = time.perf_counter()
        out = self.env.step(action)
        self.env_time_s += time.perf_counter() - t0
        return out

    def reset(self, **kwargs):
        if self._rng_state is not None:
            from agents.vec_env import generator_from_state

            self.env.np_random = generator_from_state(self._rng_state)
            kwargs.pop("seed", None)
            self._rng_state = None
        t0 = time.perf_counter()
        out = self.env.reset(**kwargs)
        self.env_time_s += time.perf_counter() - t0
        return out


def _versions() -> dict[str, str]:
    import numpy
    import stable_baselines3
    import torch

    import hubev_gym

    return {"python": platform.python_version(), "hubev_gym": hubev_gym.__version__,
            "stable_baselines3": stable_baselines3.__version__, "torch": torch.__version__,
            "gymnasium": gym.__version__, "numpy": numpy.__version__}


def make_training_env(env_id: str, env_kwargs: dict, n_envs: int, seed: int, vec_env: str,
                      normalize: dict | bool, gamma: float, stats: Path | dict | None = None):
    """``make_vec_env`` (each env inside Monitor and :class:`EnvTimer`) for ``dummy`` and
    ``subproc``, the id's batched vector env for ``batched`` (:func:`agents.vec_env.make_batched_env`:
    VecMonitor, the adapter's own timer and generator resume), wrapped in VecNormalize when asked;
    ``stats`` = saved statistics to continue from (``*_vecnormalize.json``; a ``.pkl`` of an older
    run is unpickled: the caller has checked ``--trust-pickle``), or statistics to start from (a
    dict as :func:`agents.model_files.read_stats` returns, e.g. a dataset's)."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

    from agents.model_files import read_stats, unpickle_vecnormalize, vecnormalize_from_stats
    from agents.vec_env import make_batched_env

    if vec_env == "batched":
        venv = make_batched_env(env_id, n_envs, env_kwargs, seed)
    else:
        venv = make_vec_env(env_id, n_envs=n_envs, seed=seed, env_kwargs=env_kwargs, wrapper_class=EnvTimer,
                            vec_env_cls=SubprocVecEnv if vec_env == "subproc" else DummyVecEnv)
    if normalize is False:
        return venv
    if isinstance(stats, dict):
        return vecnormalize_from_stats(stats, venv)
    if stats is not None and stats.is_file():
        if stats.suffix == ".json":  # plain statistics (agents.model_files)
            return vecnormalize_from_stats(read_stats(stats), venv, stats)
        vecnorm = unpickle_vecnormalize(stats, "hubev-train")  # an older run's: the caller checked the flag
        vecnorm.set_venv(venv)
        return vecnorm
    return VecNormalize(venv, gamma=gamma, **normalize)


@dataclass
class TrainingRun:
    """What :func:`train` returns: the summary written to ``training.json`` and the trained model
    (its env closed; ``model.get_vec_normalize_env()`` still normalises observations)."""

    summary: dict
    model: Any


def _on_policy(model: Any) -> bool:
    from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm

    return isinstance(model, OnPolicyAlgorithm)


def planned_timesteps(model: Any, total: int) -> int:
    """The step count ``model.learn`` reaches for a budget of ``total`` env steps, counted from
    ``model.num_timesteps``: an on-policy algorithm collects whole rollouts of n_steps × n_envs
    steps (off-policy ones stop within train_freq × n_envs steps of ``total``: ``total``)."""
    done = int(model.num_timesteps)
    if total <= done or not _on_policy(model):
        return max(total, done)
    chunk = model.n_steps * model.n_envs
    return done + math.ceil((total - done) / chunk) * chunk


def budget_warnings(model: Any, algo: str, total: int) -> list[str]:
    """What a budget of ``total`` env steps does not say: no gradient step at all (off-policy
    budget not above ``learning_starts``), or more steps than asked (on-policy rollouts)."""
    name, warnings = algo.upper(), []
    starts = getattr(model, "learning_starts", None)
    if starts is not None and total <= starts:
        warnings.append(f"--timesteps {total:,} is not above learning_starts {starts:,}: {name} makes no "
                        "gradient step and the model stays as initialised (raise --timesteps or lower "
                        "learning_starts in the config)")
    planned = planned_timesteps(model, total)
    if planned > total and _on_policy(model):
        warnings.append(f"{name} collects whole rollouts of n_steps × n_envs = {model.n_steps} × "
                        f"{model.n_envs} = {model.n_steps * model.n_envs:,} steps: it trains {planned:,} "
                        f"steps, not --timesteps {total:,}")
    return warnings


def _warn(text: str) -> None:
    print(f"hubev-train: warning: {text}", file=sys.stderr)


def _refuse_existing_run(out: Path) -> None:
    """A new run must not mix its outputs with another run's (or anything else in ``out``)."""
    from agents.callbacks import LATEST_FILE, MODEL_FILE

    for path in (out / MODEL_FILE, out / "checkpoints" / LATEST_FILE):
        if path.exists():
            raise OutputDirError(f"{out} holds a training run ({path} exists): continue it with --resume "
                                 "(and a larger --timesteps once it is finished), replace it with "
                                 "--overwrite, or choose another --out")
    check_output_dir(out, hint="a new run needs an empty --out: pass --resume to continue the run there, "
                               "--overwrite to replace it, or choose another --out")


def _clear_previous_run(out: Path) -> None:
    """``--overwrite``: remove what a run writes (:data:`RUN_FILES`), nothing else."""
    import shutil

    for name in RUN_FILES:
        path = out / name
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        else:
            path.unlink(missing_ok=True)


def _read_summary(path: Path) -> dict:
    """A run's ``training.json`` (``{}`` if there is none), read as bounded plain JSON."""
    if not path.is_file():
        return {}
    return read_json(path, 2**20, "a run summary", mapping=True)


def _resume_point(out: Path, total: int) -> tuple[Path, dict]:
    """The checkpoint to resume from and its ``latest.json``; refuses a finished run."""
    from agents.callbacks import latest_checkpoint, read_latest

    ckpt_dir = out / "checkpoints"
    path, latest = latest_checkpoint(ckpt_dir), read_latest(ckpt_dir)
    if path is None or latest is None:
        raise ConfigError(f"--resume: no checkpoint in {ckpt_dir}")
    steps = int(latest["timesteps"])
    done = _read_summary(out / "training.json")
    finished = done.get("timesteps") == steps and not done.get("interrupted")
    if steps >= total and finished:
        raise ConfigError(f"--resume: the run in {out} is finished: {steps:,} steps trained ({path.name}), "
                          f"--timesteps asks {total:,}; pass a larger --timesteps to train on")
    return path, latest


def _close_logs(model: Any) -> None:
    """Write what the logger holds and close it (tensorboard files are complete only when closed)."""
    try:
        logger = model.logger
    except AttributeError:  # learn() never configured one
        return
    logger.record("time/total_timesteps", model.num_timesteps)
    logger.dump(model.num_timesteps)
    logger.close()


def _save_interrupted(model: Any, ckpt_dir: Path, env_kwargs: dict, stage: str,
                      rollout_start: int | None, close_logs: bool = True) -> None:
    """Ctrl-C: make sure a checkpoint holds what was trained and say where it is. An on-policy
    model interrupted within a rollout is saved at the rollout's start, the step count its
    weights were trained on (the unfinished rollout's steps are dropped)."""
    from agents.callbacks import latest_checkpoint, save_checkpoint

    note = ""
    if stage == "learn" and rollout_start is not None and model.num_timesteps > rollout_start:
        note = (f" ({model.num_timesteps - rollout_start} steps of an unfinished rollout dropped: "
                "its update had not run)")
        model.num_timesteps = rollout_start
    if stage == "outputs":
        path = latest_checkpoint(ckpt_dir)
        print(f"hubev-train: interrupted after training; checkpoint {path} holds all "
              f"{model.num_timesteps} steps: --resume writes model.zip and the rest", file=sys.stderr)
    else:
        path = save_checkpoint(model, ckpt_dir, env_kwargs)
        print(f"hubev-train: interrupted at {model.num_timesteps} steps; checkpoint {path}{note} "
              "(continue with --resume)", file=sys.stderr)
    if close_logs:
        _close_logs(model)


@dataclass
class _Plan:
    """A run's request, resolved: the config block (overrides and CLI options applied), the env
    options, the step budget and where the outputs go."""

    algo: str
    env_id: str
    config: Path
    block: dict
    env_kwargs: dict
    total: int
    seed: int
    out: Path
    init_from: Path | None = None

    @property
    def ckpt_dir(self) -> Path:
        return self.out / "checkpoints"


class _Callbacks(NamedTuple):
    """The SB3 callbacks of a run, and those :func:`train` reads back."""

    all: list
    rollout: Any
    checkpoints: Any
    validation: Any
    bar: Any


def _plan(algo: str, env_id: str, config: str | Path | None, timesteps: int | None, seed: int,
          out: str | Path, action_mode: str | None, n_envs: int | None, vec_env: str | None,
          overrides: dict | None, init_from: str | Path | None = None) -> _Plan:
    """Resolve the config file, the overrides and the CLI options into a :class:`_Plan`
    (``ConfigError`` for what cannot run)."""
    try:
        require_hubev_env(env_id)
    except ValueError as exc:
        raise ConfigError(str(exc)) from exc
    config = Path(config) if config is not None else default_config_path(algo)
    block = load_agent_config(config, algo, env_id, overrides)
    if n_envs is not None:
        block["n_envs"] = n_envs
    if vec_env is not None:
        block["vec_env"] = vec_env
    if block["vec_env"] == "batched":
        from agents.vec_env import check_batched

        check_batched(env_id)
    env_kwargs = dict(block["env_kwargs"])
    if action_mode is not None:
        if action_mode not in ACTION_MODES:
            raise ConfigError(f"--action-mode {action_mode!r}: one of {', '.join(ACTION_MODES)}")
        env_kwargs["action_mode"] = action_mode
    if env_kwargs.get("action_mode") == "residual":
        env_kwargs.setdefault("residual_base", "reference")
    total = int(timesteps if timesteps is not None else block["n_timesteps"])
    if total < (0 if init_from is not None else 1):
        raise ConfigError(f"--timesteps {total}: must be >= 1 (0 only with --init-from: the "
                          "supervised allocator)")
    if init_from is not None and "learning_starts" in block:
        block["learning_starts"] = 0  # the replay buffer starts with the dataset's transitions
    check_training_seeds(seed, block["n_envs"])
    return _Plan(algo, env_id, config, block, env_kwargs, total, seed, Path(out),
                 None if init_from is None else Path(init_from))


def _start(plan: _Plan, resume: bool, threads: int, verbose: int, overwrite: bool = False,
           trust_pickle: bool = False) -> tuple[Any, Any, Path | None, dict | None]:
    """The training envs and the model: a new one (warm-started from ``plan.init_from``), or the
    newest checkpoint's with its replay buffer and env generators (``resume``); ``overwrite``
    removes a previous run first. Writes ``config.yaml``; returns (venv, model, checkpoint resumed
    from or None, the warm start's record or None)."""
    import torch
    from stable_baselines3.common.utils import set_random_seed

    out, block = plan.out, plan.block
    if resume and overwrite:
        raise ConfigError("--resume and --overwrite: choose one (continue the run, or replace it)")
    if resume and plan.init_from is not None:
        raise ConfigError("--resume and --init-from: a resumed run continues its checkpoint (its warm "
                          "start is already in it); drop --init-from")
    dataset = _init_dataset(plan) if plan.init_from is not None else None
    if resume:
        resume_from, latest = _resume_point(out, plan.total)
        check_output_dir(out, resume=True)
    elif overwrite:
        check_output_dir(out, overwrite=True)
        _clear_previous_run(out)
        resume_from, latest = None, None
    else:
        _refuse_existing_run(out)
        resume_from, latest = None, None
    torch.set_num_threads(threads)
    set_random_seed(plan.seed)
    gamma = float(block.get("gamma", 0.99))
    stats = _resume_stats(resume_from, trust_pickle) if resume_from else None
    if resume_from is not None and stats is None and block["normalize"] is not False:
        raise ConfigError(f"--resume: {resume_from} has no statistics ({resume_from.stem}_vecnormalize.json) "
                          "and the config normalises observations: the model would see other inputs")
    if dataset is not None and block["normalize"] is not False:
        from agents.imitation import dataset_stats

        stats = dataset_stats(dataset, block["normalize"], gamma)
    venv = make_training_env(plan.env_id, plan.env_kwargs, block["n_envs"], plan.seed, block["vec_env"],
                             block["normalize"], gamma, stats=stats)
    try:
        model = (_new_model(plan, venv, verbose) if resume_from is None
                 else _load_model(plan, venv, resume_from, latest, verbose, trust_pickle))
        warm = None if dataset is None else _warm_start(plan, dataset, model, venv)
    except BaseException:
        venv.close()
        raise
    if not (dataset is not None and plan.total == 0):  # supervised only: nothing to warn about
        for text in budget_warnings(model, plan.algo, plan.total):
            _warn(text)
    if resume_from is not None:
        remove_manifest(out)  # the run's files change from here on (the checkpoint was read whole)
    resolved = {"algo": plan.algo, "env_id": plan.env_id, "seed": plan.seed, "timesteps": plan.total,
                "config_file": str(plan.config), **{k: v for k, v in block.items() if k != "env_kwargs"},
                "env_kwargs": plan.env_kwargs}
    if plan.init_from is not None:
        resolved["init_from"] = str(plan.init_from)
    atomic_write_text(out / "config.yaml", yaml.safe_dump(resolved, sort_keys=False))
    return venv, model, resume_from, warm


INTERFACE_OPTIONS = {"residual": ("residual_base", "residual_range", "residual_deadband"),
                     "nullspace": ("nullspace_range",)}
"""The env options an action mode reads besides ``action_mode`` (the dataset must agree on them)."""


def _init_dataset(plan: _Plan) -> Any:
    """The ``--init-from`` dataset, refused (``ConfigError``) if its observation or action shape is
    not the training env's, or its env's action interface: ``action_mode``, the options that
    mode reads, ``upper_layer`` and ``safety_layer`` (defaults where unset)."""
    from agents.dataset import load_dataset
    from hubev_gym.envs.options import EnvOptions

    dataset = load_dataset(plan.init_from)
    defaults = EnvOptions.defaults()
    theirs, ours = dataset.meta["env_kwargs"], plan.env_kwargs

    def value(kwargs: dict, key: str) -> Any:
        return kwargs.get(key, defaults[key])

    mode = value(ours, "action_mode")
    if value(theirs, "action_mode") != mode:
        raise ConfigError(f"--init-from {plan.init_from}: the dataset's actions are in action_mode "
                          f"{value(theirs, 'action_mode')!r}, the training env's is {mode!r}: pass "
                          f"--action-mode {value(theirs, 'action_mode')} (or write the dataset with "
                          f"hubev-dataset --action-mode {mode})")
    for key in (*INTERFACE_OPTIONS.get(mode, ()), "upper_layer", "safety_layer"):
        if value(theirs, key) != value(ours, key):
            raise ConfigError(f"--init-from {plan.init_from}: the dataset's env has {key} = "
                              f"{value(theirs, key)!r}, the training env {value(ours, key)!r} (env_kwargs "
                              "in the config): the actions would mean other torques")
    env = make_env(plan.env_id, **plan.env_kwargs)
    for what, theirs_shape, space in (("observations", dataset.obs.shape[1:], env.observation_space),
                                      ("actions", dataset.actions.shape[1:], env.action_space)):
        if theirs_shape != tuple(space.shape):
            raise ConfigError(f"--init-from {plan.init_from}: the dataset's {what} have shape "
                              f"{theirs_shape}, the training env's {tuple(space.shape)} (another env, "
                              "action mode or fault_features setting)")
    env.close()
    return dataset


def _warm_start(plan: _Plan, dataset: Any, model: Any, venv: Any) -> dict:
    """Behaviour cloning of the new model's actor on ``dataset`` (and for TD3 / SAC the replay
    buffer and the critic warm-up, :mod:`agents.imitation`); returns what ``training.json``
    records."""
    from agents.imitation import behaviour_clone, critic_warmup, prefill_replay_buffer

    vecnorm = model.get_vec_normalize_env()  # its normalize_obs is what the model sees in training
    normalize = vecnorm.normalize_obs if vecnorm is not None else (lambda obs: obs)
    block = plan.block
    record: dict = {"dataset": str(dataset.path), "dataset_id": dataset.dataset_id,
                    "episodes": dataset.n_episodes, "steps": int(len(dataset.obs)),
                    "policy": dataset.meta["policy"], "policy_kwargs": dataset.meta["policy_kwargs"]}
    record["bc"] = behaviour_clone(model, dataset, normalize, block["bc_epochs"], block["bc_batch_size"],
                                   block["bc_learning_rate"], block["bc_validation_fraction"], plan.seed)
    if getattr(model, "replay_buffer", None) is not None and plan.total > 0:  # only for fine-tuning
        if len(dataset.obs) > model.buffer_size:
            _warn(f"--init-from: the dataset's {len(dataset.obs):,} steps exceed buffer_size "
                  f"{model.buffer_size:,}: the buffer keeps the last ones")
        record["replay_buffer_prefill"] = prefill_replay_buffer(model, dataset)
        record["critic_warmup"] = critic_warmup(model, block["bc_critic_warmup_steps"])
    if plan.total == 0 and vecnorm is not None:
        vecnorm.training = False  # supervised only: the saved statistics stay exactly the dataset's
    return record


def _resume_stats(checkpoint: Path, trust_pickle: bool) -> Path | None:
    """A checkpoint's VecNormalize statistics (a file in its directory, :func:`agents.checkpoints.inside`):
    the plain JSON, or the pickle of an older run (refused without ``trust_pickle``); None if none."""
    from agents.checkpoints import inside
    from agents.model_files import legacy_stats_path, needs_trust, stats_path

    plain, legacy = stats_path(checkpoint), legacy_stats_path(checkpoint)
    if plain.exists() or plain.is_symlink():
        return inside(checkpoint.parent, plain, "the checkpoint's statistics")
    if not (legacy.exists() or legacy.is_symlink()):
        return None
    real = inside(checkpoint.parent, legacy, "the checkpoint's statistics")
    if not trust_pickle:
        raise needs_trust(real, "the observation statistics of an older run's checkpoint are a pickle")
    return real


def _new_model(plan: _Plan, venv: Any, verbose: int) -> Any:
    cls = algo_class(plan.algo)
    kwargs = algo_kwargs(plan.block, int(venv.action_space.shape[0]))
    try:
        return cls(plan.block["policy"], venv, seed=plan.seed, device="cpu", verbose=verbose,
                   tensorboard_log=str(plan.out / "tb"), **kwargs)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{plan.config}: {plan.algo.upper()} rejected the hyper-parameters: {exc}") from exc


def _load_model(plan: _Plan, venv: Any, resume_from: Path, latest: dict, verbose: int,
                trust_pickle: bool) -> Any:
    """The checkpoint's model on ``venv`` (made from the config, the checkpoint's weights and
    progress restored without unpickling: :mod:`agents.checkpoints`), its replay buffer, and each
    env's saved generator."""
    from agents.checkpoints import restore_checkpoint, restore_replay_buffer
    from agents.vec_env import GymVectorAdapter

    states = latest.get("env_rng") or []
    if states and len(states) != venv.num_envs:
        raise ConfigError(f"{plan.ckpt_dir / 'latest.json'}: env_rng holds {len(states)} generator states, "
                          f"the run trains {venv.num_envs} envs (n_envs): resume with the run's own config")
    model = _new_model(plan, venv, verbose)
    restore_checkpoint(model, resume_from, int(latest["timesteps"]))
    if getattr(model, "replay_buffer", None) is not None:
        restore_replay_buffer(model, plan.ckpt_dir, trust_pickle)
    if isinstance(venv.unwrapped, GymVectorAdapter):
        if states:
            venv.unwrapped.resume_rng(states)
    else:
        for i, state in enumerate(states):
            venv.env_method("resume_rng", state, indices=i)
    return model


def _callbacks(plan: _Plan, model: Any, eta: bool, progress: bool, extra: list | None,
               verbose: int, on_validation: Callable[[dict], bool] | None = None) -> _Callbacks:
    """Rollout tracking, checkpoints, validation, the time estimate, ``extra``, the progress bar."""
    from agents.callbacks import (
        CheckpointCallback,
        EtaCallback,
        ProgressBar,
        RolloutStart,
        ValidationCallback,
    )

    block, out = plan.block, plan.out
    checkpoints = validation = None
    rollout = RolloutStart()
    cbs: list = [rollout]
    if block["save_freq"] > 0:
        checkpoints = CheckpointCallback(block["save_freq"], plan.ckpt_dir, plan.env_kwargs)
        cbs.append(checkpoints)
    if block["eval_freq"] > 0:
        validation = ValidationCallback(plan.env_id, plan.env_kwargs,
                                        list(VALIDATION_SEEDS[:block["eval_episodes"]]),
                                        block["eval_freq"], out / "best", out / "evaluations.csv", verbose,
                                        on_validation)
        cbs.append(validation)
    planned = planned_timesteps(model, plan.total)
    if eta:
        cbs.append(EtaCallback(planned, max(model.num_timesteps, getattr(model, "learning_starts", 0))))
    cbs.extend(extra or [])
    bar = ProgressBar(planned) if progress else None
    if bar is not None:
        cbs.append(bar)
    return _Callbacks(cbs, rollout, checkpoints, validation, bar)


def _learn(plan: _Plan, model: Any, cbs: _Callbacks, fresh: bool) -> float:
    """``model.learn`` up to the budget, the final checkpoint, ``model.zip`` and the final
    validation; returns the wall time of ``learn`` [s]. Ctrl-C: a checkpoint of what was trained
    (:func:`_save_interrupted`), then the ``KeyboardInterrupt`` goes on."""
    from agents.callbacks import MODEL_FILE, save_checkpoint, save_model

    on_policy = _on_policy(model)
    done_before = model.num_timesteps
    stage = "learn"
    t0 = time.perf_counter()
    try:
        model.learn(total_timesteps=max(plan.total - done_before, 0), callback=cbs.all,
                    reset_num_timesteps=fresh, tb_log_name=plan.algo)
        wall = time.perf_counter() - t0
        stage = "final checkpoint"
        save_checkpoint(model, plan.ckpt_dir, plan.env_kwargs,
                        scheduled=cbs.checkpoints is not None and cbs.checkpoints.due())
        stage = "outputs"
        save_model(model, plan.out / MODEL_FILE, plan.env_kwargs)
        if (cbs.validation is not None and cbs.validation.last_timesteps != model.num_timesteps
                and not cbs.validation.stopped):
            cbs.validation.validate()  # the final model, on the same seeds
    except KeyboardInterrupt as exc:
        if cbs.bar is not None:
            cbs.bar.close()
        _save_interrupted(model, plan.ckpt_dir, plan.env_kwargs, stage,
                          cbs.rollout.steps if on_policy else None)
        raise TrainingInterrupted(stage) from exc
    return wall


def _summary(plan: _Plan, model: Any, venv: Any, wall: float, done_before: int, validation: Any,
             threads: int, command: str | None) -> dict:
    """What ``training.json`` holds (module docstring)."""
    block, algo, env_id, total = plan.block, plan.algo, plan.env_id, plan.total
    env_time = _env_time(venv)
    steps = model.num_timesteps - done_before
    return {
        "command": command or f"hubev-train --algo {algo} --env {env_id} --config {plan.config} "
                              f"--timesteps {total} --seed {plan.seed} --out {plan.out}",
        "algo": algo, "env_id": env_id, "seed": plan.seed, "timesteps": model.num_timesteps,
        "timesteps_requested": total,
        "env_kwargs": plan.env_kwargs, "n_envs": block["n_envs"], "vec_env": block["vec_env"],
        "wall_time_s": wall, "env_steps_per_s": steps / wall if wall > 0 else float("nan"),
        "env_time_s": env_time,
        # in-process envs: the share of the trainer's wall time spent stepping them
        "env_share_of_wall_time": env_time / wall if block["vec_env"] in IN_PROCESS and wall > 0 else None,
        "torch_threads": threads, "best_validation": validation.best_key if validation else None,
        "versions": _versions(),
    }


def _env_time(venv: Any) -> float:
    """Seconds spent inside the training envs; NaN if they cannot answer (subprocess envs
    stopped by Ctrl-C)."""
    from agents.vec_env import GymVectorAdapter

    if isinstance(venv.unwrapped, GymVectorAdapter):
        return venv.unwrapped.env_time_s
    try:
        return float(sum(venv.get_attr("env_time_s")))
    except (EOFError, OSError):
        return float("nan")


def _finish(plan: _Plan, summary: dict, validation: Any) -> None:
    """``training.json`` of a finished run, then its manifest (last: it says the set is whole)."""
    atomic_write_json(plan.out / "training.json", {**summary, "finished": True})
    files = [f for f in MANIFEST_FILES if (plan.out / f).is_file()]
    best = plan.out / "best"
    if best.is_dir():
        files += sorted(p.relative_to(plan.out).as_posix() for p in best.rglob("*") if p.is_file()
                        and not any(part.startswith(".") for part in p.relative_to(best).parts))
    write_manifest(plan.out, files, summary.get("command"))


def train(algo: str, env_id: str, config: str | Path | None = None, timesteps: int | None = None,
          seed: int = 0, out: str | Path = "runs/agent", action_mode: str | None = None,
          resume: bool = False, n_envs: int | None = None, vec_env: str | None = None,
          progress: bool = True, threads: int = 1, verbose: int = 0, command: str | None = None,
          overrides: dict | None = None, callbacks: list | None = None, eta: bool = True,
          overwrite: bool = False, on_validation: Callable[[dict], bool] | None = None,
          init_from: str | Path | None = None, trust_pickle: bool = False) -> TrainingRun:
    """Train ``algo`` on ``env_id`` (``overrides``: keys replacing the config file's, e.g.
    ``{"eval_freq": 0}``; ``callbacks``: more SB3 callbacks, run after validation and checkpoints;
    ``eta``: print the one-line time estimate; ``on_validation(row)``: called with each
    validation's row, returning ``False`` stops training there, as if the budget were reached:
    :class:`agents.callbacks.ValidationCallback`); writes ``out`` (module docstring) and returns a
    :class:`TrainingRun`.

    Every run ends with a checkpoint of its final model (also one shorter than ``save_freq``, and
    on Ctrl-C), so ``resume=True`` with a larger ``timesteps`` always continues it: the model's
    step count, learning-rate schedules, the validation and checkpoint schedules, the replay
    buffer and each training env's generator continue where the checkpoint left them.
    ``out`` must be empty for a new run; ``overwrite=True`` removes a previous run's files
    (:data:`RUN_FILES`) first. Ctrl-C: :class:`TrainingInterrupted` (a ``KeyboardInterrupt``)
    after the checkpoint and a ``training.json`` marked ``"interrupted"`` are written.
    ``init_from``: a ``hubev-dataset`` directory to warm-start from (module docstring; with
    ``timesteps=0`` the supervised allocator). ``trust_pickle``: a resume may unpickle what an
    older run kept only as a pickle (its replay buffer, its statistics; a warning first).
    """
    require_rl("training", TRAINING_MODULES)
    import hubev_gym  # noqa: F401  (registers the envs)

    plan = _plan(algo, env_id, config, timesteps, seed, out, action_mode, n_envs, vec_env, overrides,
                 init_from)
    venv, model, resume_from, warm = _start(plan, resume, threads, verbose, overwrite, trust_pickle)
    done_before = model.num_timesteps
    cbs = _callbacks(plan, model, eta, progress, callbacks, verbose, on_validation)
    resumed = {} if resume_from is None else {"resumed_from": str(resume_from),
                                               "resumed_at_timesteps": done_before}
    if warm is not None:
        resumed["init_from"] = warm
    t0 = time.perf_counter()
    logs_open = True
    try:
        wall = _learn(plan, model, cbs, fresh=resume_from is None)
        _close_logs(model)
        logs_open = False
        summary = {**_summary(plan, model, venv, wall, done_before, cbs.validation, threads, command),
                   **resumed}
        _finish(plan, summary, cbs.validation)
    except KeyboardInterrupt as exc:
        stage = exc.stage if isinstance(exc, TrainingInterrupted) else "outputs"
        if not isinstance(exc, TrainingInterrupted):  # after learn(): the final checkpoint is there
            _save_interrupted(model, plan.ckpt_dir, plan.env_kwargs, stage, None, close_logs=logs_open)
        summary = _summary(plan, model, venv, time.perf_counter() - t0, done_before, cbs.validation,
                           threads, command)
        atomic_write_json(plan.out / "training.json",
                          {**summary, **resumed, "finished": False, "interrupted": stage})
        if isinstance(exc, TrainingInterrupted):
            raise
        raise TrainingInterrupted(stage) from exc
    venv.close()
    return TrainingRun(summary, model)


def done_line(summary: dict, out: Path) -> str:
    """What ``hubev-train`` prints at the end: steps, wall time (s), throughput, model path."""
    share, resumed = summary["env_share_of_wall_time"], summary.get("resumed_at_timesteps")
    steps = f"{summary['timesteps']} steps"
    if resumed is not None:
        steps += f" ({summary['timesteps'] - resumed} after resuming at {resumed})"
    rate = f"{summary['env_steps_per_s']:.0f} env steps/s" + (f", env {share:.0%} of wall time"
                                                              if share is not None else "")
    bc, cloned = (summary.get("init_from") or {}).get("bc"), ""
    if bc is not None:
        mse = "no validation episodes" if bc["validation_mse"] is None else \
            f"validation MSE {bc['validation_mse']:.4g} (untrained {bc['initial_validation_mse']:.4g})"
        cloned = f"; cloned on {summary['init_from']['dataset_id']} in {bc['wall_time_s']:.0f} s, {mse}"
    return (f"trained {summary['algo']} on {summary['env_id']}: {steps} in {summary['wall_time_s']:.0f} s "
            f"({rate}){cloned}; model {out / 'model.zip'}")
