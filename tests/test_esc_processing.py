"""The ESC chain (hubev_gym.families.esc) against an independent reading of FMVSS No. 126 S7.11
(tests/esc_reference.py), on a synthetic trace with known answers and on logged runs of the env."""

from __future__ import annotations

import math
import warnings

import esc_reference
import numpy as np
import pytest

import hubev_gym  # noqa: F401  (registers the envs)
from hubev_gym.config import GRAVITY_MPS2, SteeringParams
from hubev_gym.families.esc.criteria import SineWithDwellCriteria
from hubev_gym.maneuvers.steering import SteeringProgram

ENV = "HubEV-ESC-SineWithDwell-v0"
F, DWELL, T0, A_DEG = 0.7, 0.5, 0.5, 20.0
TOL = 0.005  # the agreement: displacement [m] and ratios [-]


def _handwheel_deg(t, amp_deg, s):
    """The S7.9.1 waveform written out: sine to the second peak, 500 ms dwell, last quarter."""
    tau = t - T0
    w = 2 * np.pi * F
    out = np.where(tau < 0.75 / F, amp_deg * np.sin(w * tau), -amp_deg)
    last = (tau >= 0.75 / F + DWELL) & (tau < 1 / F + DWELL)
    out = np.where(last, amp_deg * np.sin(w * (tau - DWELL)), out)
    return s * np.where((tau <= 0) | (tau >= 1 / F + DWELL), 0.0, out)


def _synthetic(factor, tau_s, direction, dt=0.01, end=5.0, a0=8.0):
    """A run with analytic channels: the handwheel program; yaw rate a half-sine lobe in the first
    steer's direction up to the handwheel's sign change t_c, then −P x e^{1−x}, x = (t − t_c)/τ
    (peak P at t_c + τ); a_y = a0 sin(ω(t − T0)) from T0."""
    s = 1.0 if direction == "left" else -1.0
    t = np.arange(0.0, end + 1e-9, dt)
    amp = factor * A_DEG
    tc = T0 + 0.5 / F
    p = 0.5
    x = np.clip((t - tc) / tau_s, 0.0, None)
    lobe = 0.3 * np.sin(np.pi * np.clip(t - T0, 0, None) / (tc - T0))
    yaw = np.where(t <= tc, lobe, -p * x * np.exp(1 - x))
    yaw = np.where(t < T0, 0.0, yaw)
    ay = np.where(t < T0, 0.0, a0 * np.sin(2 * np.pi * F * (t - T0)))
    return t, _handwheel_deg(t, amp, s), s * yaw, s * ay, (tc, tau_s, p, a0, amp)


def _analytic(tc, tau, p, a0, amp, bos=None, cos=None):
    """The known answers of :func:`_synthetic`: BOS where the sine reaches 5°, COS the waveform's
    end (or the given instants), the ratios of x e^{1−x} there, and the double integral of
    a0 sin ωτ from BOS to BOS + 1.07 s."""
    w = 2 * np.pi * F
    bos = T0 + math.asin(5.0 / amp) / w if bos is None else bos
    cos = T0 + 1 / F + DWELL if cos is None else cos

    def ratio(at):
        x = (at - tc) / tau
        return x * math.exp(1 - x)

    tb, t1 = bos - T0, bos + 1.07 - T0
    lateral = a0 / w * ((t1 - tb) * math.cos(w * tb) - (math.sin(w * t1) - math.sin(w * tb)) / w)
    return {"bos_s": bos, "cos_s": cos, "ratio_1s": ratio(cos + 1.0), "ratio_1_75s": ratio(cos + 1.75),
            "lateral_displacement_m": lateral}


def _criteria(t, hw_deg, yaw, ay, factor, direction):
    prog = SteeringProgram(SteeringParams(kind="sine_with_dwell", start_time_s=T0, direction=direction,
                                          amplitude_factor=factor), math.radians(A_DEG))
    crit = SineWithDwellCriteria(None, prog)
    for row in zip(t, np.radians(hw_deg), yaw, ay, strict=True):
        crit.record(*row)
    return crit.result()


@pytest.mark.parametrize(("factor", "tau", "direction"), [(5.0, 0.6, "left"), (5.0, 0.6, "right"),
                                                          (1.5, 0.8, "left"), (6.5, 0.45, "right")])
