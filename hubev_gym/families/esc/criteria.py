"""The sine-with-dwell performance criteria (FMVSS No. 126 S5.2, S5.3; UN R140 Annex 3).

With T_0 the completion of steer (COS) and ψ̇_peak "the first local peak value of yaw rate
recorded after the steering wheel angle changes sign (between first and second peaks)":

- S5.2.1: ψ̇(T_0 + 1.00 s) ≤ 35 % of ψ̇_peak (``esc_yaw_ratio_1s``);
- S5.2.2: ψ̇(T_0 + 1.75 s) ≤ 20 % of ψ̇_peak (``esc_yaw_ratio_1_75s``);
- S5.3: the lateral displacement of the CG from its initial straight path at BOS + 1.07 s is at
  least 1.83 m (vehicles of GVWR ≤ 3,500 kg; the car is 1,580 kg) for amplitudes of 5A and above;
  it is the double integral over time of the lateral acceleration at the CG from BOS (S5.3.1),
  ``esc_lateral_displacement_m``, positive towards the first steer.

Reading of ψ̇_peak: the handwheel changes sign at BOS + 1/(2f); ψ̇_peak is the yaw rate, in the
direction of the second steer, at its first local maximum after that instant, i.e. the peak the
second (dwelled) steer builds (between the first and the second handwheel peak the yaw rate
still carries the first steer and turns; its peak in the second steer's direction follows). A
sample counts as the local peak when no sample within the next :data:`PEAK_WINDOW_S` exceeds it
(the standard filters yaw rate at 6 Hz; the plant's trace is unfiltered). The ratios are
reported signed (negative: the yaw rate has swung back past zero, towards the first steer) and
the limits apply to their magnitude: "must not exceed 35 percent" read as |ψ̇| — a car that
swings back harder than the limit, or spins the other way, is not stable either.

Yaw rates at the measuring times are linearly interpolated between control steps; the double
integral is the trapezoid rule on the control-step samples from BOS (a_y interpolated there).

**A run that ends before a measuring time** (spin-out, off road) fails that criterion: the
ratio is reported as :data:`NOT_REACHED_RATIO` (1.0, i.e. 100 % of ψ̇_peak, failing both
limits), the displacement as 0.0 m, and ``esc_measured`` is False; likewise a run whose yaw rate
never peaks in the second steer's direction gets ratio 1.0. All metrics stay finite.
"""

from __future__ import annotations

import math

import numpy as np

from hubev_gym.config import Setup
from hubev_gym.criteria import LoopView
from hubev_gym.maneuvers.steering import SteeringProgram

YAW_RATIO_LIMIT_1S = 0.35       # S5.2.1
YAW_RATIO_LIMIT_1_75S = 0.20    # S5.2.2
LATERAL_DISPLACEMENT_MIN_M = 1.83  # S5.3, GVWR <= 3,500 kg
LATERAL_DISPLACEMENT_TIME_S = 1.07  # S5.3: after BOS
LATERAL_DISPLACEMENT_MIN_FACTOR = 5.0  # S5.3: applies to amplitudes of 5A and greater
PEAK_WINDOW_S = 0.1
NOT_REACHED_RATIO = 1.0

METRICS = ("esc_bos_s", "esc_cos_s", "esc_amplitude_deg", "esc_amplitude_factor",
           "esc_yaw_rate_peak_radps", "esc_yaw_rate_peak_time_s", "esc_yaw_ratio_1s", "esc_yaw_ratio_1_75s",
           "esc_lateral_displacement_m",
           "esc_lateral_displacement_applies", "esc_measured", "esc_pass")


def _interp(t: np.ndarray, y: np.ndarray, at: float) -> float:
    return float(np.interp(at, t, y))


def yaw_rate_peak(t: np.ndarray, yaw_rate: np.ndarray, program: SteeringProgram) -> tuple[float, float]:
    """(ψ̇_peak [rad/s] in the second steer's direction, its time [s]) by the module's reading;
    (0, nan) when the yaw rate never turns to the second steer's direction."""
    y = -program.sign * yaw_rate  # the second steer's direction positive
    after = np.flatnonzero((t > program.sign_change_s) & (y > 0.0))
    if after.size == 0:
        return 0.0, math.nan
    dt = float(np.median(np.diff(t))) if t.size > 1 else PEAK_WINDOW_S
    w = max(1, int(round(PEAK_WINDOW_S / dt)))
    for k in after:
        if k + 1 < y.size and y[k] >= y[k - 1] and y[k] >= np.max(y[k + 1:k + 1 + w]):
            return float(y[k]), float(t[k])
    k = int(after[np.argmax(y[after])])  # no peak before the run ended: the largest value seen
    return float(y[k]), float(t[k])


