"""Magic-Formula tire with combined slip (Pacejka MF 5.2 structure, no shifts).

Pure slip: ``F = D sin(C atan(B x - E (B x - atan(B x))))``. The road friction λ_μ (the road's μ;
the tire's own peak coefficient is 1 at the nominal load) scales the peak ``D = λ_μ μ_0(F_z) F_z``
only; the slip stiffness ``K = B C D`` does not depend on λ_μ, so ``B = K / (C D)`` and the force
peaks move to slips proportional to λ_μ (κ ≈ 0.03 on μ = 0.2).

Combined slip multiplies the pure-slip forces by the MF cosine weighting functions
``G_xα = cos(C_xα atan(B_xα α'))``, ``B_xα = r_Bx1 cos(atan(r_Bx2 κ'))`` and
``G_yκ = cos(C_yκ atan(B_yκ κ'))``, ``B_yκ = r_By1 cos(atan(r_By2 α'))``, floored at zero, evaluated
on the slips normalised by λ_μ, κ' = κ/λ_μ and α' = α/λ_μ. The MF coefficients are fitted at
λ_μ = 1; since the peaks move with λ_μ, the normalisation keeps the interaction on the same part of
the curves on every road (without it the resultant reaches 1.35 D on μ = 0.2 and 1.12 D on 0.8).
What remains is the example tire's own overshoot of the friction circle, ≤ 6.3 % at any μ, and the
resultant is capped at D (friction circle).

Sign conventions (ISO 8855, wheel frame): κ > 0 drives, α = atan(v_y,w / |v_x,w|) and the lateral
force opposes it (the paper's ``F_y = -C α``).
"""

from __future__ import annotations

from typing import NamedTuple

import numba

from hubev_gym import detmath
from hubev_gym.config import TireParams


class TireConstants(NamedTuple):
    """Tire coefficients in the order the compiled kernels read them."""

    fz0: float
    pd2: float
    kx_per_load: float
    cx: float
    ex: float
    pky1: float
    pky2: float
    cy: float
    ey: float
    rbx1: float
    rbx2: float
    rcx1: float
    rby1: float
    rby2: float
    rcy1: float
    eps_v: float


def tire_constants(p: TireParams) -> TireConstants:
    return TireConstants(p.nominal_load_n, p.friction_load_sensitivity, p.long_stiffness_per_load,
                         p.long_shape_c, p.long_curvature_e, p.lat_stiffness_peak_per_nominal_load,
                         p.lat_stiffness_load_at_peak_factor, p.lat_shape_c, p.lat_curvature_e,
                         p.comb_rbx1, p.comb_rbx2, p.comb_rcx1, p.comb_rby1, p.comb_rby2,
                         p.comb_rcy1, p.low_speed_eps_mps)


@numba.njit(cache=True, inline="always")
def _mf(b: float, c: float, d: float, e: float, x: float) -> float:
    bx = b * x
    return d * detmath.sin(c * detmath.atan(bx - e * (bx - detmath.atan(bx))))


@numba.njit(cache=True, inline="always")
def _mf_slope(b: float, c: float, d: float, e: float, x: float) -> float:
    """dF/dx of :func:`_mf`."""
    bx = b * x
    phi = bx - e * (bx - detmath.atan(bx))
    dphi = b * (1.0 - e + e / (1.0 + bx * bx))
    return d * detmath.cos(c * detmath.atan(phi)) * c * dphi / (1.0 + phi * phi)


@numba.njit(cache=True)
def cornering_stiffness(fz: float, tc: TireConstants) -> float:
    """Lateral slip stiffness K_yα(F_z) = p_Ky1 F_z0 sin(2 atan(F_z / (p_Ky2 F_z0))) [N/rad]."""
    if fz <= 0.0:
        return 0.0
    return tc.pky1 * tc.fz0 * detmath.sin(2.0 * detmath.atan(fz / (tc.pky2 * tc.fz0)))


