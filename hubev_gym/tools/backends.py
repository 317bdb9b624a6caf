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
"""

from __future__ import annotations

import os
import sys
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from hubev_gym.config import CONFIG_ENV
from hubev_gym.extras import require_scale

BACKENDS = ("local", "ray")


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
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            return list(pool.map(fn, *zip(*tasks, strict=True)))
    results = []
    for i, t in enumerate(tasks):
        _progress(i, len(tasks), labels)
        results.append(fn(*t))
    return results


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
    try:
        remote = ray.remote(num_cpus=1)(fn)
        refs = [remote.remote(*t) for t in tasks]
        results = []
        for i, ref in enumerate(refs):  # in task order, whatever order they finish in
            results.append(_unwrap(ray, ref))
            _progress(i, len(refs), labels)
        return results
    finally:
        if started:
            ray.shutdown()


def _unwrap(ray: Any, ref: Any) -> Any:
    """The task's result; an exception raised by ``fn`` on a worker is raised here as itself (a
    ConfigError stays a ConfigError, with its one-line message), Ray's wrapper (with the worker's
    traceback) as its cause."""
    try:
        return ray.get(ref)
    except ray.exceptions.RayTaskError as exc:
        if isinstance(exc.cause, Exception) and not isinstance(exc.cause, ray.exceptions.RayError):
            raise exc.cause from exc
        raise
