"""Training callbacks of ``hubev-train``: validation on fixed seeds with best-model saving,
bounded resumable checkpoints (named and pruned by the model's real step count), and the
one-line ETA."""

from __future__ import annotations

import csv
import io
import json
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback, ProgressBarCallback

from agents.checkpoints import (
    BUFFER_FILE,
    LATEST_FILE,
    LEGACY_BUFFER_FILE,
    inside,
    read_latest,
    save_replay_buffer,
)
from agents.model_files import legacy_stats_path, stats_path, write_description, write_stats
from hubev_gym.tools.evaluation import MODEL_ENV_KEYS, model_env_path, run_episode
from hubev_gym.tools.outputs import OutputSet, atomic_path, atomic_write_json, atomic_write_text

MODEL_FILE = "model.zip"
ACTION_INTERFACE_KEYS = MODEL_ENV_KEYS


def save_model(model: Any, path: Path, env_kwargs: dict | None = None) -> None:
    """The model (SB3's zip plus its plain-JSON policy description, :mod:`agents.model_files`);
    if it trains on a VecNormalize, its statistics next to it as plain JSON
    (``<stem>_vecnormalize.json``); and the env options that define its action space
    (:data:`ACTION_INTERFACE_KEYS` of ``env_kwargs``), so evaluation builds the env the model
    acts in. Nothing it writes has to be unpickled to evaluate the model; each file is written to
    a temporary name and renamed."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        model.save(tmp)
    try:
        write_description(path, model)
    except ValueError as exc:  # e.g. a custom activation class: only SB3's pickle describes it
        print(f"hubev-train: warning: {path}: no plain policy description ({exc}); evaluating it "
              "will need --trust-pickle", file=sys.stderr)
    vecnorm = model.get_vec_normalize_env()
    if vecnorm is not None:
        write_stats(vecnorm, stats_path(path))
    if env_kwargs is not None:
        interface = {k: v for k, v in env_kwargs.items() if k in ACTION_INTERFACE_KEYS}
        atomic_write_json(model_env_path(path), interface)


class _CurrentPolicy:
    """The model being trained as a deterministic policy; observations normalised with the
    training statistics of this moment (not updated by the validation episodes)."""

    def __init__(self, model: Any):
        self.model = model
        self.vecnorm = model.get_vec_normalize_env()

    def reset(self) -> None:
        """Start of an episode (an MLP policy keeps no state)."""

    def predict(self, observation: np.ndarray, deterministic: bool = True):
        obs = observation if self.vecnorm is None else self.vecnorm.normalize_obs(observation)
        return self.model.predict(obs, deterministic=deterministic)


def next_multiple(steps: int, period: int) -> int:
    """The first multiple of ``period`` above ``steps`` (env steps)."""
    return (int(steps) // period + 1) * period


class _EveryNSteps(BaseCallback):
    """Calls :meth:`run` each time the model's env-step count passes a multiple of ``period``.

    The schedule starts from the model's own step count (``model.num_timesteps``), so a resumed
    run continues it: a run resumed at 2000 steps with ``period`` 1000 runs next at 3000. When a
    step count passes several multiples at once, :meth:`run` runs once. On-policy algorithms (PPO)
    change their weights only between rollouts, so for them the check runs at the start of each
    rollout (after the update): what :meth:`run` sees is the model trained on exactly the steps
    it is named by. Off-policy algorithms are checked after every env step.
    """

    def __init__(self, period: int, verbose: int = 0):
        super().__init__(verbose)
        self.period = int(period)
        self._next = self.period
        self._per_rollout = False

    def _init_callback(self) -> None:
        from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm

        self._next = next_multiple(self.model.num_timesteps, self.period)
        self._per_rollout = isinstance(self.model, OnPolicyAlgorithm)

    def due(self) -> bool:
        """Whether the model's step count has reached the next multiple of ``period``."""
        return self.model.num_timesteps >= self._next

    def _check(self) -> None:
        if self.due():
            self._next = next_multiple(self.model.num_timesteps, self.period)
            self.run()

    def _on_rollout_start(self) -> None:
        if self._per_rollout:
            self._check()

    def _on_step(self) -> bool:
        if not self._per_rollout:
            self._check()
        return True

    def run(self) -> Any:
        raise NotImplementedError


