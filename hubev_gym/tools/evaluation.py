"""Evaluation of allocation policies on HubEV environments, and the ``hubev-eval`` command.

    hubev-eval --env HubEV-DLC-LowMu-v0 --policy reference --episodes 3 --seed 0 --out runs/ref

A policy is a registered name (:func:`hubev_gym.registry.policy_names`: the baselines, and
whatever plugins register) or the path of a file with a registered loader (a saved
Stable-Baselines3 model ``.zip``, :mod:`agents.sb3_policy`; the env is built with the action
interface recorded next to it, :func:`policy_env_kwargs`). A model file is loaded without
unpickling anything (:mod:`agents.model_files`); only the file named and its documented
sidecars (``<stem>_env.json``, ``<stem>_vecnormalize.json``) are read. A model that could only be
loaded by unpickling it (an old ``<stem>_vecnormalize.pkl``, a zip whose policy only its pickle
describes) is refused unless ``--trust-pickle`` (``trust_pickle=True``) says to unpickle it,
with a warning on stderr. Episode ``k`` is reset with seed ``seed + k``, and the policy is
reset with it. Before the first episode, the policy and the env take one untimed step from
``reset(seed)`` (:func:`warm_up`), so ``controller_ms_per_step`` does not include the one-off
costs of first use (numba kernels compiled or loaded from their cache, lazy imports, solver
set-up); the episodes that follow are unchanged by it. Writes ``DIR/summary.json`` (the metrics
of every episode and their means) and one time-history CSV per episode
(``DIR/history_seed<S>.csv``: the closed loop's columns plus the policy's ``kappa_c``,
``qp_status`` (:class:`~hubev_gym.status.AllocationStatus` code) and ``asr_active_<wheel>`` where
it has them).
"""

from __future__ import annotations

import argparse
import difflib
import json
import math
import re
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from tqdm import tqdm

from hubev_gym._numba import report_compile_time
from hubev_gym.config import ConfigError
from hubev_gym.config.json_file import read_json
from hubev_gym.envs.options import EnvOptions
from hubev_gym.plant.vehicle import WHEELS
from hubev_gym.registry import check_registered_name, make_policy, policy_names
from hubev_gym.simulation import write_columns_csv
from hubev_gym.status import AllocationStatus
from hubev_gym.tools.outputs import OutputSet


def _is_named(policy: str) -> bool:
    return isinstance(policy, str) and policy in policy_names()


def policy_label(policy: str) -> str:
    """Short name: the registered name, ``<config>/seed<S>`` of a training seed's ``model.zip``
    (``agents/pretrained/<config>/seed<S>/model.zip``, a ``hubev-train`` run's layout), else
    ``<dir>/<stem>`` of a model file."""
    if _is_named(policy):
        return policy
    path = Path(policy)
    if path.stem == "model" and re.fullmatch(r"seed\d+", path.parent.name) and path.parent.parent.name:
        return f"{path.parent.parent.name}/{path.parent.name}"
    return f"{path.parent.name}/{path.stem}" if path.parent.name else path.stem


MODEL_ENV_KEYS = ("action_mode", "residual_base", "residual_range", "nullspace_range", "residual_deadband",
                  "upper_layer", "safety_layer")
"""The env options a model's ``<stem>_env.json`` may hold (its action interface)."""
MAX_SIDECAR_BYTES = 65536


def loader_kwargs(policy: Any, trust_pickle: bool) -> dict:
    """``make_policy`` keywords: ``trust_pickle`` goes to a file's loader only (never to a name)."""
    return {"trust_pickle": True} if trust_pickle and not _is_named(policy) else {}


def model_env_path(model_path: str | Path) -> Path:
    """Where ``hubev-train`` records the env options of a model's action interface:
    ``<stem>_env.json`` next to the model file."""
    path = Path(model_path)
    return path.with_name(f"{path.stem}_env.json")


