"""The reward against its documented formula (hubev_gym/envs/reward.py docstring, docs/environments.md).

    r = alive − w_loss P_loss / P_ref − w_yaw min((e_γ / e_ref)², c) − w_beta min((β / β_ref)², c)
        − w_slip min(Σ_i max(κ_i − κ_th, 0) / κ_ref, c) − w_res min(|r_F| / F_ref + |r_M| / M_ref, c)

minus ``termination_penalty`` on failure. The documented defaults are written out here (not read
from the code): P_ref = 5 kW, e_ref = 0.05 rad/s, β_ref = 0.05 rad, κ_th = κ_ref = 0.05,
F_ref = 500 N, M_ref = 250 N·m, c = 5, weights 0.3 / 0.5 / 0.2 / 0.5 / 0.5, alive 1, penalty 100.
Every expected term in the table is computed by hand.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

from hubev_gym.envs.reward import Reward

DOC = {"alive": 1.0, "loss": 0.3, "loss_ref_w": 5000.0, "yaw_rate": 0.5, "yaw_rate_ref_radps": 0.05,
       "sideslip": 0.2, "sideslip_ref_rad": 0.05, "slip": 0.5, "slip_threshold": 0.05, "slip_ref": 0.05,
       "residual": 0.5, "residual_fx_ref_n": 500.0, "residual_mz_ref_nm": 250.0, "term_cap": 5.0,
       "termination_penalty": 100.0}

# (reward overrides, inputs (P_loss W, e_γ rad/s, β rad, κ fl fr rl rr, r_F N, r_M N·m), expected terms)
ROWS = [
    # all zero: nothing to pay
    ({}, (0.0, 0.0, 0.0, (0.0, 0.0, 0.0, 0.0), 0.0, 0.0),
     {"loss": 0.0, "yaw_rate": 0.0, "sideslip": 0.0, "slip": 0.0, "residual": 0.0}),
    # 2.5 kW: 0.3·2500/5000; e_γ = 0.1: 0.5·(0.1/0.05)² = 0.5·4; β = −0.05: 0.2·1²;
    # slip 0.08 on one wheel: 0.5·(0.03/0.05); residual 250 N + 125 N·m: 0.5·(0.5 + 0.5)
    ({}, (2500.0, 0.1, -0.05, (0.08, 0.0, 0.01, 0.05), 250.0, -125.0),
     {"loss": 0.15, "yaw_rate": 2.0, "sideslip": 0.2, "slip": 0.3, "residual": 0.5}),
    # e_γ = −0.025: 0.5·0.25 (squared, sign-free); β = 0.15: (3)² = 9 capped at 5 → 0.2·5;
    # slips 0.1, 0.1, 0.15, −0.2: excess 0.05 + 0.05 + 0.1 = 0.2 → 4 → 0.5·4 (a negative slip is no excess)
    ({}, (10000.0, -0.025, 0.15, (0.1, 0.1, 0.15, -0.2), -1500.0, 0.0),
     {"loss": 0.6, "yaw_rate": 0.125, "sideslip": 1.0, "slip": 2.0, "residual": 0.5 * 3.0}),
    # everything beyond the cap: yaw (0.5/0.05)² = 100 → 5; slip 4·0.45/0.05 = 36 → 5; residual 10 + 4 → 5;
    # the loss term is not capped: 0.3·50000/5000 = 3
    ({}, (50000.0, 0.5, 0.0, (0.5, 0.5, 0.5, 0.5), 5000.0, 1000.0),
     {"loss": 3.0, "yaw_rate": 2.5, "sideslip": 0.0, "slip": 2.5, "residual": 2.5}),
    # custom references, weights and cap: P_ref 2 kW → 1.0·3000/2000; e_ref 0.1 → 1.0·(0.2/0.1)² = 4;
    # β_ref 0.1 → 1.0·(0.05/0.1)²; κ_th 0.1, κ_ref 0.2 → 1.0·(0.1 + 0.1)/0.2; cap 2 on the residual
    ({"loss": 1.0, "loss_ref_w": 2000.0, "yaw_rate": 1.0, "yaw_rate_ref_radps": 0.1, "sideslip": 1.0,
      "sideslip_ref_rad": 0.1, "slip": 1.0, "slip_threshold": 0.1, "slip_ref": 0.2, "residual": 1.0,
      "residual_fx_ref_n": 100.0, "residual_mz_ref_nm": 100.0, "term_cap": 2.0},
     (3000.0, 0.2, 0.05, (0.2, 0.2, 0.0, 0.0), 150.0, 100.0),
     {"loss": 1.5, "yaw_rate": 2.0, "sideslip": 0.25, "slip": 1.0, "residual": 2.0}),
]


@pytest.mark.parametrize(("overrides", "inputs", "expected"), ROWS)
def test_terms_follow_the_documented_formula(overrides, inputs, expected):
    fn = Reward(overrides)
    loss_w, yaw_err, beta, slip, res_fx, res_mz = inputs
    terms = fn.terms(loss_w, yaw_err, beta, list(slip), res_fx, res_mz)
    assert terms.keys() == expected.keys()
    for name, value in expected.items():
        assert terms[name] == pytest.approx(value, rel=1e-12, abs=1e-12), name


def test_defaults_are_the_documented_ones():
    w = Reward().w
    for name, value in DOC.items():
        assert getattr(w, name) == value, name


def _expected_env_terms(w: dict, info: dict) -> dict[str, float]:
    """The formula from the step's own quantities (slip: see the caller)."""
    ctx = info["context"]
    e = ctx.yaw_rate_radps - ctx.yaw_rate_ref_radps
    r_f, r_m = info["allocation_residual"]
    c = w["term_cap"]
    return {
        "loss": w["loss"] * info["loss_power_w"] / w["loss_ref_w"],
        "yaw_rate": w["yaw_rate"] * min((e / w["yaw_rate_ref_radps"]) ** 2, c),
        "sideslip": w["sideslip"] * min((ctx.sideslip_rad / w["sideslip_ref_rad"]) ** 2, c),
        "residual": w["residual"] * min(abs(r_f) / w["residual_fx_ref_n"]
                                        + abs(r_m) / w["residual_mz_ref_nm"], c),
    }


