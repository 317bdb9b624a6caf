"""Per-episode randomisation of the scenario: the training distribution of ``HubEV-Random-v0``.

Each ``reset`` draws, from the env's ``np_random`` (same seed → same scenario), uniformly:

==================  ====================  ==========================================================
name                default range         what it sets
==================  ====================  ==========================================================
``mu``              0.2 … 1.0             uniform road friction (ice/snow … dry asphalt)
``mu_hat_scale``    0.8 … 1.2             estimate error: μ̂ = scale · μ (±20 %)
``mass_kg``         1400 … 1900           vehicle mass (driver only … full load; default car 1580)
``offset_m``        2.5 … 4.0             lane-change offset |h|; the side is a fair coin
``lateral_demand``  0.4 … 0.85            the path's peak a_y at the final speed, as a fraction
                                          of μ g (DESIGN.md §8: at most 0.85 μ g)
``speed_gain_kmh``  0 … 20                ramp: initial = final − gain (0 = constant speed)
``accel_mps2``      1.0 … 3.0             ramp acceleration (above μ g on low μ: wheel spin)
==================  ====================  ==========================================================

The final speed follows from the path and the draw, v_f = √(r μ g / κ_max) with
κ_max = 5.7735 |h| / L_c² (:func:`~hubev_gym.maneuvers.path.quintic_peak_curvature`), clipped to
[``min_speed_kmh``, ``max_speed_kmh``] (30 … 120 km/h); so every drawn path can be followed and the
difficulty comes from the dynamics, as in the paper scenarios. Everything else comes from the
template scenario (``configs/scenarios/random_dlc.yaml``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from hubev_gym.maneuvers.path import quintic_peak_curvature
from hubev_gym.params import GRAVITY_MPS2

RANGES = ("mu", "mu_hat_scale", "mass_kg", "offset_m", "lateral_demand", "speed_gain_kmh", "accel_mps2")


@dataclass(frozen=True)
class Randomization:
    """Ranges (low, high) of the per-episode draw; see the module docstring."""

    mu: tuple[float, float] = (0.2, 1.0)
    mu_hat_scale: tuple[float, float] = (0.8, 1.2)
    mass_kg: tuple[float, float] = (1400.0, 1900.0)
    offset_m: tuple[float, float] = (2.5, 4.0)
    lateral_demand: tuple[float, float] = (0.4, 0.85)
    speed_gain_kmh: tuple[float, float] = (0.0, 20.0)
    accel_mps2: tuple[float, float] = (1.0, 3.0)
    mirror: bool = True                 # draw the side of the lane change
    min_speed_kmh: float = 30.0
    max_speed_kmh: float = 120.0

    @classmethod
    def from_config(cls, value: bool | dict[str, Any]) -> Randomization:
        """``True`` → the defaults; a mapping overrides some of them (unknown keys are errors)."""
        if value is True:
            return cls()
        if not isinstance(value, dict):
            raise ValueError(f"randomize = {value!r}: use false, true or a mapping of ranges")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(value) - known)
        if unknown:
            raise ValueError(f"randomize: unknown key {unknown[0]!r} (known: {', '.join(sorted(known))})")
        kwargs = {}
        for key, v in value.items():
            kwargs[key] = tuple(float(x) for x in v) if key in RANGES else v
        return cls(**kwargs)

    def __post_init__(self) -> None:
        for name in RANGES:
            lo_hi = getattr(self, name)
            if len(lo_hi) != 2 or not all(math.isfinite(x) for x in lo_hi) or lo_hi[0] > lo_hi[1]:
                raise ValueError(f"randomize.{name} = {lo_hi!r}: must be [low, high], finite, low <= high")
        checks = {"mu": (0.05, 1.5), "mu_hat_scale": (0.1, 3.0), "mass_kg": (500.0, 5000.0),
                  "offset_m": (0.0, 10.0), "lateral_demand": (0.01, 0.95), "speed_gain_kmh": (0.0, 100.0),
                  "accel_mps2": (0.0, 10.0)}
        for name, (lo, hi) in checks.items():
            a, b = getattr(self, name)
            if a < lo or b > hi:
                raise ValueError(f"randomize.{name} = {(a, b)}: must lie within [{lo}, {hi}]")
        if self.offset_m[0] <= 0:
            raise ValueError("randomize.offset_m: the low end must be > 0 (a lane change needs an offset)")
        if not 0 < self.min_speed_kmh <= self.max_speed_kmh:
            raise ValueError(f"randomize speeds: need 0 < min_speed_kmh <= max_speed_kmh, got "
                             f"{self.min_speed_kmh}, {self.max_speed_kmh}")
        if not isinstance(self.mirror, bool):
            raise ValueError(f"randomize.mirror = {self.mirror!r}: must be true or false")

    def draw(self, rng: np.random.Generator, change_length_m: float) -> dict[str, float]:
        """One scenario: the drawn values plus the derived ``initial_kmh`` and ``target_kmh``."""
        d = {name: float(rng.uniform(*getattr(self, name))) for name in RANGES}
        side = -1.0 if self.mirror and rng.random() < 0.5 else 1.0
        d["offset_m"] *= side
        kappa = quintic_peak_curvature(d["offset_m"], change_length_m)
        v_f = math.sqrt(d["lateral_demand"] * d["mu"] * GRAVITY_MPS2 / kappa) * 3.6
        d["target_kmh"] = min(max(v_f, self.min_speed_kmh), self.max_speed_kmh)
        d["initial_kmh"] = max(d["target_kmh"] - d["speed_gain_kmh"], self.min_speed_kmh)
        return d

    @staticmethod
    def overrides(d: dict[str, float]) -> tuple[dict, dict]:
        """(scenario overrides, vehicle overrides) for a draw of :meth:`draw`."""
        ramp = d["target_kmh"] > d["initial_kmh"]
        scenario = {
            "road": {"kind": "uniform", "mu": d["mu"], "estimate_scale": d["mu_hat_scale"]},
            "path": {"lateral_offset_m": d["offset_m"]},
            "speed": {"initial_kmh": d["initial_kmh"], "target_kmh": d["target_kmh"],
                      "accel_mps2": d["accel_mps2"] if ramp else 0.0},
        }
        return scenario, {"chassis": {"mass_kg": d["mass_kg"]}}
