"""Behaviour cloning of an SB3 actor on a hubev-dataset, and the off-policy warm start.

Used by ``hubev-train --init-from DATASET`` (:mod:`agents.train`): one code path for the
supervised allocator (``--timesteps 0``) and for BC followed by RL fine-tuning.

* **Observations** are normalised with the dataset's own statistics
  (:func:`dataset_stats`: mean and variance of its observations, in the plain format of
  :mod:`agents.model_files`); the training env's VecNormalize starts from them, so the model's
  ``<stem>_vecnormalize.json`` holds them and :class:`agents.sb3_policy.SB3Policy` normalises
  exactly as the actor was fitted.
* **The regressed output** is the deterministic action in the action space's [-1, 1] scale,
  ``policy._predict(obs, deterministic=True)``: TD3's tanh-squashed actor, SAC's squashed mean
  tanh(μ), PPO's Gaussian mean (unsquashed; SB3 clips it to the bounds when acting). The target
  is the stored action, scaled to [-1, 1] (``policy.scale_action``, the identity on the envs'
  [-1, 1] Boxes). Loss: mean squared error, Adam, minibatches, a split by episode (whole episodes
  in the validation set, so near-duplicate neighbouring steps do not leak into it).
* **The pattern mode** (:class:`hubev_gym.actions.PatternAction`): a_0 is a choice among
  five on/off patterns by interval, and the dataset's a_0 is already the centre of the chosen
  interval (``action_for`` gives :data:`~hubev_gym.actions.PATTERN_CENTRES`), so the
  regression targets sit 0.2 from either boundary: a prediction within 0.2 of its target selects
  the expert's pattern. a_1, a_2 are unused by a pair pattern (``action_for`` stores 0 there):
  their error is masked out on those steps (:func:`loss_weights`) instead of pulling the actor
  towards an arbitrary 0. The neighbouring intervals of the order front, diagonal fl-rr, all,
  diagonal fr-rl, rear make the regression mean of a mixed front/rear state "all four", the
  pattern that meets every demand. The fit reports the share of validation steps whose predicted
  a_0 selects the expert's pattern (``pattern_accuracy``).
* **Off-policy warm start** (TD3, SAC): the replay buffer is pre-filled with the dataset's
  transitions (raw observations and rewards, as SB3 stores them; normalised when sampled), TD3's
  ``actor_target`` is set to the cloned actor, and ``bc_critic_warmup_steps`` gradient steps of
  SB3's own ``train`` run with the actor's parameters frozen (``requires_grad`` off: its
  optimiser skips them, the Polyak update of a target equal to its actor changes nothing), so
  the randomly initialised critic learns the expert's Q before it can move the actor. PPO has no
  buffer and no critic warm-up (its value function starts untrained).
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from agents.dataset_files import Dataset
from hubev_gym.actions import pattern_index

STATS_EPSILON = 1e-8
"""VecNormalize's default epsilon (added to the variance)."""


def dataset_stats(dataset: Dataset, normalize: dict, gamma: float) -> dict:
    """VecNormalize statistics (the dict :func:`agents.model_files.read_stats` returns) with the
    dataset's observation mean and variance (float64, count = its steps) and a fresh return
    statistic (mean 0, var 1, count 1e-4, as a new VecNormalize), with the config's ``normalize``
    options."""
    obs = dataset.obs.astype(np.float64)
    return {"obs_rms": {"mean": obs.mean(axis=0), "var": obs.var(axis=0), "count": float(len(obs))},
            "ret_rms": {"mean": np.zeros(()), "var": np.ones(()), "count": 1e-4},
            "clip_obs": float(normalize.get("clip_obs", 10.0)),
            "clip_reward": float(normalize.get("clip_reward", 10.0)), "gamma": float(gamma),
            "epsilon": STATS_EPSILON, "norm_obs": bool(normalize.get("norm_obs", True)),
            "norm_reward": bool(normalize.get("norm_reward", True)), "norm_obs_keys": None}


def loss_weights(actions: np.ndarray, action_mode: str) -> np.ndarray:
    """(N, n_act) weights of the squared errors: 1, except in the ``pattern`` mode where a_1, a_2
    get 0 on the steps whose a_0 selects a pair (they do not act there)."""
    w = np.ones_like(actions, dtype=np.float32)
    if action_mode == "pattern":
        pair = np.array([pattern_index(float(a)) != 2 for a in actions[:, 0]])
        w[pair, 1:] = 0.0
    return w


