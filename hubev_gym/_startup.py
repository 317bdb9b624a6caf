"""Ctrl-C while a console command starts: ``import hubev_gym`` and the command's own imports
(numpy, numba's cached kernels, torch) run before :func:`hubev_gym.cli.cli` can catch it. For a
``hubev-*`` program (``sys.argv[0]``), ``hubev_gym/__init__`` calls :func:`one_line_interrupts`
first: an uncaught ``KeyboardInterrupt`` is ``<command>: interrupted`` and exit 130, as once
``main`` runs; any other exception keeps the previous hook (its traceback). An exception raised
from or while handling a ``KeyboardInterrupt`` counts as one (:func:`is_interrupt`: Python wraps
an interrupt inside a class body's ``__set_name__``, a dataclass field's, in a ``RuntimeError``)."""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator

EXIT_INTERRUPTED = 130


def is_console_command(argv: list[str]) -> bool:
    """Whether the program is one of the ``hubev-*`` commands (the name pip's scripts run as)."""
    return bool(argv) and os.path.basename(argv[0]).startswith("hubev-")


def exception_chain(exc: BaseException | None) -> Iterator[BaseException]:
    """``exc``, then the exception it was raised from or while handling, and so on, each once."""
    seen: set[int] = set()
    while exc is not None and id(exc) not in seen:
        seen.add(id(exc))
        yield exc
        exc = exc.__cause__ or exc.__context__


def is_interrupt(exc: BaseException | None) -> bool:
    """Whether ``exc`` is a ``KeyboardInterrupt`` or was raised from or while handling one."""
    return any(isinstance(e, KeyboardInterrupt) for e in exception_chain(exc))


def one_line_interrupts() -> None:
    """For a ``hubev-*`` program, ``sys.excepthook``: an uncaught ``KeyboardInterrupt`` → one line
    on stderr, exit 130 (any other program: nothing changes)."""
    if not is_console_command(getattr(sys, "argv", [])):
        return
    previous = sys.excepthook

    def hook(kind: type[BaseException], value: BaseException, tb: object) -> None:
        if not is_interrupt(value):
            previous(kind, value, tb)
            return
        for stream in (sys.stdout, sys.stderr):  # what was printed, then the line
            try:
                if stream is sys.stderr:
                    print(f"{os.path.basename(sys.argv[0])}: interrupted", file=stream)
                stream.flush()
            except (OSError, ValueError, AttributeError):  # closed, or a broken pipe
                pass
        os._exit(EXIT_INTERRUPTED)  # nothing of the command has started: no clean-up to run

    sys.excepthook = hook