def lateral_displacement_m(t: np.ndarray, ay: np.ndarray, bos_s: float, at_s: float) -> float:
    """∬ a_y dt dt from ``bos_s`` to ``at_s`` (trapezoid rule on the samples, S5.3.1)."""
    inside = (t > bos_s) & (t < at_s)
    ts = np.concatenate(([bos_s], t[inside], [at_s]))
    a = np.concatenate(([_interp(t, ay, bos_s)], ay[inside], [_interp(t, ay, at_s)]))
    dt = np.diff(ts)
    v = np.concatenate(([0.0], np.cumsum(0.5 * (a[1:] + a[:-1]) * dt)))
    return float(np.sum(0.5 * (v[1:] + v[:-1]) * dt))


def evaluate_trace(t: np.ndarray, yaw_rate: np.ndarray, ay: np.ndarray, program: SteeringProgram) -> dict:
    """The criteria (module docstring) of a trace: time [s], yaw rate [rad/s] and the CG's lateral
    acceleration [m/s²] (ISO 8855 signs), recorded up to where the run ended."""
    t, yaw_rate, ay = (np.asarray(x, float) for x in (t, yaw_rate, ay))
    end = float(t[-1]) if t.size else -math.inf
    peak, peak_t = yaw_rate_peak(t, yaw_rate, program) if t.size > 1 else (0.0, math.nan)
    cos = program.cos_s
    ratios = []
    for dt_after in (1.0, 1.75):
        at = cos + dt_after
        if end + 1e-9 < at or peak <= 0.0:
            ratios.append(NOT_REACHED_RATIO)
        else:
            ratios.append(-program.sign * _interp(t, yaw_rate, at) / peak)
    at_lat = program.bos_s + LATERAL_DISPLACEMENT_TIME_S
    lat_reached = end + 1e-9 >= at_lat
    lat = program.sign * lateral_displacement_m(t, ay, program.bos_s, at_lat) if lat_reached else 0.0
    factor = program.params.amplitude_factor
    applies = factor >= LATERAL_DISPLACEMENT_MIN_FACTOR - 1e-9
    measured = bool(lat_reached and end + 1e-9 >= cos + 1.75 and peak > 0.0)
    ok = (measured and abs(ratios[0]) <= YAW_RATIO_LIMIT_1S and abs(ratios[1]) <= YAW_RATIO_LIMIT_1_75S
          and (not applies or lat >= LATERAL_DISPLACEMENT_MIN_M))
    return {"esc_bos_s": program.bos_s, "esc_cos_s": cos,
            "esc_amplitude_deg": math.degrees(program.amplitude_rad), "esc_amplitude_factor": factor,
            "esc_yaw_rate_peak_radps": peak,
            "esc_yaw_rate_peak_time_s": 0.0 if math.isnan(peak_t) else peak_t,
            "esc_yaw_ratio_1s": ratios[0], "esc_yaw_ratio_1_75s": ratios[1],
            "esc_lateral_displacement_m": lat, "esc_lateral_displacement_applies": applies,
            "esc_measured": measured, "esc_pass": bool(ok)}


class SineWithDwellCriteria:
    """The family ``sine_with_dwell``'s criteria (:mod:`hubev_gym.criteria`): records time, yaw
    rate and the CG's lateral acceleration every control step and evaluates them at the end
    (:func:`evaluate_trace`). :meth:`record` is the seam a test feeds a hand-built trace through."""

    names = METRICS

    def __init__(self, setup: Setup, program: SteeringProgram | None = None):
        self.setup = setup
        self.program = program
        self._rows: list[tuple[float, float, float]] = []

    def reset(self, loop: LoopView) -> None:
        self.program = loop.steering
        self._rows = []
        self.update(loop)

    def update(self, loop: LoopView) -> None:
        body = loop.plant.body_state()
        self.record(loop.plant.time_s, body.yaw_rate_radps, body.ay_mps2)

    def record(self, t_s: float, yaw_rate_radps: float, ay_mps2: float) -> None:
        self._rows.append((float(t_s), float(yaw_rate_radps), float(ay_mps2)))

    def result(self) -> dict:
        rows = np.array(self._rows, float).reshape(-1, 3)
        return evaluate_trace(rows[:, 0], rows[:, 1], rows[:, 2], self.program)
