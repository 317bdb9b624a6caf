"""How every command writes its files: atomically, as one set, into a ``--out`` checked first.

* :func:`check_output_dir` runs before any episode: ``--out`` is created and a probe file is
  written and removed there, and a non-empty ``--out`` (another run's files) is refused unless
  the caller passes ``overwrite`` (or ``resume``, for the commands that continue a run).
* :class:`OutputSet` stages a run's files in a hidden directory inside ``--out`` (same file
  system), then :meth:`OutputSet.commit` moves them into place with ``os.replace`` and writes
  :data:`MANIFEST` last. The previous set's manifest is taken away first, a failure during the
  moves puts the previous files back, and Ctrl-C is held off for the moves (a few renames), so
  ``--out`` holds either the previous complete set or the new one. A file under its final name is
  never half-written: whatever is not in the manifest with its size and SHA-256 is not part of a
  complete set (:func:`verify_output_set`).
* :func:`atomic_path`, :func:`atomic_write_text` and :func:`write_manifest` do the same for the
  files that are written one by one over a long run (training: checkpoints, ``evaluations.csv``,
  ``training.json``).
* A staging folder is named after its process (``.hubev-staging-<pid>-<host>-<random>``): the
  next run into the same ``--out`` on that host removes those of processes that are gone
  (:func:`remove_stale_staging`; a ``kill -9`` leaves them). ``replaces`` (glob patterns) names
  the files a command writes: at the commit, those the new set does not have are removed too
  (``history_seed*.csv`` of a longer run), manifest or not.
* A full device (``ENOSPC``, a quota, a file-size limit) while staging or committing is one
  :class:`OutputDirError` naming ``--out`` (:func:`full_device_error`), the staged files removed.
"""

from __future__ import annotations

import contextlib
import datetime
import errno
import fnmatch
import hashlib
import json
import os
import re
import shutil
import signal
import socket
import tempfile
import threading
from collections.abc import Iterable, Iterator, Sequence
from pathlib import Path
from typing import Any

from hubev_gym._startup import exception_chain
from hubev_gym.config import ConfigError

MANIFEST = "manifest.json"
FORMAT = "hubev-gym-outputs/1"
STAGING_PREFIX = ".hubev-staging-"
"""Hidden directories a writer stages in (left behind only by a killed process; ignored, and
removed by the next run on the same host once their process is gone)."""
_STAGING_NAME = re.compile(re.escape(STAGING_PREFIX) + r"(\d+)-([A-Za-z0-9._]+)-[^-]*$")
_LIVE_STAGING: set[str] = set()
"""The staging directories this process has open (a dead process may have had the same pid)."""
FULL_DEVICE = {errno.ENOSPC: "no space left on the device", errno.EFBIG: "file too large (file-size limit)",
               **({errno.EDQUOT: "disk quota exceeded"} if hasattr(errno, "EDQUOT") else {})}
"""The errors meaning a write did not fit (errno → what the one-line message says)."""
_STAGING_LOCK = threading.Lock()


class OutputDirError(ConfigError):
    """``--out`` cannot take this run's files (not writable, or another run's files are there)."""


class IncompleteOutputError(ValueError):
    """A directory does not hold a complete output set (no manifest, or a file differs from it)."""


def full_device_error(exc: BaseException | None, out: str | os.PathLike) -> OutputDirError | None:
    """The one-line error for ``exc`` if it, or an exception it was raised from or during, is an
    ``OSError`` of :data:`FULL_DEVICE` (``--out OUT: no space left on the device (...)``);
    ``None`` for any other error."""
    for err in exception_chain(exc):
        if isinstance(err, OSError) and err.errno in FULL_DEVICE:
            where = f", writing {_shown_file(err.filename, Path(out))}" if err.filename else ""
            return OutputDirError(f"--out {out}: {FULL_DEVICE[err.errno]} "
                                  f"({err.strerror or os.strerror(err.errno)}{where})")
    return None


def _shown_file(filename: Any, out: Path) -> str:
    """``filename`` relative to ``out``, a staging folder's files as where they were going."""
    try:
        parts = Path(os.fsdecode(filename)).relative_to(out).parts
    except (TypeError, ValueError):
        return str(filename)
    if parts and parts[0].startswith(STAGING_PREFIX):
        parts = parts[1:]
    return "/".join(parts) or str(filename)


