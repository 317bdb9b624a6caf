"""The sine-with-dwell performance criteria (FMVSS No. 126 S5.2; UN R140 Annex 3) and a graded score.

The channels of every control step (handwheel angle, yaw rate, lateral acceleration at the CG)
are processed by S7.11 (:mod:`hubev_gym.families.esc.processing`: the 10 Hz / 6 Hz phaseless
Butterworth filters, zeroing over the 1.0 s zeroing range, BOS at the filtered angle's 5°
crossing, COS at its zero crossing after the dwell), then, with T_0 = COS and ψ̇_peak the first
local peak of yaw rate produced by the handwheel's reversal (S7.11.8):

- S5.2.1: ψ̇(T_0 + 1.00 s) / ψ̇_peak ≤ 0.35 (``esc_yaw_ratio_1s``);
- S5.2.2: ψ̇(T_0 + 1.75 s) / ψ̇_peak ≤ 0.20 (``esc_yaw_ratio_1_75s``);
- S5.2.3: the lateral displacement of the CG from its initial straight path at BOS + 1.07 s,
  the double integral of a_y from BOS (S7.11.9), is at least 1.83 m (GVWR ≤ 3,500 kg; the car
  is 1,580 kg) in runs of 5A and above (``esc_lateral_displacement_m``, positive towards the
  first steer).

The ratios are signed (ψ̇ in the second steer's direction positive) and the limits are the
standard's signed ones: a yaw rate that has swung back past zero (a negative ratio) passes.
The measuring instants come from the processed data (``esc_bos_s``, ``esc_cos_s``); the
program's nominal start and end are ``esc_program_bos_s`` and ``esc_program_cos_s``.

**Graded score** (larger is better; the limit's units): ``esc_margin_yaw_ratio_1s`` = 0.35 −
ratio, ``esc_margin_yaw_ratio_1_75s`` = 0.20 − ratio [-], ``esc_margin_lateral_displacement_m``
= displacement − 1.83 m (reported at every amplitude; a limit from 5A). ``esc_score`` = the
smallest margin as a fraction of its limit, over the limits that apply; a ratio margin counts
at most 1 (a yaw rate swung back further than zero is not more stable). ``esc_score`` > 0 ⇔
every limit met (when measured); two passing runs rank by how far their nearest limit is.

**A run that ends before a measuring time** (spin-out, off road, a time limit) fails that
criterion: the ratio is reported as :data:`NOT_REACHED_RATIO` (1.0, i.e. 100 % of ψ̇_peak,
failing both limits), the displacement as 0.0 m, and ``esc_measured`` is False; likewise a run
whose yaw rate never peaks in the second steer's direction gets ratio 1.0. All metrics stay finite.
"""

from __future__ import annotations

import math

import numpy as np

from hubev_gym.config import Setup
from hubev_gym.criteria import LoopView
from hubev_gym.families.esc.processing import LATERAL_DISPLACEMENT_TIME_S, process
from hubev_gym.maneuvers.steering import SteeringProgram

YAW_RATIO_LIMIT_1S = 0.35       # S5.2.1
YAW_RATIO_LIMIT_1_75S = 0.20    # S5.2.2
LATERAL_DISPLACEMENT_MIN_M = 1.83  # S5.2.3, GVWR <= 3,500 kg
LATERAL_DISPLACEMENT_MIN_FACTOR = 5.0  # S5.2.3: applies to amplitudes of 5A and greater
NOT_REACHED_RATIO = 1.0

METRICS = ("esc_bos_s", "esc_cos_s", "esc_program_bos_s", "esc_program_cos_s", "esc_amplitude_deg",
           "esc_amplitude_factor", "esc_yaw_rate_peak_radps", "esc_yaw_rate_peak_time_s", "esc_yaw_ratio_1s",
           "esc_yaw_ratio_1_75s", "esc_lateral_displacement_m", "esc_lateral_displacement_applies",
           "esc_measured", "esc_pass", "esc_margin_yaw_ratio_1s", "esc_margin_yaw_ratio_1_75s",
           "esc_margin_lateral_displacement_m", "esc_score")


def _finite(x: float, default: float = 0.0) -> float:
    return float(x) if math.isfinite(x) else default


def score(ratio_1s: float, ratio_1_75s: float, lateral_m: float, applies: bool) -> dict:
    """The graded metrics (module docstring) of one run's criteria values."""
    m1, m2 = YAW_RATIO_LIMIT_1S - ratio_1s, YAW_RATIO_LIMIT_1_75S - ratio_1_75s
    ml = lateral_m - LATERAL_DISPLACEMENT_MIN_M
    parts = [min(1.0, m1 / YAW_RATIO_LIMIT_1S), min(1.0, m2 / YAW_RATIO_LIMIT_1_75S)]
    if applies:
        parts.append(ml / LATERAL_DISPLACEMENT_MIN_M)
    return {"esc_margin_yaw_ratio_1s": m1, "esc_margin_yaw_ratio_1_75s": m2,
            "esc_margin_lateral_displacement_m": ml, "esc_score": min(parts)}


