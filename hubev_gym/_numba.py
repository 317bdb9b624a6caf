"""Call a compiled kernel without numba's per-call type dispatch (hot paths only); the cold-start
notice and its closing line with the real compile time (:class:`CompileNotice`,
:func:`report_compile_time`), the one folder all compiled kernels are cached in
(:func:`kernel_cache_root`) and what invalidates them (:func:`install_source_stamp`).

A numba dispatcher resolves the types of every argument on every call; for the plant kernel,
whose constants travel as NamedTuples, that costs ~6 µs of a ~25 µs control step. After one
ordinary (type-checked) call, :func:`compiled_entry` returns the compiled overload for exactly
those argument types. Callers must keep passing the same types (float64 arrays of the same
layout, Python floats and ints); the plant normalises its inputs before every call.
"""

from __future__ import annotations

import atexit
import functools
import hashlib
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numba
import numba.core.event


def compiled_entry(dispatcher: Any, *example_args: Any) -> Callable[..., Any]:
    """Compile (or load from cache) ``dispatcher`` for the types of ``example_args`` by calling it
    once with them, and return the native entry point of that overload. Falls back to the
    dispatcher itself if this numba version does not expose overloads."""
    dispatcher(*example_args)
    try:
        types = tuple(dispatcher.typeof_pyval(a) for a in example_args)
        return dispatcher.overloads[types].entry_point
    except (AttributeError, KeyError):  # pragma: no cover - depends on numba internals
        return dispatcher


def native_entry(dispatcher: Any, *args: Any) -> Callable[..., Any]:
    """The native entry point of ``dispatcher``'s overload for the types of ``args``, compiled
    (or loaded from the cache) without calling it: for kernels whose every call has effects.
    Falls back to the dispatcher itself if this numba version does not expose overloads."""
    try:
        types = tuple(dispatcher.typeof_pyval(a) for a in args)
        dispatcher.compile(types)
        return dispatcher.overloads[types].entry_point
    except (AttributeError, KeyError):  # pragma: no cover - depends on numba internals
        return dispatcher


COMPILE_NOTICE_ENV = "HUBEV_COMPILE_NOTICE"
"""Set to ``0`` to silence the one-line compile notice (the test suite does)."""


def kernel_cache_dir(dispatcher: Any) -> str | None:
    """The folder numba caches ``dispatcher``'s compiled code in (for this project's kernels a
    package's subfolder of :func:`kernel_cache_root`); None if this numba version does not say."""
    try:
        return str(dispatcher._cache.cache_path)
    except AttributeError:  # pragma: no cover - depends on numba internals
        return None


def kernel_cache_root(dispatcher: Any) -> str | None:
    """The one folder that holds every compiled kernel of this project, one subfolder per package
    (:data:`KERNEL_FOLDER`): under ``$NUMBA_CACHE_DIR`` if set, else in ``hubev_gym/__pycache__``
    if writable, else under the user cache folder (numba's own fallback, e.g. ``~/.cache/numba``,
    for an install in a read-only site-packages); for another package's kernel its own folder."""
    where = kernel_cache_dir(dispatcher)
    if where is None:
        return None
    for path in (Path(where), *Path(where).parents):
        if path.name == KERNEL_FOLDER or path.name.startswith(f"{KERNEL_FOLDER}-"):
            return str(path)
    return where


class CompileNotice(numba.core.event.Listener):
    """Prints :data:`NOTICE` once on stderr when numba starts compiling one of this package's
    kernels (numba broadcasts ``numba:compile`` only after a cache miss, so a run that loads every
    kernel from the cache stays silent) and keeps the wall time spent compiling them
    (:attr:`elapsed_s`, nested compiles counted once); :meth:`report` prints it, once, and runs
    at exit if nothing called it before."""

    NOTICE = "hubev_gym: compiling kernels, first run only (cached in {where}) ..."
    REPORT = "hubev_gym: compiled {n} kernels in {elapsed:.1f} s (first run only; cached in {where})"

    def __init__(self) -> None:
        self.shown = False
        self.reported = False
        self.elapsed_s = 0.0
        self.kernels = 0
        self.where = ""
        self._depth = 0
        self._since = 0.0

    def _ours(self, event: Any) -> bool:
        module = getattr(event.data["dispatcher"].py_func, "__module__", "") or ""
        return module.partition(".")[0] in PROJECT_PACKAGES

    def on_start(self, event: Any) -> None:
        if not self._ours(event):
            return
        if self._depth == 0:
            self._since = time.perf_counter()
        self._depth += 1
        self.kernels += 1
        if self.shown or os.environ.get(COMPILE_NOTICE_ENV, "1") == "0":
            return
        self.shown = True
        self.where = kernel_cache_root(event.data["dispatcher"]) or "numba's cache"
        print(self.NOTICE.format(where=self.where), file=sys.stderr, flush=True)

    def on_end(self, event: Any) -> None:
        if not self._ours(event) or self._depth == 0:
            return
        self._depth -= 1
        if self._depth == 0:
            self.elapsed_s += time.perf_counter() - self._since

    def report(self) -> None:
        """The closing line (kernels compiled, the real wall time), if the notice was shown and
        this was not said yet: a command calls it when its kernels are ready (before a progress
        bar); at exit it runs anyway."""
        if self.shown and not self.reported and self._depth == 0:
            self.reported = True
            line = self.REPORT.format(n=self.kernels, elapsed=self.elapsed_s, where=self.where)
            print(line, file=sys.stderr, flush=True)