@contextlib.contextmanager
def full_device_reported(out: str | os.PathLike) -> Iterator[None]:
    """A full device in the block (:func:`full_device_error`) is raised as its one-line
    :class:`OutputDirError`; any other error as itself."""
    try:
        yield
    except Exception as exc:
        err = full_device_error(exc, out)
        if err is None:
            raise
        raise err from exc


# ------------------------------------------------------------------------ single files
def _fsync_file(path: Path) -> None:
    with open(path, "rb") as fh:
        os.fsync(fh.fileno())


def _fsync_dir(path: Path) -> None:
    """Make renames in ``path`` durable (where the platform allows opening a directory)."""
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _umask() -> int:
    """The process's umask (read by setting it and setting it back)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """A temporary name next to ``path`` (same suffix, so writers that append one keep it) to
    write to; on success it is fsynced, given the mode a plain ``open`` gives (0666 less the
    umask, like every other output file) and renamed to ``path``, on an exception removed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, name = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=f".tmp{path.suffix}", dir=path.parent)
    os.close(fd)
    tmp = Path(name)
    try:
        yield tmp
        _fsync_file(tmp)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp's 0600 → what open() gives (0644 under umask 022)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` to ``path`` through :func:`atomic_path`."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def atomic_write_json(path: str | os.PathLike, obj: Any, **kwargs: Any) -> Path:
    """``json.dumps(obj, indent=2, **kwargs)`` to ``path`` through :func:`atomic_path`."""
    return atomic_write_text(path, json.dumps(obj, indent=2, **kwargs))


# ------------------------------------------------------------------------ --out checks
def _entries(out: Path) -> list[str]:
    return sorted(p.name for p in out.iterdir() if not p.name.startswith(STAGING_PREFIX))


def _host() -> str:
    return re.sub(r"[^A-Za-z0-9.]", "_", socket.gethostname())[:64] or "host"


def _process_gone(pid: int) -> bool:
    """Whether no process ``pid`` runs on this host (POSIX; elsewhere: never said)."""
    if os.name != "posix":
        return False
    if pid == os.getpid():
        return True  # ours only if in _LIVE_STAGING (checked by the caller)
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    except OSError:  # another user's process, or cannot tell
        return False
    return False


def remove_stale_staging(out: str | os.PathLike) -> list[str]:
    """Remove the staging folders in ``out`` of processes of this host that are gone (a killed
    writer's); returns their names. Folders of other hosts, of running processes, and folders
    not named after a process are left."""
    out = Path(out)
    removed = []
    try:
        candidates = [p for p in out.iterdir() if p.name.startswith(STAGING_PREFIX)]
    except OSError:
        return removed
    host = _host()
    with _STAGING_LOCK:
        live = set(_LIVE_STAGING)
    for path in candidates:
        m = _STAGING_NAME.match(path.name)
        if (m is None or m.group(2) != host or str(path) in live
                or not _process_gone(int(m.group(1))) or not path.is_dir()):
            continue
        shutil.rmtree(path, ignore_errors=True)
        removed.append(path.name)
    return removed


def _staging_dir(out: Path) -> Path:
    """A new staging folder in ``out``, named after this process (:func:`remove_stale_staging`)."""
    with _STAGING_LOCK:
        path = Path(tempfile.mkdtemp(prefix=f"{STAGING_PREFIX}{os.getpid()}-{_host()}-", dir=out))
        _LIVE_STAGING.add(str(path))
    return path


@contextlib.contextmanager
def removed_if_left_empty(out: str | os.PathLike) -> Iterator[None]:
    """An ``--out`` that did not exist before the block is removed again when the block ends on
    an error or Ctrl-C and left it empty (a run interrupted before it wrote anything leaves no
    empty folder behind); a folder that existed, or holds anything, stays."""
    out = Path(out)
    existed = out.exists()
    try:
        yield
    except BaseException:
        if not existed:
            with contextlib.suppress(OSError):
                out.rmdir()  # only an empty folder
        raise


