"""The ``exact_loss`` oracle (baselines/exact_loss.py): exact against an independent MILP, never above
the reference's true loss, demand and bounds, the fallback, the hysteresis, the registry."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from scipy.optimize import Bounds, LinearConstraint, milp

import hubev_gym
from baselines.allocation_qp import announced_bounds, demand_feasible, torque_bounds
from baselines.exact_loss import N_PATTERNS, ExactLossPolicy, exact_patterns, true_loss_w
from hubev_gym.config import load_scenario
from hubev_gym.control.effectiveness import effectiveness_matrix
from hubev_gym.plant.motor import IDLE_IDEAL_OFF, IDLE_PM, can_switch_off, map_loss_w, zero_command_loss_w


@pytest.fixture(scope="module")
def setup():
    return load_scenario("dlc_high_mu")


@pytest.fixture(scope="module")
def oracle(setup):
    return ExactLossPolicy(setup, anti_slip=False)


def _milp_pattern(b_d, fx, mz, lo, hi, omega, pattern, t_off, idle, grid):
    """Independent minimum of one on/off pattern: the SOS2 (λ) MILP of the piecewise-linear map
    loss, breakpoints and costs taken from the 2-D ``map_loss_w`` directly, solved by HiGHS.
    None if the pattern is infeasible."""
    t_grid = grid.torque0_nm + grid.torque_step_nm * np.arange(grid.loss_w.shape[0])
    const = 0.0
    blocks = []  # per on motor: breakpoints, allowed segments
    fixed_u = np.zeros(4)
    for i in range(4):
        may_off = can_switch_off(omega[i], idle)
        if not pattern >> i & 1:
            if not (lo[i] <= 0.0 <= hi[i]):
                return None
            const += zero_command_loss_w(omega[i], idle, grid) if may_off else map_loss_w(0.0, omega[i], grid)
            blocks.append(None)
            continue
        p = np.concatenate((t_grid, -t_grid, [lo[i], hi[i], -t_off, t_off]))
        p = np.unique(p[(p >= lo[i]) & (p <= hi[i])])
        segs = [(k, k + 1) for k in range(len(p) - 1)]
        if may_off:
            segs = [s for s in segs if not (p[s[0]] >= -t_off and p[s[1]] <= t_off)]  # the off band
            p_ok = np.abs(p) >= t_off
        else:
            p_ok = np.ones(len(p), bool)
        if may_off:  # an on motor never commands exactly 0 in this pattern (that is "off")
            p_ok &= p != 0.0
        if not p_ok.any():
            return None
        blocks.append((p, segs, p_ok, may_off))
    # variables: per on motor λ (len p) then z (len segs + isolated points)
    cost, integ, ub = [], [], []
    layout = []
    n = 0
    for i, blk in enumerate(blocks):
        if blk is None:
            layout.append(None)
            continue
        p, segs, p_ok, may_off = blk
        # isolated allowed points (an allowed point with no allowed segment next to it)
        in_seg = np.zeros(len(p), bool)
        for a, b in segs:
            in_seg[a] = in_seg[b] = True
        iso = [k for k in range(len(p)) if p_ok[k] and not in_seg[k]]
        nl, nz = len(p), len(segs) + len(iso)
        layout.append((n, nl, nz, segs, iso))
        cost += [map_loss_w(t, omega[i], grid) for t in p] + [0.0] * nz
        integ += [0] * nl + [1] * nz
        ub += [1.0] * (nl + nz)
        n += nl + nz
    if n == 0:
        if abs(b_d[0] @ fixed_u - fx) < 1e-6 and abs(b_d[1] @ fixed_u - mz) < 1e-6:
            return const
        return None
    rows = []
    for lay in layout:
        if lay is None:
            continue
        s, nl, nz, segs, iso = lay
        r = np.zeros(n)
        r[s:s + nl] = 1.0
        rows.append((r, 1.0, 1.0))      # Σ λ = 1
        r = np.zeros(n)
        r[s + nl:s + nl + nz] = 1.0
        rows.append((r, 1.0, 1.0))      # one segment / isolated point
        for k in range(nl):             # λ_k only on a chosen segment's ends
            r = np.zeros(n)
            r[s + k] = 1.0
            for q, (a, b) in enumerate(segs):
                if k in (a, b):
                    r[s + nl + q] = -1.0
            for q, kk in enumerate(iso):
                if kk == k:
                    r[s + nl + len(segs) + q] = -1.0
            rows.append((r, -np.inf, 0.0))
    for row, target in ((0, fx), (1, mz)):
        r = np.zeros(n)
        for i, lay in enumerate(layout):
            if lay is None:
                continue
            s, nl = lay[0], lay[1]
            r[s:s + nl] = b_d[row, i] * blocks[i][0]
        rows.append((r, target, target))
    A = np.array([r for r, _, _ in rows])
    lhs, rhs = [a for _, a, _ in rows], [b for _, _, b in rows]
    res = milp(np.array(cost), constraints=LinearConstraint(A, lhs, rhs),
               integrality=np.array(integ), bounds=Bounds(0.0, np.array(ub)),
               options={"mip_rel_gap": 1e-10, "presolve": True})
    if res.status != 0:
        return None
    u = np.zeros(4)
    for i, lay in enumerate(layout):
        if lay is not None:
            u[i] = res.x[lay[0]:lay[0] + lay[1]] @ blocks[i][0]
    _milp_pattern.last_u = u
    return res.fun + const


def _random_context(rng, setup):
    ch = setup.vehicle.chassis
    delta = rng.uniform(-0.15, 0.15)
    b_d = effectiveness_matrix(delta, ch.cg_to_front_axle_m, ch.track_width_m, ch.wheel_radius_m,
                               np.zeros((2, 4)))
    cap = rng.uniform(50.0, 1250.0, 4)
    lo, hi = -cap, cap.copy()
    if rng.random() < 0.2:                       # an announced open motor
        k = rng.integers(4)
        lo[k] = hi[k] = 0.0
    omega = rng.uniform(0.0, 150.0) * (1.0 + rng.uniform(-0.05, 0.05, 4))
    if rng.random() < 0.15:                      # reversing
        omega = -omega
    u = rng.uniform(lo, hi)
    v = b_d @ u
    if rng.random() < 0.3:                       # light demands: the vertices matter most
        v *= 0.05
    return b_d, float(v[0]), float(v[1]), lo, hi, omega


@pytest.mark.parametrize("idle_code", [IDLE_IDEAL_OFF, IDLE_PM])
def test_exact_against_an_independent_milp(setup, oracle, idle_code):
    """Every pattern's minimum equals the SOS2 MILP's (HiGHS, gap 1e-10). Tolerance 1e-6 relative +
    1e-3 W: HiGHS meets the equalities to its primal feasibility tolerance 1e-7 in λ, i.e. ~1e-4 N·m
    of torque at ~10 W/(N·m) of map slope; the enumeration itself is exact to round-off."""
    rng = np.random.default_rng(12 + idle_code)
    idle = oracle.idle._replace(code=idle_code)
    grid, t_off = oracle.grid, oracle.t_off
    best_cost, best_u = np.empty(N_PATTERNS), np.empty((N_PATTERNS, 4))
    checked = 0
    for _ in range(6):
        b_d, fx, mz, lo, hi, omega = _random_context(rng, setup)
        exact_patterns(b_d, fx, mz, lo, hi, omega, t_off, idle, grid, best_cost, best_u)
        fixed_on = sum(1 << i for i in range(4) if not can_switch_off(omega[i], idle))
        for pat in range(N_PATTERNS):
            ref = _milp_pattern(b_d, fx, mz, lo, hi, omega, pat, t_off, idle, grid)
            # the oracle's pattern bit is u_i != 0; a motor that cannot switch off is "on" in the MILP
            # on all of [lo, hi], 0 included: its MILP pattern covers the oracle's with that bit 0 too
            covered = [q for q in range(N_PATTERNS)
                       if (q & ~fixed_on) == (pat & ~fixed_on) and (q & fixed_on) & ~pat == 0]
            mine = min(best_cost[q] for q in covered)
            if ref is None:
                # the MILP finds no point: the enumeration must not either
                assert not np.isfinite(mine), (pat, mine)
                continue
            assert np.isfinite(mine), (pat, ref)
            assert abs(mine - ref) <= 1e-6 * abs(ref) + 1e-3, (pat, mine, ref)
            # the reported cost is the true loss of the reported torques, and they meet the demand
            u = best_u[pat]
            if np.isfinite(best_cost[pat]):
                true = true_loss_w(u, omega, t_off, idle, grid)
                assert abs(true - best_cost[pat]) <= 1e-6 * abs(ref) + 1e-6
                assert np.allclose(b_d @ u, [fx, mz], rtol=1e-7, atol=1e-6)
                assert np.all(u >= lo) and np.all(u <= hi)
            checked += 1
    assert checked >= 20


@pytest.mark.parametrize("idle_code", [IDLE_IDEAL_OFF, IDLE_PM])
def test_demand_bounds_and_fallback(setup, oracle, idle_code):
    rng = np.random.default_rng(99 + idle_code)
    oracle.idle = oracle.idle._replace(code=idle_code)
    try:
        n_scaled = 0
        for _ in range(40):
            b_d, fx, mz, lo, hi, omega = _random_context(rng, setup)
            if rng.random() < 0.3:
                fx *= 4.0                        # beyond the reachable set mostly
            feasible = demand_feasible(b_d, lo, hi, fx, mz, oracle.row_scale)
            u, code, fx_met, mz_met = oracle.solve(b_d, fx, mz, lo, hi, omega)
            assert np.all(u >= lo - 1e-9) and np.all(u <= hi + 1e-9)
            may_off = np.array([can_switch_off(w, oracle.idle) for w in omega])
            assert np.all((u == 0.0) | (np.abs(u) >= oracle.t_off) | ~may_off)  # the plant keeps on motors on
            assert code != 3
            assert abs(b_d[0] @ u - fx_met) <= 1e-6 * (1 + abs(fx_met))
            assert abs(b_d[1] @ u - mz_met) <= 1e-6 * (1 + abs(mz_met))
            if feasible:
                assert code == 0 and fx_met == fx and mz_met == mz
            else:
                n_scaled += 1
                assert code in (1, 2)
                assert abs(fx_met) < abs(fx)
                if code == 1:
                    assert mz_met == mz
        assert n_scaled >= 3
    finally:
        oracle.idle = ExactLossPolicy(setup).idle


@pytest.mark.parametrize("env_id", ["HubEV-DLC-LowMu-v0", "HubEV-SplitMu-Launch-v0"])  # ideal-off, pm
def test_never_above_the_reference_at_the_same_context(env_id):
    """At the contexts of a reference run, the oracle's true loss <= the reference QP's (no anti-slip
    on either), both evaluated with the map and the idle model at the commands. The plant switches
    off a QP command inside the off band (|T| < t_off, where the idle model allows it), so the
    reference is taken as the plant runs it (those commands at 0) and the oracle solves the demand
    that point meets: the reference's point is then feasible for the oracle, which must not lose."""
    env = gym.make(env_id)
    ref = hubev_gym.make_policy("reference_no_asr", env)
    ora = ExactLossPolicy(env.unwrapped.setup, anti_slip=False, hysteresis_w=0.0)
    drive = hubev_gym.make_policy("reference", env)
    obs, info = env.reset(seed=3)
    drive.reset()
    t_off, idle, grid = ora.t_off, ora.idle, ora.grid
    compared = savings = 0.0
    for step in range(400):
        ctx = env.unwrapped.context
        if step % 4 == 0 and not np.any(ctx.torque_min_nm == ctx.torque_max_nm):
            u_ref = ref.allocate(ctx).copy()
            band = (np.abs(u_ref) < t_off) & np.array([can_switch_off(w, idle) for w in ctx.omega_radps])
            u_ref[band] = 0.0
            t_max = torque_bounds(ctx.mu_hat, ctx.wheel_load_n, ora.radius_m, ctx.torque_limit_nm)
            lo, hi, _, _ = announced_bounds(t_max, ctx.torque_min_nm, ctx.torque_max_nm)
            fx, mz = ctx.effectiveness @ u_ref
            u_ora, code, _, _ = ora.solve(ctx.effectiveness, float(fx), float(mz), lo, hi, ctx.omega_radps)
            assert code == 0
            l_ref = true_loss_w(u_ref, ctx.omega_radps, t_off, idle, grid)
            l_ora = true_loss_w(u_ora, ctx.omega_radps, t_off, idle, grid)
            assert l_ora <= l_ref + 1e-6 * l_ref + 1e-3, (step, l_ora, l_ref, u_ora, u_ref)
            compared += 1
            savings += l_ref - l_ora
        obs, _, term, trunc, info = env.step(drive.act(obs, info))
        if term or trunc:
            break
    env.close()
    assert compared >= 20
    assert savings > 0.0


def test_hysteresis_keeps_the_pattern_and_registry(setup):
    env = gym.make("HubEV-DLC-HighMu-v0")
    for name in ("exact_loss", "exact_loss_no_hysteresis"):
        assert name in hubev_gym.policy_registry
    switches = {}
    for name in ("exact_loss", "exact_loss_no_hysteresis"):
        pol = hubev_gym.make_policy(name, env)
        obs, info = env.reset(seed=0)
        pol.reset()
        for _ in range(300):
            obs, _, term, trunc, info = env.step(pol.act(obs, info))
            if term or trunc:
                break
        switches[name] = pol.n_switches
    env.close()
    assert switches["exact_loss"] < switches["exact_loss_no_hysteresis"]
    with pytest.raises(hubev_gym.config.errors.ConfigError):
        ExactLossPolicy(setup, hysteresis_w=-1.0)
