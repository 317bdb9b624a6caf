"""Training of learned allocators with Stable-Baselines3: the ``hubev-train`` command.

    hubev-train --algo sac --env HubEV-Random-v0 --config configs/agents/sac.yaml \\
        --timesteps 200000 --seed 0 --out runs/sac

Writes into ``--out``:

==============================  ==================================================================
``model.zip``                   the final model (SB3 format)
``model_vecnormalize.pkl``      its observation / reward normalisation (if ``normalize`` is on)
``model_env.json``              the env options of its action space (``action_mode`` ...)
``best/model.zip`` (+ stats)    the best model on the validation seeds (:mod:`agents.callbacks`)
``evaluations.csv``             every validation: completion rate, return, energy loss, slip
``checkpoints/``                the newest checkpoints (+ replay buffer), for ``--resume``
``tb/``                         tensorboard logs (``tensorboard --logdir DIR/tb``)
``config.yaml``                 the resolved hyper-parameters and env options
``training.json``               command, versions, wall time, env steps/s, env share of wall time
==============================  ==================================================================

Seeds: training env ``i`` is first reset with ``seed + i`` (later resets continue its generator);
validation uses :data:`VALIDATION_SEEDS`, the leaderboard's test set
:data:`hubev_gym.envs.HELD_OUT_SEEDS`; a training seed range that reaches either is refused.
"""

from __future__ import annotations

import argparse
import json
import platform
import shlex
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import yaml

from agents.config import ALGOS, algo_class, algo_kwargs, default_config_path, load_agent_config
from hubev_gym.envs import HELD_OUT_SEEDS
from hubev_gym.envs.actions import ACTION_MODES
from hubev_gym.params import ConfigError

VALIDATION_SEEDS = tuple(range(50_000, 50_100))


class EnvTimer(gym.Wrapper):
    """Accumulates the wall time spent inside the env's ``step`` and ``reset`` (``env_time_s``)."""

    def __init__(self, env: gym.Env):
        super().__init__(env)
        self.env_time_s = 0.0

    def step(self, action):
        t0 = time.perf_counter()
        out = self.env.step(action)
        self.env_time_s += time.perf_counter() - t0
        return out

    def reset(self, **kwargs):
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


def _check_seed(seed: int, n_envs: int) -> None:
    lo, hi = seed, seed + n_envs - 1
    for name, seeds in (("validation", VALIDATION_SEEDS), ("held-out test", HELD_OUT_SEEDS)):
        if lo <= max(seeds) and hi >= min(seeds):
            raise ConfigError(f"--seed {seed}: training seeds {lo}..{hi} overlap the {name} seeds "
                              f"{min(seeds)}..{max(seeds)}")
    if seed < 0:
        raise ConfigError(f"--seed {seed}: must be >= 0")


