"""Configuration errors and how they are worded: :class:`ConfigError`, values quoted
short (:func:`short`), the label of a dotted field, the unknown-key message with close
matches (:class:`UnknownOptionError` for a keyword option, as Python's own), and any
exception's message on one line (:func:`one_line`, the commands' one-line reports)."""

from __future__ import annotations

import difflib
import reprlib
from collections.abc import Iterable
from typing import Any

REPR_LIMIT = 80
"""Quoted values in error messages are cut to this many characters (:func:`short`)."""


class ConfigError(ValueError):
    """A configuration (file, option, override) is invalid; the message names where and the field."""


class UnknownOptionError(ConfigError, TypeError):
    """A keyword option a constructor does not take: a ``TypeError`` worded as Python's own
    (``HubEVEnv() got an unexpected keyword argument 'frameskip'``), so that wrappers which probe a
    keyword and drop it on that error (TorchRL's ``frameskip``) work, and a :class:`ConfigError`,
    so that the commands report it in one line. The message is cut to :data:`MAX_MESSAGE`
    characters: ``gymnasium.make`` re-raises a ``TypeError`` of the env's constructor with every
    keyword's value appended, which may be huge."""

    def __init__(self, message: str = "") -> None:
        text = str(message)
        super().__init__(text if len(text) <= MAX_MESSAGE else text[:MAX_MESSAGE - 3] + "...")


_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxlist, _REPR.maxtuple, _REPR.maxdict = 3, 8, 8, 8
_REPR.maxstring = _REPR.maxother = _REPR.maxlong = REPR_LIMIT


def short(value: Any) -> str:
    """``repr(value)`` cut to :data:`REPR_LIMIT` characters (``...`` marks the cut); computed by
    :mod:`reprlib`, so a huge value is never formatted in full."""
    text = _REPR.repr(value)
    return text if len(text) <= REPR_LIMIT else text[:REPR_LIMIT - 3] + "..."


MAX_MESSAGE = 600
"""Characters of an error message shown (the rest is cut: a message quoting a huge value)."""


def one_line(exc: BaseException) -> str:
    """``exc``'s message on one line (whitespace runs → one space), cut to :data:`MAX_MESSAGE`
    characters; the exception's type where it has no message."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= MAX_MESSAGE else text[:MAX_MESSAGE] + f"… ({len(text):,} characters)"


def field_path(where: str, name: str) -> str:
    """Label of field ``name`` under ``where``: ``x.yaml: name`` below a file (ends in ``:``),
    ``HubEVEnv option name`` below a phrase (ends in a space), ``parent.name`` below a field."""
    if not where or where.endswith(" "):
        return f"{where}{name}"
    return f"{where} {name}" if where.endswith(":") else f"{where}.{name}"


def _hint(text: str, known: list[str]) -> str:
    close = difflib.get_close_matches(text, known, n=3)
    return f"did you mean {' or '.join(map(repr, close))}? " if close else ""


def unknown_option(owner: str, key: Any, known: Iterable[str]) -> UnknownOptionError:
    """The error for a keyword option ``key`` that ``owner`` (``HubEVEnv``) does not take: Python's
    wording, then the close matches and every known option."""
    known = list(known)
    text = str(key) if isinstance(key, str) and len(key) <= REPR_LIMIT else short(key)
    return UnknownOptionError(f"{owner}() got an unexpected keyword argument {text!r} "
                              f"({_hint(text, known)}known options: {', '.join(known)})")


def unknown_key(where: str, key: Any, known: Iterable[str]) -> ConfigError:
    """The error for an unknown ``key`` under ``where``: close matches first, then every known key."""
    known = list(known)
    text = str(key) if isinstance(key, str) and len(key) <= REPR_LIMIT else short(key)
    hint = _hint(text, known)
    return ConfigError(f"{field_path(where, text)}: unknown key ({hint}known: {', '.join(known)})")
