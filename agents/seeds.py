"""The seed sets that keep training apart from evaluation.

Training runs and expert datasets use training seeds only: a seed range that reaches the
validation seeds (:data:`VALIDATION_SEEDS`, the trainer's evaluation) or the leaderboard's
held-out test seeds (:data:`hubev_gym.envs.HELD_OUT_SEEDS`) is refused.
"""

from __future__ import annotations

from hubev_gym.config import ConfigError
from hubev_gym.envs import HELD_OUT_SEEDS

VALIDATION_SEEDS = tuple(range(50_000, 50_100))
"""The seeds a training run evaluates its checkpoints on."""


def check_training_seeds(seed: int, count: int) -> None:
    """Refuse (``ConfigError``, naming ``--seed``) the range ``seed`` .. ``seed + count - 1`` if
    it overlaps :data:`VALIDATION_SEEDS` or :data:`~hubev_gym.envs.HELD_OUT_SEEDS`, or if ``seed``
    is negative."""
    lo, hi = seed, seed + count - 1
    for name, seeds in (("validation", VALIDATION_SEEDS), ("held-out test", HELD_OUT_SEEDS)):
        if lo <= max(seeds) and hi >= min(seeds):
            raise ConfigError(f"--seed {seed}: training seeds {lo}..{hi} overlap the {name} seeds "
                              f"{min(seeds)}..{max(seeds)}")
    if seed < 0:
        raise ConfigError(f"--seed {seed}: must be >= 0")
