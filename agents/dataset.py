"""Expert rollouts as a Minari dataset: the ``hubev-dataset`` command (warm starts, issue 12).

    hubev-dataset --policy exact_loss --env HubEV-Random-v0 --action-mode pattern \\
        --env-kwarg safety_layer=asr --episodes 30 --seed 0 --out datasets/exact_loss-pattern

Runs a policy (a registered name, or a model file, through :func:`hubev_gym.make_policy` as
``hubev-eval`` does) on a HubEV env and writes its episodes as a `Minari
<https://minari.farama.org>`_ dataset (HDF5). **The stored action is the one the env was stepped
with**: a torque policy's torques are mapped into the env's action mode by the env's own
``action_for`` (:meth:`hubev_gym.policy.AllocationPolicy.act`, what ``hubev-eval`` does in a
non-absolute env), an observation policy's action is clipped to the action space first; both are
float32 and the env is stepped with exactly that array, so replaying the actions reproduces the
episode.

**The expert's anti-slip and the env's safety layer.** ``reference``, ``exact_loss`` and their
variants end with the anti-slip stage (ASR, Eq. 55-60). In an env with ``safety_layer="asr"``
the env applies the same stage (same gains, same control period, reset with the episode) after
the action's torques, so the expert is built with its own stage off (``anti_slip=False``, the
constructor option of :class:`baselines.policies.ReferencePolicy` and
:class:`baselines.exact_loss.ExactLossPolicy`): the stored action is its allocation *before*
ASR, and the env's layer supplies the ASR. Otherwise ASR would run twice, and a demand-meeting
mode (``pattern``, ``axle_split``, ``nullspace``) would be asked to represent ASR-reduced
torques, which miss F_x by construction. ``--policy-kwarg anti_slip=true`` keeps the expert's own
stage. In an env without a safety layer the expert keeps its ASR (the dataset then holds the
post-ASR torques, as ``hubev-eval`` runs it). What a demand-meeting mode still cannot represent:
an allocation that deliberately misses the demand, e.g. the oracle's and the reference's F_x
scaled down to the adhesion bounds (Eq. 45) on a slippery launch; the action then meets the full
demand (``expert_demand_residual`` says where this happened) and the env's ASR pulls it back.

Layout: ``--out DIR`` is the dataset's own directory, what Minari calls
``$MINARI_DATASETS_PATH/<dataset id>``: ``DIR/data/metadata.json`` and
``DIR/data/main_data.hdf5`` (Minari's), plus ``DIR/manifest.json`` (:mod:`hubev_gym.tools.outputs`:
staged and committed as one set; a non-empty ``DIR`` is refused without ``--overwrite``).
``MINARI_DATASETS_PATH`` is neither read nor changed: load the dataset with
:func:`load_dataset` (``DIR`` or ``DIR/data``; :mod:`agents.dataset_files` reads it as data,
never through Minari's loader, which makes the env of a stored spec: for a dataset you did not
write, use :func:`load_dataset`) or ``minari.MinariDataset("DIR/data")``; to have
``minari.load_dataset(id)`` find it, pass ``--out $MINARI_DATASETS_PATH/<id>`` (the id defaults
to ``hubev/<policy>-<action mode>[-asr]-v0``; ``--dataset-id`` sets it).

Per episode (Minari's convention: T steps, T + 1 observations and infos, the first of each from
``reset``): ``observations`` (T+1, n_obs) float32, ``actions`` (T, n_act) float32, ``rewards``,
``terminations``, ``truncations``, the reset ``seed`` (episode ``k`` is reset with ``--seed`` +
k), and ``infos``: ``cost`` [-], ``loss_power_w`` [W], ``torque_cmd_nm`` (4,) [N·m] sent to the
plant, ``expert_torque_nm`` (4,) [N·m] the torque policy's own allocation and
``expert_demand_residual`` (2,) [N, N·m] its B_d T − [F_x, ΔM_z] (NaN for an observation
policy), ``action_clipped``, ``safety_layer_acted``, ``demand_reachable`` (False /
NaN on the reset row). Episode metadata: the scenario draw (``scenario_draw/<key>``) and the
metrics ``completed``, ``motor_loss_kj``, ``termination_reason``. The dataset metadata's
:data:`METADATA_KEY` entry holds what a replay needs (:data:`DATASET_FORMAT`): ``env_id``,
``env_kwargs``, ``policy``, ``policy_kwargs``, ``seeds``, the hubev-gym version.

Seeds are training seeds: a range reaching :data:`agents.seeds.VALIDATION_SEEDS` or
:data:`hubev_gym.envs.HELD_OUT_SEEDS` is refused (an expert's episodes on them would leak the
evaluation sets into a warm start).
"""