_NOTICE: CompileNotice | None = None


def install_compile_notice() -> CompileNotice:
    """Register the :class:`CompileNotice` listener (once per process, its report at exit);
    returns it."""
    global _NOTICE
    if _NOTICE is None:
        _NOTICE = CompileNotice()
        numba.core.event.register("numba:compile", _NOTICE)
        atexit.register(_NOTICE.report)
    return _NOTICE


def report_compile_time() -> None:
    """Say now how long this run spent compiling kernels (:meth:`CompileNotice.report`; nothing
    if every kernel came from the cache): call it when a command's kernels are ready."""
    if _NOTICE is not None:
        _NOTICE.report()


# ------------------------------------------------------------------ cache keyed on the sources
PROJECT_PACKAGES = ("hubev_gym", "baselines", "agents")
"""The packages whose kernels call one another's (numba inlines them into the caller's code)."""


@functools.cache
def project_roots() -> tuple[Path, ...]:
    """The folders of :data:`PROJECT_PACKAGES` (those importable side by side with this one)."""
    here = Path(__file__).resolve().parent
    return tuple(p for p in (here.parent / name for name in PROJECT_PACKAGES) if p.is_dir())


@functools.cache
def _project_digest() -> bytes:
    return source_digest(project_roots())


def source_digest(roots: tuple[Path, ...] | list[Path] | None = None) -> bytes:
    """sha256 over every ``.py`` file below ``roots`` (default :func:`project_roots`): relative
    path and bytes, in sorted order; computed once per process for the default roots."""
    if roots is None:
        return _project_digest()
    h = hashlib.sha256()
    for root in roots:
        for path in sorted(root.rglob("*.py")):
            h.update(str(path.relative_to(root.parent)).encode())
            h.update(b"\0")
            h.update(path.read_bytes())
    return h.digest()


def _in_project(py_file: str) -> bool:
    path = Path(py_file).resolve()
    return any(path.is_relative_to(root) for root in project_roots())


KERNEL_FOLDER = "hubev_gym-kernels"
"""The folder of every compiled kernel of the project (:func:`kernel_cache_root`)."""


def _package_folder(py_file: str) -> str:
    """``hubev_gym.plant`` for ``.../hubev_gym/plant/vehicle.py``: a kernel's subfolder (file
    names are numba's, unique within a package)."""
    path = Path(py_file).resolve().parent
    for root in project_roots():
        if path.is_relative_to(root):
            return ".".join(path.relative_to(root.parent).parts)
    return path.name  # pragma: no cover - only project files get a project locator


def _project_locator(base: type) -> type:
    class ProjectLocator(base):
        """numba's ``base`` locator, keyed on all the project's sources, caching in one folder."""

        def __init__(self, py_func, py_file):
            super().__init__(py_func, py_file)
            if self._cache_path.endswith("__pycache__"):  # in tree: hubev_gym/__pycache__/<folder>
                self._cache_path = os.path.join(project_roots()[0], "__pycache__", KERNEL_FOLDER,
                                                _package_folder(py_file))

        @classmethod
        def get_suitable_cache_subpath(cls, py_file):
            # $NUMBA_CACHE_DIR or the user cache: one folder per checkout (its path's hash)
            checkout = hashlib.sha1(str(project_roots()[0].parent).encode()).hexdigest()[:12]
            return os.path.join(f"{KERNEL_FOLDER}-{checkout}", _package_folder(py_file))

        def get_source_stamp(self):
            return source_digest()

        @classmethod
        def from_function(cls, py_func, py_file):
            return super().from_function(py_func, py_file) if _in_project(py_file) else None

    ProjectLocator.__name__ = ProjectLocator.__qualname__ = f"Project{base.__name__}"
    return ProjectLocator


def install_source_stamp() -> bool:
    """Key every cached kernel of this project on all of the project's sources.

    numba checks a cached kernel against its own file's stamp only; a kernel that inlines a
    function of another module (the batch kernels inline the motor model, everything inlines
    :mod:`hubev_gym.detmath`) keeps the machine code of the old callee when only the callee's file
    changes, and silently computes other numbers than the source says (seen: the batched step and
    the per-copy step disagreeing in the last bit after ``motor.py`` changed). Here the stamp is
    :func:`source_digest`: any change to a ``.py`` file of :data:`PROJECT_PACKAGES` recompiles
    every kernel (10-30 s once), an unchanged install loads them all. Call before any kernel is
    defined (this module's import does, and ``import hubev_gym`` imports it as soon as numba is
    imported); returns False where this numba has no such hook."""
    try:
        from numba.core import caching

        classes = caching.CacheImpl._locator_classes
        bases = (caching.UserProvidedCacheLocator, caching.InTreeCacheLocator,
                 caching.UserWideCacheLocator)
    except AttributeError:  # pragma: no cover - depends on numba internals
        return False
    if not any(getattr(c, "__name__", "").startswith("Project") for c in classes):
        classes[:0] = [_project_locator(b) for b in bases]
    return True


# On import (``import hubev_gym`` imports this module as soon as numba is imported, before any
# kernel of the project is defined): the notice before any kernel compiles, the stamp before any
# kernel's cache is set up.
install_compile_notice()
install_source_stamp()
