"""The optional ``rl`` extra (stable-baselines3, torch, rich, tensorboard): one check and one message.

A core install (``pip install hubev-gym``) runs the environments, the baselines and their
evaluation; training, and loading a saved SB3 model, need the extra. Without it the commands
print one line naming the extra and exit with status 2 instead of a ``ModuleNotFoundError``
traceback.
"""

from __future__ import annotations

import importlib.util

RL_INSTALL = "pip install 'hubev-gym[rl]'"
MODEL_MODULES = ("stable_baselines3", "torch")            # loading a saved model
TRAINING_MODULES = (*MODEL_MODULES, "tensorboard", "rich")  # + DIR/tb logs and the progress bar


class MissingExtraError(ImportError, ValueError):
    """A module of the ``rl`` extra is not installed. Also a :class:`ValueError`, so every
    command's one-line error report (``hubev-eval``, ``hubev-leaderboard``, ``hubev-report``)
    prints it."""


def require_rl(what: str, modules: tuple[str, ...] = MODEL_MODULES) -> None:
    """Check that ``modules`` are installed (without importing them); if one is missing raise
    :class:`MissingExtraError`: ``"<what> needs the `rl` extra: pip install 'hubev-gym[rl]' (no
    module 'torch')"``."""
    for name in modules:
        if importlib.util.find_spec(name) is None:
            raise MissingExtraError(f"{what} needs the `rl` extra: {RL_INSTALL} (no module {name!r})",
                                    name=name)