def test_synthetic_trace_matches_the_analytic_answer_and_the_reference(factor, tau, direction):
    """Both chains find the analytic BOS (the 5° point of the sine) and COS (+ the 10 Hz filter's
    smear of the waveform's corner, < 25 ms), and at those instants the analytic ratios and
    displacement; and they agree with each other to 0.005. The
    signals are at 0.7 Hz and below, where the 6 Hz 12-pole filter passes them unchanged to
    < 0.1 %; the remaining differences are its smoothing of the corners at BOS and t_c."""
    t, hw, yaw, ay, known = _synthetic(factor, tau, direction)
    want = _analytic(*known)
    m = _criteria(t, hw, yaw, ay, factor, direction)
    ref = esc_reference.sine_with_dwell(t, hw, np.degrees(yaw), ay / GRAVITY_MPS2, direction)
    assert m["esc_bos_s"] == pytest.approx(want["bos_s"], abs=0.006)
    assert 0.0 < m["esc_cos_s"] - want["cos_s"] < 0.025
    want = _analytic(*known, bos=m["esc_bos_s"], cos=m["esc_cos_s"])  # the rest at the found instants
    assert m["esc_yaw_ratio_1s"] == pytest.approx(want["ratio_1s"], abs=TOL)
    assert m["esc_yaw_ratio_1_75s"] == pytest.approx(want["ratio_1_75s"], abs=TOL)
    # 1 %: the 6 Hz filter rounds a_y's corner at T0 and its pre-ringing enters the zeroing mean
    assert m["esc_lateral_displacement_m"] == pytest.approx(want["lateral_displacement_m"], rel=0.01)
    assert m["esc_yaw_ratio_1s"] == pytest.approx(ref["ratio_1s"], abs=TOL)
    assert m["esc_yaw_ratio_1_75s"] == pytest.approx(ref["ratio_1_75s"], abs=TOL)
    assert m["esc_lateral_displacement_m"] == pytest.approx(ref["lateral_displacement_m"], abs=TOL)
    assert m["esc_bos_s"] == pytest.approx(ref["bos_s"], abs=1e-3)
    assert m["esc_cos_s"] == pytest.approx(ref["cos_s"], abs=1e-3)
    passes = want["ratio_1s"] <= 0.35 and want["ratio_1_75s"] <= 0.20 and (
        factor < 5 or want["lateral_displacement_m"] >= 1.83)
    assert m["esc_pass"] is passes and (m["esc_score"] > 0) is passes


def test_signed_limit_and_graded_score():
    """S5.2.1 is signed: a yaw rate swung back past zero (ratio < 0) passes; the score ranks two
    passing runs by their nearest limit (here the displacement) and is negative for a failure."""
    t, hw, yaw, ay, _ = _synthetic(5.0, 0.6, "left")
    late = t > T0 + 1 / F + DWELL + 0.5
    swung = yaw.copy()
    swung[late] = 0.2  # the first steer's direction, after the peak of −0.5: ratio −0.4
    m = _criteria(t, hw, swung, ay, 5.0, "left")
    assert m["esc_yaw_ratio_1s"] == pytest.approx(-0.4, abs=0.01) and m["esc_pass"]
    weak = _criteria(t, hw, yaw, 0.8 * ay, 5.0, "left")
    strong = _criteria(t, hw, yaw, ay, 5.0, "left")
    assert strong["esc_pass"] and weak["esc_pass"]
    assert strong["esc_score"] > weak["esc_score"] > 0
    assert strong["esc_margin_lateral_displacement_m"] - weak["esc_margin_lateral_displacement_m"] == (
        pytest.approx(0.2 * strong["esc_lateral_displacement_m"], rel=1e-6))
    slow = _criteria(*_synthetic(5.0, 0.8, "left")[:4], 5.0, "left")
    assert not slow["esc_pass"] and slow["esc_score"] < 0


def test_time_limit_follows_control_dt_override():
    """A control_dt_s override of 0.002 s: the tools' env runs the whole program (COS + 2.5 s, time
    based) and measures; a direct gym.make with the id's 550-step TimeLimit warns."""
    import gymnasium as gym

    from hubev_gym.tools.evaluation import evaluate

    kw = {"scenario_overrides": {"simulation": {"control_dt_s": 0.002}}}
    _, (ep,) = evaluate(ENV, "no_control", 1, 0, kw, record=False)
    m = ep.metrics
    assert m["termination_reason"] == "completed" and m["duration_s"] == pytest.approx(4.93, abs=0.003)
    assert m["esc_measured"] and m["esc_lateral_displacement_m"] > 1.83
    env = gym.make(ENV, **kw)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env.reset(seed=0)
    assert any("max_episode_steps=2750" in str(w.message) for w in caught)
    env.close()


@pytest.mark.slow
@pytest.mark.parametrize(("policy", "factor", "mu"), [("no_control", 5.0, 1.0), ("no_control", 1.5, 1.0),
                                                      ("reference", 6.5, 1.0), ("uniform", 5.0, 0.5)])
def test_logged_runs_agree_with_the_reference(policy, factor, mu):
    """The env's esc_* metrics and the reference on the run's logged channels agree to 0.005
    (displacement [m], ratios [-]) and to 2 ms (BOS, COS)."""
    from hubev_gym.tools.evaluation import evaluate

    kw = {"mu": mu, "scenario_overrides": {"steering": {"amplitude_factor": factor, "direction": "right"}}}
    _, (ep,) = evaluate(ENV, policy, 1, 0, kw, record=True)
    m, h = ep.metrics, ep.history
    t = h["t_s"]
    hw = _handwheel_deg(t, m["esc_amplitude_deg"], -1.0)
    ref = esc_reference.sine_with_dwell(t, hw, np.degrees(h["yaw_rate_radps"]), h["ay_mps2"] / GRAVITY_MPS2,
                                        "right")
    assert m["esc_lateral_displacement_m"] == pytest.approx(ref["lateral_displacement_m"], abs=TOL)
    assert m["esc_yaw_ratio_1s"] == pytest.approx(ref["ratio_1s"], abs=TOL)
    assert m["esc_yaw_ratio_1_75s"] == pytest.approx(ref["ratio_1_75s"], abs=TOL)
    assert m["esc_bos_s"] == pytest.approx(ref["bos_s"], abs=2e-3)
    assert m["esc_cos_s"] == pytest.approx(ref["cos_s"], abs=2e-3)
