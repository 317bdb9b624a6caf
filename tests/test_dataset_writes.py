"""hubev-dataset on a device that fills up: one line naming --out, exit 2, no staging folder left
(HDF5 is written by a child process: a failed write there neither crashes the command nor goes
unreported)."""

from __future__ import annotations

import faulthandler
import os
import signal
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import pytest

pytest.importorskip("minari")

import agents.dataset as dataset  # noqa: E402
from hubev_gym.tools.outputs import STAGING_PREFIX, OutputDirError, OutputSet  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
ENV = "HubEV-DLC-HighMu-v0"
FILE_SIZE_LIMITED = """
import resource, signal, sys
import agents.dataset
from hubev_gym.cli.dataset import main
write = agents.dataset.write_minari

def limited(*args):   # the episodes have run; the device fills up while the dataset is written
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)   # a write past the limit fails (EFBIG)
    resource.setrlimit(resource.RLIMIT_FSIZE, (100_000, resource.getrlimit(resource.RLIMIT_FSIZE)[1]))
    return write(*args)

agents.dataset.write_minari = limited
sys.exit(main(sys.argv[1:]))
"""


@pytest.mark.skipif(not hasattr(signal, "SIGXFSZ"), reason="needs POSIX file-size limits")
def test_a_dataset_that_does_not_fit_is_one_line_and_leaves_nothing(tmp_path):
    out = tmp_path / "ds"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    run = subprocess.run([sys.executable, "-c", FILE_SIZE_LIMITED, "--policy", "uniform", "--env", ENV,
                          "--episodes", "3", "--no-progress", "--out", str(out)],
                         env=env, capture_output=True, text=True, timeout=600)
    assert run.returncode == 2, run.stderr[-3000:]
    lines = [line for line in run.stderr.splitlines() if not line.startswith("hubev_gym: compiling")]
    assert lines == [f"hubev-dataset: --out {out}: file too large (file-size limit) (File too large, "
                     "writing data/main_data.hdf5)"]
    assert list(out.iterdir()) == []


def dummy_env() -> gym.Env:
    return gym.make("CartPole-v1")


def test_a_writer_that_dies_or_fails_is_an_os_error(tmp_path, monkeypatch):
    env = dummy_env()

    def segfault(*args):
        faulthandler.disable()   # pytest's, inherited by the writer: no dump of its stack
        os.kill(os.getpid(), signal.SIGSEGV)

    monkeypatch.setattr(dataset, "_store", segfault)
    with pytest.raises(OSError, match=r"main_data.hdf5: the writer process died \(SIGSEGV\)"):
        dataset.write_minari(tmp_path / "data", env, [], [], {})

    class Object:
        def __del__(self):   # what h5py does: a failed close reported as "ignored", then going on
            raise OSError(28, "Driver write request failed (errno = 28, 'No space left on device')")

    def unraisable_then_crash(*args):
        Object()
        faulthandler.disable()
        os.kill(os.getpid(), signal.SIGSEGV)   # not reached: the first report ends the writer

    monkeypatch.setattr(dataset, "_store", unraisable_then_crash)
    with pytest.raises(OutputDirError, match=r"--out .*: no space left on the device \(No space left on "
                                             r"device, writing data/main_data.hdf5\)"):
        with OutputSet(tmp_path / "out") as staged:
            dataset.write_minari(staged.dir / "data", env, [], [], {})
    assert not [p for p in (tmp_path / "out").iterdir() if p.name.startswith(STAGING_PREFIX)]
    monkeypatch.setattr(dataset, "_store", lambda *a: (_ for _ in ()).throw(ValueError("bad episode")))
    with pytest.raises(OSError, match=r"main_data.hdf5: ValueError: bad episode"):
        dataset.write_minari(tmp_path / "data", env, [], [], {})


def test_a_relative_out_is_written(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    summary = dataset.write_dataset("ds", "uniform", env_id=ENV, episodes=1)
    assert summary["episodes"] == 1 and summary["steps"] > 0
    loaded = dataset.load_dataset("ds")
    assert loaded.n_episodes == 1 and len(loaded.actions) == summary["steps"]
    assert not [p.name for p in (tmp_path / "ds").iterdir() if p.name.startswith(STAGING_PREFIX)]
