"""hubev-leaderboard's task backends (hubev_gym.tools.backends): the ray backend writes the tables the
local one writes (everything but wall-clock timings and the command), in task order; errors on a
worker come back as themselves; a missing extra or a bad option is one line."""

from __future__ import annotations

import contextlib
import csv
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from hubev_gym.cli.leaderboard import main
from hubev_gym.config import ConfigError
from hubev_gym.extras import MissingExtraError
from hubev_gym.tools.backends import WorkerDiedError, check_backend, run_tasks
from hubev_gym.tools.leaderboard import _run, wilson_interval

ROOT = Path(__file__).resolve().parents[1]
ENV = "HubEV-DLC-HighMu-v0"   # the shortest paper episode
TIMING = ("wall_time_s", "controller_ms_per_step")   # wall clock: differs between any two runs
GRID = ["--policies", "reference", "uniform", "--envs", ENV, "HubEV-Random-v0", "--episodes", "2"]


def without_timing(obj):
    """``obj`` (the board JSON) without wall-clock fields and the command line."""
    if isinstance(obj, dict):
        return {k: without_timing(v) for k, v in obj.items()
                if not k.startswith(TIMING) and k != "command"}
    if isinstance(obj, list):
        return [without_timing(v) for v in obj]
    return obj


def markdown_without_timing(text: str) -> list[str]:
    """The Markdown lines, the ``ctrl ms/step`` column and the ``Reproduce:`` line removed."""
    out, col = [], None
    for line in text.splitlines():
        if line.startswith("Reproduce:"):
            continue
        cells = line.split(" | ")
        if line.startswith("| rank |"):
            col = cells.index("ctrl ms/step")
        if line.startswith("|") and col is not None and len(cells) > col:
            cells = cells[:col] + cells[col + 1:]
        out.append(" | ".join(cells))
    return out


def board(out, *extra: str) -> None:
    with contextlib.redirect_stdout(io.StringIO()):
        assert main([*GRID, "--out", str(out), *extra]) == 0


@pytest.mark.slow
def test_ray_board_equals_local_board(tmp_path):
    """2 policies × 2 env ids (one deterministic, one with different scenarios per seed) × 2
    episodes, on a local Ray instance of 2 CPUs started by the command."""
    pytest.importorskip("ray", reason="the ray backend needs the scale extra (pip install -e '.[scale]')")
    board(tmp_path / "local")
    board(tmp_path / "ray", "--backend", "ray", "--jobs", "2")
    local, ray = (json.loads((tmp_path / d / "leaderboard.json").read_text()) for d in ("local", "ray"))
    assert "--backend ray" in ray["meta"]["command"]
    assert without_timing(local) == without_timing(ray)
    assert [e["policy"] for e in ray["board"][ENV]] == [e["policy"] for e in local["board"][ENV]]
    rows_local, rows_ray = (list(csv.DictReader(io.StringIO((tmp_path / d / "leaderboard.csv").read_text())))
                            for d in ("local", "ray"))
    assert len(rows_local) == 4
    for r_local, r_ray in zip(rows_local, rows_ray, strict=True):
        assert {k: v for k, v in r_local.items() if not k.startswith(TIMING)} == \
               {k: v for k, v in r_ray.items() if not k.startswith(TIMING)}
    md_local, md_ray = ((tmp_path / d / "leaderboard.md").read_text() for d in ("local", "ray"))
    assert markdown_without_timing(md_local) == markdown_without_timing(md_ray)


@pytest.fixture(scope="module")
def ray_instance():
    """One local Ray instance (one CPU) for the tests below; run_tasks uses it and leaves it running."""
    ray = pytest.importorskip("ray", reason="the ray backend needs the scale extra")
    ray.init(num_cpus=1, include_dashboard=False, logging_level="warning")
    yield ray
    ray.shutdown()


def test_results_in_task_order_on_every_backend(ray_instance, capsys):
    tasks = [(4, 4), (0, 4), (3, 7), (1, 2)]
    expected = [wilson_interval(*t) for t in tasks]
    assert run_tasks(wilson_interval, tasks, backend="ray", labels=list("abcd")) == expected
    assert capsys.readouterr().err.splitlines() == ["[1/4] a", "[2/4] b", "[3/4] c", "[4/4] d"]
    assert ray_instance.is_initialized()  # a caller's instance is left running
    assert run_tasks(wilson_interval, tasks, jobs=1) == expected
    assert run_tasks(wilson_interval, tasks, jobs=2) == expected