def check_output_dir(out: str | os.PathLike, *, overwrite: bool = False, resume: bool = False,
                     hint: str = "pass --overwrite to replace them, or choose another --out") -> Path:
    """Before any episode: ``out`` is a directory this process can write to (created if needed;
    a probe file is written and removed), and it is empty unless ``overwrite`` or ``resume``.
    Raises :class:`OutputDirError` naming ``--out`` and what is wrong; ``hint`` ends the message
    for a non-empty directory."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise OutputDirError(f"--out {out}: exists and is not a directory")
    if out.is_dir() and not (overwrite or resume):
        entries = _entries(out)
        if entries:
            shown = ", ".join(entries[:4]) + (f" and {len(entries) - 4} more" if len(entries) > 4 else "")
            raise OutputDirError(f"--out {out}: not empty (holds {shown}): {hint}")
    try:
        out.mkdir(parents=True, exist_ok=True)
        remove_stale_staging(out)
        fd, probe = tempfile.mkstemp(prefix=".hubev-probe-", dir=out)
        try:
            os.write(fd, b"probe")
        finally:
            os.close(fd)
            os.unlink(probe)
    except OSError as exc:
        raise (full_device_error(exc, out)
               or OutputDirError(f"--out {out}: cannot write there ({exc.strerror or exc})")) from exc
    return out


# ------------------------------------------------------------------------ manifests
def _digest(path: Path) -> dict[str, Any]:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return {"bytes": path.stat().st_size, "sha256": h.hexdigest()}


def _manifest_doc(files: dict[str, dict], command: str | None) -> dict:
    import hubev_gym

    return {"format": FORMAT, "command": command, "hubev_gym": hubev_gym.__version__,
            "written_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "files": files}


def read_manifest(out: str | os.PathLike) -> dict | None:
    """The manifest of ``out``, or ``None`` if there is none (or it is not one of ours)."""
    path = Path(out) / MANIFEST
    try:
        doc = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT or not isinstance(doc.get("files"), dict):
        return None
    return doc


def verify_output_set(out: str | os.PathLike) -> dict:
    """The manifest of ``out`` if every file it names is there with its size and SHA-256;
    raises :class:`IncompleteOutputError` naming the first that is not."""
    out = Path(out)
    doc = read_manifest(out)
    if doc is None:
        raise IncompleteOutputError(f"{out}: no {MANIFEST}: not a complete output set")
    for rel, expected in doc["files"].items():
        path = out / rel
        if not path.is_file():
            raise IncompleteOutputError(f"{out}: {rel} is missing")
        if _digest(path) != {"bytes": expected["bytes"], "sha256": expected["sha256"]}:
            raise IncompleteOutputError(f"{out}: {rel} differs from {MANIFEST}")
    return doc


def write_manifest(out: str | os.PathLike, files: Iterable[str | os.PathLike],
                   command: str | None = None) -> Path:
    """Write :data:`MANIFEST` for ``files`` (paths relative to ``out``, already in place)."""
    out = Path(out)
    entries = {Path(f).as_posix(): _digest(out / f) for f in files}
    return atomic_write_json(out / MANIFEST, _manifest_doc(entries, command))


def remove_manifest(out: str | os.PathLike) -> None:
    """Mark ``out`` as not (or no longer) a complete set: its files are about to change."""
    (Path(out) / MANIFEST).unlink(missing_ok=True)
    _fsync_dir(Path(out))


@contextlib.contextmanager
def _sigint_held() -> Iterator[None]:
    """Ctrl-C during the block is raised when it ends (main thread only; elsewhere a no-op)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught: list[int] = []
    previous = signal.getsignal(signal.SIGINT)
    signal.signal(signal.SIGINT, lambda signum, frame: caught.append(signum))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous if previous is not None else signal.default_int_handler)
    if caught:
        raise KeyboardInterrupt


