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
                                          of μ g (docs/design.md §8: at most 0.85 μ g)
``speed_gain_kmh``  0 … 20                ramp: initial = final − gain (0 = constant speed)
``accel_mps2``      1.0 … 3.0             ramp acceleration (above μ g on low μ: wheel spin)
==================  ====================  ==========================================================

The final speed follows from the path and the draw, v_f = √(r μ g / κ_max) with
κ_max = 5.7735 |h| / L_c² (:func:`~hubev_gym.maneuvers.path.quintic_peak_curvature`), clipped to
[``min_speed_kmh``, ``max_speed_kmh``] (30 … 120 km/h); so every drawn path can be followed and the
difficulty comes from the dynamics, as in the paper scenarios. Everything else comes from the
template scenario (``configs/scenarios/random_dlc.yaml``). Every range lies within the bounds of
the field it sets (``min_speed_kmh`` / ``max_speed_kmh`` within the speed profile's [1, 250] km/h;
``tests/test_hardening.py`` checks them all), and the env loads one draw at make time, so a range
accepted at make never fails a reset.

**Motor faults** (``fault``, :class:`FaultRandomization`; docs/design.md §14), off by default
(``probability: 0``): with ``probability`` p > 0 every episode becomes a ``motor_fault`` scenario;
with probability p a motor fails (mode, wheel drawn evenly from ``modes`` — by default open /
stuck / derated, :data:`~hubev_gym.config.LEGACY_FAULT_MODES`; the later modes may be named —
and ``wheels``; ``time_s``,
``detection_delay_s`` and ``derate_factor`` uniformly from their ranges), else it runs healthy
(``mode: none``, so the fault metrics compare like with like). The fault draw comes after all the
others and only when p > 0: with the option off the draws, the held-out seeds' episodes and the
observation (43 entries; 51 with faults on) are exactly those of the default ranges.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from hubev_gym.config import (
    FAULT_MODES,
    GRAVITY_MPS2,
    LEGACY_FAULT_MODES,
    MAX_SPEED_KMH,
    WHEELS,
    ConfigError,
    bounded,
    build,
    short,
)
from hubev_gym.maneuvers.path import quintic_peak_curvature

RANGES = ("mu", "mu_hat_scale", "mass_kg", "offset_m", "lateral_demand", "speed_gain_kmh", "accel_mps2")
WHERE = "randomize"
"""Label of the ranges in error messages (``randomize.mu = [0.9, 0.2]: ...``)."""


@dataclass(frozen=True)
class FaultRandomization:
    """The per-episode motor-fault draw (module docstring); ``probability: 0`` (default) is off."""

    probability: float = bounded(ge=0.0, le=1.0, default=0.0)  # a probability
    modes: tuple[str, ...] = bounded(choices=FAULT_MODES[1:], default=LEGACY_FAULT_MODES)
    wheels: tuple[str, ...] = bounded(choices=WHEELS, default=WHEELS)
    time_s: tuple[float, float] = bounded(ge=0.0, le=60.0, default=(1.5, 6.0))  # the first change: 1.8-6 s
    detection_delay_s: tuple[float, float] = bounded(ge=0.0, le=10.0, default=(0.0, 0.2))  # as the fault's
    derate_factor: tuple[float, float] = bounded(ge=0.01, lt=1.0, default=(0.3, 0.7))  # as the fault's

    def check(self) -> list[str]:
        errs = [f"{name} = {list(getattr(self, name))}: must be [low, high] with low <= high"
                for name in ("time_s", "detection_delay_s", "derate_factor")
                if getattr(self, name)[0] > getattr(self, name)[1]]
        errs += [f"{name}: must name at least one" for name in ("modes", "wheels") if not getattr(self, name)]
        return errs

    def draw(self, rng: np.random.Generator) -> dict[str, Any]:
        """One fault (``fault_*`` keys; the same number of draws whether a motor fails or not)."""
        fails = rng.random() < self.probability
        mode = self.modes[int(rng.integers(len(self.modes)))]
        wheel = self.wheels[int(rng.integers(len(self.wheels)))]
        return {"fault_mode": mode if fails else "none", "fault_wheel": wheel,
                "fault_time_s": float(rng.uniform(*self.time_s)),
                "fault_detection_delay_s": float(rng.uniform(*self.detection_delay_s)),
                "fault_derate_factor": float(rng.uniform(*self.derate_factor))}