def policy_env_kwargs(policy: str) -> dict:
    """Env options a saved model was trained with (its action interface: ``action_mode`` ...),
    from the plain-JSON ``<stem>_env.json`` that ``hubev-train`` writes next to it; ``{}`` for
    registered names and for models without one.

    The file may hold only the keys of :data:`MODEL_ENV_KEYS`, with plain values; its
    ``residual_base`` must be a registered policy name (never a module path or a file): a
    model's file cannot make the env import or load anything. A value out of its option's range
    or choices is refused here too: every error names the file (ValueError)."""
    if _is_named(policy):
        return {}
    sidecar = model_env_path(policy)
    if not sidecar.is_file():
        return {}
    data = read_json(sidecar, MAX_SIDECAR_BYTES, "an action interface (env options)", mapping=True)
    unknown = sorted(set(data) - set(MODEL_ENV_KEYS))
    if unknown:
        raise ValueError(f"{sidecar}: {', '.join(map(repr, unknown))}: not an action-interface option "
                         f"(allowed: {', '.join(MODEL_ENV_KEYS)})")
    for key, value in data.items():
        if key in ("action_mode", "residual_base", "upper_layer", "safety_layer"):
            if not isinstance(value, str):
                raise ValueError(f"{sidecar}: {key} = {str(value)[:80]}: must be a string")
        elif isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{sidecar}: {key} = {str(value)[:80]}: must be a number")
    try:
        if "residual_base" in data:
            check_registered_name(data["residual_base"], "residual_base")
        EnvOptions.from_mapping(data)  # choices and ranges, as gym.make would check them
    except ConfigError as exc:
        raise ValueError(f"{sidecar}: {exc}") from exc
    return data


def require_hubev_env(env_id: str) -> None:
    """Raise ``ValueError`` unless ``env_id`` is a registered HubEV env (its entry point a
    :class:`~hubev_gym.envs.HubEVEnv`): the tools need its history, metrics and policies' context."""
    from gymnasium.envs.registration import load_env_creator

    import hubev_gym  # noqa: F401  (registers the envs)
    from hubev_gym.envs import ENV_SCENARIOS, HubEVEnv

    if env_id not in gym.registry:
        close = difflib.get_close_matches(env_id, list(ENV_SCENARIOS), n=3)
        hint = (f"did you mean {', '.join(close)}?" if close else
                f"{len(ENV_SCENARIOS)} HubEV ids, e.g. HubEV-DLC-LowMu-v0; hubev-eval --help lists them")
        raise ValueError(f"unknown env id {env_id!r} ({hint})")
    entry = gym.spec(env_id).entry_point
    creator = load_env_creator(entry) if isinstance(entry, str) else entry
    if not (isinstance(creator, type) and issubclass(creator, HubEVEnv)):
        raise ValueError(f"env id {env_id!r} is not a HubEV env (its entry point is {entry}): these "
                         "tools evaluate HubEV-* ids only, e.g. HubEV-DLC-LowMu-v0 (hubev-eval --help "
                         "lists them)")


def make_env(env_id: str, **env_kwargs: Any) -> gym.Env:
    """``gym.make`` of a HubEV env (:func:`require_hubev_env`); an option of the wrong type that
    Gymnasium or the env rejects with a ``TypeError`` becomes a ``ValueError`` naming the option.

    The time limit is the built env's own (``⌈max_duration_s / control_dt_s⌉`` of its scenario
    after the overrides, :attr:`~hubev_gym.envs.HubEVEnv.max_episode_steps`), not the id's
    registered step count, which holds for the file's ``control_dt_s`` only: a
    ``simulation.control_dt_s`` override of 0.002 s would otherwise end a 5.5 s ESC run after
    550 steps = 1.1 s. An explicit ``max_episode_steps`` option is passed on as given."""
    require_hubev_env(env_id)
    try:
        if "max_episode_steps" in env_kwargs:
            return gym.make(env_id, **env_kwargs)
        env = gym.make(env_id, max_episode_steps=-1, **env_kwargs)
        env.unwrapped.time_limit_steps = env.unwrapped.max_episode_steps
        return gym.wrappers.TimeLimit(env, env.unwrapped.max_episode_steps)
    except TypeError as exc:
        text = " ".join(str(exc).split())
        named = [k for k in env_kwargs if k in text] or sorted(env_kwargs)
        raise ValueError(f"{env_id}: env option {', '.join(named)}: {text}") from exc


class Episode:
    """Result of one episode: metrics, history (with policy diagnostics), total reward and cost."""

    def __init__(self, seed: int, metrics: dict, history: dict[str, np.ndarray] | None,
                 episode_return: float, episode_cost: float, steps: int):
        self.seed = seed
        self.metrics = metrics
        self.history = history
        self.episode_return = episode_return
        self.episode_cost = episode_cost
        self.steps = steps

    def as_dict(self) -> dict:
        return {"seed": self.seed, "return": self.episode_return, "cost": self.episode_cost,
                "steps": self.steps, **self.metrics}


def policy_action(policy: Any, obs: np.ndarray, info: dict) -> np.ndarray:
    """The action of ``policy`` for observation ``obs`` (the env's observation shape) and the
    step's ``info``: ``policy.act(obs, info)``, or SB3's ``predict(obs, deterministic=True)[0]``
    for an object without ``act``; an array of the env's action shape."""
    act = getattr(policy, "act", None)
    return act(obs, info) if act is not None else policy.predict(obs, deterministic=True)[0]


