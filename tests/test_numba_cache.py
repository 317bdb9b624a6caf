"""The cold-start notice (hubev_gym._numba.CompileNotice) and the kernel cache of a read-only install."""

from __future__ import annotations

import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numba
import pytest

from hubev_gym._numba import (
    COMPILE_NOTICE_ENV,
    KERNEL_FOLDER,
    CompileNotice,
    install_compile_notice,
    kernel_cache_dir,
    kernel_cache_root,
)

ROOT = Path(__file__).resolve().parents[1]


def _kernel(module: str):
    """A fresh (never compiled, not cached) kernel whose ``__module__`` is ``module``."""
    namespace: dict = {"__name__": module}
    exec("def probe(x):\n    return x + 1\n", namespace)
    return numba.njit(namespace["probe"])


def test_notice_once_on_compile_of_own_kernels(monkeypatch, capsys):
    notice = install_compile_notice()
    assert install_compile_notice() is notice  # one listener per process
    monkeypatch.setattr(notice, "shown", False)
    monkeypatch.setenv(COMPILE_NOTICE_ENV, "1")
    _kernel("other_package.kernels")(1)
    assert capsys.readouterr().err == ""  # another package's compile: not ours to announce
    _kernel("hubev_gym.probe")(1)
    _kernel("hubev_gym.probe2")(2)
    err = capsys.readouterr().err
    assert err.count("compiling kernels, first run only") == 1
    assert CompileNotice.NOTICE.split("(")[0] in err


def test_notice_silenced(monkeypatch, capsys):
    notice = install_compile_notice()
    monkeypatch.setattr(notice, "shown", False)
    monkeypatch.setenv(COMPILE_NOTICE_ENV, "0")
    _kernel("hubev_gym.probe3")(1)
    assert capsys.readouterr().err == ""
    assert not notice.shown  # a later compile with the notice on still says it


READ_ONLY = """
import numba.core.caching as caching

def read_only(self):  # what a non-writable site-packages __pycache__ does (the tests run as root)
    if self.get_cache_path().startswith({root!r}):
        raise PermissionError(13, "Permission denied", self.get_cache_path())
    return original(self)

original = caching.InTreeCacheLocator.ensure_cache_path
caching.InTreeCacheLocator.ensure_cache_path = read_only
import hubev_gym.maneuvers.path as path
stats = path.path_point_at.stats
print(sum(stats.cache_hits.values()), sum(stats.cache_misses.values()))
"""


@pytest.mark.parametrize("where", ["numba_cache_dir",
                                   pytest.param("read_only_package", marks=pytest.mark.slow)])
def test_cache_outside_the_package(tmp_path, where):
    """An install whose package folder is not writable (or ``NUMBA_CACHE_DIR``) caches the kernels
    elsewhere: the first import compiles and says so once, naming the folder; the second loads
    them and is silent."""
    cache = tmp_path / "cache"
    env = {**os.environ, COMPILE_NOTICE_ENV: "1", "PYTHONPATH": str(ROOT), "XDG_CACHE_HOME": str(cache)}
    env.pop("NUMBA_CACHE_DIR", None)
    if where == "numba_cache_dir":
        env["NUMBA_CACHE_DIR"] = str(cache / "numba")
    code = READ_ONLY.format(root=str(ROOT))

    def run() -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                              timeout=600, cwd=tmp_path)

    first, second = run(), run()
    assert first.returncode == 0, first.stderr
    notices = [line for line in first.stderr.splitlines() if "compiling kernels, first run only" in line]
    # every kernel in one folder, the one the notice names
    roots = {p.relative_to(cache / "numba").parts[0] for p in (cache / "numba").rglob("*.nbi")}
    assert len(roots) == 1 and next(iter(roots)).startswith(KERNEL_FOLDER)
    folder = cache / "numba" / roots.pop()
    assert len(notices) == 1 and notices[0].endswith(f"cached in {folder}) ..."), notices
    # and one closing line with the compile time, at exit
    reports = [line for line in first.stderr.splitlines() if "kernels in" in line]
    assert len(reports) == 1 and re.match(r"hubev_gym: compiled [1-9]\d* kernels in \d+\.\d s", reports[0])
    assert "compiling kernels" not in second.stderr and "kernels in" not in second.stderr, second.stderr
    assert first.stdout.split() == ["0", "1"]  # a kernel compiled at import: a miss
    assert second.returncode == 0 and second.stdout.split() == ["1", "0"]  # loaded from the cache
    assert list((cache / "numba").rglob("*.nbi"))  # the index files are there


def test_kernel_cache_dir_of_a_shipped_kernel():
    from baselines.allocation_qp import torque_bounds
    from hubev_gym.plant.vehicle import advance

    where = kernel_cache_dir(advance)
    assert where is not None and Path(where).is_dir()
    # the kernels of every package under one folder (in tree here: the checkout is writable)
    root = kernel_cache_root(advance)
    assert Path(where).parent == Path(root) and Path(root).name.startswith(KERNEL_FOLDER)
    assert kernel_cache_root(torque_bounds) == root != kernel_cache_dir(torque_bounds)


def test_report_names_the_real_compile_time(monkeypatch, capsys):
    """The closing line: the kernels compiled and the wall time they took, said once."""
    notice = CompileNotice()
    monkeypatch.setenv(COMPILE_NOTICE_ENV, "1")
    numba.core.event.register("numba:compile", notice)
    try:
        t0 = time.perf_counter()
        _kernel("hubev_gym.probe4")(1)
        wall = time.perf_counter() - t0
    finally:
        numba.core.event.unregister("numba:compile", notice)
    assert notice.kernels == 1 and 0.0 < notice.elapsed_s <= wall
    notice.report()
    notice.report()
    err = capsys.readouterr().err
    assert err.count("compiled 1 kernels in") == 1 and f"in {notice.elapsed_s:.1f} s" in err


def test_a_cached_kernel_is_keyed_on_every_project_source(tmp_path, monkeypatch):
    """numba keys a cache on the kernel's own file; ours on all of the project's sources, so a
    kernel that inlined a changed callee from another module is recompiled, not reused stale."""
    import importlib

    from hubev_gym import detmath
    from hubev_gym._numba import project_roots, source_digest
    from hubev_gym.plant import motor

    for kernel in (detmath.exp, motor.map_loss_w):
        locator = kernel._cache._impl.locator
        assert type(locator).__name__.startswith("Project")
        assert locator.get_source_stamp() == source_digest()
    assert {p.name for p in project_roots()} == {"hubev_gym", "baselines", "agents"}
    # another package's kernels keep numba's own locator
    source = "import numba\n\n@numba.njit(cache=True)\ndef f(x):\n    return x\n"
    (tmp_path / "elsewhere_mod.py").write_text(source)
    monkeypatch.syspath_prepend(str(tmp_path))
    other = importlib.import_module("elsewhere_mod")
    assert not type(other.f._cache._impl.locator).__name__.startswith("Project")
    # the digest moves with any source of the tree, not only the kernel's file
    tree = tmp_path / "tree"
    (tree / "pkg" / "sub").mkdir(parents=True)
    (tree / "pkg" / "a.py").write_text("x = 1\n")
    (tree / "pkg" / "sub" / "b.py").write_text("y = 2\n")
    first = source_digest([tree / "pkg"])
    assert source_digest([tree / "pkg"]) == first
    (tree / "pkg" / "sub" / "b.py").write_text("y = 3\n")
    assert source_digest([tree / "pkg"]) != first