class ValidationCallback(_EveryNSteps):
    """Every ``eval_freq`` env steps, run the deterministic policy for one episode per validation
    seed (``hubev_gym.tools.evaluation.run_episode``, the code path of ``hubev-eval``) and keep the best
    model under ``best_dir``.

    Best = highest completion rate, ties broken by mean episode return. Rows go to
    ``log_path`` (CSV) and to the logger (``eval/*``, tensorboard). The log continues the model's
    own history: at the start, rows after the model's step count are dropped (they belong to a
    run past the checkpoint it resumes from; a new model starts a new log) and the best so far
    is taken from the rows kept. A best model saved past the checkpoint stays in ``best_dir``
    until a better validation replaces it.

    ``on_result(row)``, if given, is called after each validation with its row; when it returns
    ``False`` training stops at the next env step (``stopped``; ``hubev-tune``'s pruning).
    """

    FIELDS = ("timesteps", "completion_rate", "mean_return", "mean_motor_loss_kj", "mean_max_slip",
              "failures")

    def __init__(self, env_id: str, env_kwargs: dict, seeds: list[int], eval_freq: int, best_dir: Path,
                 log_path: Path, verbose: int = 0, on_result: Callable[[dict], bool] | None = None):
        super().__init__(eval_freq, verbose)
        self.on_result = on_result
        self.stopped = False
        self.env_id = env_id
        self.env_kwargs = dict(env_kwargs)
        self.seeds = list(seeds)
        self.best_dir = Path(best_dir)
        self.log_path = Path(log_path)
        self.best_key: tuple[float, float] | None = None
        self._env: gym.Env | None = None
        self.last: dict | None = None
        self.last_timesteps: int | None = None  # of the newest row in the log

    def _init_callback(self) -> None:
        super()._init_callback()
        self._env = gym.make(self.env_id, **self.env_kwargs)
        self._continue_log(self.model.num_timesteps)

    def _continue_log(self, steps: int) -> None:
        """Keep the rows up to ``steps`` env steps and take the best so far from them."""
        if not self.log_path.is_file():
            return
        with self.log_path.open(newline="") as fh:
            rows = list(csv.DictReader(fh))
        kept = [r for r in rows if int(r["timesteps"]) <= steps]
        if len(kept) < len(rows):
            self._write_log(kept)
        if kept:
            self.last_timesteps = int(kept[-1]["timesteps"])
        for row in kept:
            key = (float(row["completion_rate"]), float(row["mean_return"]))
            self.best_key = key if self.best_key is None else max(self.best_key, key)

    def _write_log(self, rows: list[dict]) -> None:
        """The whole log, to a temporary name and renamed: a kill never leaves half a row."""
        buf = io.StringIO(newline="")
        writer = csv.DictWriter(buf, fieldnames=self.FIELDS)
        writer.writeheader()
        writer.writerows(rows)
        atomic_write_text(self.log_path, buf.getvalue())

    def _append(self, row: dict) -> None:
        rows = []
        if self.log_path.is_file():
            with self.log_path.open(newline="") as fh:
                rows = list(csv.DictReader(fh))
        self._write_log([*rows, row])

    def run(self) -> dict:
        return self.validate()

    def validate(self) -> dict:
        policy = _CurrentPolicy(self.model)
        episodes = [run_episode(self._env, policy, s, record=False) for s in self.seeds]
        row = {
            "timesteps": self.model.num_timesteps,
            "completion_rate": float(np.mean([e.metrics["completed"] for e in episodes])),
            "mean_return": float(np.mean([e.episode_return for e in episodes])),
            "mean_motor_loss_kj": float(np.mean([e.metrics["motor_loss_kj"] for e in episodes])),
            "mean_max_slip": float(np.mean([e.metrics["max_slip_ratio"] for e in episodes])),
            "failures": ";".join(e.metrics["termination_reason"] for e in episodes
                                 if not e.metrics["completed"]),
        }
        for key in ("completion_rate", "mean_return", "mean_motor_loss_kj", "mean_max_slip"):
            self.logger.record(f"eval/{key}", row[key])
        self._append(row)
        key = (row["completion_rate"], row["mean_return"])
        if self.best_key is None or key > self.best_key:
            self.best_key = key
            with OutputSet(self.best_dir) as staged:  # the model, its sidecars, best.json: one set
                save_model(self.model, staged.dir / MODEL_FILE, self.env_kwargs)
                (staged.dir / "best.json").write_text(json.dumps(row, indent=2))
                staged.commit()
        if self.verbose:
            print(f"validation at {row['timesteps']} steps: {row['completion_rate']:.0%} completed, "
                  f"return {row['mean_return']:.1f}, loss {row['mean_motor_loss_kj']:.2f} kJ")
        self.last, self.last_timesteps = row, row["timesteps"]
        if self.on_result is not None and self.on_result(row) is False:
            self.stopped = True
        return row

    def _on_step(self) -> bool:
        super()._on_step()
        return not self.stopped

    def _on_training_end(self) -> None:
        if self._env is not None:
            self._env.close()


