"""Upper layer: 2-DOF reference model (Eq. 1-6) and incremental yaw-moment MPC (Eq. 11-34).

Physics and maths checks against independent computations (numpy linear algebra, scipy expm,
brute-force roll-outs, the daqp active-set QP solver, an RK4 simulation of the continuous model).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import qpsolvers
import scipy.linalg

from hubev_gym.config import (
    GRAVITY_MPS2,
    ConfigError,
    ControllerParams,
    build,
    config_file,
    load_controller,
    load_vehicle,
    read_yaml,
)
from hubev_gym.control.mpc import SOLVERS, YawMomentMPC
from hubev_gym.control.reference_model import ReferenceModel

CP = load_controller()
CH = load_vehicle().chassis
M, IZ, A_CG, B_CG, L_WB = (CH.mass_kg, CH.yaw_inertia_kgm2, CH.cg_to_front_axle_m,
                           CH.cg_to_rear_axle_m, CH.wheelbase_m)
CF = CP.reference_model.cornering_stiffness_front_npr
CR = CP.reference_model.cornering_stiffness_rear_npr


# ------------------------------------------------------------------ independent model (numpy)
def continuous_model(v: float, delta: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eq. 14-15 written out again from the paper (independent of the package's kernels)."""
    v = max(v, CP.mpc.min_speed_mps)
    cfc = CF * math.cos(delta)
    At = np.array([[-(cfc + CR) / (M * v), -(A_CG * cfc - B_CG * CR) / (M * v**2) - 1.0],
                   [-(A_CG * cfc - B_CG * CR) / IZ, -(A_CG**2 * cfc + B_CG**2 * CR) / (IZ * v)]])
    Bt = np.array([0.0, 1.0 / IZ])
    Ec = np.array([cfc / (M * v), A_CG * cfc / IZ])
    return At, Bt, Ec


def augmented_model(v: float, delta: float, ts: float, exact: bool):
    """Eq. 17-18 (Euler) or ZOH via scipy.linalg.expm, then the augmentation of Eq. 22."""
    At, Bt, Ec = continuous_model(v, delta)
    if exact:
        Mc = np.zeros((4, 4))
        Mc[:2, :2], Mc[:2, 2], Mc[:2, 3] = At, Bt, Ec
        Ex = scipy.linalg.expm(Mc * ts)
        Ad, Bd, Ed = Ex[:2, :2], Ex[:2, 2], Ex[:2, 3]
    else:
        Ad, Bd, Ed = np.eye(2) + At * ts, Bt * ts, Ec * ts
    A = np.zeros((3, 3))
    A[:2, :2], A[:2, 2], A[2, 2] = Ad, Bd, 1.0
    B = np.r_[Bd, 1.0]
    E = np.r_[Ed, 0.0]
    return A, B, E


def simulate_linear_plant(mpc: YawMomentMPC, v: float, delta: float, gamma_d: float,
                          duration_s: float, beta_d: float = 0.0, plant_dt: float = 1e-3,
                          reference=None) -> np.ndarray:
    """Continuous Eq. 13 (with cos delta_f) integrated by RK4 with 1 ms steps; the MPC runs every
    T_s and its Delta M_z is held between samples (ZOH). Returns rows (t, beta, gamma, u)."""
    n_sub = int(round(mpc.sample_time_s / plant_dt))
    beta = gamma = 0.0
    rows = []
    for k in range(int(round(duration_s / mpc.sample_time_s))):
        t = k * mpc.sample_time_s
        if reference is not None:
            v, delta, gamma_d = reference(t)
        At, Bt, Ec = continuous_model(v, delta)
        a11, a12, a21, a22 = At[0, 0], At[0, 1], At[1, 0], At[1, 1]
        u = mpc.step(beta, gamma, v, delta, beta_d, gamma_d)
        f1 = Ec[0] * delta
        f2 = Ec[1] * delta + u / IZ

        def f(b, g, a11=a11, a12=a12, a21=a21, a22=a22, f1=f1, f2=f2):
            return a11 * b + a12 * g + f1, a21 * b + a22 * g + f2

        h = plant_dt
        for _ in range(n_sub):
            k1 = f(beta, gamma)
            k2 = f(beta + 0.5 * h * k1[0], gamma + 0.5 * h * k1[1])
            k3 = f(beta + 0.5 * h * k2[0], gamma + 0.5 * h * k2[1])
            k4 = f(beta + h * k3[0], gamma + h * k3[1])
            beta += h / 6.0 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            gamma += h / 6.0 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        rows.append((t + mpc.sample_time_s, beta, gamma, u))
    return np.array(rows)


