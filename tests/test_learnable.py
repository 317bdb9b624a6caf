"""Issue 12, the learnable side: the counterfactual energy signal, the safety layer, the residual
deadband and the hybrid ``pattern`` action mode."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import hubev_gym  # noqa: F401  (registers the ids)
from hubev_gym.actions import PATTERN_WHEELS, PATTERNS, pattern_index
from hubev_gym.config import ConfigError
from hubev_gym.control.effectiveness import even_split
from hubev_gym.plant.motor import MotorModel, map_loss_w


def _run(env, action, steps):
    out = []
    for _ in range(steps):
        ctx = env.unwrapped.context
        obs, r, term, trunc, info = env.step(action)
        out.append((ctx, info))
        if term or trunc:
            break
    return out


# ------------------------------------------------------------------ counterfactual energy signal
@pytest.mark.parametrize("idle", ["ideal-off", "pm", "induction"])
def test_counterfactual_loss_term_is_the_documented_formula(idle):
    """r_energy = −w (P_loss(T) − P_loss(T_even)) / P_ref, both from the map at the step's start
    ω (idle model included), recomputed here by MotorModel.loss_w and a hand bilinear lookup."""
    w, p_ref = 0.7, 2000.0
    env = gym.make("HubEV-DLC-HighMu-v0", idle_loss=idle,
                   reward={"loss_baseline": "even_split", "loss": w, "loss_ref_w": p_ref})
    env.reset(seed=0)
    motor = MotorModel(env.unwrapped.setup.vehicle.motor)
    action = np.array([0.6, 0.0, 0.3, -0.05], np.float32)  # fr off: the idle model's cost
    for ctx, info in _run(env, action, 30)[5:]:
        torque = action.astype(float) * ctx.torque_limit_nm
        even = even_split(ctx.effectiveness, ctx.fx_demand_n, ctx.yaw_moment_demand_nm, ctx.torque_min_nm,
                          ctx.torque_max_nm)
        p_agent = motor.loss_w(torque, ctx.omega_radps).sum()
        p_even = motor.loss_w(even, ctx.omega_radps).sum()
        assert info["counterfactual_loss_w"] == pytest.approx(p_even, rel=1e-12, abs=1e-9)
        assert info["reward_terms"]["loss"] == pytest.approx(w * (p_agent - p_even) / p_ref, rel=1e-9,
                                                             abs=1e-12)
        # the energised wheel fl by hand: bilinear interpolation of the grid at (T, |ω|)
        g = motor.grid
        x = (torque[0] - g.torque0_nm) / g.torque_step_nm
        y = (abs(ctx.omega_radps[0]) - g.speed0_radps) / g.speed_step_radps
        i, j = int(x), int(y)
        fx, fy = x - i, y - j
        lw = g.loss_w
        hand = ((1 - fx) * (1 - fy) * lw[i, j] + (1 - fx) * fy * lw[i, j + 1] + fx * (1 - fy) * lw[i + 1, j]
                + fx * fy * lw[i + 1, j + 1])
        assert map_loss_w(torque[0], ctx.omega_radps[0], g) == pytest.approx(hand, rel=1e-12)
        assert info["loss_power_w"] > 0  # the plant's true loss is still reported


def test_counterfactual_term_is_exactly_zero_for_the_even_split():
    """The residual mode's default base is the even split: action 0 gives its torques exactly."""
    env = gym.make("HubEV-DLC-LowMu-v0", action_mode="residual", reward={"loss_baseline": "even_split"})
    env.reset(seed=0)
    steps = _run(env, np.zeros(4, np.float32), 200)
    assert len(steps) == 200
    assert all(info["reward_terms"]["loss"] == 0.0 for _, info in steps)
    assert any(info["counterfactual_loss_w"] > 0 for _, info in steps)


def test_default_reward_unchanged_and_baseline_validated():
    env = gym.make("HubEV-DLC-HighMu-v0")
    env.reset(seed=0)
    _, info = _run(env, np.full(4, 0.1, np.float32), 1)[0]
    assert "counterfactual_loss_w" not in info
    assert info["reward_terms"]["loss"] == pytest.approx(0.3 * info["loss_power_w"] / 5000.0)
    with pytest.raises(ConfigError, match="loss_baseline"):
        gym.make("HubEV-DLC-HighMu-v0", reward={"loss_baseline": "reference"})


# --------------------------------------------------------------------------------- safety layer
def _drive(env, action):
    env.reset(seed=0)
    while True:
        _, _, term, trunc, info = env.step(action)
        if term or trunc:
            return env.unwrapped.episode_metrics()


def test_safety_layer_lets_an_even_axle_split_complete_low_mu():
    """Paper scenario 2: the even axle split (action 0) spins out without the safety layer and
    completes with the reference's anti-slip after it."""
    a = np.zeros(2, np.float32)
    bare = _drive(gym.make("HubEV-DLC-LowMu-v0", action_mode="axle_split"), a)
    assert not bare["completed"]
    assert "safety_layer_active_fraction" not in bare
    safe = _drive(gym.make("HubEV-DLC-LowMu-v0", action_mode="axle_split", safety_layer="asr"),
                  a)
    assert safe["completed"], safe["termination_reason"]
    assert 0.0 < safe["safety_layer_active_fraction"] < 1.0
    with pytest.raises(ConfigError, match="safety_layer"):
        gym.make("HubEV-DLC-LowMu-v0", safety_layer="abs")