def make_training_env(env_id: str, env_kwargs: dict, n_envs: int, seed: int, vec_env: str,
                      normalize: dict | bool, gamma: float, stats: Path | None = None):
    """``make_vec_env`` (each env inside :class:`EnvTimer`), wrapped in VecNormalize when asked;
    ``stats`` = saved statistics to continue from."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecNormalize

    venv = make_vec_env(env_id, n_envs=n_envs, seed=seed, env_kwargs=env_kwargs, wrapper_class=EnvTimer,
                        vec_env_cls=SubprocVecEnv if vec_env == "subproc" else DummyVecEnv)
    if normalize is False:
        return venv
    if stats is not None and stats.is_file():
        return VecNormalize.load(str(stats), venv)
    return VecNormalize(venv, gamma=gamma, **normalize)


@dataclass
class TrainingRun:
    """What :func:`train` returns: the summary written to ``training.json`` and the trained model
    (its env closed; ``model.get_vec_normalize_env()`` still normalises observations)."""

    summary: dict
    model: Any


def train(algo: str, env_id: str, config: str | Path | None = None, timesteps: int | None = None,
          seed: int = 0, out: str | Path = "runs/agent", action_mode: str | None = None,
          resume: bool = False, n_envs: int | None = None, vec_env: str | None = None,
          progress: bool = True, threads: int = 1, verbose: int = 0, command: str | None = None,
          overrides: dict | None = None) -> TrainingRun:
    """Train ``algo`` on ``env_id`` (``overrides``: keys replacing the config file's, e.g.
    ``{"eval_freq": 0}``); writes ``out`` (module docstring) and returns a :class:`TrainingRun`."""
    import torch
    from stable_baselines3.common.utils import set_random_seed

    import hubev_gym  # noqa: F401  (registers the envs)
    from agents.callbacks import (
        MODEL_FILE,
        CheckpointCallback,
        ValidationCallback,
        latest_checkpoint,
        save_checkpoint,
        save_model,
    )
    from agents.sb3_policy import stats_path

    if env_id not in gym.registry:
        raise ConfigError(f"unknown env id {env_id!r}")
    config = Path(config) if config is not None else default_config_path(algo)
    block = load_agent_config(config, algo, env_id, overrides)
    if n_envs is not None:
        block["n_envs"] = n_envs
    if vec_env is not None:
        block["vec_env"] = vec_env
    env_kwargs = dict(block["env_kwargs"])
    if action_mode is not None:
        if action_mode not in ACTION_MODES:
            raise ConfigError(f"--action-mode {action_mode!r}: one of {', '.join(ACTION_MODES)}")
        env_kwargs["action_mode"] = action_mode
    if env_kwargs.get("action_mode") == "residual":
        env_kwargs.setdefault("residual_base", "reference")
    total = int(timesteps if timesteps is not None else block["n_timesteps"])
    if total < 1:
        raise ConfigError(f"--timesteps {total}: must be >= 1")
    _check_seed(seed, block["n_envs"])
    out = Path(out)
    ckpt_dir = out / "checkpoints"
    resume_from = latest_checkpoint(ckpt_dir) if resume else None
    if resume and resume_from is None:
        raise ConfigError(f"--resume: no checkpoint in {ckpt_dir}")
    if not resume and (out / MODEL_FILE).exists():
        raise ConfigError(f"{out / MODEL_FILE} exists: choose another --out or pass --resume")
    out.mkdir(parents=True, exist_ok=True)

    torch.set_num_threads(threads)
    set_random_seed(seed)
    gamma = float(block.get("gamma", 0.99))
    venv = make_training_env(env_id, env_kwargs, block["n_envs"], seed, block["vec_env"], block["normalize"],
                             gamma, stats=stats_path(resume_from) if resume_from else None)
    cls = algo_class(algo)
    kwargs = algo_kwargs(block, int(venv.action_space.shape[0]))
    if resume_from is not None:
        model = cls.load(resume_from, env=venv, device="cpu", tensorboard_log=str(out / "tb"))
        buffer = ckpt_dir / "replay_buffer.pkl"
        if hasattr(model, "load_replay_buffer") and buffer.is_file():
            model.load_replay_buffer(buffer)
    else:
        try:
            model = cls(block["policy"], venv, seed=seed, device="cpu", verbose=verbose,
                        tensorboard_log=str(out / "tb"), **kwargs)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{config}: {algo.upper()} rejected the hyper-parameters: {exc}") from exc
    resolved = {"algo": algo, "env_id": env_id, "seed": seed, "timesteps": total, "config_file": str(config),
                **{k: v for k, v in block.items() if k != "env_kwargs"}, "env_kwargs": env_kwargs}
    (out / "config.yaml").write_text(yaml.safe_dump(resolved, sort_keys=False))

    callbacks = []
    if block["save_freq"] > 0:
        callbacks.append(CheckpointCallback(block["save_freq"], ckpt_dir, env_kwargs))
    validation = None
    if block["eval_freq"] > 0:
        validation = ValidationCallback(env_id, env_kwargs, list(VALIDATION_SEEDS[:block["eval_episodes"]]),
                                        block["eval_freq"], out / "best", out / "evaluations.csv", verbose)
        callbacks.append(validation)
    done_before = model.num_timesteps
    t0 = time.perf_counter()
    try:
        model.learn(total_timesteps=max(total - done_before, 0), callback=callbacks, progress_bar=progress,
                    reset_num_timesteps=resume_from is None, tb_log_name=algo)
    except KeyboardInterrupt:
        path = save_checkpoint(model, ckpt_dir, env_kwargs)
        print(f"hubev-train: interrupted at {model.num_timesteps} steps; checkpoint {path} "
              "(continue with --resume)", file=sys.stderr)
        raise
    wall = time.perf_counter() - t0
    save_model(model, out / MODEL_FILE, env_kwargs)
    last = validation.last if validation is not None else None
    if validation is not None and (last is None or last["timesteps"] != model.num_timesteps):
        validation.validate()  # the final model, on the same seeds
    env_time = sum(venv.get_attr("env_time_s"))
    steps = model.num_timesteps - done_before
    summary = {
        "command": command or f"hubev-train --algo {algo} --env {env_id} --config {config} "
                              f"--timesteps {total} --seed {seed} --out {out}",
        "algo": algo, "env_id": env_id, "seed": seed, "timesteps": model.num_timesteps,
        "env_kwargs": env_kwargs, "n_envs": block["n_envs"], "vec_env": block["vec_env"],
        "wall_time_s": wall, "env_steps_per_s": steps / wall if wall > 0 else float("nan"),
        "env_time_s": env_time,
        # in-process envs: the share of the trainer's wall time spent stepping them
        "env_share_of_wall_time": env_time / wall if block["vec_env"] == "dummy" and wall > 0 else None,
        "torch_threads": threads, "best_validation": validation.best_key if validation else None,
        "versions": _versions(),
    }
    if resume_from is not None:
        summary["resumed_from"] = str(resume_from)
    (out / "training.json").write_text(json.dumps(summary, indent=2))
    venv.close()
    return TrainingRun(summary, model)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="hubev-train",
        description="Train a Stable-Baselines3 allocator on a HubEV environment. Hyper-parameters come from "
                    "an rl-zoo3-style YAML file (configs/agents/<algo>.yaml). --resume continues from the "
                    "newest checkpoint in DIR, which unpickles it: resume only directories you trust.")
    ap.add_argument("--algo", required=True, choices=ALGOS)
    ap.add_argument("--env", default="HubEV-Random-v0", help="env id (default: the training distribution)")
    ap.add_argument("--config", type=Path, default=None,
                    help="hyper-parameter YAML (default configs/agents/<algo>.yaml)")
    ap.add_argument("--timesteps", type=int, default=None, help="env steps (default: the file's n_timesteps)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", type=Path, required=True, help="output directory")
    ap.add_argument("--action-mode", choices=ACTION_MODES, default=None,
                    help="override env_kwargs.action_mode (residual uses the reference policy as base)")
    ap.add_argument("--n-envs", type=int, default=None, help="override n_envs")
    ap.add_argument("--vec-env", choices=("dummy", "subproc"), default=None, help="override vec_env")
    ap.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    ap.add_argument("--resume", action="store_true", help="continue from DIR/checkpoints")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--verbose", type=int, default=0)
    args = ap.parse_args(argv)
    command = "hubev-train " + " ".join(shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv))
    try:
        summary = train(args.algo, args.env, args.config, args.timesteps, args.seed, args.out,
                        args.action_mode, args.resume, args.n_envs, args.vec_env, not args.no_progress,
                        args.threads, args.verbose, command=command).summary
    except (ConfigError, gym.error.Error) as exc:
        print(f"hubev-train: {exc}", file=sys.stderr)
        return 2
    share = summary["env_share_of_wall_time"]
    print(f"trained {summary['algo']} on {summary['env_id']}: {summary['timesteps']} steps in "
          f"{summary['wall_time_s']:.0f} s ({summary['env_steps_per_s']:.0f} env steps/s"
          + (f", env {share:.0%} of wall time" if share is not None else "")
          + f"); model {args.out / 'model.zip'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
