"""Learned allocators (Stable-Baselines3 training, evaluation, loading): built on hubev_gym."""

from __future__ import annotations

import importlib.resources
from pathlib import Path


def pretrained_dir() -> Path:
    """The shipped pretrained agents' folder (package data ``agents/pretrained/``, read through
    :mod:`importlib.resources`; the checkout's folder in an editable install), e.g.
    ``pretrained_dir() / "bc_oracle_pattern" / "seed0" / "model.zip"`` for ``hubev-eval --policy``."""
    root = importlib.resources.files(__name__) / "pretrained"
    if not isinstance(root, Path):  # e.g. a zip import: Stable-Baselines3 loads models from files
        raise RuntimeError(f"the pretrained agents need an install on the file system, not {root}")
    return root
