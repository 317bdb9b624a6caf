"""The console commands, one thin module each (``hubev_gym.cli.<command>``: an argparse ``main``
calling library functions), and what they share: the argument parser (``--debug``, one-line
usage errors), the ``--overwrite`` flag, and :func:`cli`, which turns an error into one line and
exit code 2.

    @cli("hubev-eval")
    def main(argv: list[str] | None = None) -> int:
        ap = CliParser(prog="hubev-eval", description=...)
        ...

Errors reported in one line (``prog: message``, exit 2): :data:`CLI_ERRORS` (``ValueError`` and
so :class:`~hubev_gym.config.errors.ConfigError`, ``OSError``, ``gymnasium.error.Error``) and bad
command-line arguments. Ctrl-C: ``prog: interrupted``, exit 130 (before ``main`` runs, while the
command's modules import, the same: :mod:`hubev_gym._startup`). ``--debug`` prints the traceback
before the line. Anything else is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import functools
import shlex
import sys
import traceback
from collections.abc import Callable

import gymnasium as gym

from hubev_gym._startup import EXIT_INTERRUPTED as EXIT_INTERRUPTED  # re-exported
from hubev_gym._startup import is_interrupt
from hubev_gym.config.errors import MAX_MESSAGE as MAX_MESSAGE  # re-exported
from hubev_gym.config.errors import one_line
from hubev_gym.text_tables import HelpFormatter

CLI_ERRORS: tuple[type[BaseException], ...] = (ValueError, OSError, gym.error.Error)
EXIT_ERROR = 2


class UsageError(ValueError):
    """A command-line argument argparse refused (reported as one line, exit 2)."""


class CliParser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` with the commands' help formatter, ``--debug``, and usage
    errors raised as :class:`UsageError` (one line, via :func:`cli`) instead of usage + exit."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", HelpFormatter)
        super().__init__(*args, **kwargs)
        self.add_argument("--debug", action="store_true", help="on an error, print its traceback too")

    def error(self, message: str):
        raise UsageError(f"{message} (see {self.prog} --help)")


def add_overwrite(ap: argparse.ArgumentParser, what: str = "its files") -> None:
    """``--overwrite``: write into a non-empty ``--out`` (replacing ``what``)."""
    ap.add_argument("--overwrite", action="store_true",
                    help=f"write into a non-empty --out, replacing {what} (default: refuse)")


def command_line(prog: str, argv: list[str] | None) -> str:
    """The command as typed (for manifests and reports)."""
    return " ".join([prog, *(shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv))])


def cli(prog: str) -> Callable[[Callable[[list[str] | None], int]], Callable[[list[str] | None], int]]:
    """Decorate a command's ``main(argv) -> int``: :data:`CLI_ERRORS` and usage errors → one line
    on stderr and :data:`EXIT_ERROR`; ``KeyboardInterrupt`` (or an error raised from or while
    handling one) → ``prog: interrupted`` and :data:`EXIT_INTERRUPTED`; with ``--debug`` in
    ``argv`` the traceback first."""

    def decorate(main: Callable[[list[str] | None], int]) -> Callable[[list[str] | None], int]:
        @functools.wraps(main)
        def run(argv: list[str] | None = None) -> int:
            debug = "--debug" in (sys.argv[1:] if argv is None else argv)
            try:
                return main(argv)
            except KeyboardInterrupt as exc:
                _report(prog, "interrupted", exc, debug)
                return EXIT_INTERRUPTED
            except Exception as exc:
                if is_interrupt(exc):  # e.g. a RuntimeError wrapping Ctrl-C in a lazy import
                    _report(prog, "interrupted", exc, debug)
                    return EXIT_INTERRUPTED
                if not isinstance(exc, CLI_ERRORS):
                    raise
                _report(prog, one_line(exc), exc, debug)
                return EXIT_ERROR

        return run

    return decorate


def _report(prog: str, message: str, exc: BaseException, debug: bool) -> None:
    if debug:
        traceback.print_exception(exc, file=sys.stderr)
    print(f"{prog}: {message}", file=sys.stderr)