@pytest.fixture(scope="module")
def ref() -> ReferenceModel:
    return ReferenceModel(CP.reference_model, CH)


# ================================================================ reference model (Eq. 1-6)
def test_stability_factor_matches_paper_definition(ref):
    K = M / L_WB**2 * (B_CG * CR - A_CG * CF) / (CF * CR)
    assert ref.stability_factor == pytest.approx(K, rel=1e-14)
    # the default vehicle understeers (b C_r > a C_f), so Eq. 4 has a steady state at every speed
    assert ref.stability_factor > 0


@pytest.mark.parametrize("v", [3.0, 10.0, 20.0, 27.8, 45.0])
def test_eq4_equals_numerical_steady_state_of_eq1_3(ref, v):
    A, B = ref.state_matrices(v)
    # premise of Eq. 4 (and the paper's "trace < 0, open-loop stable" remark): A is Hurwitz
    assert np.all(np.linalg.eigvals(A).real < 0)
    delta = 0.03
    x_ss = np.linalg.solve(A, -B * delta)          # 0 = A x + B delta
    beta_s, gamma_s = ref.steady_state(v, delta)
    # pure algebra on O(1e2)-conditioned 2x2 matrices in double precision: 1e-12 relative
    assert gamma_s == pytest.approx(x_ss[1], rel=1e-12)
    assert beta_s == pytest.approx(x_ss[0], rel=1e-12, abs=1e-15)
    # and the same state is reached by integrating Eq. 1 (transient dies out in << 5 s)
    x = np.zeros(2)
    h = 1e-3
    for _ in range(5000):
        k1 = A @ x + B * delta
        k2 = A @ (x + 0.5 * h * k1) + B * delta
        k3 = A @ (x + 0.5 * h * k2) + B * delta
        k4 = A @ (x + h * k3) + B * delta
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    np.testing.assert_allclose(x, x_ss, rtol=1e-6, atol=1e-12)


def test_state_matrices_guard_low_speed(ref):
    A0, B0 = ref.state_matrices(0.0)
    Am, Bm = ref.state_matrices(CP.reference_model.min_speed_mps)
    assert np.all(np.isfinite(A0)) and np.all(np.isfinite(B0))
    np.testing.assert_array_equal(A0, Am)
    np.testing.assert_array_equal(B0, Bm)


def test_eq6_cap_sign_and_beta_zero(ref):
    v = 20.0
    delta = 0.03
    _, gamma_star = ref.steady_state(v, delta)
    # high mu: the steady state is below the cap -> gamma_d = gamma_d*
    beta_d, gamma_d = ref.desired(v, delta, 1.0)
    assert beta_d == 0.0
    assert gamma_star < 0.85 * 1.0 * GRAVITY_MPS2 / v
    assert gamma_d == pytest.approx(gamma_star, rel=1e-14)
    # low mu: capped at margin * mu g / v, sign from delta_f
    cap = CP.reference_model.lateral_accel_margin * 0.3 * GRAVITY_MPS2 / v
    assert gamma_star > cap
    assert ref.desired(v, delta, 0.3) == (0.0, pytest.approx(cap, rel=1e-14))
    assert ref.desired(v, -delta, 0.3) == (0.0, pytest.approx(-cap, rel=1e-14))
    assert ref.desired(v, -delta, 1.0)[1] == pytest.approx(-gamma_star, rel=1e-14)
    assert ref.desired(v, 0.0, 0.3) == (0.0, 0.0)
    # capped yaw rate means the steady lateral acceleration v gamma_d = 0.85 mu g exactly
    assert v * ref.desired(v, delta, 0.3)[1] == pytest.approx(0.85 * 0.3 * GRAVITY_MPS2, rel=1e-14)
    # standstill: both gamma* and the cap use max(v, v_min) -> finite
    assert math.isfinite(ref.desired(0.0, 0.3, 0.3)[1])
    assert ref.desired(0.0, 0.3, 0.3) == ref.desired(CP.reference_model.min_speed_mps, 0.3, 0.3)