from __future__ import annotations

import os
import re
import signal
import sys
import time
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from agents.dataset_files import (  # noqa: F401  (the reader, re-exported)
    DATA_DIR,
    DATASET_FORMAT,
    METADATA_KEY,
    Dataset,
    data_path,
    load_dataset,
    read_metadata,
    replay_env,
)
from agents.extras import DATASET_MODULES, require_rl
from agents.seeds import check_training_seeds
from hubev_gym.config import ConfigError, one_line
from hubev_gym.policy import is_torque_policy
from hubev_gym.registry import make_policy
from hubev_gym.tools.evaluation import (
    loader_kwargs,
    make_env,
    policy_env_kwargs,
    policy_label,
)
from hubev_gym.tools.outputs import FULL_DEVICE, OutputSet, check_output_dir

_ID_PART = re.compile(r"[^-_\w]+")


def expert_policy(policy: str, env: gym.Env, policy_kwargs: dict | None = None,
                  trust_pickle: bool = False) -> tuple[Any, dict]:
    """The policy for the dataset and the keyword arguments it was built with: with
    ``safety_layer="asr"`` a torque policy that has its own anti-slip stage (an ``asr``
    attribute that is not None) is rebuilt with ``anti_slip=False`` unless ``policy_kwargs``
    says ``anti_slip`` (module docstring)."""
    kwargs = dict(policy_kwargs or {})
    kwargs.update(loader_kwargs(policy, trust_pickle))
    pol = make_policy(policy, env, **kwargs)
    if (env.unwrapped.config["safety_layer"] == "asr" and "anti_slip" not in kwargs
            and getattr(pol, "asr", None) is not None):
        kwargs["anti_slip"] = False
        try:
            pol = make_policy(policy, env, **kwargs)
        except TypeError as exc:
            raise ConfigError(f"policy {policy!r} has its own anti-slip stage and cannot be built without "
                              f"it (anti_slip=False: {exc}); the env's safety_layer=asr would apply ASR "
                              "twice: pass --policy-kwarg anti_slip=true to keep both, or "
                              "--env-kwarg safety_layer=none") from exc
    kwargs.pop("trust_pickle", None)
    return pol, kwargs


def _reset_info_row() -> dict:
    return {"cost": 0.0, "loss_power_w": np.nan, "torque_cmd_nm": np.full(4, np.nan),
            "expert_torque_nm": np.full(4, np.nan), "expert_demand_residual": np.full(2, np.nan),
            "action_clipped": False}


def rollout(env: gym.Env, policy: Any, seed: int) -> tuple[dict, dict]:
    """One episode of ``policy`` from ``env.reset(seed=seed)`` (the policy reset with it): the
    episode's arrays (module docstring) and its metadata."""
    from hubev_gym.tools.evaluation import policy_action, start_episode

    base = env.unwrapped
    space = env.action_space
    obs, info = start_episode(env, policy, seed)
    torque_policy = is_torque_policy(policy)
    observations, actions, rewards, terms, truncs = [obs], [], [], [], []
    rows = [_reset_info_row()]
    extra_keys: set[str] = set()
    while True:
        if torque_policy:  # the policy's allocation, mapped by the env's action type (policy.act)
            ctx = info["context"]
            torque = np.asarray(policy.allocate(ctx), float)
            action = policy.action_type.action_for(torque, ctx)
            residual = ctx.effectiveness @ torque - np.array([ctx.fx_demand_n, ctx.yaw_moment_demand_nm])
        else:
            torque, residual = np.full(4, np.nan), np.full(2, np.nan)
            action = policy_action(policy, obs, info)
        action = np.clip(np.asarray(action, np.float32), space.low, space.high).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        observations.append(obs)
        actions.append(action)
        rewards.append(float(reward))
        terms.append(bool(terminated))
        truncs.append(bool(truncated))
        row = {"cost": float(info["cost"]), "loss_power_w": float(info["loss_power_w"]),
               "torque_cmd_nm": np.asarray(info["torque_cmd_nm"], float), "expert_torque_nm": torque,
               "expert_demand_residual": residual, "action_clipped": bool(info["action_clipped"])}
        for key in ("safety_layer_acted", "demand_reachable"):
            if key in info:
                row[key] = bool(info[key])
                extra_keys.add(key)
        rows.append(row)
        if terminated or truncated:
            break
    for key in extra_keys:
        rows[0][key] = False
    infos = {key: np.asarray([r[key] for r in rows]) for key in rows[0]}
    metrics = base.episode_metrics()
    meta = {"completed": bool(metrics["completed"]), "motor_loss_kj": float(metrics["motor_loss_kj"]),
            "termination_reason": str(metrics.get("termination_reason", "")),
            **{f"scenario_draw/{k}": float(v) for k, v in (base.scenario_draw or {}).items()}}
    episode = {"observations": np.asarray(observations, np.float32),
               "actions": np.asarray(actions, np.float32), "rewards": np.asarray(rewards, float),
               "terminations": np.asarray(terms), "truncations": np.asarray(truncs), "infos": infos}
    return episode, meta


