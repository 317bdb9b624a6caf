"""Batched forms of the model-based policies, for :class:`~hubev_gym.envs.vector_env.HubEVVectorEnv`.

``make_batched_policy(name, vec_env)`` (:func:`hubev_gym.registry.make_batched_policy`) builds N
instances of a registered policy (one per copy: its own piqp workspace, anti-slip state, pattern
hysteresis) and allocates all N from the vector env's batched ``info["context"]`` in one call:

* :class:`BatchedReference` — every policy built on :class:`~baselines.policies.ReferencePolicy`
  (``reference``, ``stability_only``, ``reference_no_asr``, ``reference_kappa_floor``);
* :class:`BatchedExactLoss` — :class:`~baselines.exact_loss.ExactLossPolicy` (``exact_loss``,
  ``exact_loss_no_hysteresis``);
* ``uniform``, ``mpc_uniform``, ``no_control`` (stateless, a few µs) are
  :class:`~hubev_gym.policy.RowwisePolicy`: each copy's own ``allocate`` on its row.

What runs over all rows in one compiled call: the QP inputs and the announced bounds
(:func:`reference_inputs_rows`, :func:`announced_bounds_rows`: the single policy's own kernels
looped over the rows), anti-slip (:class:`~hubev_gym.control.anti_slip.AntiSlipRows`) and the
``absolute`` action mapping (:meth:`~hubev_gym.actions.AbsoluteAction.action_for_rows`).
With ``allocation.solver: exact`` (the default) the allocation QPs of all rows are one compiled
call too (:func:`~baselines.allocation_qp.solve_exact_rows`: per row the single solve's kernel).
What stays per vehicle, through the single policy's own stages (``solve_qp`` / ``choose``,
``finish``): κ_c (plain Python, a few floats), a piqp solve (the same solver, settings and
workspace) or the exact pattern search with its hysteresis, the diagnostics. Row k is therefore
``policies[k].allocate`` of row k, bit for bit (tests/test_batched_policies.py).
"""

from __future__ import annotations

from collections.abc import Sequence

import numba
import numpy as np

from baselines.allocation_qp import (
    STATUSES,
    AllocationResult,
    InputConstants,
    allocation_inputs,
    announced_bounds,
    solve_exact_rows,
    torque_bounds,
)
from baselines.exact_loss import ExactLossPolicy
from baselines.policies import ReferencePolicy
from hubev_gym.context import AllocationContext
from hubev_gym.control.anti_slip import AntiSlipRows
from hubev_gym.policy import AllocationPolicy, BatchedPolicy


@numba.njit(cache=True)
def reference_inputs_rows(mu_hat: np.ndarray, wheel_load_n: np.ndarray, torque_limit_nm: np.ndarray,
                          torque_nm: np.ndarray, omega_radps: np.ndarray, torque_min_nm: np.ndarray,
                          torque_max_nm: np.ndarray, k: InputConstants):
    """:func:`allocation_inputs` then :func:`announced_bounds` on every row of (N, 4) arrays:
    (lo, hi, fixed, g⁺, |g⁻|, H) each (N, 4) and n_fixed (N,) int."""
    n = mu_hat.shape[0]
    lo, hi, fixed = np.empty((n, 4)), np.empty((n, 4)), np.empty((n, 4))
    g_pos, g_neg, h = np.empty((n, 4)), np.empty((n, 4)), np.empty((n, 4))
    n_fixed = np.empty(n, np.int64)
    for r in range(n):
        t_max, g_pos[r], g_neg[r], h[r] = allocation_inputs(mu_hat[r], wheel_load_n[r], torque_limit_nm[r],
                                                            torque_nm[r], omega_radps[r], k)
        lo[r], hi[r], fixed[r], n_fixed[r] = announced_bounds(t_max, torque_min_nm[r], torque_max_nm[r])
    return lo, hi, fixed, g_pos, g_neg, h, n_fixed


@numba.njit(cache=True)
def announced_bounds_rows(mu_hat: np.ndarray, wheel_load_n: np.ndarray, radius_m: float,
                          torque_limit_nm: np.ndarray, torque_min_nm: np.ndarray, torque_max_nm: np.ndarray):
    """:func:`torque_bounds` then :func:`announced_bounds` on every row of (N, 4) arrays:
    (lo, hi, fixed) each (N, 4) and n_fixed (N,) int."""
    n = mu_hat.shape[0]
    lo, hi, fixed = np.empty((n, 4)), np.empty((n, 4)), np.empty((n, 4))
    n_fixed = np.empty(n, np.int64)
    for r in range(n):
        t_max = torque_bounds(mu_hat[r], wheel_load_n[r], radius_m, torque_limit_nm[r])
        lo[r], hi[r], fixed[r], n_fixed[r] = announced_bounds(t_max, torque_min_nm[r], torque_max_nm[r])
    return lo, hi, fixed, n_fixed


def _same(a, b) -> bool:
    """Equal constants (numbers, arrays, NamedTuples of them)."""
    if isinstance(a, tuple):
        return isinstance(b, tuple) and len(a) == len(b) and all(map(_same, a, b))
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and np.array_equal(a, b)
    return a == b


def _shared(policies: Sequence[AllocationPolicy], attr: str):
    """``policies[0].attr``, which every policy must have equal: the row kernels take it once
    (a randomised copy differs in its mass only, which these policies do not read)."""
    value = getattr(policies[0], attr)
    for k, p in enumerate(policies):
        if not _same(getattr(p, attr), value):
            raise ValueError(f"batched policy: policy {k}'s {attr} differs from policy 0's (the row kernels "
                             "share it: build the copies' policies from setups of the same vehicle)")
    return value


def _rows(a: np.ndarray) -> np.ndarray:
    """A context field as the kernels read it: float64, C order (a no-op for a vector env's)."""
    return np.ascontiguousarray(a, dtype=float)


