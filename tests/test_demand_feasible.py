"""``demand_feasible`` in both directions, on cases computed by hand from the geometry.

At δ_f = 0, B_d maps the torques u (fl, fr, rl, rr) [N·m] to F_x = Σ u_i / R and
ΔM_z = h (u_fr + u_rr − u_fl − u_rl) / R (h = half track). With the left sum L = u_fl + u_rl and
the right sum S = u_fr + u_rr: F_x R = L + S, ΔM_z R / h = S − L, each sum within the sum of its
wheels' bounds. So with symmetric bounds ±H per side (H = hi_front + hi_rear):
|F_x| <= 2H / R, and at a given F_x the largest |ΔM_z| is (h / R)(2H − |F_x| R).
"""

from __future__ import annotations

import numpy as np
import pytest

from baselines.allocation_qp import demand_feasible
from hubev_gym.control.effectiveness import effectiveness_matrix

R = 0.3          # wheel radius [m]
TRACK = 1.6      # h = 0.8 m
A = 1.2          # CG to front axle [m]
HI = np.array([400.0, 400.0, 600.0, 600.0])   # H = 1000 N·m per side
FX_MAX = 2000.0 / R                           # Σ hi / R = 6666.7 N
MZ_MAX = 0.8 * 2000.0 / R                     # at F_x = 0: h Σ hi / R = 5333.3 N·m


def b_d(delta: float = 0.0) -> np.ndarray:
    return effectiveness_matrix(delta, A, TRACK, R, np.empty((2, 4)))


def mz_max(fx: float) -> float:
    """Largest |ΔM_z| reachable at F_x (symmetric bounds, δ_f = 0): (h / R)(2H − |F_x| R)."""
    return 0.8 / R * (2000.0 - abs(fx) * R)


@pytest.mark.parametrize(("fx", "mz"), [
    (0.0, 0.0),
    (0.999 * FX_MAX, 0.0),                    # almost every motor at its upper bound
    (-0.999 * FX_MAX, 0.0),                   # ... or its lower bound (braking)
    (0.0, 0.999 * MZ_MAX),                    # left side at −H, right side at +H
    (0.0, -0.999 * MZ_MAX),
    (0.5 * FX_MAX, 0.99 * mz_max(0.5 * FX_MAX)),   # F_x R = 1000: S = 1000, L = 0 → 2666.7 N·m
    (-0.25 * FX_MAX, -0.99 * mz_max(0.25 * FX_MAX)),
])
def test_reachable_demands_are_accepted(fx, mz):
    assert demand_feasible(b_d(), -HI, HI, fx, mz)


@pytest.mark.parametrize(("fx", "mz"), [
    (1.001 * FX_MAX, 0.0),                    # more than every motor at its bound
    (-1.001 * FX_MAX, 0.0),
    (FX_MAX, 1.0),                            # all four at +hi: no moment left at all
    (0.0, 1.001 * MZ_MAX),
    (0.0, -1.001 * MZ_MAX),
    (0.5 * FX_MAX, 1.01 * mz_max(0.5 * FX_MAX)),   # beyond 2666.7 N·m at F_x = 3333.3 N
    (0.5 * FX_MAX, 2700.0),
    (-0.25 * FX_MAX, -1.01 * mz_max(0.25 * FX_MAX)),
])
def test_unreachable_demands_are_refused(fx, mz):
    assert not demand_feasible(b_d(), -HI, HI, fx, mz)


def test_hand_computed_corner():
    """F_x = 3333.3 N: the largest ΔM_z is 2666.7 N·m (S = 1000 N·m, L = 0): 2600 in, 2700 out."""
    assert mz_max(0.5 * FX_MAX) == pytest.approx(2666.667, abs=1e-3)
    assert demand_feasible(b_d(), -HI, HI, 0.5 * FX_MAX, 2600.0)
    assert not demand_feasible(b_d(), -HI, HI, 0.5 * FX_MAX, 2700.0)


def test_drive_only_bounds():
    """Motors that can only drive (lo = 0): no braking force, and ΔM_z at F_x = 0 is impossible."""
    lo = np.zeros(4)
    assert demand_feasible(b_d(), lo, HI, 0.5 * FX_MAX, 0.0)
    assert not demand_feasible(b_d(), lo, HI, -1.0, 0.0)
    assert not demand_feasible(b_d(), lo, HI, 0.0, 100.0)
    # F_x R = 1000 from the right side only: S = 1000, L = 0 → ΔM_z = 0.8 · 1000 / 0.3
    assert demand_feasible(b_d(), lo, HI, 1000.0 / R, 0.99 * 0.8 * 1000.0 / R)
    assert not demand_feasible(b_d(), lo, HI, 1000.0 / R, 1.01 * 0.8 * 1000.0 / R)


@pytest.mark.parametrize("delta", [0.0, 0.05, -0.1])
def test_images_of_torques_within_bounds_are_accepted(delta):
    """B_d u for u strictly within the bounds is reachable by construction (steered too)."""
    rng = np.random.default_rng(3)
    lo = -np.array([300.0, 350.0, 500.0, 450.0])
    hi = np.array([400.0, 380.0, 600.0, 550.0])
    for _ in range(200):
        u = lo + (hi - lo) * rng.uniform(0.02, 0.98, 4)
        fx, mz = b_d(delta) @ u
        assert demand_feasible(b_d(delta), lo, hi, fx, mz)
        # and scaled well beyond the largest reachable F_x, never
        assert not demand_feasible(b_d(delta), lo, hi, 1.1 * hi.sum() / R, mz)
