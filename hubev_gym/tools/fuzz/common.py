"""The campaign's categories, value classes and tally (:mod:`hubev_gym.tools.fuzz`)."""

from __future__ import annotations

import math
import sys
from collections import Counter

import numpy as np

# ------------------------------------------------------------------------------------ constants
ACTION_CATEGORIES = ("actions.valid", "actions.clipped", "actions.huge_finite", "actions.nonfinite",
                     "actions.wrong_shape", "actions.wrong_dtype")
VALUE_CLASSES = ("in_range", "at_bound", "out_of_range", "wrong_type", "nonfinite", "huge", "tiny", "long")
CONFIG_CATEGORIES = tuple(f"configs.{c}" for c in VALUE_CLASSES) + ("configs.combined",)
ARTEFACT_FAMILIES = ("datasets", "runs", "models", "yaml", "bounds", "tiny", "disk_full")
ARTEFACT_CATEGORIES = tuple(f"artefacts.{f}" for f in ARTEFACT_FAMILIES)
CATEGORIES = ACTION_CATEGORIES + CONFIG_CATEGORIES + ("determinism",)
ALL_CATEGORIES = CATEGORIES + ARTEFACT_CATEGORIES
MAX_MESSAGE_CHARS = 2000
LONG = 100_000
F32_MAX = float(np.finfo(np.float32).max)
EDGE_VALUES = (-1.0, 1.0, 0.0, -0.0, math.nextafter(1.0, 2.0), math.nextafter(-1.0, -2.0), 5e-324,
               -5e-324, 1e-300, F32_MAX, -F32_MAX, 0.9999999, -0.9999999, 1.0000001)
HUGE_VALUES = (1e308, -1e308, sys.float_info.max, -sys.float_info.max, 1e300, -1e300)
VALID_DTYPES = ("float32", "float64", "float16", "int", "list", "tuple")
BAD_SHAPES = ("short", "long", "scalar", "column", "row", "empty", "ragged")
BAD_DTYPES = ("complex_zero_imag", "complex", "str_numeric", "str_text", "bytes", "object_float",
              "object_none", "dict")


def hubev_env_ids() -> list[str]:
    """The ids of every registered ``HubEV-*`` env, in registration order."""
    import gymnasium as gym

    import hubev_gym  # noqa: F401  (registers the ids)

    return [i for i in gym.registry if i.startswith("HubEV-")]


# --------------------------------------------------------------------------------- the report
class Tally:
    """Counts (tried, failed) per category, failures (capped per kind), notes."""

    def __init__(self) -> None:
        self.tried: Counter = Counter()
        self.failed: Counter = Counter()
        self.kinds: Counter = Counter()
        self.failures: list[dict] = []
        self.notes: list[dict] = []

    def ok(self, category: str) -> None:
        self.tried[category] += 1

    def fail(self, category: str, kind: str, detail: str, repro: str, cap: int = 20) -> None:
        self.tried[category] += 1
        self.failed[category] += 1
        key = f"{category}: {kind}"
        self.kinds[key] += 1
        if self.kinds[key] <= cap:
            self.failures.append({"category": category, "kind": kind, "detail": detail[:3000],
                                  "repro": repro})

    def merge(self, other: dict) -> None:
        self.tried.update(other["tried"])
        self.failed.update(other["failed"])
        for key, n in other["kinds"].items():
            before = self.kinds[key]
            self.kinds[key] += n
            room = max(20 - before, 0)
            self.failures += [f for f in other["failures"] if f"{f['category']}: {f['kind']}" == key][:room]
        self.notes += other["notes"][:max(50 - len(self.notes), 0)]

    def as_dict(self) -> dict:
        return {"tried": dict(self.tried), "failed": dict(self.failed), "kinds": dict(self.kinds),
                "failures": self.failures, "notes": self.notes}


