"""Where the leaderboard's tasks run: ``local`` (this process, or a pool of ``jobs`` worker
processes) or ``ray`` (Ray tasks: a local Ray instance of ``jobs`` CPUs, or a running cluster).

    results = run_tasks(fn, tasks, jobs=2, backend="ray", address="auto")

Every backend calls the same ``fn`` on the same argument tuples and returns the results in the
order of ``tasks``, so what is built from them does not depend on the backend. ``fn`` must be a
module-level function (a worker imports it by name). Ray is the ``scale`` extra and is imported
only when asked for (:func:`hubev_gym.extras.require_scale`).

Ray: without ``address`` a local instance is started with ``num_cpus = jobs`` (no dashboard) and
stopped at the end; ``address="auto"`` joins the cluster running on this machine, ``ray://host:10001``
a remote one through Ray Client (every node needs hubev-gym installed, at the version of the
driver, and the same config folder; ``$HUBEV_CONFIG_DIR`` is passed on to the workers). If Ray is
already initialised in this process (a caller's ``ray.init``), that instance is used and left
running.

Failing cleanly: a worker that dies (killed, out of memory; every backend) is a
:class:`WorkerDiedError` naming the backend and what died, one line. Ctrl-C ends the run at once:
the local pool's workers ignore SIGINT (the parent handles it) and are terminated, pending tasks
cancelled; Ray's are stopped with the instance (or cancelled, on a caller's).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import sys
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

from hubev_gym.config import CONFIG_ENV
from hubev_gym.extras import require_scale

BACKENDS = ("local", "ray")


class WorkerDiedError(ChildProcessError):
    """A backend's worker died under a task (killed, out of memory, its node lost): the message
    names the backend and what died (an ``OSError``: one line from the commands)."""


def check_backend(backend: str, jobs: int, address: str | None) -> None:
    """ValueError naming what is wrong: an unknown backend, ``jobs`` < 1, an ``address`` without
    Ray, or a missing Ray (:class:`~hubev_gym.extras.MissingExtraError`)."""
    if backend not in BACKENDS:
        raise ValueError(f"backend {backend!r}: one of {', '.join(BACKENDS)}")
    if jobs < 1:
        raise ValueError(f"jobs = {jobs}: must be >= 1")
    if address is not None and backend != "ray":
        raise ValueError(f"address {address!r} needs the ray backend (--backend ray)")
    if backend == "ray":
        require_scale("the ray backend")


def run_tasks(fn: Callable[..., Any], tasks: Sequence[tuple], jobs: int = 1, backend: str = "local",
              address: str | None = None, labels: Sequence[str] | None = None) -> list[Any]:
    """``[fn(*t) for t in tasks]``, computed by ``backend`` (module docstring), in the order of
    ``tasks``. ``labels`` (one per task): a progress line ``[i/n] label`` on stderr as each task
    starts (local, one job) or as its result arrives (ray)."""
    check_backend(backend, jobs, address)
    if labels is not None and len(labels) != len(tasks):
        raise ValueError(f"{len(labels)} labels for {len(tasks)} tasks")
    if backend == "ray":
        return _run_ray(fn, tasks, jobs, address, labels)
    if jobs > 1:
        return _run_pool(fn, tasks, jobs)
    results = []
    for i, t in enumerate(tasks):
        _progress(i, len(tasks), labels)
        results.append(fn(*t))
    return results


def _ignore_sigint() -> None:
    """A pool worker's initializer: Ctrl-C is the parent's to handle (it terminates the workers)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run_pool(fn: Callable[..., Any], tasks: Sequence[tuple], jobs: int) -> list[Any]:
    """``tasks`` on a pool of ``jobs`` processes, in order. On any exception here (Ctrl-C, a task's
    error) the pending tasks are cancelled and the workers terminated, so the run ends at once
    instead of after the tasks already running; a worker that died is a :class:`WorkerDiedError`."""
    before = set(multiprocessing.active_children())
    pool = ProcessPoolExecutor(max_workers=jobs, initializer=_ignore_sigint)
    try:
        return list(pool.map(fn, *zip(*tasks, strict=True)))
    except BrokenProcessPool as exc:
        raise WorkerDiedError(f"local backend: a worker process died under a task (killed, or out of "
                              f"memory?): {exc}") from None
    except BaseException:
        pool.shutdown(wait=False, cancel_futures=True)
        for proc in set(multiprocessing.active_children()) - before:  # the pool's workers
            proc.terminate()
        raise
    finally:
        pool.shutdown(wait=True)


