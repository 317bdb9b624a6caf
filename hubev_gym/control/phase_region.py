"""The β–β̇ double-line region of Eq. 49-52 from ``controller.phase_plane``: used by the reference
policy's κ_c (:mod:`baselines.phase_plane`), the phase-plane figures (:mod:`hubev_gym.tools.figures`)
and the renderer's inset."""

from __future__ import annotations

import math
from typing import NamedTuple

from hubev_gym import detmath
from hubev_gym.config import PhasePlaneParams


class PhaseRegion(NamedTuple):
    """Stability boundary |β̇ + K_1A*(β − Δd)| = K_2B* (Eq. 49); coordination boundary at ξ times
    that distance (d_x = ξ d_s, Eq. 52): κ_c = 0 inside it, 1 beyond the stability boundary."""

    slope_per_s: float          # K_1 A*
    half_width_radps: float     # K_2 B*
    coordination_ratio: float   # ξ
    shift_rad: float = 0.0      # Δd

    def distance_ratio(self, beta_rad: float, beta_dot_radps: float) -> float:
        """d / d_s of Eq. 50-51 (the common 1/√(1 + (K_1A*)²) cancels): 0 on the centre line, 1 on
        the stability boundary."""
        return abs(self.slope_per_s * (beta_rad - self.shift_rad) + beta_dot_radps) / self.half_width_radps


def phase_region(p: PhasePlaneParams, mu_hat: float, delta_rad: float = 0.0) -> PhaseRegion:
    """The band of Eq. 49 on a road of estimated friction ``mu_hat`` at front steer ``delta_rad``."""
    if not math.isfinite(mu_hat):
        raise ValueError(f"phase_region: non-finite mu_hat {mu_hat}")
    mu = max(float(mu_hat), p.min_mu)
    k1 = detmath.pow(mu, p.k1_exponent)   # not libm's pow: the same bits on every CPU
    k2 = detmath.pow(mu, p.k2_exponent)
    return PhaseRegion(k1 * p.slope_per_s, k2 * p.half_width_radps, p.coordination_ratio,
                       p.steer_shift * float(delta_rad))
