"""FMVSS No. 126 S7.11 post data processing of one sine-with-dwell run.

The channels are the ones the standard measures, sampled at a constant interval (the control
step): handwheel angle δ_sw [deg], yaw rate ψ̇ [rad/s] and lateral acceleration a_y at the CG
[m/s²], ISO 8855 signs. In the order of S7.11:

- S7.11.1: δ_sw is filtered with a 12-pole phaseless Butterworth filter, cut-off 10 Hz;
- S7.11.2: ψ̇ likewise, cut-off 6 Hz;
- S7.11.3: a_y likewise, cut-off 6 Hz ("corrected" to the CG for roll and sensor position: the
  plant has no roll and its a_y is the CG's, so it is used as is);
  "12-pole phaseless" is read as a 6th-order low-pass run forwards and backwards
  (``scipy.signal.butter`` + ``sosfiltfilt``): 12 poles in all, zero phase;
- S7.11.4: the handwheel rate is the derivative of the filtered δ_sw, smoothed by a 0.1 s
  moving average;
- S7.11.5: every channel is zeroed by its mean over the "zeroing range", the 1.0 s before the
  first instant the handwheel rate exceeds 75 deg/s and stays above it for at least 200 ms
  (S7.11.5.1, S7.11.5.2); the range is clipped at the record's start (the scenario runs 0.5 s
  straight before the steer: the plant has no sensor offsets, so zeroing removes only the
  coasting's residual values);
- S7.11.6: BOS is the first instant after the zeroing range's end at which the filtered, zeroed
  δ_sw reaches 5° in the direction of the first steer, interpolated;
- S7.11.7: COS is the instant the filtered δ_sw returns to zero at the end of the manoeuvre
  (read here: the first upward zero crossing, in the first steer's sign, after the dwell's
  extreme), interpolated;
- S7.11.8: ψ̇_peak is the first local peak of the filtered yaw rate produced by the reversal of
  the handwheel (the first local maximum in the second steer's direction after the filtered
  δ_sw changes sign); ψ̇ at COS + 1.000 s and COS + 1.750 s by interpolation;
- S7.11.9: lateral velocity = ∫ a_y dt (filtered, zeroed), zeroed at BOS; lateral displacement
  = ∫ v_y dt, zeroed at BOS; its value at BOS + 1.07 s by interpolation (trapezoid rule).

The criteria these feed are S5.2.1 (ψ̇(COS + 1 s) ≤ 35 % of ψ̇_peak), S5.2.2 (ψ̇(COS + 1.75 s)
≤ 20 %) and S5.2.3 (the lateral displacement at BOS + 1.07 s ≥ 1.83 m, GVWR ≤ 3,500 kg, from
5A): :mod:`hubev_gym.families.esc.criteria`. SciPy is imported by :func:`process` only.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

FILTER_ORDER = 6                 # 6 poles forwards + 6 backwards = the standard's 12-pole phaseless
STEERING_CUTOFF_HZ = 10.0        # S7.11.1
YAW_RATE_CUTOFF_HZ = 6.0         # S7.11.2
LATERAL_ACCEL_CUTOFF_HZ = 6.0    # S7.11.3
RATE_AVERAGE_S = 0.1             # S7.11.4
ZEROING_RATE_DEG_PER_S = 75.0    # S7.11.5.1
ZEROING_RATE_HOLD_S = 0.2        # S7.11.5.1
ZEROING_RANGE_S = 1.0            # S7.11.5.2
BOS_ANGLE_DEG = 5.0              # S7.11.6
LATERAL_DISPLACEMENT_TIME_S = 1.07  # S5.2.3: after BOS
MIN_SAMPLES = 40                 # fewer (a run that ended at once): nothing is measured


class ProcessedRun(NamedTuple):
    """The S7.11 quantities of one run (nan where the run did not get there). Angles and rates
    are signed with the first steer positive (``sign`` · ISO 8855); the yaw-rate peak is in the
    second steer's direction, positive."""

    t: np.ndarray
    handwheel_deg: np.ndarray    # filtered, zeroed, first steer positive
    yaw_rate: np.ndarray         # filtered, zeroed [rad/s], first steer positive
    ay: np.ndarray               # filtered, zeroed [m/s²], first steer positive
    zeroing_end_s: float
    bos_s: float
    sign_change_s: float
    cos_s: float
    peak_radps: float
    peak_time_s: float
    lateral_displacement_m: float  # at BOS + 1.07 s, towards the first steer


def zero_phase_lowpass(x: np.ndarray, cutoff_hz: float, dt_s: float) -> np.ndarray:
    """The standard's 12-pole phaseless Butterworth low-pass of ``x`` sampled every ``dt_s``."""
    from scipy.signal import butter, sosfiltfilt

    sos = butter(FILTER_ORDER, cutoff_hz, fs=1.0 / dt_s, output="sos")
    return sosfiltfilt(sos, x, padlen=min(3 * (2 * len(sos) + 1), x.size - 1))


