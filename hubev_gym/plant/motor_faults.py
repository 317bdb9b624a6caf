"""Electrical fault torques of a permanent-magnet hub motor, from the vehicle's own motor data.

A surface-PM machine (non-salient, L_d = L_q = L) with K_t = (3/2) p ψ (p pole pairs, ψ the magnet
flux linkage, peak-value d-q quantities) is pinned down, for its faults, by two numbers the
vehicle file already gives (``hubev_gym/plant/motor.py``, ``configs/vehicles/default.yaml``):

* the copper loss P_cu = k T² (``copper_loss_w_per_nm2``) is (3/2) R i_q² with i_q = T / K_t, so
  R / K_t² = 2k/3;
* the field-weakening loss P_fw (1 − ω_N/ω)² (``field_weakening_loss_w``) is the copper loss
  (3/2) R i_d² of the d-axis current that holds the back-EMF at the bus voltage,
  L i_d = −ψ (1 − ω_N/ω), so P_fw = (3/2) R I_ch² with I_ch = ψ / L the characteristic current.

Hence K_t I_ch = √(P_fw / k) [N·m] and the electrical corner R / L, as a wheel speed,
ω_sc = R / (p L) = k K_t I_ch [rad/s] (default vehicle: K_t I_ch = √(1200 / 0.0075) = 400 N·m,
ω_sc = 3.0 rad/s, ~3.4 km/h).

**Three-phase winding short circuit** (``short_circuit``; steady state, e.g. Welchko, Jahns, Soong,
Nagashima, "IPM synchronous machine drive response to symmetrical and asymmetrical short circuit
faults", IEEE Trans. Energy Conversion 18(2), 2003, Eq. 3-5 with L_d = L_q): with the terminals
shorted, 0 = R i_d − ω_e L i_q and 0 = R i_q + ω_e (L i_d + ψ), so

    T_sc(ω) = −(3/2) p ψ² R ω_e / (R² + (ω_e L)²) = −K_t I_ch x / (1 + x²),   x = ω / ω_sc,

a braking torque that peaks at −K_t I_ch / 2 at ω = ω_sc (−200 N·m near walking speed) and falls
as −P_fw / ω above (−13.5 N·m at 100 km/h): its power (3/2) R |i|² = −T_sc ω heats the winding.
Without copper loss or field-weakening data (k = 0 or P_fw = 0, the limits R → 0 or L → ∞) the
torque is 0.

**Uncontrolled generation** (``generating``; an open inverter above the back-EMF speed, T. M.
Jahns, V. Caliskan, "Uncontrolled generator operation of interior PM synchronous machines
following high-speed inverter shutdown", IEEE Trans. Ind. Appl. 35(6), 1999): with the inverter's
switches off, the anti-parallel diodes rectify the back-EMF into the bus once its amplitude ψ ω_e
exceeds the bus's, at the vehicle's ``back_emf_limit_speed_rpm`` ω_b. Fundamental model: the
bridge imposes a phase voltage V = ψ p ω_b in phase with the current I, so
(V + R I)² + (ω_e L I)² = (ψ ω_e)²; with i = I / I_ch, r = ω / ω_b, ε = ω_sc / ω_b

    (ε² + r²) i² + 2 ε i + 1 − r² = 0,   i = (−ε + √(ε² − (ε² + r²)(1 − r²))) / (ε² + r²)  (r > 1),

the bus takes P_bus = (3/2) V I = K_t I_ch ω_b i (it charges the battery), the winding dissipates
P_cu = (3/2) R I² = P_fw i², and the wheel feels T = −(P_bus + P_cu) / ω (default vehicle at
100 km/h: r = 1.39, i = 0.67, T ≈ −199 N·m; below ω_b: no current, the open motor's drag only).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba

from hubev_gym.config import MotorParams


class WindingConstants(NamedTuple):
    """The fault models' machine constants (module docstring; SI)."""

    kt_ich_nm: float  # K_t I_ch = √(P_fw / k)
    corner_radps: float  # ω_sc = R / (p L) as a wheel speed
    fw_loss_w: float  # P_fw = (3/2) R I_ch²
    back_emf_radps: float  # ω_b: the back-EMF amplitude reaches the bus voltage


def winding_constants(p: MotorParams) -> WindingConstants:
    """:class:`WindingConstants` of motor ``p``; zeros where its data define no winding."""
    k, p_fw = p.copper_loss_w_per_nm2, p.field_weakening_loss_w
    if not (k > 0.0 and p_fw > 0.0):
        return WindingConstants(0.0, 1.0, 0.0, p.back_emf_limit_speed_radps)
    kt_ich = math.sqrt(p_fw / k)
    return WindingConstants(kt_ich, k * kt_ich, p_fw, p.back_emf_limit_speed_radps)


@numba.njit(cache=True)
def short_circuit_torque_nm(omega: float, wc: WindingConstants) -> float:
    """T_sc(ω) of a three-phase winding short circuit [N·m], opposing ω (module docstring)."""
    x = omega / wc.corner_radps
    return -wc.kt_ich_nm * x / (1.0 + x * x)


@numba.njit(cache=True)
def generating_current(omega: float, wc: WindingConstants) -> float:
    """i = I / I_ch of uncontrolled generation at wheel speed ω (0 at or below ω_b)."""
    r = abs(omega) / wc.back_emf_radps
    if r <= 1.0 or wc.kt_ich_nm <= 0.0:
        return 0.0
    eps = wc.corner_radps / wc.back_emf_radps
    a = eps * eps + r * r
    return (-eps + math.sqrt(eps * eps - a * (1.0 - r * r))) / a


@numba.njit(cache=True)
def generating_powers_w(omega: float, wc: WindingConstants) -> tuple[float, float]:
    """(P_bus, P_cu) of uncontrolled generation at ω [W], both ≥ 0: the power rectified into the
    bus and the winding's copper loss; the wheel's torque is −(P_bus + P_cu) / ω."""
    i = generating_current(omega, wc)
    return wc.kt_ich_nm * wc.back_emf_radps * i, wc.fw_loss_w * i * i