def default_dataset_id(policy: str, env_kwargs: dict) -> str:
    """``hubev/<policy label>-<action mode>[-asr]-v0`` (characters Minari refuses become ``_``)."""
    mode = env_kwargs.get("action_mode", "absolute")
    asr = "-asr" if env_kwargs.get("safety_layer") == "asr" else ""
    return f"hubev/{_ID_PART.sub('_', policy_label(policy))}-{mode}{asr}-v0"


def write_dataset(out: str | Path, policy: str, env_id: str = "HubEV-Random-v0", episodes: int = 30,
                  seed: int = 0, env_kwargs: dict | None = None, policy_kwargs: dict | None = None,
                  dataset_id: str | None = None, overwrite: bool = False, trust_pickle: bool = False,
                  progress: bool = False, command: str | None = None) -> dict:
    """Roll ``policy`` out for ``episodes`` training seeds from ``seed`` and write the dataset into
    ``out`` (module docstring); returns a summary (id, episodes, steps, wall time [s], completion,
    mean motor loss [kJ]). Without the ``rl`` extra: :class:`~agents.extras.MissingExtraError`."""
    require_rl("writing a dataset", DATASET_MODULES)
    import minari
    from minari.data_collector import EpisodeBuffer
    from minari.dataset.minari_dataset import parse_dataset_id
    from tqdm import tqdm

    import hubev_gym

    if episodes < 1:
        raise ConfigError(f"--episodes {episodes}: must be >= 1")
    check_training_seeds(seed, episodes)
    env_kwargs = {**policy_env_kwargs(policy), **(env_kwargs or {})}
    dataset_id = dataset_id or default_dataset_id(policy, env_kwargs)
    try:
        parse_dataset_id(dataset_id)
    except ValueError as exc:
        raise ConfigError(f"--dataset-id {dataset_id!r}: {exc}") from exc
    out = check_output_dir(out, overwrite=overwrite)
    env = make_env(env_id, **env_kwargs)
    pol, used_kwargs = expert_policy(policy, env, policy_kwargs, trust_pickle)
    t0 = time.perf_counter()
    buffers, metas = [], []
    seeds = list(range(seed, seed + episodes))
    for k, s in enumerate(tqdm(seeds, desc=f"{policy_label(policy)} on {env_id}", unit="episode",
                               disable=not progress, leave=False)):
        ep, meta = rollout(env, pol, s)
        buffers.append(EpisodeBuffer(id=k, seed=s, **ep))
        metas.append(meta)
    env.close()
    wall = time.perf_counter() - t0
    hubev_meta = {"format": DATASET_FORMAT, "env_id": env_id, "env_kwargs": env_kwargs, "policy": policy,
                  "policy_kwargs": used_kwargs, "seeds": seeds, "hubev_gym_version": hubev_gym.__version__,
                  "command": command}
    metadata = {"dataset_id": dataset_id, "minari_version": minari.__version__,
                "algorithm_name": policy_label(policy),
                "description": f"{policy_label(policy)} on {env_id} {env_kwargs}, "
                               f"seeds {seed}..{seed + episodes - 1} (hubev-dataset)",
                "author": {"hubev-gym"}, "code_permalink": "hubev-gym " + hubev_gym.__version__,
                METADATA_KEY: hubev_meta}
    with OutputSet(out, command=command, replaces=(f"{DATA_DIR}/*",)) as staged:
        write_minari(staged.dir / DATA_DIR, env, buffers, metas, metadata)
        staged.commit()
    steps = sum(len(b.rewards) for b in buffers)
    return {"dataset_id": dataset_id, "path": str(out / DATA_DIR), "episodes": episodes, "steps": steps,
            "wall_time_s": wall, "completed": float(np.mean([m["completed"] for m in metas])),
            "motor_loss_kj": float(np.mean([m["motor_loss_kj"] for m in metas])),
            "policy_kwargs": used_kwargs}