def start_episode(env: gym.Env, policy: Any, seed: int) -> tuple[np.ndarray, dict]:
    """Reset the env with ``seed`` and signal the policy a new episode (``policy.reset()``);
    returns the reset's ``(observation, info)``."""
    obs, info = env.reset(seed=seed)
    policy.reset()
    return obs, info


def warm_up(env: gym.Env, policy: Any, seed: int) -> None:
    """One untimed step of ``policy`` on ``env`` from ``reset(seed)``: whatever is compiled, loaded
    or set up on first use happens here, not in the first timed step of an episode. Every episode
    resets the policy, so the episodes are the same with or without it."""
    obs, info = start_episode(env, policy, seed)
    env.step(policy_action(policy, obs, info))


def run_episode(env: gym.Env, policy: Any, seed: int, record: bool = True) -> Episode:
    """Run ``policy`` (``act(obs, info)`` or SB3 ``predict``) for one episode from ``reset(seed)``
    (the policy's ``reset()`` is called with it).

    The policy's wall time per step is handed to the env (``set_allocation_time``), so the
    ``controller_ms_per_step`` metric is upper layer + allocation.
    """
    base = env.unwrapped
    obs, info = start_episode(env, policy, seed)
    diag: dict[str, list] = {"kappa_c": [], "qp_status": [], "asr": []}
    total_r = total_c = 0.0
    steps = 0
    while True:
        t0 = time.perf_counter()
        action = policy_action(policy, obs, info)
        base.set_allocation_time(time.perf_counter() - t0)
        d = getattr(policy, "diagnostics", None) or {}
        diag["kappa_c"].append(d.get("kappa_c", np.nan))
        status = d.get("qp_status")
        diag["qp_status"].append(-1 if status is None else AllocationStatus(status).code)
        asr = d.get("asr_active")
        diag["asr"].append(asr if asr is not None else np.full(4, np.nan))
        obs, reward, terminated, truncated, info = env.step(action)
        total_r += reward
        total_c += info["cost"]
        steps += 1
        if terminated or truncated:
            break
    metrics = base.episode_metrics()
    history = None
    if record and base.record_history:
        history = dict(base.history)
        n = len(history["t_s"])
        if not np.all(np.isnan(diag["kappa_c"])):
            history["kappa_c"] = np.asarray(diag["kappa_c"][:n], float)
            history["qp_status"] = np.asarray(diag["qp_status"][:n], float)
        asr = np.asarray(diag["asr"][:n], float)
        if not np.all(np.isnan(asr)):
            for k, w in enumerate(WHEELS):
                history[f"asr_active_{w}"] = asr[:, k]
    return Episode(seed, metrics, history, total_r, total_c, steps)


def summarise(episodes: list[Episode]) -> dict:
    """Means (numbers) and completion rate over episodes."""
    rows = [e.as_dict() for e in episodes]
    mean = {}
    for key, value in rows[0].items():
        if key == "seed" or isinstance(value, str):
            continue
        vals = [float(r[key]) for r in rows]
        mean[key] = float(np.mean(vals))
    return {"episodes": rows, "mean": mean}


def evaluate(env_id: str, policy: str, episodes: int = 1, seed: int = 0, env_kwargs: dict | None = None,
             progress: bool = False, record: bool = True, trust_pickle: bool = False,
             policy_kwargs: dict | None = None) -> tuple[dict, list[Episode]]:
    """Evaluate ``policy`` on ``env_id`` for ``episodes`` seeds; returns (summary, episodes).
    ``trust_pickle``: a model file that needs unpickling is unpickled (with a warning) instead of
    refused (the module docstring); ``policy_kwargs``: options of the policy's constructor
    (``make_policy``'s keywords, e.g. ``anti_slip=False``)."""
    if episodes < 1:
        raise ValueError(f"episodes = {episodes}: must be >= 1")
    env_kwargs = {**policy_env_kwargs(policy), **(env_kwargs or {})}
    env = make_env(env_id, **{**env_kwargs, "record_history": record})
    pol = make_policy(policy, env, **{**(policy_kwargs or {}), **loader_kwargs(policy, trust_pickle)})
    warm_up(env, pol, seed)
    report_compile_time()  # the kernels are ready: the compile line before the progress bar
    results = []
    for k in tqdm(range(episodes), desc=f"{policy_label(policy)} on {env_id}", unit="episode",
                  disable=not progress, leave=False):
        results.append(run_episode(env, pol, seed + k, record=record))
    env.close()
    summary = {"env_id": env_id, "policy": policy, "env_kwargs": env_kwargs, "seed": seed,
               **({"policy_kwargs": policy_kwargs} if policy_kwargs else {}), **summarise(results)}
    return summary, results


