"""A JSON data file read as plain data: its size bounded before it is read, its text parsed by
:mod:`json` (nothing constructed but dicts, lists, strings, numbers), every failure one
ConfigError line naming the file."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from hubev_gym.config.errors import ConfigError


def read_json(path: Path, max_bytes: int, what: str, *, mapping: bool = False) -> Any:
    """The JSON value in ``path`` (``what`` it holds names it in errors: ``"a checkpoint index"``),
    refused unread if larger than ``max_bytes`` [bytes]; ``mapping``: it must be a JSON object."""
    size = path.stat().st_size
    if size > max_bytes:
        raise ConfigError(f"{path}: {size:,} bytes, more than the {max_bytes:,} of {what}: not read")
    try:
        data = json.loads(path.read_bytes())
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise ConfigError(f"{path}: not valid JSON, expected {what} ({exc})") from exc
    if mapping and not isinstance(data, dict):
        raise ConfigError(f"{path}: must hold a JSON object ({what}), not a {type(data).__name__}")
    return data
