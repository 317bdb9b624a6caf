"""The exact allocation-QP solver (baselines/allocation_exact.py, ``allocation.solver: exact``)
against piqp through qpsolvers on the same scaled split QP, on the random problems of
tests/test_allocation_qp.py and on the QPs of logged reference episodes; one call for N copies
bit for bit the single solve; degenerate and bad data; the config field."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from qpsolvers import solve_qp
from test_allocation_qp import random_problem

from baselines.allocation_exact import exact_split_qp
from baselines.allocation_qp import STATUSES, AllocationQP, solve_exact_rows
from hubev_gym.config import ConfigError
from hubev_gym.control.effectiveness import effectiveness_matrix
from hubev_gym.plant.motor import MotorModel

# piqp's interior point run to residuals far below the 1e-9 asked of the comparison (its default
# 1e-8 leaves up to 2e-4 of the peak torque on the scaled-fallback slivers; at 1e-13 one QP of a
# DLC-LowMu episode stayed 2.9e-9 off, with an objective 3.6e-12 above the exact one's): the
# tightest residual piqp reaches on the problem
TIGHT = [{"eps_abs": eps, "eps_rel": eps, "check_duality_gap": False, "max_iter": 1000}
         for eps in (1e-15, 1e-14, 1e-13)]
AGREE = 1e-9  # |u_exact − u_piqp| / peak torque


def _qp(controller, vehicle, solver: str = "exact") -> AllocationQP:
    ch = vehicle.chassis
    params = dataclasses.replace(controller.allocation, solver=solver)
    return AllocationQP(params, vehicle.motor.peak_torque_nm, ch.wheel_radius_m, 0.5 * ch.track_width_m)


def piqp_tight(qp: AllocationQP, lo: np.ndarray, hi: np.ndarray) -> np.ndarray | None:
    """piqp (qpsolvers) on the QP ``qp`` last handed to its solver: the torques [N·m]."""
    for settings in TIGHT:
        x = solve_qp(np.ascontiguousarray(qp.P), qp.c, A=np.ascontiguousarray(qp.A), b=qp.b, lb=qp.xl,
                     ub=qp.xu, solver="piqp", **settings)
        if x is not None:
            return np.clip((x[:4] - x[4:]) * qp.t_scale, lo, hi)
    return None


def test_exact_agrees_with_piqp_on_the_400_problem_cross_check(controller, vehicle):
    """The 400 scaled-fallback problems of test_scaled_fallback_is_optimal_against_an_independent_solver
    (split-μ every other one) and 400 feasible ones: same status, torques within 1e-9 of the peak."""
    qp, motor = _qp(controller, vehicle), MotorModel(vehicle.motor)
    worst, n, candidates = 0.0, 0, []
    for seed, feasible in ((11, False), (1, True)):
        rng = np.random.default_rng(seed)
        for k in range(400):
            problem = random_problem(rng, vehicle, controller, motor, feasible=feasible,
                                     split_mu=not feasible and k % 2 == 1)
            r = qp.solve(*problem)
            assert r.status == ("optimal" if feasible else r.status) and r.status != "failed"
            u = piqp_tight(qp, problem[3], problem[4])
            assert u is not None
            worst = max(worst, float(np.abs(u - r.torque_nm).max()) / qp.t_scale)
            candidates.append(r.iterations)
            n += 1
    print(f"exact vs piqp (tightest residual): {n} problems, worst {worst:.1e} of peak, candidates median "
          f"{np.median(candidates):.0f} max {max(candidates)}")
    assert worst < AGREE


@pytest.mark.slow
@pytest.mark.parametrize("env_id", ["HubEV-DLC-LowMu-v0", "HubEV-SplitMu-Launch-v0"])
def test_exact_agrees_with_piqp_on_logged_episodes(env_id):
    """Every allocation QP of a reference episode (the exact solver drives it): piqp through
    qpsolvers on the same data gives the same torques to 1e-9 of the peak, and piqp's own
    AllocationQP (``solver: piqp``, default settings) the same status."""
    import gymnasium as gym

    import hubev_gym  # noqa: F401
    from hubev_gym.registry import make_policy

    env = gym.make(env_id)
    pol = make_policy("reference", env)
    qp = pol.qp
    assert qp.params.solver == "exact"
    other = qp.with_solver("piqp")
    solve, seen = qp.solve, {"n": 0, "worst": 0.0, "scaled": 0}

    def checked(*args):
        r = solve(*args)
        u = piqp_tight(qp, args[3], args[4])
        assert u is not None and r.status == other.solve(*args).status
        seen["worst"] = max(seen["worst"], float(np.abs(u - r.torque_nm).max()) / qp.t_scale)
        seen["n"] += 1
        seen["scaled"] += r.status != "optimal"
        return r

    qp.solve = checked
    obs, info = env.reset(seed=0)
    pol.reset()
    done = False
    while not done:
        obs, _, term, trunc, info = env.step(pol.act(obs, info))
        done = term or trunc
    env.close()
    print(f"{env_id}: {seen['n']} QPs ({seen['scaled']} scaled), worst {seen['worst']:.1e} of peak")
    assert seen["n"] > 100
    assert seen["worst"] < AGREE


def test_rows_are_the_single_solve_bit_for_bit(controller, vehicle):
    """solve_exact_rows over N rows (some with a stuck motor) = the single AllocationQP.solve of
    each row, after the same subtraction of the fixed share (ReferencePolicy.solve_qp)."""
    from hubev_gym import detmath

    qp, motor = _qp(controller, vehicle), MotorModel(vehicle.motor)
    rng = np.random.default_rng(4)
    rows = [random_problem(rng, vehicle, controller, motor, feasible=k % 3 != 0) for k in range(60)]
    b_d = np.array([r[0] for r in rows])
    fx, mz = np.array([r[1] for r in rows]), np.array([r[2] for r in rows])
    lo, hi = np.array([r[3] for r in rows]), np.array([r[4] for r in rows])
    g_pos, g_neg, h = (np.array([r[i] for r in rows]) for i in (5, 6, 7))
    k_c = np.array([min(max(r[8], controller.allocation.kappa_c_min), 1.0) for r in rows])
    fixed, n_fixed = np.zeros((60, 4)), np.zeros(60, np.int64)
    for k in range(0, 60, 5):  # motor k % 4 stuck at 300 N·m: bounds 0 (announced_bounds)
        fixed[k, k % 4], n_fixed[k] = 300.0, 1
        lo[k, k % 4] = hi[k, k % 4] = 0.0
    u, code, fx_met, mz_met, iters = solve_exact_rows(b_d, fx, mz, lo, hi, fixed, n_fixed, g_pos, g_neg, h,
                                                      k_c, qp.scaling)
    for k in range(60):
        f, m = fx[k], mz[k]
        if n_fixed[k]:
            f -= detmath.dot(b_d[k, 0], fixed[k])
            m -= detmath.dot(b_d[k, 1], fixed[k])
        r = qp.solve(b_d[k], f, m, lo[k], hi[k], g_pos[k], g_neg[k], h[k], k_c[k])
        assert np.array_equal(r.torque_nm, u[k]) and r.status == STATUSES[code[k]], k
        assert (r.fx_met_n, r.mz_met_nm, r.iterations) == (fx_met[k], mz_met[k], iters[k])


def test_degenerate_problems(controller, vehicle):
    """Zero demand (u = 0, λ not unique), δ_f = 0 (left and right wheels collinear in B_d), a
    lifted wheel (zero bounds), κ_c = 1 (no kink): each the optimum piqp finds, equality met."""
    qp = _qp(controller, vehicle)
    ch = vehicle.chassis
    b_d = np.empty((2, 4))
    effectiveness_matrix(0.0, ch.cg_to_front_axle_m, ch.track_width_m, ch.wheel_radius_m, b_d)
    hi = np.array([900.0, 0.0, 700.0, 650.0])  # fr lifted
    h = np.array([2e-6, 1e-3, 3e-6, 3e-6])
    g_pos, g_neg = np.array([30.0, 30.0, 8.0, 9.0]), np.array([40.0, 40.0, 12.0, 10.0])
    for fx, mz, k in ((0.0, 0.0, 0.3), (1500.0, 0.0, 0.02), (1500.0, 400.0, 1.0), (-3000.0, -300.0, 0.5),
                      (800.0, -900.0, 0.02)):
        r = qp.solve(b_d, fx, mz, -hi, hi, g_pos, g_neg, h, k)
        assert r.status != "failed" and r.torque_nm[1] == 0.0
        u = piqp_tight(qp, -hi, hi)
        assert np.abs(u - r.torque_nm).max() < AGREE * qp.t_scale, (fx, mz, k)
        if r.status == "optimal":
            assert abs(b_d[0] @ r.torque_nm - fx) < 1e-9 * qp.t_scale / ch.wheel_radius_m
            assert abs(b_d[1] @ r.torque_nm - mz) < 1e-9 * qp.t_scale
    np.testing.assert_array_equal(qp.solve(b_d, 0.0, 0.0, -hi, hi, g_pos, g_neg, h, 0.3).torque_nm, 0.0)


def test_bad_data_fails_like_a_solver_failure(controller, vehicle):
    """NaN in the data: status ``failed``, finite torques within the bounds (the piqp path's
    fallback); the kernel itself reports no solution and leaves x untouched."""
    qp = _qp(controller, vehicle)
    ch = vehicle.chassis
    b_d = np.empty((2, 4))
    effectiveness_matrix(0.02, ch.cg_to_front_axle_m, ch.track_width_m, ch.wheel_radius_m, b_d)
    hi = np.full(4, 800.0)
    g = np.array([10.0, np.nan, 10.0, 10.0])
    r = qp.solve(b_d, 1000.0, 0.0, -hi, hi, g, g, np.full(4, 1e-6), 0.5)
    assert r.status == "failed" and np.all(np.isfinite(r.torque_nm)) and np.all(np.abs(r.torque_nm) <= hi)
    x = np.full(8, 7.0)
    assert exact_split_qp(qp.P, qp.c, qp.A, qp.b, qp.xu, x) == -1 and np.all(x == 7.0)


def test_solver_field_is_validated():
    """``allocation.solver``: exact (the default), piqp or daqp; anything else is one clear line."""
    from hubev_gym.config import load_controller

    assert load_controller("default").allocation.solver == "exact"
    piqp = load_controller("default", overrides={"allocation": {"solver": "piqp"}})
    assert piqp.allocation.solver == "piqp"
    with pytest.raises(ConfigError) as err:
        load_controller("default", overrides={"allocation": {"solver": "simplex"}})
    msg = str(err.value)
    assert "solver" in msg and "simplex" in msg and "\n" not in msg
