"""An independent reading of FMVSS No. 126 S7.11 and S5.2, written from the regulation's text
alone (it imports nothing of hubev_gym): the yardstick tests/test_esc_processing.py holds the
package's chain (hubev_gym.families.esc) to.

Input: one run's samples at a constant interval dt: time [s], handwheel angle [deg], yaw rate
[deg/s], lateral acceleration [g], as a test logger records them, and which way the first steer
went. Output: BOS, COS, the peak, the two yaw-rate ratios and the lateral displacement [m].

S7.11.1-S7.11.3: a 12-pole phaseless Butterworth filter (a 6th-order design applied forwards
and backwards, transfer-function form here), 10 Hz on the handwheel angle, 6 Hz on yaw rate and
lateral acceleration. S7.11.4: handwheel rate by central differences, then a 0.1 s running
average. S7.11.5: zeroing range = the 1.0 s before the first instant the rate exceeds 75 deg/s
and stays above it for 200 ms; each channel minus its mean there. S7.11.6: BOS, the first
instant after that the angle reaches 5° in the first steer's direction (interpolated).
S7.11.7: COS, the angle's return to zero after the dwell (interpolated). S7.11.8: the first
local yaw-rate peak produced by the handwheel's reversal; yaw rate at COS + 1.000 s and + 1.750 s
(interpolated). S7.11.9: velocity by integrating a_y, zeroed at BOS; displacement by integrating
that, zeroed at BOS; at BOS + 1.07 s (interpolated). S5.2.1 / S5.2.2: ratio ≤ 0.35 / 0.20.
S5.2.3: displacement ≥ 1.83 m (from 5A on).
"""

from __future__ import annotations

import numpy as np
from scipy import integrate, signal

G = 9.80665


def _filter(x, fc, fs):
    b, a = signal.butter(6, fc / (fs / 2.0))
    return signal.filtfilt(b, a, x, padtype="odd", padlen=21)


def _first_crossing(t, x, level, after_t, upwards=True):
    for i in range(len(t) - 1):
        if t[i] < after_t:
            continue
        lo, hi = (x[i], x[i + 1]) if upwards else (-x[i], -x[i + 1])
        lv = level if upwards else -level
        if lo < lv <= hi:
            return t[i] + (lv - lo) / (hi - lo) * (t[i + 1] - t[i])
    return None


def sine_with_dwell(t, handwheel_deg, yaw_rate_deg_s, ay_g, first_steer="left"):
    """The S7.11 / S5.2 quantities of one run (module docstring); ``first_steer`` 'left'
    (counter-clockwise, positive angle) or 'right'."""
    t = np.asarray(t, float)
    s = 1.0 if first_steer == "left" else -1.0
    fs = 1.0 / (t[1] - t[0])
    sw = _filter(s * np.asarray(handwheel_deg, float), 10.0, fs)
    r = _filter(s * np.asarray(yaw_rate_deg_s, float), 6.0, fs)
    ay = _filter(s * np.asarray(ay_g, float) * G, 6.0, fs)
    rate = np.gradient(sw, t)
    n_avg = int(round(0.1 * fs))
    rate = np.array([rate[max(0, i - n_avg // 2): i - n_avg // 2 + n_avg].mean() for i in range(len(t))])
    n_hold = int(round(0.2 * fs))
    t_end = None
    for i in range(1, len(t)):
        if abs(rate[i]) > 75.0 and abs(rate[i - 1]) <= 75.0 and np.all(np.abs(rate[i:i + n_hold]) > 75.0):
            t_end = t[i]
            break
    window = (t >= t_end - 1.0 - 1e-9) & (t < t_end)
    sw, r, ay = sw - sw[window].mean(), r - r[window].mean(), ay - ay[window].mean()
    bos = _first_crossing(t, sw, 5.0, t_end)
    reversal = _first_crossing(t, sw, 0.0, bos, upwards=False)
    # the dwell's extreme, then the angle's way back up to zero
    after = t >= reversal
    dwell_t = t[after][np.argmin(sw[after])]
    cos = _first_crossing(t, sw, 0.0, dwell_t)
    second = -r  # the second steer's direction positive
    peak = peak_t = None
    for i in range(1, len(t) - 1):
        if t[i] > reversal and second[i] > 0 and second[i - 1] <= second[i] > second[i + 1]:
            peak, peak_t = second[i], t[i]
            break
    ratio_1 = -np.interp(cos + 1.0, t, r) / peak
    ratio_175 = -np.interp(cos + 1.75, t, r) / peak
    vy = integrate.cumulative_trapezoid(ay, t, initial=0.0)
    vy = vy - np.interp(bos, t, vy)
    y = integrate.cumulative_trapezoid(vy, t, initial=0.0)
    y = y - np.interp(bos, t, y)
    lateral = float(np.interp(bos + 1.07, t, y))
    return {"bos_s": bos, "cos_s": cos, "zeroing_end_s": t_end, "peak_deg_s": peak, "peak_time_s": peak_t,
            "ratio_1s": float(ratio_1), "ratio_1_75s": float(ratio_175), "lateral_displacement_m": lateral,
            "pass_ratios": bool(ratio_1 <= 0.35 and ratio_175 <= 0.20)}