def evaluate_trace(t: np.ndarray, handwheel_rad: np.ndarray, yaw_rate: np.ndarray, ay: np.ndarray,
                   program: SteeringProgram) -> dict:
    """The criteria (module docstring) of a trace: time [s], handwheel angle [rad], yaw rate
    [rad/s] and the CG's lateral acceleration [m/s²] (ISO 8855 signs), sampled at a constant
    interval up to where the run ended."""
    t = np.asarray(t, float)
    end = float(t[-1]) if t.size else -math.inf
    run = process(t, handwheel_rad, yaw_rate, ay, program.sign)
    cos, peak = run.cos_s, run.peak_radps
    ratios = []
    for after in (1.0, 1.75):
        if not math.isfinite(cos) or end + 1e-9 < cos + after or peak <= 0.0:
            ratios.append(NOT_REACHED_RATIO)
        else:
            ratios.append(-float(np.interp(cos + after, run.t, run.yaw_rate)) / peak)
    lat_reached = math.isfinite(run.bos_s) and end + 1e-9 >= run.bos_s + LATERAL_DISPLACEMENT_TIME_S
    lat = run.lateral_displacement_m if lat_reached else 0.0
    factor = program.params.amplitude_factor
    applies = factor >= LATERAL_DISPLACEMENT_MIN_FACTOR - 1e-9
    measured = bool(lat_reached and math.isfinite(cos) and end + 1e-9 >= cos + 1.75 and peak > 0.0)
    ok = (measured and ratios[0] <= YAW_RATIO_LIMIT_1S and ratios[1] <= YAW_RATIO_LIMIT_1_75S
          and (not applies or lat >= LATERAL_DISPLACEMENT_MIN_M))
    return {"esc_bos_s": _finite(run.bos_s), "esc_cos_s": _finite(cos),
            "esc_program_bos_s": program.bos_s, "esc_program_cos_s": program.cos_s,
            "esc_amplitude_deg": math.degrees(program.amplitude_rad), "esc_amplitude_factor": factor,
            "esc_yaw_rate_peak_radps": peak, "esc_yaw_rate_peak_time_s": _finite(run.peak_time_s),
            "esc_yaw_ratio_1s": ratios[0], "esc_yaw_ratio_1_75s": ratios[1],
            "esc_lateral_displacement_m": lat, "esc_lateral_displacement_applies": applies,
            "esc_measured": measured, "esc_pass": bool(ok), **score(ratios[0], ratios[1], lat, applies)}


class SineWithDwellCriteria:
    """The family ``sine_with_dwell``'s criteria (:mod:`hubev_gym.criteria`): records time, the
    handwheel angle, yaw rate and the CG's lateral acceleration every control step and evaluates
    them at the end (:func:`evaluate_trace`). The handwheel channel is the program's angle at the
    sample instant (a steering robot's measured angle = its command; the plant holds the road-wheel
    angle over the control step from there). :meth:`record` is the seam a test feeds a hand-built
    trace through."""

    names = METRICS
    directions = {"esc_score": "higher", "esc_margin_yaw_ratio_1s": "higher",
                  "esc_margin_yaw_ratio_1_75s": "higher", "esc_margin_lateral_displacement_m": "higher"}
    """Which way each graded metric is better (:func:`hubev_gym.criteria.score_directions`)."""

    def __init__(self, setup: Setup, program: SteeringProgram | None = None):
        self.setup = setup
        self.program = program
        self._rows: list[tuple[float, float, float, float]] = []

    def reset(self, loop: LoopView) -> None:
        self.program = loop.steering
        self._rows = []
        self.update(loop)

    def update(self, loop: LoopView) -> None:
        body = loop.plant.body_state()
        t = loop.plant.time_s
        self.record(t, self.program.handwheel_rad(t), body.yaw_rate_radps, body.ay_mps2)

    def record(self, t_s: float, handwheel_rad: float, yaw_rate_radps: float, ay_mps2: float) -> None:
        self._rows.append((float(t_s), float(handwheel_rad), float(yaw_rate_radps), float(ay_mps2)))

    def result(self) -> dict:
        rows = np.array(self._rows, float).reshape(-1, 4)
        return evaluate_trace(rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3], self.program)
