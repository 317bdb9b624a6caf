"""Uniform allocation (the paper's Strategy 1 / Scheme 2): F_x and ΔM_z shared evenly.

The even split is the minimum-norm solution of B_d u = v_d (Eq. 36-37): at δ_f = 0 every wheel
gives a quarter of F_x and the left/right pairs a quarter of ΔM_z each, T_i = F_x R/4 ∓ ΔM_z R/(2c).
No optimisation, no friction bound, no anti-slip; only the motors' Eq. 10 envelope clips it.
"""

from __future__ import annotations

from hubev_gym.actions import uniform_base as uniform_torques

__all__ = ["uniform_torques"]