def _progress(i: int, n: int, labels: Sequence[str] | None) -> None:
    if labels is not None:
        print(f"[{i + 1}/{n}] {labels[i]}", file=sys.stderr)


def _run_ray(fn: Callable[..., Any], tasks: Sequence[tuple], jobs: int, address: str | None,
             labels: Sequence[str] | None) -> list[Any]:
    import ray

    started = not ray.is_initialized()
    if started:
        env_vars = {CONFIG_ENV: os.environ[CONFIG_ENV]} if os.environ.get(CONFIG_ENV) else {}
        options: dict[str, Any] = {"include_dashboard": False, "logging_level": "warning",
                                   "runtime_env": {"env_vars": env_vars} if env_vars else None}
        if address is None:
            options["num_cpus"] = jobs
        try:
            ray.init(address=address, **options)
        except ConnectionError as exc:  # no cluster at the address: one line, not a traceback
            raise ValueError(f"ray backend: cannot connect to {address!r}: {exc}") from exc
    refs: list = []
    try:
        remote = ray.remote(num_cpus=1)(fn)
        refs = [remote.remote(*t) for t in tasks]
        results = []
        for i, ref in enumerate(refs):  # in task order, whatever order they finish in
            results.append(_unwrap(ray, ref, i, labels))
            _progress(i, len(refs), labels)
        return results
    except BaseException:
        if not started:  # a caller's instance goes on: our tasks do not
            _cancel_unfinished(ray, refs)
        raise
    finally:
        if started:
            ray.shutdown()


def _cancel_unfinished(ray: Any, refs: list) -> None:
    """Cancel the tasks of ``refs`` that have not finished, without killing their workers: a
    forced cancel racing with a task's completion aborts the driver process inside Ray
    (``Check failed: it != submissible_tasks_.end()``, seen with Ray 2.61 when one task failed and
    the finished ones were cancelled)."""
    with contextlib.suppress(Exception):
        _, pending = ray.wait(refs, num_returns=len(refs), timeout=0)
        for ref in pending:
            with contextlib.suppress(Exception):
                ray.cancel(ref, force=False)


RAY_DEATHS = {"WorkerCrashedError": "its worker process died", "NodeDiedError": "its node died",
              "LocalRayletDiedError": "the local raylet died", "OutOfMemoryError": "it was killed for memory",
              "ObjectLostError": "its result was lost", "TaskCancelledError": "it was cancelled"}
"""What a Ray error class says died (others: their own name)."""


def _unwrap(ray: Any, ref: Any, i: int = 0, labels: Sequence[str] | None = None) -> Any:
    """The task's result; an exception raised by ``fn`` on a worker is raised here as itself (a
    ConfigError stays a ConfigError, with its one-line message), Ray's wrapper (with the worker's
    traceback) as its cause. Ray's own failures (a worker or node that died) are a
    :class:`WorkerDiedError` naming the task."""
    try:
        return ray.get(ref)
    except ray.exceptions.RayTaskError as exc:
        if isinstance(exc.cause, Exception) and not isinstance(exc.cause, ray.exceptions.RayError):
            raise exc.cause from exc
        raise _died(exc, i, labels) from exc
    except ray.exceptions.RayError as exc:
        raise _died(exc, i, labels) from exc


def _died(exc: Exception, i: int, labels: Sequence[str] | None) -> WorkerDiedError:
    kind = type(getattr(exc, "cause", None) or exc).__name__
    what = RAY_DEATHS.get(kind, kind)
    task = f"task {i + 1}" + (f" ({labels[i]})" if labels is not None else "")
    first = str(exc).strip().splitlines()[0] if str(exc).strip() else kind
    return WorkerDiedError(f"ray backend: {task}: {what} ({first})")