@pytest.mark.parametrize("overrides", [{}, {"alive": 2.0, "termination_penalty": 40.0, "loss_ref_w": 1000.0}])
def test_env_total_is_alive_minus_terms_minus_penalty(overrides):
    """A full episode that ends in a spin-out: an even drive, then a full yaw moment (right wheels
    braking). Every step's reward = alive − Σ terms, the last one also − termination_penalty."""
    w = {**DOC, **overrides}
    env = gym.make("HubEV-DLC-LowMu-v0", reward=overrides)
    env.reset(seed=0)
    terminated = truncated = False
    steps = checked_slip = 0
    while not (terminated or truncated):
        action = np.array([1.0, -1.0, 1.0, -1.0]) if steps > 50 else np.full(4, 0.3)
        _, reward, terminated, truncated, info = env.step(action)
        terms = info["reward_terms"]
        for name, value in _expected_env_terms(w, info).items():
            assert terms[name] == pytest.approx(value, rel=1e-9, abs=1e-12), (steps, name)
        # the slip term uses the wheels' true slip ratios; the context holds the measured ones
        # (Eq. 55-56), close to them: exact checks where both sides give the same (none or capped)
        slip = info["context"].slip_ratio
        excess = float(np.maximum(slip - w["slip_threshold"], 0.0).sum()) / w["slip_ref"]
        if slip.max() < 0.5 * w["slip_threshold"]:
            assert terms["slip"] == 0.0
            checked_slip += 1
        elif excess > 2.0 * w["term_cap"]:
            assert terms["slip"] == pytest.approx(w["slip"] * w["term_cap"])
            checked_slip += 1
        penalty = w["termination_penalty"] if terminated else 0.0
        assert reward == pytest.approx(w["alive"] - sum(terms.values()) - penalty, rel=1e-12, abs=1e-12)
        steps += 1
    assert terminated and info["termination_reason"] == "spin_out"
    assert checked_slip > 10
    assert math.isfinite(reward) and reward < -w["termination_penalty"] + w["alive"]
