"""Determinism comparisons and the killable worker processes every case runs in
(:mod:`hubev_gym.tools.fuzz`)."""

from __future__ import annotations

import hashlib
import multiprocessing as mp
import os
import pickle
import time
import traceback
import warnings
from multiprocessing.connection import wait
from typing import Any

import numpy as np

from hubev_gym.tools.fuzz.actions import task_actions
from hubev_gym.tools.fuzz.artefact_checks import task_artefact
from hubev_gym.tools.fuzz.bounds import task_bounds
from hubev_gym.tools.fuzz.common import Tally
from hubev_gym.tools.fuzz.configs import task_config


# -------------------------------------------------------------------------------- determinism
def episode_trace(env: Any, seed: int, steps: int) -> str:
    """A hash of one seeded episode (observations, rewards, flags) under seeded random actions."""
    h = hashlib.sha256()
    obs, _ = env.reset(seed=seed)
    h.update(np.asarray(obs).tobytes())
    rs = np.random.default_rng(seed)
    for _ in range(steps):
        obs, r, te, tr, _ = env.step(rs.uniform(-1, 1, env.action_space.shape).astype(np.float32))
        h.update(np.asarray(obs).tobytes() + repr((float(r), te, tr)).encode())
        if te or tr:
            break
    return h.hexdigest()


def _task_trace(payload: dict) -> dict:
    import gymnasium as gym

    env = gym.make(payload["id"], action_mode=payload["mode"])
    return {"trace": episode_trace(env, payload["seed"], payload["steps"])}


def _task_determinism(payload: dict) -> dict:
    import gymnasium as gym

    tally = Tally()
    env_id, mode, seed, steps, how = (payload[k] for k in ("id", "mode", "seed", "steps", "how"))
    repro = (f"gym.make({env_id!r}, action_mode={mode!r}): episode_trace(env, seed={seed}, steps={steps}) "
             f"[{how}]")
    try:
        env = gym.make(env_id, action_mode=mode)
        first = episode_trace(env, seed, steps)
        if how == "same_env":
            second = episode_trace(env, seed, steps)
        elif how == "after_other_seeds":
            episode_trace(env, seed + 1, steps // 2)
            episode_trace(env, seed + 12345, steps // 3)
            second = episode_trace(env, seed, steps)
        elif how == "pickled":
            episode_trace(env, seed + 3, steps // 2)
            second = episode_trace(pickle.loads(pickle.dumps(env)), seed, steps)
        else:  # other_process: the parent compares with a trace from another worker
            return {**tally.as_dict(), "trace": first}
    except Exception as exc:  # noqa: BLE001
        tally.fail("determinism", f"raised_{type(exc).__name__}", f"{exc!r}"[:800], repro)
        return tally.as_dict()
    if first != second:
        tally.fail("determinism", f"differs_{how}", "two runs of the same seeded episode differ", repro)
    else:
        tally.ok("determinism")
    return tally.as_dict()


# --------------------------------------------------------------------------------- the workers
def _task_selftest_sleep(payload: dict) -> dict:
    """The pool's own test: a task that outlives its timeout."""
    time.sleep(payload["seconds"])
    return {"slept": payload["seconds"]}


def _task_selftest_exit(payload: dict) -> dict:
    """The pool's own test: a worker that dies mid-task (as on a segfault)."""
    os._exit(3)


TASKS = {"actions": task_actions, "config": task_config, "artefact": task_artefact, "bounds": task_bounds,
         "determinism": _task_determinism,
         "trace": _task_trace, "selftest_sleep": _task_selftest_sleep, "selftest_exit": _task_selftest_exit}


def _worker(conn: Any) -> None:
    warnings.simplefilter("ignore")
    while True:
        try:
            msg = conn.recv()
        except EOFError:
            return
        if msg is None:
            return
        index, name, payload = msg
        try:
            result = TASKS[name](payload)
        except BaseException as exc:  # noqa: BLE001 - reported, the worker lives on
            result = {"error": f"{exc!r}\n{traceback.format_exc()[-1500:]}"}
        conn.send((index, result))


class Pool:
    """Worker processes, one task each at a time; a task past its timeout kills its worker (by
    the process we started) and is reported as a hang; a replacement worker is started."""

    def __init__(self, n: int):
        methods = mp.get_all_start_methods()
        self.ctx = mp.get_context("fork" if "fork" in methods else "spawn")
        self.n = max(1, n)

    def _start(self) -> tuple[Any, Any]:
        parent, child = self.ctx.Pipe()
        proc = self.ctx.Process(target=_worker, args=(child,), daemon=True)
        proc.start()
        child.close()
        return proc, parent

    def run(self, tasks: list[tuple[str, dict, float]], on_result: Any) -> None:
        """``tasks``: (name, payload, timeout_s); calls ``on_result(index, result)`` for each,
        ``result`` = the task's dict, or ``{"hang": seconds}`` / ``{"died": exitcode}``."""
        workers = [self._start() for _ in range(min(self.n, len(tasks)))]
        busy: dict[int, tuple[int, float]] = {}  # worker slot -> (task index, deadline)
        todo = list(range(len(tasks)))[::-1]
        try:
            while todo or busy:
                for slot, (_proc, conn) in enumerate(workers):
                    if slot not in busy and todo:
                        i = todo.pop()
                        name, payload, timeout = tasks[i]
                        conn.send((i, name, payload))
                        busy[slot] = (i, time.monotonic() + timeout)
                ready = wait([workers[s][1] for s in busy], timeout=0.2)
                for slot in list(busy):
                    proc, conn = workers[slot]
                    i, deadline = busy[slot]
                    if conn in ready:
                        try:
                            _, result = conn.recv()
                        except (EOFError, OSError):
                            proc.join(1.0)
                            result = {"died": proc.exitcode}
                            workers[slot] = self._start()
                        del busy[slot]
                        on_result(i, result)
                    elif time.monotonic() > deadline:
                        proc.kill()
                        proc.join(5.0)
                        conn.close()
                        workers[slot] = self._start()
                        del busy[slot]
                        on_result(i, {"hang": tasks[i][2]})
        finally:
            for _proc, conn in workers:
                try:
                    conn.send(None)
                except OSError:
                    pass
            for proc, _ in workers:
                proc.join(2.0)
                if proc.is_alive():
                    proc.kill()
                    proc.join(2.0)