@numba.njit(cache=True)
def peak_friction(fz: float, mu: float, tc: TireConstants) -> float:
    """Peak friction coefficient λ_μ μ_0(F_z) with the MF load sensitivity p_D2, floored at 0.1 λ_μ."""
    dfz = (fz - tc.fz0) / tc.fz0
    return mu * max(0.1, 1.0 + tc.pd2 * dfz)


@numba.njit(cache=True)
def slip_ratio(omega_r: float, vxw: float, eps_v: float) -> float:
    """κ = (R ω − v_x,w) / max(|R ω|, |v_x,w|, ε_v): Eq. 55 when driving, SAE form when braking.

    Bounded in [−1, 1] for ω and v of the same sign, finite at standstill.
    """
    return (omega_r - vxw) / max(abs(omega_r), abs(vxw), eps_v)


@numba.njit(cache=True)
def slip_angle(vxw: float, vyw: float, eps_v: float) -> float:
    """α = atan(v_y,w / max(|v_x,w|, ε_v)) [rad]."""
    return detmath.atan(vyw / max(abs(vxw), eps_v))


@numba.njit(cache=True)
def tire_forces(slip: float, alpha: float, fz: float, mu: float,
                tc: TireConstants) -> tuple[float, float, float]:
    """Combined-slip forces (F_x, F_y) [N] in the wheel frame and the local longitudinal slope
    ∂F_x/∂κ [N per unit slip] at slip ratio κ = ``slip`` and slip angle α = ``alpha`` [rad],
    weighting and cap included (the wheel update linearises the tire there; it is negative past
    the force peak)."""
    if fz <= 1.0:
        return 0.0, 0.0, 0.0
    mu_pk = peak_friction(fz, mu, tc)
    d = mu_pk * fz
    kx = tc.kx_per_load * fz
    bx = kx / (tc.cx * d)
    ky = cornering_stiffness(fz, tc)
    by = ky / (tc.cy * d)
    fx0 = _mf(bx, tc.cx, d, tc.ex, slip)
    dfx0 = _mf_slope(bx, tc.cx, d, tc.ex, slip)
    fy0 = -_mf(by, tc.cy, d, tc.ey, alpha)
    # weighting on slips normalised by λ_μ (the pure-slip peaks sit at slips ∝ λ_μ)
    kn = slip / mu
    an = alpha / mu
    u = tc.rbx2 * kn
    bxa = tc.rbx1 * detmath.cos(detmath.atan(u))
    dbxa = -tc.rbx1 * detmath.sin(detmath.atan(u)) * (tc.rbx2 / mu) / (1.0 + u * u)
    psi = tc.rcx1 * detmath.atan(bxa * an)
    gxa = detmath.cos(psi)
    dgxa = -detmath.sin(psi) * tc.rcx1 * an * dbxa / (1.0 + (bxa * an) ** 2)
    if gxa < 0.0:
        gxa, dgxa = 0.0, 0.0
    byk = tc.rby1 * detmath.cos(detmath.atan(tc.rby2 * an))
    chi = tc.rcy1 * detmath.atan(byk * kn)
    gyk = detmath.cos(chi)
    dgyk = -detmath.sin(chi) * tc.rcy1 * (byk / mu) / (1.0 + (byk * kn) ** 2)
    if gyk < 0.0:
        gyk, dgyk = 0.0, 0.0
    fx = fx0 * gxa
    fy = fy0 * gyk
    dfx = dfx0 * gxa + fx0 * dgxa
    # the example tire's weighting overshoots the friction circle by up to 6.3 %: cap at D
    f = detmath.hypot(fx, fy)
    if f > d:
        dfy = fy0 * dgyk
        dfx = d * fy * (fy * dfx - fx * dfy) / (f * f * f)
        fx *= d / f
        fy *= d / f
    return fx, fy, dfx


def axle_cornering_stiffness(p: TireParams, static_wheel_load_n: float) -> float:
    """Axle cornering stiffness 2 K_yα(F_z,static) [N/rad]: the C_f / C_r of Eq. 2 consistent with
    this tire at its static load."""
    return 2.0 * cornering_stiffness(static_wheel_load_n, tire_constants(p))
