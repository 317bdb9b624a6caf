"""Training callbacks of ``hubev-train``: validation on fixed seeds with best-model saving, and
bounded, resumable checkpoints."""

from __future__ import annotations

import csv
import json
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from agents.sb3_policy import stats_path
from hubev_gym.evaluation import model_env_path, run_episode

MODEL_FILE = "model.zip"
ACTION_INTERFACE_KEYS = ("action_mode", "residual_base", "residual_range", "nullspace_range", "upper_layer")


def save_model(model: Any, path: Path, env_kwargs: dict | None = None) -> None:
    """The model; if it trains on a VecNormalize, its statistics next to it; and the env options
    that define its action space (:data:`ACTION_INTERFACE_KEYS` of ``env_kwargs``), so evaluation
    builds the env the model acts in."""
    path.parent.mkdir(parents=True, exist_ok=True)
    model.save(path)
    vecnorm = model.get_vec_normalize_env()
    if vecnorm is not None:
        vecnorm.save(stats_path(path))
    if env_kwargs is not None:
        interface = {k: v for k, v in env_kwargs.items() if k in ACTION_INTERFACE_KEYS}
        model_env_path(path).write_text(json.dumps(interface, indent=2))


class _CurrentPolicy:
    """The model being trained as a deterministic policy; observations normalised with the
    training statistics of this moment (not updated by the validation episodes)."""

    def __init__(self, model: Any):
        self.model = model
        self.vecnorm = model.get_vec_normalize_env()

    def predict(self, observation: np.ndarray, deterministic: bool = True):
        obs = observation if self.vecnorm is None else self.vecnorm.normalize_obs(observation)
        return self.model.predict(obs, deterministic=deterministic)


class _EveryNSteps(BaseCallback):
    """Calls :meth:`run` each time the env-step count passes a multiple of ``period`` (also after
    a resume: the schedule continues from the model's step count)."""

    def __init__(self, period: int, verbose: int = 0):
        super().__init__(verbose)
        self.period = int(period)
        self._next = self.period

    def _init_callback(self) -> None:
        self._next = (self.num_timesteps // self.period + 1) * self.period

    def _on_step(self) -> bool:
        if self.num_timesteps >= self._next:
            self._next += self.period
            self.run()
        return True

    def run(self) -> Any:
        raise NotImplementedError


class ValidationCallback(_EveryNSteps):
    """Every ``eval_freq`` env steps, run the deterministic policy for one episode per validation
    seed (``hubev_gym.evaluation.run_episode``, the code path of ``hubev-eval``) and keep the best
    model under ``best_dir``.

    Best = highest completion rate, ties broken by mean episode return. Rows go to
    ``log_path`` (CSV) and to the logger (``eval/*``, tensorboard).
    """

    FIELDS = ("timesteps", "completion_rate", "mean_return", "mean_energy_loss_kj", "mean_max_slip",
              "failures")

    def __init__(self, env_id: str, env_kwargs: dict, seeds: list[int], eval_freq: int, best_dir: Path,
                 log_path: Path, verbose: int = 0):
        super().__init__(eval_freq, verbose)
        self.env_id = env_id
        self.env_kwargs = dict(env_kwargs)
        self.seeds = list(seeds)
        self.best_dir = Path(best_dir)
        self.log_path = Path(log_path)
        self.best_key: tuple[float, float] | None = None
        self._env: gym.Env | None = None
        self.last: dict | None = None

    def _init_callback(self) -> None:
        super()._init_callback()
        self._env = gym.make(self.env_id, **self.env_kwargs)
        if self.log_path.is_file():  # resumed: the best so far is in the log
            with self.log_path.open() as fh:
                for row in csv.DictReader(fh):
                    key = (float(row["completion_rate"]), float(row["mean_return"]))
                    self.best_key = key if self.best_key is None else max(self.best_key, key)

    def run(self) -> dict:
        return self.validate()

    def validate(self) -> dict:
        policy = _CurrentPolicy(self.model)
        episodes = [run_episode(self._env, policy, s, record=False) for s in self.seeds]
        row = {
            "timesteps": self.num_timesteps,
            "completion_rate": float(np.mean([e.metrics["completed"] for e in episodes])),
            "mean_return": float(np.mean([e.episode_return for e in episodes])),
            "mean_energy_loss_kj": float(np.mean([e.metrics["energy_loss_kj"] for e in episodes])),
            "mean_max_slip": float(np.mean([e.metrics["max_slip_ratio"] for e in episodes])),
            "failures": ";".join(e.metrics["termination_reason"] for e in episodes
                                 if not e.metrics["completed"]),
        }
        for key in ("completion_rate", "mean_return", "mean_energy_loss_kj", "mean_max_slip"):
            self.logger.record(f"eval/{key}", row[key])
        new_file = not self.log_path.is_file()
        with self.log_path.open("a", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=self.FIELDS)
            if new_file:
                writer.writeheader()
            writer.writerow(row)
        key = (row["completion_rate"], row["mean_return"])
        if self.best_key is None or key > self.best_key:
            self.best_key = key
            save_model(self.model, self.best_dir / MODEL_FILE, self.env_kwargs)
            (self.best_dir / "best.json").write_text(json.dumps(row, indent=2))
        if self.verbose:
            print(f"validation at {row['timesteps']} steps: {row['completion_rate']:.0%} completed, "
                  f"return {row['mean_return']:.1f}, loss {row['mean_energy_loss_kj']:.2f} kJ")
        self.last = row
        return row

    def _on_training_end(self) -> None:
        if self._env is not None:
            self._env.close()


class CheckpointCallback(_EveryNSteps):
    """Every ``save_freq`` env steps: ``checkpoints/model_<N>_steps.zip`` with its VecNormalize
    statistics; off-policy algorithms also their replay buffer (one file, overwritten). Keeps the
    newest ``keep`` checkpoints; ``checkpoints/latest.json`` names the newest (for ``--resume``).
    SB3 runs callbacks before it stores the step's transition: a checkpoint's replay buffer lacks
    that one transition (as with SB3's own ``CheckpointCallback``)."""

    def __init__(self, save_freq: int, directory: Path, env_kwargs: dict | None = None, keep: int = 3,
                 verbose: int = 0):
        super().__init__(save_freq, verbose)
        self.env_kwargs = env_kwargs
        self.directory = Path(directory)
        self.keep = int(keep)

    def run(self) -> Path:
        return save_checkpoint(self.model, self.directory, self.env_kwargs, self.keep)


def save_checkpoint(model: Any, directory: Path, env_kwargs: dict | None = None, keep: int = 3) -> Path:
    """Write a resumable checkpoint of ``model`` (see :class:`CheckpointCallback`)."""
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"model_{model.num_timesteps}_steps.zip"
    save_model(model, path, env_kwargs)
    if getattr(model, "replay_buffer", None) is not None:
        model.save_replay_buffer(directory / "replay_buffer.pkl")
    (directory / "latest.json").write_text(json.dumps({"model": path.name, "timesteps": model.num_timesteps}))
    old = sorted(directory.glob("model_*_steps.zip"), key=lambda p: int(p.stem.split("_")[1]))[:-keep]
    for p in old:
        for f in (p, stats_path(p), model_env_path(p)):
            f.unlink(missing_ok=True)
    return path


def latest_checkpoint(directory: Path) -> Path | None:
    meta = directory / "latest.json"
    if not meta.is_file():
        return None
    path = directory / json.loads(meta.read_text())["model"]
    return path if path.is_file() else None