TABLE_COLUMNS = (("seed", "seed", "{}"), ("termination_reason", "result", "{}"),
                 ("battery_energy_kj", "battery kJ ↓", "{:.1f}"),
                 ("battery_wh_per_km", "battery Wh/km ↓", "{:.1f}"),
                 ("motor_loss_kj", "motor loss kJ ↓", "{:.2f}"),
                 ("idle_drag_kj", "of it idle drag kJ ↓", "{:.2f}"),
                 ("max_abs_yaw_rate_error", "max \\|γ−γd\\| rad/s ↓", "{:.4f}"),
                 ("max_abs_sideslip_deg", "max \\|β\\| ° ↓", "{:.2f}"),
                 ("max_slip_ratio", "max slip ↓", "{:.3f}"),
                 ("max_lateral_deviation_m", "max lat. dev. m ↓", "{:.2f}"),
                 ("controller_ms_per_step", "ctrl ms/step ↓", "{:.3f}"))
"""``hubev-eval``'s printed columns: metric key, header (human label, units, ↑/↓ which way is
better; the legend line comes from :func:`hubev_gym.text_tables.plain_text`), fixed number format.
``summary.json`` keeps the keys."""


def format_table(summary: dict) -> str:
    """Markdown table: one row per episode and a mean row; a scenario family's pass criterion
    (``<family>_pass``, :mod:`hubev_gym.criteria`) gets a column (the mean row: the pass rate)."""
    columns = TABLE_COLUMNS
    pass_key = next((k for k in summary["episodes"][0] if k.endswith("_pass")), None)
    if pass_key is not None:
        columns = TABLE_COLUMNS[:2] + ((pass_key, pass_key.removesuffix("_pass") + " pass ↑", "{}"),) + \
            TABLE_COLUMNS[2:]
    head = "| " + " | ".join(t for _, t, _ in columns) + " |"
    lines = [head, "|" + "---|" * len(columns)]

    def cell(row: dict, key: str, fmt: str) -> str:
        v = row.get(key, "")
        if isinstance(v, float) and not math.isfinite(v):
            return str(v)
        return fmt.format(v) if v != "" else ""

    for row in summary["episodes"]:
        lines.append("| " + " | ".join(cell(row, k, f) for k, _, f in columns) + " |")
    m = dict(summary["mean"], seed="mean", termination_reason=f"{summary['mean']['completed']:.0%} completed")
    if pass_key is not None:
        m[pass_key] = f"{summary['mean'][pass_key]:.0%}"
    lines.append("| " + " | ".join(cell(m, k, f) for k, _, f in columns) + " |")
    return "\n".join(lines)


def parse_env_kwargs(items: list[str], flag: str = "--env-kwarg") -> dict:
    """``key=value`` pairs; values parsed as JSON where they can be (numbers, true, lists);
    ``flag`` names the option in the error."""
    out = {}
    for item in items:
        if "=" not in item:
            raise ValueError(f"{flag} {item!r}: expected key=value")
        key, text = item.split("=", 1)
        try:
            out[key] = json.loads(text)
        except json.JSONDecodeError:
            out[key] = text
    return out


def add_trust_pickle_argument(ap: argparse.ArgumentParser) -> None:
    """``--trust-pickle``, the same on every command that loads model files."""
    ap.add_argument("--trust-pickle", action="store_true",
                    help="unpickle model files that cannot be loaded otherwise (an old "
                         "*_vecnormalize.pkl, a zip whose policy only its pickle describes): a pickle "
                         "can run any code, so only for files you trust; a warning is printed")


EVAL_FILES = ("summary.json", "history_seed*.csv")
"""What ``hubev-eval --out`` writes (glob patterns): ``--overwrite`` replaces all of them."""


def write_eval_outputs(summary: dict, episodes: list[Episode], out: Path,
                       command: str | None = None) -> list[Path]:
    """``summary.json`` and one ``history_seed<S>.csv`` per recorded episode, written into
    ``out`` as one set (:class:`~hubev_gym.tools.outputs.OutputSet`: staged, renamed, manifest last)."""
    with OutputSet(out, command=command, replaces=EVAL_FILES) as staged:
        (staged.dir / "summary.json").write_text(json.dumps(summary, indent=2))
        for ep in episodes:
            if ep.history is not None:
                write_columns_csv(ep.history, staged.dir / f"history_seed{ep.seed}.csv")
        return staged.commit()