def split_episodes(episode: np.ndarray, validation_fraction: float,
                   seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Step indices of the training and validation sets: ``round(fraction × episodes)`` whole
    episodes (at least one when there are two or more and the fraction is > 0), drawn with ``seed``."""
    episodes = np.unique(episode)
    n_val = int(round(validation_fraction * len(episodes)))
    if validation_fraction > 0 and len(episodes) > 1:
        n_val = min(max(n_val, 1), len(episodes) - 1)
    val_eps = np.random.default_rng(seed).choice(episodes, size=n_val, replace=False)
    in_val = np.isin(episode, val_eps)
    return np.flatnonzero(~in_val), np.flatnonzero(in_val)


def predict_scaled(model: Any, obs: Any) -> Any:
    """The deterministic action in [-1, 1] for a batch of normalised observations (a tensor, with
    gradients): what the model's ``predict`` returns before unscaling (module docstring)."""
    return model.policy._predict(obs, deterministic=True)


def _weighted_mse(pred: Any, target: Any, weight: Any) -> Any:
    return (weight * (pred - target) ** 2).sum() / weight.sum().clamp_min(1.0)


def behaviour_clone(model: Any, dataset: Dataset, normalize_obs: Any, epochs: int, batch_size: int,
                    learning_rate: float, validation_fraction: float, seed: int) -> dict:
    """Fit ``model``'s actor to the dataset's (observation, action) pairs (module docstring);
    ``normalize_obs`` maps raw observations to the model's inputs. Returns the losses: ``initial``
    and final ``train`` / ``validation`` MSE (weighted, in [-1, 1] action units²), the
    ``validation_max_abs_error``, ``pattern_accuracy`` (pattern mode), set sizes and wall time [s]."""
    import torch

    t0 = time.perf_counter()
    gen = torch.Generator().manual_seed(seed)
    x = torch.as_tensor(normalize_obs(dataset.obs), dtype=torch.float32)
    y = torch.as_tensor(model.policy.scale_action(dataset.actions), dtype=torch.float32)
    w = torch.as_tensor(loss_weights(dataset.actions, dataset.action_mode))
    train_idx, val_idx = split_episodes(dataset.episode, validation_fraction, seed)
    eval_idx = val_idx if len(val_idx) else train_idx
    params = list(model.actor.parameters()) if hasattr(model, "actor") else list(model.policy.parameters())
    optimiser = torch.optim.Adam(params, lr=learning_rate)

    def evaluate(idx: np.ndarray) -> tuple[float, Any]:
        with torch.no_grad():
            pred = predict_scaled(model, x[idx])
            return float(_weighted_mse(pred, y[idx], w[idx])), pred

    model.policy.set_training_mode(False)
    initial, _ = evaluate(eval_idx)
    tr = torch.as_tensor(train_idx)
    for _ in range(epochs):
        model.policy.set_training_mode(True)
        order = tr[torch.randperm(len(tr), generator=gen)]
        for start in range(0, len(order), batch_size):
            b = order[start:start + batch_size]
            loss = _weighted_mse(predict_scaled(model, x[b]), y[b], w[b])
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
    model.policy.set_training_mode(False)
    train_loss, _ = evaluate(train_idx)
    val_loss, pred = evaluate(eval_idx)
    err = ((pred - y[eval_idx]).abs() * w[eval_idx]).max()
    out = {"epochs": int(epochs), "batch_size": int(batch_size), "learning_rate": float(learning_rate),
           "train_steps": int(len(train_idx)), "validation_steps": int(len(val_idx)),
           "validation_episodes": int(len(np.unique(dataset.episode[val_idx]))),
           "initial_validation_mse": initial, "train_mse": train_loss,
           "validation_mse": val_loss if len(val_idx) else None,
           "validation_max_abs_error": float(err) if len(val_idx) else None}
    if dataset.action_mode == "pattern":
        chosen = [pattern_index(float(a)) for a in pred[:, 0].numpy()]
        expert = [pattern_index(float(a)) for a in dataset.actions[eval_idx, 0]]
        out["pattern_accuracy"] = float(np.mean(np.equal(chosen, expert)))
    if hasattr(model, "actor_target"):  # TD3: the target starts as the cloned actor
        model.actor_target.load_state_dict(model.actor.state_dict())
    out["wall_time_s"] = time.perf_counter() - t0
    return out


def prefill_replay_buffer(model: Any, dataset: Dataset) -> int:
    """Add the dataset's transitions to an off-policy model's replay buffer, ``n_envs`` at a time
    (a remainder of fewer steps is dropped); returns the number added. A truncation (time limit,
    end of the maneuver) is stored as SB3 stores one: done, with ``TimeLimit.truncated``."""
    buf = model.replay_buffer
    n_envs = buf.n_envs
    actions = model.policy.scale_action(dataset.actions)
    done = dataset.terminations | dataset.truncations
    n = (len(dataset.obs) // n_envs) * n_envs
    for start in range(0, n, n_envs):
        s = slice(start, start + n_envs)
        infos = [{"TimeLimit.truncated": bool(tr and not te)}
                 for te, tr in zip(dataset.terminations[s], dataset.truncations[s], strict=True)]
        buf.add(dataset.obs[s], dataset.next_obs[s], actions[s], dataset.rewards[s], done[s], infos)
    return n


def critic_warmup(model: Any, steps: int) -> dict:
    """``steps`` gradient steps of the model's own ``train`` with the actor frozen (module
    docstring); returns the steps and wall time [s]. Uses a silent logger for them and leaves
    ``learn`` to set up its own."""
    from stable_baselines3.common.logger import Logger

    t0 = time.perf_counter()
    if steps > 0:
        actor = list(model.actor.parameters())
        before = [p.detach().clone() for p in actor]
        model.set_logger(Logger(None, []))
        for p in actor:
            p.requires_grad_(False)
        try:
            model.train(gradient_steps=steps, batch_size=model.batch_size)
        finally:
            for p in actor:
                p.requires_grad_(True)
            model._custom_logger = False  # learn() configures the run's tensorboard logger
        if any(not bool((a.detach() == b).all()) for a, b in zip(actor, before, strict=True)):
            raise RuntimeError("critic warm-up changed the actor")  # a bug, never a user error
    return {"steps": int(steps), "wall_time_s": time.perf_counter() - t0}
