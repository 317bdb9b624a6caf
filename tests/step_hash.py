"""A hash over whole episodes of every registered id and every action mode, stepped by the single
env and by the vector env: observations, rewards, flags and infos (every float bit for bit; wall
times left out), so a restructuring that must change no number can show it changed none.

    python tests/step_hash.py [--quick] [--detail]

Per id and mode two action streams run to the episode's end: zeros (a long, calm episode: the even
split in ``nullspace`` / ``axle_split``, no torque in ``absolute``), and a seeded uniform draw in
[−1.2, 1.2] (clipped actions, bang-bang-like torques). The vector env runs both streams as two
copies (plus, for ``absolute``, the safety layer and the even-split energy signal as options).
``--detail`` prints one hash per run instead of only the total; ``--old-info`` hashes the infos
in their layout before issue 25 (no ``termination_code``, ``scenario_draw`` at reset only,
``allocation_residual`` tuples, the batched context as one of arrays, a reset's info only the
context and the reason, ``episode_metrics`` on the single env's last step), so the total can be
compared with one taken before that change.
"""

from __future__ import annotations

import hashlib
import json
import sys

import numpy as np

TIMING = ("controller_ms_per_step",)
MODES = ("absolute", "residual", "nullspace", "axle_split", "pattern")
VARIANTS = {"absolute": ({}, {"safety_layer": "asr"}, {"reward": {"loss_baseline": "even_split"}})}


def canon(x) -> object:
    """``x`` as JSON-able data with every float's exact bits (``float.hex``)."""
    if isinstance(x, dict):
        return {str(k): canon(v) for k, v in sorted(x.items(), key=lambda kv: str(kv[0])) if k not in TIMING}
    if hasattr(x, "_fields"):
        return {f: canon(getattr(x, f)) for f in x._fields}
    if isinstance(x, np.ndarray):
        if x.dtype == object:
            return [canon(v) for v in x.tolist()]
        return [str(x.dtype), list(x.shape), hashlib.sha256(np.ascontiguousarray(x).tobytes()).hexdigest()]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x).hex()
    if isinstance(x, (list, tuple)):
        return [canon(v) for v in x]
    if x is None or isinstance(x, str):
        return x
    return str(x)


OLD_INFO = "--old-info" in sys.argv[1:]


def old_single(info: dict, env, reset: bool) -> dict:
    """A single env's info as it was before issue 25 (module docstring)."""
    if not OLD_INFO:
        return info
    if reset:
        return {k: v for k, v in info.items() if k in ("context", "termination_reason", "scenario_draw")}
    out = {k: v for k, v in info.items() if k not in ("termination_code", "scenario_draw")}
    out["allocation_residual"] = tuple(float(x) for x in info["allocation_residual"])
    if info["termination_reason"] != "running":
        out["episode_metrics"] = env.unwrapped.episode_metrics()
    return out


def old_vector(info: dict, reset: bool) -> dict:
    """A vector env's info as it was before issue 25 (module docstring; no episode ended)."""
    if not OLD_INFO:
        return info
    keep = ("context", "termination_reason", "scenario_draw")
    out = {k: v for k, v in info.items() if not reset or k.lstrip("_") in keep}
    out["context"] = info["context"].batch
    if not reset:
        for k in ("termination_code", "scenario_draw"):
            out.pop(k, None)
            out.pop(f"_{k}", None)
        out["allocation_residual"] = [tuple(r) for r in info["allocation_residual"].tolist()]
    return out


def actions(space, seed: int, n: int) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [rng.uniform(-1.2, 1.2, space.shape).astype(np.float32) for _ in range(n)]


def single_run(env_id: str, kwargs: dict, stream: int) -> str:
    import gymnasium as gym

    env = gym.make(env_id, **kwargs)
    h = hashlib.sha256()
    obs, info = env.reset(seed=7)
    h.update(json.dumps([canon(obs), canon(old_single(info, env, True))]).encode())
    draws = actions(env.action_space, 11, 5000)
    for t in range(5000):
        a = np.zeros(env.action_space.shape, np.float32) if stream == 0 else draws[t]
        obs, r, term, trunc, info = env.step(a)
        h.update(json.dumps([canon(obs), canon(r), bool(term), bool(trunc),
                             canon(old_single(info, env, False))]).encode())
        if term or trunc:
            break
    env.close()
    return h.hexdigest()


def vector_run(env_id: str, kwargs: dict, steps: int) -> str:
    import gymnasium as gym

    envs = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", **kwargs)
    h = hashlib.sha256()
    obs, info = envs.reset(seed=7)
    h.update(json.dumps([canon(obs), canon(old_vector(info, True))]).encode())
    draws = actions(envs.single_action_space, 11, steps)
    for t in range(steps):
        a = np.stack([np.zeros(envs.single_action_space.shape, np.float32), draws[t]])
        obs, r, term, trunc, info = envs.step(a)
        h.update(json.dumps([canon(obs), canon(r), canon(term), canon(trunc),
                             canon(old_vector(info, False))]).encode())
    envs.close()
    return h.hexdigest()


def run(quick: bool) -> dict[str, str]:
    import hubev_gym  # noqa: F401 - registers the ids
    from hubev_gym.envs import ENV_SCENARIOS

    ids = list(ENV_SCENARIOS)
    if quick:
        ids = ["HubEV-DLC-LowMu-v0", "HubEV-Fault-HighMu-v0", "HubEV-Random-v0"]
    out = {}
    for env_id in ids:
        for mode in MODES:
            for extra in VARIANTS.get(mode, ({},)):
                kwargs = {"action_mode": mode, **extra}
                tag = f"{env_id} {json.dumps(kwargs, sort_keys=True)}"
                for stream in (0, 1):
                    out[f"single {tag} {stream}"] = single_run(env_id, kwargs, stream)
                out[f"vector {tag}"] = vector_run(env_id, kwargs, 40 if quick else 400)
    return out


if __name__ == "__main__":
    hashes = run("--quick" in sys.argv[1:])
    if "--detail" in sys.argv[1:]:
        for k, v in hashes.items():
            print(v[:16], k)
    total = hashlib.sha256(json.dumps(hashes, sort_keys=True).encode()).hexdigest()
    print(f"total {total} over {len(hashes)} runs")