@dataclass(frozen=True)
class Randomization:
    """Ranges (low, high) of the per-episode draw; see the module docstring. Each end must lie
    within the field's bounds; built and validated by :meth:`from_config`."""

    mu: tuple[float, float] = bounded(ge=0.05, le=1.5, default=(0.2, 1.0))  # the road's (MU_MIN, MU_MAX)
    mu_hat_scale: tuple[float, float] = bounded(ge=0.1, le=3.0, default=(0.8, 1.2))  # road.estimate_scale's
    # a small car .. a heavy van, within chassis.mass_kg's bounds
    mass_kg: tuple[float, float] = bounded(ge=500.0, le=5000.0, default=(1400.0, 1900.0))
    # |h| >= 1 cm: the final speed divides by the path's peak curvature, ~|h|
    offset_m: tuple[float, float] = bounded(ge=0.01, le=10.0, default=(2.5, 4.0))
    # the peak a_y as a share of μ g: 1 % .. 95 % (beyond, no path is followed)
    lateral_demand: tuple[float, float] = bounded(ge=0.01, le=0.95, default=(0.4, 0.85))
    speed_gain_kmh: tuple[float, float] = bounded(ge=0.0, le=100.0, default=(0.0, 20.0))  # 0: constant speed
    accel_mps2: tuple[float, float] = bounded(ge=0.0, le=10.0, default=(1.0, 3.0))  # as speed.accel_mps2's
    mirror: bool = bounded(default=True)                 # draw the side of the lane change
    # the clip of the drawn speeds: they become the speed profile's, so its bounds [1, 250] km/h
    min_speed_kmh: float = bounded(ge=1, le=MAX_SPEED_KMH, default=30.0)
    max_speed_kmh: float = bounded(ge=1, le=MAX_SPEED_KMH, default=120.0)  # as min_speed_kmh
    fault: FaultRandomization = bounded(factory=FaultRandomization)  # off unless probability > 0

    @classmethod
    def from_config(cls, value: bool | dict[str, Any]) -> Randomization:
        """``True`` → the defaults; a mapping overrides some of them (ConfigError if invalid)."""
        if value is True:
            return cls()
        if not isinstance(value, dict):
            raise ConfigError(f"{WHERE} = {short(value)}: use false, true or a mapping of ranges")
        return build(cls, value, where=WHERE)

    def check(self) -> list[str]:
        errs = [f"{name} = {list(getattr(self, name))}: must be [low, high] with low <= high"
                for name in RANGES if getattr(self, name)[0] > getattr(self, name)[1]]
        if self.accel_mps2[0] <= 0 and self.speed_gain_kmh[1] > 0:
            errs.append(f"accel_mps2 = {list(self.accel_mps2)}: must be > 0 where speed_gain_kmh = "
                        f"{list(self.speed_gain_kmh)} draws a ramp (a ramp needs an acceleration)")
        if self.min_speed_kmh > self.max_speed_kmh:
            errs.append(f"min_speed_kmh = {self.min_speed_kmh}: must be <= max_speed_kmh = "
                        f"{self.max_speed_kmh}")
        return errs

    def draw(self, rng: np.random.Generator, change_length_m: float) -> dict[str, Any]:
        """One scenario: the drawn values plus the derived ``initial_kmh`` and ``target_kmh``."""
        d = {name: float(rng.uniform(*getattr(self, name))) for name in RANGES}
        side = -1.0 if self.mirror and rng.random() < 0.5 else 1.0
        d["offset_m"] *= side
        curvature = quintic_peak_curvature(d["offset_m"], change_length_m)  # peak path curvature [1/m]
        v_f = math.sqrt(d["lateral_demand"] * d["mu"] * GRAVITY_MPS2 / curvature) * 3.6
        d["target_kmh"] = min(max(v_f, self.min_speed_kmh), self.max_speed_kmh)
        d["initial_kmh"] = max(d["target_kmh"] - d["speed_gain_kmh"], self.min_speed_kmh)
        if self.fault.probability > 0.0:  # after every other draw: off leaves them as they were
            d.update(self.fault.draw(rng))
        return d

    @staticmethod
    def overrides(d: dict[str, Any]) -> tuple[dict, dict]:
        """(scenario overrides, vehicle overrides) for a draw of :meth:`draw`."""
        ramp = d["target_kmh"] > d["initial_kmh"]
        scenario = {
            "road": {"kind": "uniform", "mu": d["mu"], "estimate_scale": d["mu_hat_scale"]},
            "path": {"lateral_offset_m": d["offset_m"]},
            "speed": {"initial_kmh": d["initial_kmh"], "target_kmh": d["target_kmh"],
                      "accel_mps2": d["accel_mps2"] if ramp else 0.0},
        }
        if "fault_mode" in d:
            scenario["family"] = "motor_fault"
            scenario["fault"] = {key: d[f"fault_{key}"] for key in
                                 ("mode", "wheel", "time_s", "detection_delay_s", "derate_factor")}
        return scenario, {"chassis": {"mass_kg": d["mass_kg"]}}