def test_safety_layer_only_pulls_driving_torque_back():
    env = gym.make("HubEV-DLC-LowMu-v0", action_mode="absolute", safety_layer="asr")
    env.reset(seed=0)
    action = np.full(4, 0.9, np.float32)
    acted = 0
    for ctx, info in _run(env, action, 150):
        raw = action.astype(float) * ctx.torque_limit_nm
        assert np.all(info["torque_cmd_nm"] <= raw + 1e-12) and np.all(info["torque_cmd_nm"] >= 0.0)
        acted += info["safety_layer_acted"]
    assert acted > 0
    frac = env.unwrapped.episode_metrics()["safety_layer_active_fraction"]
    assert frac == pytest.approx(acted / 150)


def test_baselines_anti_slip_is_the_env_one():
    from baselines import anti_slip
    from hubev_gym.control import anti_slip as core

    assert anti_slip.AntiSlip is core.AntiSlip


# ------------------------------------------------------------------------- residual deadband
def test_residual_deadband_gives_the_base_exactly():
    env = gym.make("HubEV-DLC-HighMu-v0", action_mode="residual", residual_deadband=0.1)
    env.reset(seed=0)
    for ctx, info in _run(env, np.array([0.099, -0.05, 0.0, 0.3], np.float32), 40):
        base = env.unwrapped.action_type.base_torques(ctx)
        t = info["torque_cmd_nm"]
        assert np.array_equal(t[:3], base[:3])
        assert t[3] != base[3] or ctx.torque_limit_nm[3] == 0.0
    with pytest.raises(ConfigError, match="residual_deadband"):
        gym.make("HubEV-DLC-HighMu-v0", residual_deadband=1.0)


# ------------------------------------------------------------------------------ pattern mode
def test_pattern_intervals():
    assert [pattern_index(a) for a in (-1.0, -0.61, -0.6, -0.21, -0.2, 0.0, 0.2, 0.21, 0.6, 0.61, 1.0)] == [
        0, 0, 1, 1, 2, 2, 2, 3, 3, 4, 4]
    assert PATTERNS[2] == "all"


@pytest.mark.parametrize("idle", ["ideal-off", "pm"])
@pytest.mark.parametrize("k", range(len(PATTERNS)))
def test_every_pattern_vertex_is_reached_and_meets_the_demand(idle, k):
    """A clipped action (a_0 far beyond ±1 for the end patterns, an interval's interior for the
    others) reaches each pattern: off motors at exactly 0 N·m, B_d u = v_d where reachable."""
    a0 = {0: -7.0, 1: -0.4, 2: 0.0, 3: 0.4, 4: 1e9}[k]
    env = gym.make("HubEV-DLC-HighMu-v0", action_mode="pattern", idle_loss=idle)
    env.reset(seed=0)
    on = PATTERN_WHEELS[PATTERNS[k]]
    met = 0
    for ctx, info in _run(env, np.array([a0, 0.3, -0.2], np.float32), 300):
        t = info["torque_cmd_nm"]
        assert info["action_clipped"] == (abs(a0) > 1)
        assert env.unwrapped.action_type.last_pattern == PATTERNS[k]
        for i in range(4):
            if i not in on:
                assert t[i] == 0.0
        if info["demand_reachable"]:
            met += 1
            v = ctx.effectiveness @ t
            assert v[0] == pytest.approx(ctx.fx_demand_n, abs=1e-6 * (1 + abs(ctx.fx_demand_n)))
            mz = ctx.yaw_moment_demand_nm
            assert v[1] == pytest.approx(mz, abs=1e-6 * (1 + abs(mz)))
    assert met > 50


def test_pattern_action_for_round_trip():
    env = gym.make("HubEV-DLC-HighMu-v0", action_mode="pattern")
    env.reset(seed=0)
    _run(env, np.zeros(3, np.float32), 20)
    ctx = env.unwrapped.context
    at = env.unwrapped.action_type
    for k in range(len(PATTERNS)):
        a = np.array([(-0.8, -0.4, 0.0, 0.4, 0.8)[k], 0.2, -0.1], np.float32)
        t = at.torques(a, ctx)
        b = env.unwrapped.action_for(t, ctx)
        assert pattern_index(float(b[0])) == k
        assert np.allclose(at.torques(b, ctx), t, atol=1e-6)


def test_pattern_mode_survives_the_fault_campaign():
    """The permanent campaign's action invariants (issue 15) in the new mode (the campaign's
    default modes stay the pinned four of docs/environments.md)."""
    from hubev_gym.tools import fuzz

    report = fuzz.run_campaign(steps=600, configs=0, seed=1, ids=["HubEV-DLC-LowMu-v0", "HubEV-Random-v0"],
                               modes=["pattern"], determinism=2, timeout=120.0, workers=1)
    assert report["failures"] == [], report["failures"][:3]
    assert sum(report["tried"].values()) > 0
