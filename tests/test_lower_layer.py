"""Phase-plane weight κ_c (Eq. 49-54) and anti-slip regulation (Eq. 55-60)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from baselines.anti_slip import AntiSlip
from baselines.phase_plane import kappa_c, phase_region


@pytest.fixture(scope="module")
def pp(controller):
    return controller.phase_plane


def _state_at_ratio(region, ratio: float, beta: float = 0.01) -> tuple[float, float]:
    """(β, β̇) at distance ratio d/d_s = ratio from the centre line (β̇ chosen, β given)."""
    beta_dot = ratio * region.half_width_radps - region.slope_per_s * (beta - region.shift_rad)
    return beta, beta_dot


def test_kappa_zero_inside_one_outside_linear_between(pp):
    reg = phase_region(pp, 0.2, 0.0)
    xi = reg.coordination_ratio
    for ratio, expected in ((0.0, 0.0), (0.5 * xi, 0.0), (xi, 0.0), (1.0, 1.0), (1.5, 1.0), (4.0, 1.0)):
        b, bd = _state_at_ratio(reg, ratio)
        assert kappa_c(pp, 0.2, 0.0, b, bd) == pytest.approx(expected, abs=1e-12)
    mid = 0.5 * (xi + 1.0)
    b, bd = _state_at_ratio(reg, mid)
    assert kappa_c(pp, 0.2, 0.0, b, bd) == pytest.approx(0.5, abs=1e-12)  # Eq. 53
    # symmetric: the band's other side
    b, bd = _state_at_ratio(reg, -mid)
    assert kappa_c(pp, 0.2, 0.0, b, bd) == pytest.approx(0.5, abs=1e-12)


def test_kappa_continuous_across_both_boundaries(pp):
    reg = phase_region(pp, 0.5, 0.02)
    for edge in (reg.coordination_ratio, 1.0):
        for eps in (1e-6, 1e-9):
            lo = kappa_c(pp, 0.5, 0.02, *_state_at_ratio(reg, edge - eps))
            hi = kappa_c(pp, 0.5, 0.02, *_state_at_ratio(reg, edge + eps))
            assert abs(hi - lo) <= 3 * eps / (1 - reg.coordination_ratio)


@settings(max_examples=200, deadline=None)
@given(st.floats(0.1, 1.2), st.floats(-0.1, 0.1), st.floats(-0.3, 0.3), st.floats(-1.5, 1.5))
def test_kappa_in_unit_interval_and_monotone_in_distance(mu, delta, beta, beta_dot):
    from hubev_gym.config import load_controller

    pp = load_controller().phase_plane
    k = kappa_c(pp, mu, delta, beta, beta_dot)
    assert 0.0 <= k <= 1.0
    reg = phase_region(pp, mu, delta)
    # moving further from the centre line never lowers κ_c
    r = reg.distance_ratio(beta, beta_dot)
    sign = 1.0 if reg.slope_per_s * (beta - reg.shift_rad) + beta_dot >= 0 else -1.0
    k2 = kappa_c(pp, mu, delta, beta, beta_dot + sign * 0.05)
    assert k2 >= k - 1e-12 and reg.distance_ratio(beta, beta_dot + sign * 0.05) >= r


def test_region_narrows_on_low_friction(pp):
    high, low = phase_region(pp, 1.0), phase_region(pp, 0.2)
    assert low.half_width_radps < high.half_width_radps and low.slope_per_s < high.slope_per_s
    assert high.half_width_radps == pytest.approx(pp.half_width_radps)  # K(1) = 1 on the standard road
    # the same state is safe on dry asphalt and near the limit on ice
    state = (math.radians(3.0), 0.15)
    assert kappa_c(pp, 1.0, 0.0, *state) == 0.0
    assert kappa_c(pp, 0.2, 0.0, *state) > 0.5
    assert phase_region(pp, 0.2, 0.05).shift_rad == pytest.approx(pp.steer_shift * 0.05)


def test_kappa_rejects_nan(pp):
    with pytest.raises(ValueError, match="non-finite"):
        kappa_c(pp, 0.2, 0.0, float("nan"), 0.0)


# --------------------------------------------------------------------------------- anti-slip
@pytest.fixture()
def asr(controller):
    return AntiSlip(controller.anti_slip, 0.01)


def test_asr_hysteresis(asr, controller):
    p = controller.anti_slip
    t = np.full(4, 300.0)
    mid = 0.5 * (p.slip_off + p.slip_on)
    seq = [0.0, mid, p.slip_on + 0.01, mid, p.slip_target, p.slip_off + 1e-4, p.slip_off - 1e-4, mid]
    flags = []
    for s in seq:
        asr.apply(t, np.full(4, s))
        flags.append(bool(asr.active[0]))
    # off until above s_on; held in [s_off, s_on]; off below s_off; held off again
    assert flags == [False, False, True, True, True, True, False, False]


def test_asr_same_reduction_per_axle_keeps_differences(asr):
    t_opt = np.array([400.0, 250.0, 500.0, 400.0])
    slip = np.array([0.05, 0.045, 0.045, 0.0])    # fl, fr slipping; rl slipping, rr gripping
    out = asr.apply(t_opt, slip)
    red = t_opt - out
    assert red[0] == pytest.approx(red[1]) and red[2] == pytest.approx(red[3])
    assert red[0] > 0 and red[2] > 0
    # Eq. 59: the larger of the two corrections, applied to both
    assert red[0] == pytest.approx(max(asr.correction_nm[0], asr.correction_nm[1]))
    assert out[0] - out[1] == pytest.approx(t_opt[0] - t_opt[1])
    assert out[2] - out[3] == pytest.approx(t_opt[2] - t_opt[3])


def test_asr_clamps_at_zero_and_leaves_braking(asr, controller):
    big = dataclasses.replace(controller.anti_slip, kp_nm=1e6)
    a = AntiSlip(big, 0.01)
    out = a.apply(np.array([100.0, 30.0, 50.0, -80.0]), np.array([0.3, 0.0, 0.3, 0.0]))
    assert np.all(out[:3] >= 0.0) and np.allclose(out[:3], 0.0)
    assert out[3] == -80.0  # braking torque untouched by the drive-slip regulator


def test_asr_pd_law_and_reset(asr, controller):
    p = controller.anti_slip
    t = np.full(4, 500.0)
    asr.apply(t, np.full(4, 0.05))                         # first sample: no derivative kick
    assert asr.correction_nm[0] == pytest.approx(p.kp_nm * (0.05 - p.slip_target))
    asr.apply(t, np.full(4, 0.06))
    expect = p.kp_nm * (0.06 - p.slip_target) + p.kd_nms * (0.01 / 0.01)
    assert asr.correction_nm[0] == pytest.approx(expect)
    asr.reset()
    assert not asr.active.any()
    with pytest.raises(ValueError, match="non-finite"):
        asr.apply(t, np.array([0.0, np.nan, 0.0, 0.0]))


def test_asr_never_adds_torque(asr):
    rng = np.random.default_rng(0)
    for _ in range(500):
        t = rng.uniform(-300, 800, 4)
        out = asr.apply(t, rng.uniform(-0.1, 0.5, 4))
        drive = t > 0
        assert np.all(out[drive] <= t[drive] + 1e-12) and np.all(out[drive] >= 0)