def _crossing(t: np.ndarray, x: np.ndarray, level: float, start: int, rising: bool) -> float:
    """The first time at or after sample ``start`` that ``x`` crosses ``level`` (upwards when
    ``rising``), linearly interpolated; nan if it never does."""
    d = (x - level) if rising else (level - x)
    k = np.flatnonzero((d[start:-1] < 0.0) & (d[start + 1:] >= 0.0))
    if k.size == 0:
        return math.nan
    i = start + int(k[0])
    return float(t[i] + (t[i + 1] - t[i]) * (-d[i]) / (d[i + 1] - d[i]))


def zeroing_end_index(t: np.ndarray, handwheel_deg: np.ndarray, dt_s: float) -> int:
    """S7.11.4-S7.11.5.1: the first sample at which the averaged handwheel rate exceeds 75 deg/s
    and stays above it for 200 ms (-1: never)."""
    rate = np.gradient(handwheel_deg, dt_s)
    w = max(1, int(round(RATE_AVERAGE_S / dt_s)))
    rate = np.convolve(rate, np.ones(w) / w, mode="same")
    above = np.abs(rate) > ZEROING_RATE_DEG_PER_S
    hold = max(1, int(round(ZEROING_RATE_HOLD_S / dt_s)))
    for k in np.flatnonzero(above[1:] & ~above[:-1]) + 1:
        if k + hold <= above.size and above[k:k + hold].all():
            return int(k)
    return -1


def _yaw_peak(t: np.ndarray, y2: np.ndarray, after_s: float) -> tuple[float, float]:
    """The first local maximum > 0 of ``y2`` (second steer's direction positive) after
    ``after_s``: (value, time); the largest value seen if the run ended before one; (0, nan) if
    the yaw rate never turned."""
    idx = np.flatnonzero((t > after_s) & (y2 > 0.0))
    for k in idx:
        if 0 < k < y2.size - 1 and y2[k] >= y2[k - 1] and y2[k] > y2[k + 1]:
            return float(y2[k]), float(t[k])
    if idx.size == 0:
        return 0.0, math.nan
    k = int(idx[np.argmax(y2[idx])])
    return float(y2[k]), float(t[k])


def _double_integral(t: np.ndarray, ay: np.ndarray, bos_s: float, at_s: float) -> float:
    """S7.11.9: v_y = ∫a_y dt zeroed at BOS, y = ∫v_y dt zeroed at BOS, y(at_s) (trapezoids)."""
    dt = np.diff(t)
    v = np.concatenate(([0.0], np.cumsum(0.5 * (ay[1:] + ay[:-1]) * dt)))
    v = v - np.interp(bos_s, t, v)
    y = np.concatenate(([0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * dt)))
    return float(np.interp(at_s, t, y) - np.interp(bos_s, t, y))


def process(t: np.ndarray, handwheel_rad: np.ndarray, yaw_rate_radps: np.ndarray, ay_mps2: np.ndarray,
            sign: float) -> ProcessedRun:
    """S7.11 on one run's channels (module docstring); ``sign`` +1 for a left first steer."""
    t = np.asarray(t, float)
    nan = math.nan
    if t.size < MIN_SAMPLES:
        z = np.zeros_like(t)
        return ProcessedRun(t, z, z, z, nan, nan, nan, nan, 0.0, nan, 0.0)
    dt = float(np.median(np.diff(t)))
    hw = zero_phase_lowpass(sign * np.degrees(np.asarray(handwheel_rad, float)), STEERING_CUTOFF_HZ, dt)
    yaw = zero_phase_lowpass(sign * np.asarray(yaw_rate_radps, float), YAW_RATE_CUTOFF_HZ, dt)
    ay = zero_phase_lowpass(sign * np.asarray(ay_mps2, float), LATERAL_ACCEL_CUTOFF_HZ, dt)
    k_end = zeroing_end_index(t, hw, dt)
    if k_end < 0:
        return ProcessedRun(t, hw, yaw, ay, nan, nan, nan, nan, 0.0, nan, 0.0)
    zero = (t >= t[k_end] - ZEROING_RANGE_S - 1e-9) & (t < t[k_end])
    if zero.any():
        hw, yaw, ay = (x - x[zero].mean() for x in (hw, yaw, ay))
    bos = _crossing(t, hw, BOS_ANGLE_DEG, k_end, rising=True)
    start = int(np.searchsorted(t, bos)) if math.isfinite(bos) else t.size - 1
    change = _crossing(t, hw, 0.0, start, rising=False)
    cos = peak = nan
    peak_v = 0.0
    lat = 0.0
    if math.isfinite(change):
        k_change = int(np.searchsorted(t, change))
        k_dwell = k_change + int(np.argmin(hw[k_change:]))
        cos = _crossing(t, hw, 0.0, k_dwell, rising=True)
        peak_v, peak = _yaw_peak(t, -yaw, change)
    if math.isfinite(bos) and t[-1] + 1e-9 >= bos + LATERAL_DISPLACEMENT_TIME_S:
        lat = _double_integral(t, ay, bos, bos + LATERAL_DISPLACEMENT_TIME_S)
    return ProcessedRun(t, hw, yaw, ay, float(t[k_end]), bos, change, cos, peak_v, peak, lat)
