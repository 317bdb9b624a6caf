"""Baseline policies in the closed loop, and the paper's claims (section 5) on our plant."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import hubev_gym  # noqa: F401
from baselines.policies import POLICY_NAMES
from hubev_gym import make_policy
from hubev_gym.tools.evaluation import evaluate, run_episode
from hubev_gym.tools.paper import check_claims


def test_make_policy_names_and_errors():
    env = gym.make("HubEV-DLC-HighMu-v0")
    for name in POLICY_NAMES:
        pol = make_policy(name, env)
        obs, info = env.reset(seed=0)
        a = pol.act(obs, info)
        assert env.action_space.contains(a)
        a2, state = pol.predict(obs)
        np.testing.assert_array_equal(a, a2)  # predict reads the same context from the env
        assert state is None
    with pytest.raises(ValueError, match="unknown policy"):
        make_policy("greedy", env)
    with pytest.raises(ValueError, match="upper layer"):
        make_policy("mpc_uniform", gym.make("HubEV-DLC-HighMu-v0", upper_layer="none"))


@pytest.mark.parametrize("mode", ["residual", "nullspace"])
def test_reference_runs_in_every_action_mode(mode):
    """The reference maps its torques to the nearest action of any mode and still completes."""
    env = gym.make("HubEV-DLC-HighMu-v0", action_mode=mode)
    ep = run_episode(env, make_policy("reference", env), seed=0, record=False)
    assert ep.metrics["completed"]


def test_residual_on_the_reference_base():
    """residual_base='reference': a zero residual reproduces the reference policy's episode."""
    env = gym.make("HubEV-DLC-HighMu-v0", action_mode="residual", residual_base="reference")
    obs, info = env.reset(seed=0)
    while True:
        obs, r, te, tr, info = env.step(np.zeros(4, np.float32))
        if te or tr:
            break
    ref, _ = evaluate("HubEV-DLC-HighMu-v0", "reference", record=False)
    got = env.unwrapped.episode_metrics()["motor_loss_kj"]
    assert got == pytest.approx(ref["mean"]["motor_loss_kj"], rel=1e-9)


def test_reference_torques_are_smooth_on_high_mu(paper_results):
    """κ_c floor: no chatter between vertices (docs/design.md §7). Against the even split the torque
    rate may grow (it concentrates torque) but stays of the same order; 99 % of steps change a
    torque by less than 5 N·m (a motor switching off or on is the rare larger step)."""
    runs = paper_results["scenario1"]
    ref, uni = runs["reference"], runs["uniform"]
    assert ref[0]["torque_smoothness_nm_per_s"] < 3.0 * uni[0]["torque_smoothness_nm_per_s"]
    h = ref[1]
    torque = np.column_stack([h[f"torque_cmd_{w}_nm"] for w in ("fl", "fr", "rl", "rr")])
    steps = np.abs(np.diff(torque, axis=0)).max(axis=1)
    assert np.percentile(steps, 99) < 5.0 and steps.max() < 30.0


def test_reference_concentrates_torque_when_stable(paper_results):
    """Scenario 1 stays well inside the stable region: κ_c at its floor, torque moved to fewer
    motors (their efficiency is poor at 1/4 of the cruise torque), the rear ones mostly off."""
    h = paper_results["scenario1"]["reference"][1]
    assert np.all(h["kappa_c"] <= 0.05)
    rear = np.abs(h["torque_cmd_rl_nm"]) + np.abs(h["torque_cmd_rr_nm"])
    assert np.mean(rear < 1.0) > 0.8


def test_paper_claims_on_default_scenarios(paper_results):
    """Every claim of :func:`hubev_gym.tools.paper.check_claims` holds on the default scenarios except
    one, documented in docs/results.md ("The paper's experiments"): at the scenario's 2.9 m/s² ramp
    MPC + uniform spins out (its yaw moment is made of torque differences on wheels beyond their
    adhesion limit)."""
    claims = {c["claim"]: c for c in check_claims(paper_results)}
    failed = [k for k, c in claims.items() if not c["holds"]]
    assert failed == ["S2: MPC + uniform completes"], failed
    mu = paper_results["scenario2"]["mpc_uniform"][0]
    assert mu["termination_reason"] == "spin_out" and mu["max_slip_ratio"] > 0.3


def test_mpc_uniform_completes_worse_on_a_milder_ramp():
    """The paper's scheme-2 ordering at 1.3 m/s²: MPC + uniform completes, with more slip than
    the reference; and the MPC improves yaw tracking over no control there."""
    kw = {"end_on_boundary": False, "scenario_overrides": {"speed": {"accel_mps2": 1.3}}}
    res = {p: evaluate("HubEV-DLC-LowMu-v0", p, env_kwargs=kw, record=False)[0]["mean"]
           for p in ("no_control", "mpc_uniform", "reference")}
    assert res["mpc_uniform"]["completed"] and res["reference"]["completed"]
    assert res["mpc_uniform"]["max_slip_ratio"] > 2 * res["reference"]["max_slip_ratio"]
    assert res["mpc_uniform"]["max_abs_yaw_rate_error"] < res["no_control"]["max_abs_yaw_rate_error"]


def test_anti_slip_is_what_saves_the_car():
    """Ablation (hubev-paper): with the true μ̂ the QP's adhesion bound μ̂ R F_z (Eq. 44) holds the
    wheels without anti-slip (its fallback drives them 0.1 % inside the reachable set); with μ̂ =
    2μ the QP allows twice the transmissible torque, and only the anti-slip stage prevents the
    spin; our tire-derived s_opt holds less slip than the paper's 0.1."""
    from hubev_gym.tools.paper import ablation

    rows = {r["case"]: r for r in ablation()}
    exact, exact_no = rows["reference, μ̂ = μ"], rows["reference without anti-slip, μ̂ = μ"]
    assert exact["termination_reason"] == "completed" and exact["max_slip_ratio"] < 0.05
    # the tire's peak on ice is at κ ≈ 0.145 μ = 0.029 (combined slip lowers it): just past it
    assert exact_no["termination_reason"] == "completed" and exact_no["max_slip_ratio"] < 0.1
    assert rows["reference without anti-slip, μ̂ = 2μ"]["termination_reason"] == "spin_out"
    wrong = rows["reference, μ̂ = 2μ"]
    paper_asr = rows["reference with the paper's s_opt = 0.1, μ̂ = 2μ"]
    assert wrong["termination_reason"] == paper_asr["termination_reason"] == "completed"
    assert wrong["max_slip_ratio"] < 0.1 < paper_asr["max_slip_ratio"]


@pytest.mark.parametrize(("policy", "env_id"), [("stability_only", "HubEV-DLC-HighMu-v0"),
                                                ("reference", "HubEV-DLC-LowMu-v0")])
def test_an_episode_does_not_depend_on_the_episodes_before_it(policy, env_id):
    """Same seed, same episode, bit for bit, also after other episodes in the same env: the
    solvers' workspaces (allocation QP, MPC) are rebuilt at every episode start."""
    env = gym.make(env_id)
    pol = make_policy(policy, env)
    first = run_episode(env, pol, 0, record=False).metrics
    run_episode(env, pol, 1, record=False)
    again = run_episode(env, pol, 0, record=False).metrics
    first.pop("controller_ms_per_step"), again.pop("controller_ms_per_step")   # wall time
    assert again == first