class CheckpointCallback(_EveryNSteps):
    """Every ``save_freq`` env steps: ``checkpoints/model_<N>_steps.zip`` (N = the model's step
    count) with its VecNormalize statistics; off-policy algorithms also their replay buffer (one
    file, overwritten). See :func:`save_checkpoint` for what is kept. SB3 runs callbacks before
    it stores the step's transition: a scheduled checkpoint's replay buffer of an off-policy
    algorithm lacks that one transition (as with SB3's own ``CheckpointCallback``); the final
    checkpoint of a run has it."""

    def __init__(self, save_freq: int, directory: Path, env_kwargs: dict | None = None, keep: int = 3,
                 verbose: int = 0):
        super().__init__(save_freq, verbose)
        self.env_kwargs = env_kwargs
        self.directory = Path(directory)
        self.keep = int(keep)

    def run(self) -> Path:
        return save_checkpoint(self.model, self.directory, self.env_kwargs, self.keep, scheduled=True)


def checkpoint_steps(path: Path) -> int:
    """N of ``model_<N>_steps.zip``."""
    return int(path.stem.split("_")[1])


def save_checkpoint(model: Any, directory: Path, env_kwargs: dict | None = None, keep: int = 3,
                    scheduled: bool = False) -> Path:
    """Write a resumable checkpoint of ``model`` at its step count: ``model_<N>_steps.zip`` (+
    VecNormalize statistics and action interface), the replay buffer of an off-policy algorithm,
    and ``latest.json`` (:func:`read_latest`) naming it.

    ``scheduled`` = written by the ``save_freq`` schedule. An unscheduled checkpoint (Ctrl-C, the
    end of a run) is kept only while it is the newest: the next checkpoint replaces it, so a
    resumed run ends with the checkpoint files of an uninterrupted one. Then the newest ``keep``
    checkpoints by step count are kept. The replay buffer and ``latest.json`` are written to a
    temporary file and renamed: an interrupted write leaves the previous ones whole.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    steps = int(model.num_timesteps)
    path = directory / f"model_{steps}_steps.zip"
    previous = read_latest(directory)
    if previous is not None and previous["model"] == path.name:  # the same step count, rewritten
        scheduled = scheduled or previous.get("scheduled", True)
    save_model(model, path, env_kwargs)
    if getattr(model, "replay_buffer", None) is not None:
        if save_replay_buffer(model.replay_buffer, directory / BUFFER_FILE):
            (directory / LEGACY_BUFFER_FILE).unlink(missing_ok=True)  # an older run's, now replaced
        else:  # another buffer class: only SB3's pickle holds it (resuming needs --trust-pickle)
            tmp = directory / "replay_buffer.tmp.pkl"
            model.save_replay_buffer(tmp)
            tmp.replace(directory / LEGACY_BUFFER_FILE)
    latest = {"model": path.name, "timesteps": steps, "scheduled": scheduled, "env_rng": _env_rng(model)}
    tmp = directory / "latest.tmp.json"
    tmp.write_text(json.dumps(latest))
    tmp.replace(directory / LATEST_FILE)
    if previous is not None and not previous.get("scheduled", True) and previous["model"] != path.name:
        _remove_checkpoint(directory / previous["model"])
    for old in sorted(directory.glob("model_*_steps.zip"), key=checkpoint_steps)[:-keep]:
        _remove_checkpoint(old)
    return path


def _remove_checkpoint(path: Path) -> None:
    for f in (path, stats_path(path), legacy_stats_path(path), model_env_path(path)):
        f.unlink(missing_ok=True)


def _env_rng(model: Any) -> list[dict] | None:
    """The bit-generator state of each training env's ``np_random`` (JSON-able)."""
    env = model.get_env()
    if env is None:
        return None
    return [gen.bit_generator.state for gen in env.get_attr("np_random")]