class _WithAntiSlip(BatchedPolicy):
    """The shared part: the copies' anti-slip stages stepped together (none without anti-slip)."""

    def __init__(self, policies: Sequence[AllocationPolicy]):
        super().__init__(policies)
        stages = [p.asr for p in self.policies]
        if any((s is None) != (stages[0] is None) for s in stages):
            raise ValueError(f"{type(self).__name__}: some policies have anti-slip and some not")
        self.asr = None if stages[0] is None else AntiSlipRows(stages)

    def _anti_slip(self, torque: np.ndarray, ctx: AllocationContext) -> np.ndarray:
        return torque if self.asr is None else self.asr.apply(torque, ctx.slip_ratio)


class BatchedReference(_WithAntiSlip):
    """:class:`~baselines.policies.ReferencePolicy` (QP + κ_c + anti-slip) for N copies."""

    policy_class = ReferencePolicy

    def __init__(self, policies: Sequence[ReferencePolicy]):
        super().__init__(policies)
        self._constants = _shared(self.policies, "_constants")
        exact = [p.qp.params.solver == "exact" for p in self.policies]
        # the exact solver runs over all rows in one call (solve_exact_rows), with the scaling all share
        self._scaling = _shared([p.qp for p in self.policies], "scaling") if all(exact) else None

    def _allocate(self, ctx: AllocationContext) -> np.ndarray:
        lo, hi, fixed, g_pos, g_neg, h, n_fixed = reference_inputs_rows(
            _rows(ctx.mu_hat), _rows(ctx.wheel_load_n), _rows(ctx.torque_limit_nm), _rows(ctx.torque_nm),
            _rows(ctx.omega_radps), _rows(ctx.torque_min_nm), _rows(ctx.torque_max_nm), self._constants)
        b_d, mu_hat = _rows(ctx.effectiveness), _rows(ctx.mu_hat)
        delta, beta = ctx.delta_rad.tolist(), ctx.sideslip_rad.tolist()
        beta_dot = ctx.sideslip_rate_radps.tolist()
        nf = n_fixed.tolist()
        k_c = [p.kappa_c_at(mu_hat[k], delta[k], beta[k], beta_dot[k]) for k, p in enumerate(self.policies)]
        if self._scaling is not None:
            results = self._solve_exact(ctx, b_d, lo, hi, fixed, n_fixed, g_pos, g_neg, h, k_c)
        else:
            fx, mz = ctx.fx_demand_n.tolist(), ctx.yaw_moment_demand_nm.tolist()
            results = [p.solve_qp(b_d[k], fx[k], mz[k], lo[k], hi[k], fixed[k], nf[k], g_pos[k], g_neg[k],
                                  h[k], k_c[k]) for k, p in enumerate(self.policies)]
        torque = np.empty((self.n, 4))
        for k, res in enumerate(results):
            torque[k] = res.torque_nm
        steps = list(zip(k_c, results, strict=True))
        torque = self._anti_slip(torque, ctx)
        for k, (p, (k_c, res)) in enumerate(zip(self.policies, steps, strict=True)):
            torque[k] = p.finish(torque[k], fixed[k], nf[k], k_c, res)
        return torque

    def _solve_exact(self, ctx, b_d, lo, hi, fixed, n_fixed, g_pos, g_neg, h, k_c) -> list[AllocationResult]:
        """Every row's QP in one :func:`solve_exact_rows` call (κ_c floored as
        :meth:`AllocationQP.solve` floors it)."""
        floors = [p.alloc_params.kappa_c_min for p in self.policies]
        k_c = np.array([min(max(float(k), f), 1.0) for k, f in zip(k_c, floors, strict=True)])
        u, code, fx_met, mz_met, iters = solve_exact_rows(
            b_d, _rows(ctx.fx_demand_n), _rows(ctx.yaw_moment_demand_nm), lo, hi, fixed, n_fixed, g_pos,
            g_neg, h, k_c, self._scaling)
        fx_l, mz_l, it_l = fx_met.tolist(), mz_met.tolist(), iters.tolist()
        return [AllocationResult(u[k], STATUSES[c], fx_l[k], mz_l[k], it_l[k])
                for k, c in enumerate(code.tolist())]


class BatchedExactLoss(_WithAntiSlip):
    """:class:`~baselines.exact_loss.ExactLossPolicy` (exact loss minimum + hysteresis + anti-slip)
    for N copies."""

    policy_class = ExactLossPolicy

    def __init__(self, policies: Sequence[ExactLossPolicy]):
        super().__init__(policies)
        self._radius_m = _shared(self.policies, "radius_m")

    def _allocate(self, ctx: AllocationContext) -> np.ndarray:
        lo, hi, fixed, n_fixed = announced_bounds_rows(
            _rows(ctx.mu_hat), _rows(ctx.wheel_load_n), self._radius_m, _rows(ctx.torque_limit_nm),
            _rows(ctx.torque_min_nm), _rows(ctx.torque_max_nm))
        b_d, omega = _rows(ctx.effectiveness), _rows(ctx.omega_radps)
        fx, mz = ctx.fx_demand_n.tolist(), ctx.yaw_moment_demand_nm.tolist()
        nf = n_fixed.tolist()
        torque = np.empty((self.n, 4))
        codes = []
        for k, p in enumerate(self.policies):
            torque[k], code = p.choose(b_d[k], fx[k], mz[k], lo[k], hi[k], fixed[k], nf[k], omega[k])
            codes.append(code)
        torque = self._anti_slip(torque, ctx)
        for k, (p, code) in enumerate(zip(self.policies, codes, strict=True)):
            torque[k] = p.finish(torque[k], fixed[k], nf[k], code)
        return torque
