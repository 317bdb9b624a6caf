"""Speed profile of a scenario: hold v0, ramp at a constant rate to the target, hold the target.

v_ref(t) = v0 for t < t_0, v0 ± a (t − t_0) until the target is reached at t_1 = t_0 + |v_T − v0|/a,
then v_T. Works for acceleration and deceleration (a is a magnitude). ``a_ref`` is the derivative
(± a inside the ramp, 0 outside). Station helpers map the profile to distance for path-geometry
checks (``v_at_station`` answers "what speed does the reference ask for at station s", assuming
the vehicle starts at s = 0 at t = 0 and follows v_ref exactly).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np

from hubev_gym.config import SpeedProfileParams

_F8 = numba.float64


class SpeedProfileConstants(NamedTuple):
    """The hold–ramp–hold profile as the compiled kernels read it (SI)."""

    v0: float     # initial speed [m/s]
    v1: float     # target speed [m/s]
    t0: float     # ramp start [s]
    t1: float     # ramp end [s]
    sign: float   # +1 accelerating, −1 decelerating, 0 no ramp
    accel: float  # ramp rate magnitude a [m/s²]


SPEED_PROFILE_TYPE = numba.typeof(SpeedProfileConstants(0.0, 0.0, 0.0, 0.0, 0.0, 0.0))
"""numba type of :class:`SpeedProfileConstants` (for explicit kernel signatures)."""


@numba.njit(numba.types.UniTuple(_F8, 2)(_F8, SPEED_PROFILE_TYPE), cache=True)
def speed_profile_ref(t_s: float, sp: SpeedProfileConstants) -> tuple[float, float]:
    """(v_ref, a_ref) of the hold–ramp–hold profile of :class:`SpeedProfile` at time ``t_s``: v0
    for t ≤ t0, v0 + sign·a (t − t0) inside the ramp, v1 for t ≥ t1; a_ref = sign·a strictly inside
    the ramp, 0 outside. The one implementation of the law: ``SpeedProfile.v_ref`` / ``a_ref`` and
    the compiled driver kernel both call it."""
    v0, v1, t0, t1, sign, accel = sp
    if t_s <= t0:
        v = v0
    elif t_s >= t1:
        v = v1
    else:
        v = v0 + sign * accel * (t_s - t0)
    a = sign * accel if t0 < t_s < t1 else 0.0
    return v, a


class SpeedProfile:
    """Reference speed v_ref(t) [m/s] and acceleration a_ref(t) [m/s²] of a scenario."""

    def __init__(self, params: SpeedProfileParams):
        self.params = params
        self.v0 = params.initial_kmh / 3.6
        self.v1 = params.target_kmh / 3.6
        self.t0 = float(params.start_time_s)
        dv = self.v1 - self.v0
        if abs(dv) < 1e-12:
            self.sign, self.accel, self.t1 = 0.0, 0.0, self.t0
        elif params.accel_mps2 <= 0.0:
            raise ValueError(f"speed profile {params.initial_kmh} -> {params.target_kmh} km/h needs "
                             "accel_mps2 > 0")
        else:
            self.sign = math.copysign(1.0, dv)
            self.accel = float(params.accel_mps2)
            self.t1 = self.t0 + abs(dv) / self.accel
        # stations at the ramp start and end (s = 0 at t = 0)
        self.s0 = self.v0 * self.t0
        self.s1 = self.s0 + 0.5 * (self.v0 + self.v1) * (self.t1 - self.t0)
        self.constants = SpeedProfileConstants(float(self.v0), float(self.v1), self.t0,
                                               float(self.t1), float(self.sign), float(self.accel))
        """The profile as the compiled kernels read it (:class:`SpeedProfileConstants`)."""

    @property
    def max_speed_mps(self) -> float:
        return max(self.v0, self.v1)

    @property
    def ramp_end_s(self) -> float:
        """Time at which v_ref reaches the target [s]."""
        return self.t1

    def v_ref(self, t_s: float) -> float:
        return speed_profile_ref(t_s, self.constants)[0]

    def a_ref(self, t_s: float) -> float:
        return speed_profile_ref(t_s, self.constants)[1]

    def station_at(self, t_s: float) -> float:
        """Distance covered by v_ref from t = 0 to t_s [m]."""
        if t_s <= self.t0:
            return self.v0 * t_s
        if t_s >= self.t1:
            return self.s1 + self.v1 * (t_s - self.t1)
        dt = t_s - self.t0
        return self.s0 + self.v0 * dt + 0.5 * self.sign * self.accel * dt * dt

    def v_at_station(self, s_m):
        """v_ref at the station reached by v_ref (vectorised over ``s_m``) [m/s]:
        v² = v0² + 2 a_signed (s − s_0) inside the ramp."""
        s = np.asarray(s_m, dtype=float)
        v = np.where(s <= self.s0, self.v0, self.v1)
        if self.t1 > self.t0:
            inside = (s > self.s0) & (s < self.s1)
            v2 = self.v0 ** 2 + 2.0 * self.sign * self.accel * (s - self.s0)
            v = np.where(inside, np.sqrt(np.maximum(v2, 0.0)), v)
        return float(v) if v.ndim == 0 else v

    def duration_to_station(self, s_m: float) -> float:
        """Time v_ref needs to cover ``s_m`` [s]."""
        if s_m <= self.s0:
            return s_m / self.v0
        if s_m >= self.s1:
            return self.t1 + (s_m - self.s1) / self.v1
        v = float(self.v_at_station(s_m))
        return self.t0 + abs(v - self.v0) / self.accel