def latest_checkpoint(directory: Path) -> Path | None:
    """The newest checkpoint's model file (``latest.json``, checked: :func:`read_latest`), ``None``
    if there is none; ConfigError if it names a file that is not in ``directory``."""
    latest = read_latest(directory)
    if latest is None:
        return None
    path = Path(directory) / latest["model"]
    return inside(directory, path, "the checkpoint named by latest.json") if path.exists() else None


class RolloutStart(BaseCallback):
    """Records the model's step count at the start of each rollout (``steps``): an on-policy
    algorithm's weights are those of that step count until the rollout's update."""

    def __init__(self):
        super().__init__()
        self.steps = 0

    def _init_callback(self) -> None:
        self.steps = self.model.num_timesteps

    def _on_rollout_start(self) -> None:
        self.steps = self.model.num_timesteps

    def _on_step(self) -> bool:
        return True


class ProgressBar(ProgressBarCallback):
    """SB3's progress bar (tqdm + rich: steps, rate, time elapsed and time left) up to the steps the
    run will have made (``total``, e.g. PPO's whole rollouts; a resumed run starts at its
    checkpoint's steps, as ``hubev-train``'s messages count), also closed on Ctrl-C (:meth:`close`)."""

    def __init__(self, total: int):
        super().__init__()
        self.total = int(total)
        self.pbar = None

    def _on_training_start(self) -> None:
        from tqdm.rich import tqdm

        # the run's steps in all, from those a resumed run already has: the done line's count
        self.pbar = tqdm(total=max(self.total, self.model.num_timesteps), initial=self.model.num_timesteps)

    def close(self) -> None:
        if self.pbar is not None:
            self.pbar.refresh()
            self.pbar.close()
            self.pbar = None

    def _on_training_end(self) -> None:
        self.close()


class EtaCallback(BaseCallback):
    """Prints once, to stderr: the env steps per second measured over the first ``after_s``
    seconds (s) of training past ``start_steps`` (off-policy: ``learning_starts``, before which no
    gradient step is made and stepping is much faster), and the time the rest of ``total`` env
    steps will take at that rate."""

    def __init__(self, total: int, start_steps: int = 0, after_s: float = 20.0, prefix: str = "hubev-train"):
        super().__init__()
        self.total = int(total)
        self.start_steps = int(start_steps)
        self.after_s = float(after_s)
        self.prefix = prefix
        self._t0: float | None = None
        self._steps0 = 0
        self.printed: str | None = None

    def _on_step(self) -> bool:
        if self.printed is not None:
            return True
        now, steps = time.perf_counter(), self.model.num_timesteps
        if self._t0 is None:
            if steps > self.start_steps:
                self._t0, self._steps0 = now, steps
            return True
        elapsed = now - self._t0
        if elapsed >= self.after_s and steps > self._steps0:
            rate = (steps - self._steps0) / elapsed
            rest = max(self.total - steps, 0)
            self.printed = (f"{self.prefix}: {rate:,.0f} env steps/s over {elapsed:.0f} s: the remaining "
                            f"{rest:,} of {self.total:,} steps take about {format_duration(rest / rate)} "
                            "(plus validations)")
            print(self.printed, file=sys.stderr)
        return True


def format_duration(seconds: float) -> str:
    """``"1 h 05 min"``, ``"12 min"``, ``"40 s"``."""
    seconds = max(float(seconds), 0.0)
    if seconds < 90:
        return f"{seconds:.0f} s"
    minutes = round(seconds / 60)
    return f"{minutes // 60} h {minutes % 60:02d} min" if minutes >= 60 else f"{minutes} min"