def _store(data_dir: Path, spaces: tuple, spec: Any, buffers: list, metas: list, metadata: dict) -> None:
    from minari.dataset.minari_storage import MinariStorage

    storage = MinariStorage.new(data_dir, observation_space=spaces[0], action_space=spaces[1], env_spec=spec)
    storage.update_metadata(metadata)
    storage.update_episodes(buffers)
    storage.update_episode_metadata(metas, range(len(metas)))


def _failure(exc: BaseException) -> tuple[str, int | None, str, str | None]:
    """What the parent needs of a writer's error: type, errno (an HDF5 error's message carries
    it: ``errno = 28``), message, file."""
    code = exc.errno if isinstance(exc, OSError) else None
    found = re.search(r"errno = (\d+)", str(exc))
    if found and code not in FULL_DEVICE:
        code = int(found.group(1))
    filename = getattr(exc, "filename", None)
    return type(exc).__name__, code, one_line(exc), str(filename) if filename else None


def _writer_process(conn: Any, *args: Any) -> None:
    """The child of :func:`write_minari`: stores the dataset, sends ``None`` or :func:`_failure`,
    and exits at once. HDF5 reports a failed write while closing an object (``sys.unraisablehook``)
    and goes on, with a corrupt cache, to a segfault: the first such report ends the child."""
    def stop(unraisable: Any) -> None:
        conn.send(_failure(unraisable.exc_value))
        os._exit(1)

    sys.unraisablehook = stop
    sys.stderr = open(os.devnull, "w")  # noqa: SIM115  (h5py prints each failed close; reported above)
    try:
        _store(*args)
    except BaseException as exc:  # noqa: B036  (everything is reported, then the child ends)
        conn.send(_failure(exc))
        os._exit(1)
    conn.send(None)
    os._exit(0)


def write_minari(data_dir: Path, env: gym.Env, buffers: list, metas: list, metadata: dict) -> None:
    """Minari's files in ``data_dir`` (``main_data.hdf5``, ``metadata.json``), written by a child
    process: HDF5 can crash the process that writes on a full device (:func:`_writer_process`).
    A failed write is an ``OSError`` (its errno, so a full device is named as one by
    :class:`~hubev_gym.tools.outputs.OutputSet`); a writer that died is one naming its signal."""
    import multiprocessing

    data_dir = Path(data_dir).absolute()  # Minari joins a relative data path twice
    method = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
    ctx = multiprocessing.get_context(method)
    receive, send = ctx.Pipe(duplex=False)
    args = (data_dir, (env.observation_space, env.action_space), env.spec, buffers, metas, metadata)
    proc = ctx.Process(target=_writer_process, args=(send, *args), daemon=True)
    proc.start()
    send.close()
    try:
        try:
            report = receive.recv()
        except EOFError:  # died without a word
            report = "died"
        proc.join()
    finally:  # Ctrl-C: the child is not left writing
        if proc.is_alive():
            proc.kill()
            proc.join()
        receive.close()
    if report is None and proc.exitcode == 0:
        return
    where = data_dir / "main_data.hdf5"
    if not isinstance(report, tuple):
        code = -proc.exitcode if proc.exitcode and proc.exitcode < 0 else None
        died = signal.Signals(code).name if code else f"exit status {proc.exitcode}"
        raise OSError(f"writing the dataset {where}: the writer process died ({died})")
    kind, code, message, filename = report
    if code is not None:
        raise OSError(code, os.strerror(code), filename or str(where))
    raise OSError(f"writing the dataset {where}: {kind}: {message}")

