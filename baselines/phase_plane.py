"""Adaptive coordination weight κ_c from the β–β̇ phase plane (Eq. 49-54).

The stable region is the band between two parallel lines (Eq. 49)::

    |β̇ + K_1 A* (β − Δd)| = K_2 B*

with A*, B* the slope and half-width on the standard road (μ = 1), K_1 = μ̂^p_1, K_2 = μ̂^p_2
their friction multipliers and Δd = c_d δ_f the shift with front steering. The state's distance
from the band's centre line d (Eq. 50) is compared with the boundary distance d_s (Eq. 51) and the
coordination-region distance d_x = ξ d_s (Eq. 52)::

    κ_c = 0                         d <= d_x      (economy: motor loss only)
    κ_c = (d − d_x) / (d_s − d_x)   d_x < d < d_s (Eq. 53, linear in d: continuous at both ends)
    κ_c = 1                         d >= d_s      (stability: adhesion use only)

The common factor 1/√(1 + (K_1 A*)²) of Eq. 50-51 cancels in Eq. 53. Tuning data and their
source: ``controller.phase_plane`` in ``configs/controllers/default.yaml``, fitted to phase
portraits of a nonlinear single-track model with this project's tire by
:mod:`baselines.phase_plane_calibration` (the paper gives no numbers).
"""

from __future__ import annotations

import math

from hubev_gym.config import PhasePlaneParams
from hubev_gym.control.phase_region import PhaseRegion, phase_region


def coordination_weight(region: PhaseRegion, beta_rad: float, beta_dot_radps: float) -> float:
    """κ_c of Eq. 54 at the state (β [rad], β̇ [rad/s])."""
    r = region.distance_ratio(beta_rad, beta_dot_radps)
    xi = region.coordination_ratio
    if r <= xi:
        return 0.0
    if r >= 1.0:
        return 1.0
    return (r - xi) / (1.0 - xi)


def kappa_c(p: PhasePlaneParams, mu_hat: float, delta_rad: float, beta_rad: float,
            beta_dot_radps: float) -> float:
    """Eq. 49-54 in one call. NaN states raise (a NaN would silently mean "stable")."""
    if not (math.isfinite(beta_rad) and math.isfinite(beta_dot_radps)):
        raise ValueError(f"kappa_c: non-finite state beta = {beta_rad}, beta_dot = {beta_dot_radps}")
    return coordination_weight(phase_region(p, mu_hat, delta_rad), beta_rad, beta_dot_radps)
