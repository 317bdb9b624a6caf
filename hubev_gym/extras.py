"""Optional extras of the package: one check and one message for a missing one.

A core install (``pip install hubev-gym``) runs the environments, the baselines and their
evaluation. The ``rl`` extra (:mod:`agents.extras`) adds training and saved SB3 models; the
``scale`` extra (:data:`SCALE_INSTALL`: ray, optuna) adds ``hubev-leaderboard --backend ray`` and
``hubev-tune``. A command that needs a missing extra prints one line naming it and exits with
status 2 (:func:`require_extra` raises :class:`MissingExtraError`, a ``ValueError`` that
:func:`hubev_gym.cli.cli` reports) instead of a ``ModuleNotFoundError`` traceback.
"""

from __future__ import annotations

import importlib.util

SCALE_INSTALL = "pip install 'hubev-gym[scale]'"
RAY_MODULES = ("ray",)        # hubev-leaderboard --backend ray
TUNE_MODULES = ("optuna",)    # hubev-tune (it needs the rl extra too)


class MissingExtraError(ImportError, ValueError):
    """A module of an optional extra is not installed. Also a :class:`ValueError`, so every
    command's one-line error report prints it."""


def require_extra(extra: str, what: str, modules: tuple[str, ...]) -> None:
    """Check that ``modules`` are installed (without importing them); if one is missing raise
    :class:`MissingExtraError`: ``"<what> needs the `<extra>` extra: pip install
    'hubev-gym[<extra>]' (no module '<name>')"``."""
    for name in modules:
        if importlib.util.find_spec(name) is None:
            raise MissingExtraError(f"{what} needs the `{extra}` extra: pip install 'hubev-gym[{extra}]' "
                                    f"(no module {name!r})", name=name)


def require_scale(what: str, modules: tuple[str, ...] = RAY_MODULES) -> None:
    """:func:`require_extra` for the ``scale`` extra (ray, optuna)."""
    require_extra("scale", what, modules)
