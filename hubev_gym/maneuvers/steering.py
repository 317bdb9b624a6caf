"""Open-loop handwheel programs: the sine with dwell of the ESC test and the slowly increasing steer.

FMVSS No. 126 (49 CFR 571.126) and UN R140 Annex 3 test an ESC system with open-loop steering
at 80 km/h:

- **Slowly increasing steer** (S7.6): the handwheel turns at 13.5 deg/s from zero; the angle
  that gives 0.3 g of lateral acceleration is the test's unit angle A (found on the plant by
  :func:`hubev_gym.families.esc.sis.reference_angle_deg`). :class:`SteeringProgram` of kind ``ramp``.
- **Sine with dwell** (S7.9): δ_sw(t) = A_sw sin(2π f t), f = 0.7 Hz, up to the second peak at
  t = 3/(4f), held there for the dwell (500 ms), then the last quarter of the sine back to zero.
  The beginning of steer (BOS) is the program's start; the completion of steer (COS, S7.11's
  T_0 of the yaw-rate criteria) is 1/f + dwell after BOS. The amplitudes run from 1.5A in steps
  of 0.5A (S7.9.4, :func:`amplitude_series`).

The program's BOS is the start of the commanded waveform and its COS = BOS + 1/f + dwell the
waveform's own zero. The criteria do not use these: they find BOS and COS in the processed
measurements as the standard does (S7.11.6: the filtered, zeroed handwheel angle's first 5°
crossing in the first steer's direction, 38 ms after the waveform's start at 1.5A = 30°; S7.11.7:
the filtered angle's return to zero, ~14 ms after the waveform's; :mod:`hubev_gym.families.esc.processing`).

Angles are radians inside (degrees only in :class:`~hubev_gym.config.scenario.SteeringParams` and the
series' output, with the unit in the name); ``left`` steers counter-clockwise first, δ > 0 by
ISO 8855. The closed loop applies ``road_wheel_rad(t)`` = handwheel / steering ratio at the start
of each control step (held over the step, like the driver's δ).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from hubev_gym import detmath
from hubev_gym.config import ConfigError, SteeringParams

FINAL_AMPLITUDE_MIN_DEG = 270.0
"""S7.9.4: the final run's amplitude is at least 270° ..."""
AMPLITUDE_CAP_DEG = 300.0
"""... and at most 300° (when 6.5A, or any 0.5A step up to it, exceeds 300°)."""


@dataclass(frozen=True)
class SteeringProgram:
    """A handwheel program of :class:`~hubev_gym.config.scenario.SteeringParams` with A resolved.

    ``reference_angle_rad`` is A (the 0.3 g handwheel angle; unused by a ramp). Times in s from
    the episode start; angles in rad.
    """

    params: SteeringParams
    reference_angle_rad: float = 0.0

    def __post_init__(self) -> None:
        if self.params.kind == "sine_with_dwell" and not self.reference_angle_rad > 0:
            raise ConfigError(f"steering: the sine with dwell needs A > 0, got "
                              f"{self.reference_angle_rad} rad")

    # ------------------------------------------------------------------------ timing
    @property
    def sign(self) -> float:
        """+1 for a left (counter-clockwise) first steer, −1 for right."""
        return 1.0 if self.params.direction == "left" else -1.0

    @property
    def amplitude_rad(self) -> float:
        """Handwheel amplitude A_sw = amplitude_factor × A [rad] (sine with dwell)."""
        return self.params.amplitude_factor * self.reference_angle_rad

    @property
    def bos_s(self) -> float:
        """Beginning of steer."""
        return self.params.start_time_s

    @property
    def sign_change_s(self) -> float:
        """The handwheel angle changes sign: BOS + 1/(2f)."""
        return self.bos_s + 0.5 / self.params.frequency_hz

    @property
    def second_peak_s(self) -> float:
        """Start of the dwell at the second peak: BOS + 3/(4f)."""
        return self.bos_s + 0.75 / self.params.frequency_hz

    @property
    def cos_s(self) -> float:
        """Completion of steer: BOS + 1/f + dwell."""
        return self.bos_s + 1.0 / self.params.frequency_hz + self.params.dwell_s

    @property
    def end_time_s(self) -> float:
        """When the episode ends (completed): COS + ``run_after_completion_s`` for the sine with
        dwell; ``inf`` for a ramp (the path or the time limit ends it)."""
        if self.params.kind == "sine_with_dwell":
            return self.cos_s + self.params.run_after_completion_s
        return math.inf

    # ------------------------------------------------------------------------ angles
    def handwheel_rad(self, t_s: float) -> float:
        """The handwheel angle δ_sw(t) [rad] (module docstring)."""
        p = self.params
        tau = t_s - p.start_time_s
        if tau <= 0.0:
            return 0.0
        if p.kind == "ramp":
            angle = math.radians(p.ramp_rate_deg_per_s) * tau
            if p.hold_angle_deg is not None:
                angle = min(angle, math.radians(p.hold_angle_deg))
            return self.sign * angle
        w = 2.0 * math.pi * p.frequency_hz
        peak2 = 0.75 / p.frequency_hz
        if tau < peak2:
            return self.sign * self.amplitude_rad * detmath.sin(w * tau)
        if tau < peak2 + p.dwell_s:
            return -self.sign * self.amplitude_rad
        if tau < 1.0 / p.frequency_hz + p.dwell_s:
            return self.sign * self.amplitude_rad * detmath.sin(w * (tau - p.dwell_s))
        return 0.0

    def road_wheel_rad(self, t_s: float) -> float:
        """Front road-wheel angle δ_f = δ_sw / steering ratio [rad]."""
        return self.handwheel_rad(t_s) / self.params.steering_ratio


def amplitude_series(reference_angle_deg: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The sine-with-dwell amplitudes of one series (FMVSS No. 126 S7.9.4): (factors of A,
    handwheel amplitudes [deg]).

    From 1.5A in steps of 0.5A; the final run is the greater of 6.5A and 270°, provided 6.5A is at
    most 300°; if any 0.5A step up to 6.5A is greater than 300°, the final run is 300°. So for
    A ≤ 41.5° the 0.5A steps continue past 6.5A up to 270°, and the last run is 270° exactly.
    """
    a = float(reference_angle_deg)
    if not (math.isfinite(a) and a > 0):
        raise ConfigError(f"reference_angle_deg = {reference_angle_deg!r}: must be a finite angle > 0")
    final = AMPLITUDE_CAP_DEG if 6.5 * a > AMPLITUDE_CAP_DEG else max(6.5 * a, FINAL_AMPLITUDE_MIN_DEG)
    factors = []
    k = 1.5
    while k * a < final - 1e-9:
        factors.append(k)
        k += 0.5
    factors.append(final / a)
    return tuple(factors), tuple(f * a for f in factors)