@pytest.mark.parametrize("bad", [(math.nan, 0.01, 0.5), (20.0, math.inf, 0.5), (20.0, 0.01, 0.0),
                                 (20.0, 0.01, math.nan)])
def test_reference_rejects_bad_input(ref, bad):
    with pytest.raises(ValueError, match="non-finite or invalid"):
        ref.desired(*bad)


# ============================================================ MPC model and prediction matrices
@pytest.mark.parametrize("exact", [False, True])
@pytest.mark.parametrize("v,delta", [(25.0, 0.0), (12.0, 0.15), (1.0, -0.3)])
def test_discrete_model_matches_independent_build(v, delta, exact):
    mpc = YawMomentMPC(CP, CH, discretization="exact" if exact else "euler")
    A, B, E = mpc.discrete_model(v, delta)
    A_ref, B_ref, E_ref = augmented_model(v, delta, CP.mpc.sample_time_s, exact)
    # Euler: identical formulas (rounding only). Exact: compiled Taylor vs scipy's Pade expm,
    # both accurate to a few ulp of O(1) entries -> 1e-12 on the O(1) entries, 1e-18 absolute
    # on the O(1e-6) input columns.
    np.testing.assert_allclose(A, A_ref, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(B, B_ref, rtol=1e-11, atol=1e-18)
    np.testing.assert_allclose(E, E_ref, rtol=1e-11, atol=1e-15)


def test_prediction_model_degenerates_to_reference_model_at_zero_steer(ref):
    """Paper after Eq. 15: with cos(delta_f) = 1, A~ = A and E_c = B (Eq. 2-3)."""
    mpc = YawMomentMPC(CP, CH)
    v = 22.0
    A_aug, _, E_aug = mpc.discrete_model(v, 0.0)
    A, B = ref.state_matrices(v)
    ts = CP.mpc.sample_time_s
    np.testing.assert_allclose(A_aug[:2, :2], np.eye(2) + ts * A, rtol=1e-14)
    np.testing.assert_allclose(E_aug[:2], ts * B, rtol=1e-14)


@pytest.mark.parametrize("exact", [False, True])
def test_prediction_matrices_equal_brute_force_rollout(exact):
    rng = np.random.default_rng(1)
    mpc = YawMomentMPC(CP, CH, discretization="exact" if exact else "euler")
    n_p, n_c = mpc.n_p, mpc.n_c
    for _ in range(5):
        v = rng.uniform(2.0, 40.0)
        delta = rng.uniform(-0.3, 0.3)
        S_xi, S_u, S_w = mpc.prediction_matrices(v, delta)
        assert S_xi.shape == (2 * n_p, 3) and S_u.shape == (2 * n_p, n_c) and S_w.shape == (2 * n_p,)
        A, B, E = augmented_model(v, delta, CP.mpc.sample_time_s, exact)
        xi = np.array([rng.normal(0, 0.05), rng.normal(0, 0.3), rng.uniform(-4000, 4000)])
        dU = rng.uniform(-200, 200, n_c)
        w = delta
        # roll-out of Eq. 20-21, Delta u = 0 beyond N_c
        x = xi.copy()
        Y = []
        for j in range(n_p):
            x = A @ x + B * (dU[j] if j < n_c else 0.0) + E * w
            Y.append(x[:2])
        Y = np.concatenate(Y)
        Y_pred = S_xi @ xi + S_u @ dU + S_w * w
        # entries O(0.1-1); 20 steps of 3x3 products accumulate ~1e-15: 1e-10 leaves margin
        np.testing.assert_allclose(Y_pred, Y, rtol=0, atol=1e-10 * max(1.0, np.abs(Y).max()))
        # S_w is the cumulative sum of C A^i E (the printed Eq. 26 is not)
        CAE = [(np.linalg.matrix_power(A, i) @ E)[:2] for i in range(n_p)]
        np.testing.assert_allclose(S_w.reshape(n_p, 2), np.cumsum(CAE, axis=0), rtol=1e-10,
                                   atol=1e-16)
        # Toeplitz structure of Eq. 25: block (j, l) = C A^(j-l) B, zero above the diagonal
        for j in range(n_p):
            for col in range(n_c):
                blk = S_u[2 * j:2 * j + 2, col]
                if col > j:
                    assert np.all(blk == 0.0)
                else:
                    np.testing.assert_allclose(
                        blk, (np.linalg.matrix_power(A, j - col) @ B)[:2], rtol=1e-10, atol=1e-18)


def test_qp_matrices_are_the_cost_and_constraints():
    cp2 = load_controller(overrides={"mpc": {"weight_sideslip": 0.7}})  # exercise the beta rows
    rng = np.random.default_rng(2)
    for params in (CP, cp2):
        mpc = YawMomentMPC(params, CH)
        mp = params.mpc
        n_p, n_c = mpc.n_p, mpc.n_c
        beta, gamma, v, delta, beta_d, gamma_d, u_prev = 0.01, 0.12, 18.0, 0.04, 0.0, 0.2, 1500.0
        P, c, G, h_l, h_u = mpc.qp_matrices(beta, gamma, v, delta, beta_d, gamma_d, u_prev)
        S_xi, S_u, S_w = mpc.prediction_matrices(v, delta)
        Q = np.diag(np.tile([mp.weight_sideslip, mp.weight_yaw_rate], n_p))
        R = np.tile([beta_d, gamma_d], n_p)
        xi = np.array([beta, gamma, u_prev])

        def J(dU, S_xi=S_xi, S_u=S_u, S_w=S_w, xi=xi, R=R, Q=Q, w_inc=mp.weight_increment,
              delta=delta):                          # Eq. 28 evaluated by prediction
            e = S_xi @ xi + S_u @ dU + S_w * delta - R
            return e @ Q @ e + w_inc * dU @ dU

        # the QP objective 1/2 x'Px + c'x differs from J by a constant: check on random points
        for _ in range(5):
            x = rng.uniform(-200, 200, n_c)
            lhs = 0.5 * x @ P @ x + c @ x
            assert lhs == pytest.approx(J(x) - J(np.zeros(n_c)), rel=1e-9, abs=1e-15)
        H = S_u.T @ Q @ S_u + mp.weight_increment * np.eye(n_c)
        np.testing.assert_allclose(P, 2 * H, rtol=1e-12)
        np.testing.assert_allclose(c, 2 * S_u.T @ Q @ (S_xi @ xi + S_w * delta - R), rtol=1e-12)
        # Eq. 30-31: G = [I; lower-triangular ones], bounds on increments and on u(k-1) + cumsum
        np.testing.assert_array_equal(G, np.vstack([np.eye(n_c), np.tril(np.ones((n_c, n_c)))]))
        du, um = mp.yaw_moment_increment_max_nm, mp.yaw_moment_max_nm
        np.testing.assert_array_equal(h_l, np.r_[np.full(n_c, -du), np.full(n_c, -um - u_prev)])
        np.testing.assert_array_equal(h_u, np.r_[np.full(n_c, du), np.full(n_c, um - u_prev)])
        x = rng.uniform(-200, 200, n_c)
        np.testing.assert_allclose((G @ x)[n_c:] + u_prev, u_prev + np.cumsum(x), rtol=1e-14)


# (beta, gamma, v, delta, beta_d, gamma_d, u_prev): interior, increment bounds active, cumulative
# bound active (upper and lower), mixed, low speed below the guard
QP_CASES = [
    (0.0, 0.1, 20.0, 0.02, 0.0, 0.11, 0.0),
    (0.0, 0.1, 20.0, 0.02, 0.0, 0.1005, 0.0),
    (0.0, 0.1, 20.0, 0.02, 0.0, 0.3, 0.0),
    (0.0, 0.1, 20.0, 0.02, 0.0, 0.3, 3700.0),
    (0.01, -0.2, 30.0, -0.02, 0.0, 0.1, -3950.0),
    (0.0, 0.1, 1.0, 0.1, 0.0, 0.1, 1000.0),
    (0.02, 0.25, 35.0, 0.01, 0.0, 0.05, 3900.0),
]


@pytest.mark.parametrize("shortcut", [False, True])
@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("case", QP_CASES)
def test_qp_solution_matches_active_set_solver(case, solver, shortcut):
    *state, u_prev = case
    mpc = YawMomentMPC(CP, CH, solver=solver, unconstrained_shortcut=shortcut)
    mpc.reset(u_prev)
    u = mpc.step(*state)
    assert mpc.last_status == "solved" or (shortcut and mpc.last_status == "solved (unconstrained)")
    x = mpc.last_solution_nm
    P, c, G, h_l, h_u = mpc.qp_matrices(*state, u_prev_nm=u_prev)
    # independent exact active-set solver on the physical (unscaled) QP
    x_ref = qpsolvers.solve_qp(P, c, np.vstack([G, -G]), np.r_[h_u, -h_l], solver="daqp")
    assert x_ref is not None
    # interior point with eps 1e-8 on a QP whose Hessian condition number is ~1e3: the observed
    # deviation is <= 2e-7 of max|x|; 1e-6 relative is the acceptance band
    scale = np.abs(x_ref).max()
    assert scale > 1.0
    np.testing.assert_allclose(x, x_ref, rtol=0, atol=1e-6 * scale)
    du = CP.mpc.yaw_moment_increment_max_nm
    assert u == pytest.approx(u_prev + x_ref[0], abs=1e-6 * scale)
    assert abs(u - u_prev) <= du and abs(u) <= CP.mpc.yaw_moment_max_nm


def test_qp_cases_exercise_active_constraints():
    """The cases above include active increment and cumulative bounds (else the test is weak)."""
    kinds = set()
    for *state, u_prev in QP_CASES:
        mpc = YawMomentMPC(CP, CH)
        P, c, G, h_l, h_u = mpc.qp_matrices(*state, u_prev_nm=u_prev)
        x = qpsolvers.solve_qp(P, c, np.vstack([G, -G]), np.r_[h_u, -h_l], solver="daqp")
        gx = G @ x
        act = np.isclose(gx, h_u, rtol=0, atol=1e-6) | np.isclose(gx, h_l, rtol=0, atol=1e-6)
        n_c = mpc.n_c
        kinds.add("increment" if act[:n_c].any() else "none")
        if act[n_c:].any() and not np.allclose(x, np.sign(x[0]) * h_u[0]):
            kinds.add("cumulative")
    assert {"none", "increment", "cumulative"} <= kinds


# ===================================================================== closed loop, linear plant
@pytest.mark.parametrize("v,delta,mu", [(20.0, 0.03, 0.3), (30.0, 0.02, 0.3), (8.0, 0.1, 0.3),
                                        (20.0, 0.03, 1.0)])
@pytest.mark.parametrize("disc", ["euler", "exact"])
def test_step_yaw_rate_reference_tracked_on_linear_plant(ref, v, delta, mu, disc):
    """Default weights (weight_sideslip = 0): a steering step with the Eq. 6 reference.

    The Euler and exact discrete models have the same equilibria as the continuous plant (with
    Delta u = 0 the predicted free response is constant at the plant's steady state), so the
    incremental MPC has no steady-state offset on a plant that *is* its prediction model; the 2 %
    acceptance band only absorbs the settling tail. (On a mismatched plant -- e.g. C_r 20 % lower --
    the offset is several percent: the paper's formulation has no disturbance model.)
    """
    _, gamma_d = ref.desired(v, delta, mu)
    mpc = YawMomentMPC(CP, CH, discretization=disc)
    # the steady moment needed must lie inside the limits, else the test is about saturation
    At, Bt, Ec = continuous_model(v, delta)
    # gamma_ss(u) = g_d delta + g_u u with x_ss = -At^-1 (Bt u + Ec delta)
    g_u = -np.linalg.solve(At, Bt)[1]
    g_d = -np.linalg.solve(At, Ec)[1]
    u_ss = (gamma_d - g_d * delta) / g_u
    assert abs(u_ss) < 0.9 * CP.mpc.yaw_moment_max_nm
    out = simulate_linear_plant(mpc, v, delta, gamma_d, duration_s=3.0)
    tail = out[out[:, 0] > 2.5]
    err = np.abs(tail[:, 2] - gamma_d).max() / abs(gamma_d)
    assert err < 0.02
    assert tail[-1, 3] == pytest.approx(u_ss, rel=0.02)


def test_sideslip_weight_trades_yaw_rate_error_for_sideslip():
    """With weight_sideslip > 0 and beta_d = 0 (Eq. 6) one input cannot null both errors at steady
    state: the MPC settles on a compromise with a yaw-rate offset and a smaller |beta|. This is
    why the default config uses weight_sideslip = 0."""
    v, delta, gamma_d = 20.0, 0.03, 0.125
    runs = {}
    for qb in (0.0, 50.0):
        cp = load_controller(overrides={"mpc": {"weight_sideslip": qb}})
        out = simulate_linear_plant(YawMomentMPC(cp, CH), v, delta, gamma_d, duration_s=3.0)
        runs[qb] = out[-1]
    err0 = abs(runs[0.0][2] - gamma_d) / gamma_d
    err1 = abs(runs[50.0][2] - gamma_d) / gamma_d
    assert err0 < 1e-3
    assert err1 > 0.02
    assert abs(runs[50.0][1]) < abs(runs[0.0][1])


def test_limits_never_violated_with_aggressive_references():
    rng = np.random.default_rng(3)
    switch = np.cumsum(rng.uniform(0.05, 0.3, 100))
    levels = rng.uniform(-1.0, 1.0, 101)
    deltas = rng.uniform(-0.1, 0.1, 101)

    def reference(t):
        i = int(np.searchsorted(switch, t))
        return 5.0 + 30.0 * (0.5 + 0.5 * math.sin(0.7 * t)), deltas[i], levels[i]

    mpc = YawMomentMPC(CP, CH)
    out = simulate_linear_plant(mpc, 20.0, 0.0, 0.0, duration_s=6.0, reference=reference)
    u = np.r_[0.0, out[:, 3]]
    du = np.diff(u)
    u_max = CP.mpc.yaw_moment_max_nm
    du_max = CP.mpc.yaw_moment_increment_max_nm
    assert mpc.n_failures == 0
    # the clamps make the limits exact; the difference of two stored values adds one rounding of
    # numbers <= 4000 (ulp 9e-13), hence the 1e-9 N m allowance on the increments
    assert np.abs(u).max() <= u_max
    assert np.abs(du).max() <= du_max + 1e-9
    # and the run really pushed both limits (an interior-point optimum reaches an active bound
    # only to ~1e-11 relative, hence the 1e-6 N m)
    assert np.abs(u).max() > u_max - 1e-6
    assert np.mean(np.abs(du) > du_max - 1e-6) > 0.1


def test_planned_sequence_respects_cumulative_limit_near_saturation():
    mpc = YawMomentMPC(CP, CH)
    mpc.reset(3850.0)
    mpc.step(0.0, 0.0, 20.0, 0.0, 0.0, 0.5)             # wants much more positive moment
    plan = 3850.0 + np.cumsum(mpc.last_solution_nm)
    # interior-point solution: constraints hold to the solver tolerance (~1e-8 of the scaled
    # bound of 1 -> ~1e-6 N m); 1e-4 N m is generous
    assert plan.max() <= CP.mpc.yaw_moment_max_nm + 1e-4
    assert plan.max() == pytest.approx(CP.mpc.yaw_moment_max_nm, abs=1e-4)
    assert mpc.delta_mz_nm == pytest.approx(3850.0 + 150.0, abs=1e-6)


# ===================================================================== robustness and interface
@pytest.mark.parametrize("bad_index", range(6))
def test_nan_or_inf_input_raises_value_error(bad_index):
    mpc = YawMomentMPC(CP, CH)
    mpc.step(0.0, 0.1, 20.0, 0.02, 0.0, 0.15)
    before = mpc.delta_mz_nm
    args = [0.0, 0.1, 20.0, 0.02, 0.0, 0.15]
    args[bad_index] = math.nan if bad_index % 2 == 0 else math.inf
    with pytest.raises(ValueError, match="non-finite input"):
        mpc.step(*args)
    assert mpc.delta_mz_nm == before                     # state untouched


def test_unconstrained_shortcut_only_when_no_constraint_is_active():
    """The shortcut is taken for the interior case and never when a bound is active (there the
    unconstrained optimum is infeasible and piqp must run)."""
    interior, *_ = QP_CASES
    mpc = YawMomentMPC(CP, CH, unconstrained_shortcut=True)
    mpc.reset(interior[-1])
    mpc.step(*interior[:-1])
    assert mpc.last_status == "solved (unconstrained)"
    for *state, u_prev in QP_CASES[2:5]:
        mpc.reset(u_prev)
        mpc.step(*state)
        assert mpc.last_status == "solved"


def test_solver_failure_holds_previous_moment():
    mpc = YawMomentMPC(CP, CH, unconstrained_shortcut=False)
    u1 = mpc.step(0.0, 0.1, 20.0, 0.02, 0.0, 0.2)
    for s in mpc._native:                                # starve piqp of iterations
        s.settings.max_iter = 1
    u2 = mpc.step(0.0, 0.1, 20.0, 0.02, 0.0, 0.2)
    assert mpc.last_status == "PIQP_MAX_ITER_REACHED"
    assert u2 == u1 and math.isfinite(u2)
    assert mpc.n_failures == 1
    assert np.all(mpc.last_solution_nm == 0.0)


def test_standstill_uses_speed_guard():
    a = YawMomentMPC(CP, CH)
    b = YawMomentMPC(CP, CH)
    ua = a.step(0.0, 0.05, 0.0, 0.2, 0.0, 0.1)
    ub = b.step(0.0, 0.05, CP.mpc.min_speed_mps, 0.2, 0.0, 0.1)
    assert math.isfinite(ua) and ua == pytest.approx(ub, rel=1e-6)


def test_fixed_sample_time_override():
    mpc = YawMomentMPC(CP, CH, sample_time_s=0.005)
    assert mpc.sample_time_s == 0.005
    _, B, _ = mpc.discrete_model(20.0, 0.0)
    assert B[1] == pytest.approx(0.005 / IZ, rel=1e-14)     # Euler B_d = T_s / I_z (Eq. 18)
    with pytest.raises(ValueError, match="sample_time_s"):
        YawMomentMPC(CP, CH, sample_time_s=0.0)


def test_control_horizon_longer_than_prediction_horizon_is_a_config_error():
    with pytest.raises(ConfigError, match="control_horizon"):
        load_controller(overrides={"mpc": {"control_horizon": 25, "prediction_horizon": 20}})
    data = read_yaml(config_file("controllers", "default"))
    data["mpc"]["control_horizon"] = data["mpc"]["prediction_horizon"] + 1
    with pytest.raises(ConfigError, match="control_horizon"):
        build(ControllerParams, data, where="default.yaml:")


def test_reset_clips_and_restarts():
    mpc = YawMomentMPC(CP, CH)
    mpc.reset(1e6)
    assert mpc.delta_mz_nm == CP.mpc.yaw_moment_max_nm
    mpc.reset()
    assert mpc.delta_mz_nm == 0.0 and mpc.last_status == "not solved"