# ------------------------------------------------------------------------ sets
class OutputSet:
    """The files of one run, staged and then committed as one set (module docstring).

        with OutputSet(out, command=...) as staged:
            (staged.dir / "summary.json").write_text(...)   # any writer, any sub-directory
            paths = staged.commit()

    Leaving the block without :meth:`commit` (an exception, Ctrl-C) removes the staged files and
    leaves ``out`` as it was; a full device is raised as :func:`full_device_error`'s one line.
    ``replaces``: glob patterns (relative to ``out``) of the files the command writes; at the
    commit, files matching them that the new set does not have are removed with the previous set's
    (``history_seed*.csv`` of a longer run, left without a manifest by a killed commit)."""

    def __init__(self, out: str | os.PathLike, command: str | None = None, replaces: Sequence[str] = ()):
        self.out = Path(out)
        self.command = command
        self.replaces = tuple(replaces)
        self.dir: Path | None = None
        self._previous: Path | None = None

    def __enter__(self) -> OutputSet:
        with full_device_reported(self.out):
            self.out.mkdir(parents=True, exist_ok=True)
            remove_stale_staging(self.out)
            self.dir = _staging_dir(self.out)
        return self

    def __exit__(self, exc_type: type | None, exc: BaseException | None, tb: object) -> None:
        for d in (self.dir, self._previous):
            if d is not None:
                shutil.rmtree(d, ignore_errors=True)
                _LIVE_STAGING.discard(str(d))
        self.dir = self._previous = None
        err = full_device_error(exc, self.out) if isinstance(exc, Exception) else None
        if err is not None and not isinstance(exc, OutputDirError):
            raise err from exc

    def staged_files(self) -> list[str]:
        """The staged files, relative to the staging directory (POSIX separators), sorted."""
        if self.dir is None:
            raise RuntimeError("OutputSet: use it in a with block")
        return sorted(p.relative_to(self.dir).as_posix() for p in self.dir.rglob("*") if p.is_file())

    def commit(self) -> list[Path]:
        """Move the staged files into ``out`` and write the manifest; returns their final paths.
        Files of the previous set (its manifest) or matching :attr:`replaces` that this set does
        not have are removed; other files are left alone."""
        files = self.staged_files()
        if not files:
            raise ValueError(f"{self.out}: no files to write")
        if MANIFEST in files:
            raise ValueError(f"{self.out}: {MANIFEST} is the set's own file; stage it under another name")
        entries = {}
        for rel in files:
            _fsync_file(self.dir / rel)
            entries[rel] = _digest(self.dir / rel)
        atomic_write_json(self.dir / MANIFEST, _manifest_doc(entries, self.command))
        old = read_manifest(self.out)
        stale = [rel for rel in (old or {}).get("files", {}) if rel not in entries]
        stale += [rel for rel in self._replaced() if rel not in entries and rel not in stale]
        self._previous = _staging_dir(self.out)
        with _sigint_held():
            self._swap(files, stale)
        return [self.out / rel for rel in files]

    def _replaced(self) -> list[str]:
        """The files in ``out`` matching :attr:`replaces` (relative, POSIX separators), sorted."""
        found = set()
        for pattern in self.replaces:
            for path in self.out.glob(pattern):
                rel = path.relative_to(self.out).as_posix()
                if path.is_file() and not rel.startswith(STAGING_PREFIX) and fnmatch.fnmatch(rel, pattern):
                    found.add(rel)
        return sorted(found)

    def _swap(self, files: list[str], stale: list[str]) -> None:
        """The renames of :meth:`commit`, undone in reverse order if one fails."""
        done: list[tuple[Path, Path]] = []
        made: list[Path] = []

        def move(src: Path, dst: Path) -> None:
            for parent in reversed(dst.parents):
                if not parent.exists():
                    parent.mkdir()
                    made.append(parent)
            os.replace(src, dst)
            done.append((src, dst))

        try:
            if (self.out / MANIFEST).exists():
                move(self.out / MANIFEST, self._previous / MANIFEST)
            for rel in stale:
                if (self.out / rel).is_file():
                    move(self.out / rel, self._previous / rel)
            for rel in files:
                final = self.out / rel
                if final.exists():
                    move(final, self._previous / rel)
                move(self.dir / rel, final)
            move(self.dir / MANIFEST, self.out / MANIFEST)
        except BaseException:
            for src, dst in reversed(done):
                os.replace(dst, src)
            for d in reversed(made):
                with contextlib.suppress(OSError):
                    d.rmdir()
            raise
        for d in {self.out, *(p.parent for _, p in done)}:
            _fsync_dir(d)
