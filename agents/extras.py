"""The optional ``rl`` extra (stable-baselines3, torch, rich, tensorboard, minari): one check and one
message.

A core install (``pip install hubev-gym``) runs the environments, the baselines and their
evaluation; training, loading a saved SB3 model and writing a dataset need the extra. Without it
the commands print one line naming the extra and exit with status 2 instead of a
``ModuleNotFoundError`` traceback.
"""

from __future__ import annotations

from hubev_gym.extras import MissingExtraError, require_extra

__all__ = ["DATASET_MODULES", "MODEL_MODULES", "RL_INSTALL", "TRAINING_MODULES", "MissingExtraError",
           "require_rl"]

RL_INSTALL = "pip install 'hubev-gym[rl]'"
MODEL_MODULES = ("stable_baselines3", "torch")            # loading a saved model
TRAINING_MODULES = (*MODEL_MODULES, "tensorboard", "rich")  # + DIR/tb logs and the progress bar
DATASET_MODULES = ("minari", "h5py")                       # writing an expert dataset (hubev-dataset)


def require_rl(what: str, modules: tuple[str, ...] = MODEL_MODULES) -> None:
    """Check that ``modules`` are installed (without importing them); if one is missing raise
    :class:`~hubev_gym.extras.MissingExtraError`: ``"<what> needs the `rl` extra: pip install
    'hubev-gym[rl]' (no module 'torch')"`` (:func:`hubev_gym.extras.require_extra`)."""
    require_extra("rl", what, modules)