def test_an_error_on_a_worker_comes_back_as_itself(ray_instance):
    with pytest.raises(ConfigError, match=r"mass_kg = 1e-12: must be >= 200"):
        run_tasks(_run, [(ENV, "reference", 1, 0, {"mass_kg": 1e-12})], backend="ray")
    with pytest.raises(ValueError, match="need 0 <= successes <= trials"):
        run_tasks(wilson_interval, [(1, 2), (3, 2)], backend="ray")


def test_bad_backend_options_are_one_clear_error(monkeypatch):
    with pytest.raises(ValueError, match="backend 'dask': one of local, ray"):
        check_backend("dask", 1, None)
    with pytest.raises(ValueError, match=r"address 'auto' needs the ray backend \(--backend ray\)"):
        check_backend("local", 1, "auto")
    with pytest.raises(ValueError, match="jobs = 0: must be >= 1"):
        check_backend("local", 0, None)
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(MissingExtraError, match=r"the ray backend needs the `scale` extra: "
                                                r"pip install 'hubev-gym\[scale\]' \(no module 'ray'\)"):
        check_backend("ray", 1, None)


def test_cli_without_ray_names_the_extra_before_any_episode(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "ray", None)
    out = tmp_path / "board"
    assert main(["--policies", "reference", "--envs", ENV, "--episodes", "1", "--backend", "ray",
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.splitlines() == ["hubev-leaderboard: the ray backend needs the `scale` extra: "
                                "pip install 'hubev-gym[scale]' (no module 'ray')"]
    assert not any(out.glob("*"))


# ---------------------------------------------------------------- failing cleanly
def _die(*args):
    """A task whose worker process dies under it (killed, out of memory)."""
    os._exit(1)


def test_a_worker_that_dies_is_one_line_naming_the_backend(ray_instance, tmp_path, monkeypatch, capsys):
    from hubev_gym.tools import leaderboard as lb

    with pytest.raises(WorkerDiedError, match=r"^local backend: a worker process died under a task"):
        run_tasks(_die, [(1,), (2,)], jobs=2)
    with pytest.raises(WorkerDiedError, match=r"^ray backend: task 1 \(x\): its worker process died \(The "
                                              r"worker died unexpectedly"):
        run_tasks(lambda: os._exit(1), [()], backend="ray", labels=["x"])   # by value: Ray's workers
    monkeypatch.setattr(lb, "_run", _die)
    assert main([*GRID, "--jobs", "2", "--out", str(tmp_path / "board")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("hubev-leaderboard: local backend: a worker process died")


def children(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (Linux /proc)."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and fields[0] != "Z":
            found.append(int(stat.parent.name))
    return found


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads the process tree from /proc")
@pytest.mark.parametrize("to", [pytest.param("the process group", marks=pytest.mark.slow),
                                "the command only"])
def test_ctrl_c_ends_a_two_job_board_within_seconds(tmp_path, to):
    """Ctrl-C (SIGINT to the terminal's process group, or to the command alone) while both workers
    run long tasks: the command ends within seconds, its workers terminated, one line, exit 130."""
    code = "import sys; from hubev_gym.cli.leaderboard import main; sys.exit(main())"
    args = ["--jobs", "2", "--policies", "reference", "uniform", "--envs", "HubEV-Random-v0",
            "--episodes", "200", "--out", str(tmp_path / "board")]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    proc = subprocess.Popen([sys.executable, "-c", code, *args], env=env, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 300
        while len(children(proc.pid)) < 2 and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.2)
        workers = children(proc.pid)
        assert len(workers) >= 2, f"the workers never started: {proc.poll()}"
        time.sleep(3)   # inside their tasks
        t0 = time.monotonic()
        if to == "the process group":
            os.killpg(proc.pid, signal.SIGINT)
        else:
            os.kill(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=30)
        took = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    assert took < 5, f"{took:.1f} s after Ctrl-C"
    assert proc.returncode == 130 and err.splitlines()[-1] == "hubev-leaderboard: interrupted", err[-2000:]
    assert "Traceback" not in err
    time.sleep(1)
    assert [w for w in workers if Path(f"/proc/{w}").exists()] == []
