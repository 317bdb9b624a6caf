"""Model-based allocation policies for the HubEV environments: the paper's reference and baselines.

Registered (:mod:`baselines.registration`) under these names; build one with
``hubev_gym.make_policy(name, env_or_loop_or_setup)``:

=================  ==================================================================================
name               allocation
=================  ==================================================================================
``reference``      the paper's lower layer: QP of Eq. 35-48 with the adaptive κ_c of Eq. 49-54
                   (:mod:`baselines.phase_plane`), then anti-slip regulation Eq. 55-60
                   (:mod:`baselines.anti_slip`)
``stability_only`` the same with κ_c = 1 (paper scenario 1, strategy 2: adhesion use only)
``uniform``        F_x and ΔM_z shared evenly (least-norm, Eq. 36-37), no QP, no anti-slip
                   (scenario 1 strategy 1; scenario 2 scheme 2 "MPC + uniform")
``mpc_uniform``    ``uniform``, insisting that the upper layer is the MPC
``no_control``     F_x shared evenly, ΔM_z ignored, no anti-slip (scenario 2 scheme 1)
``reference_no_asr`` the reference without its anti-slip stage (an ablation, not in the paper)
``reference_kappa_floor`` the reference with κ_c pinned at its floor ``allocation.kappa_c_min`` (an
                   ablation: the phase-plane stage switched off, :func:`kappa_floor_policy`)
``exact_loss``     the oracle: the exact per-step minimum of the true motor loss (map + idle model,
                   all on/off patterns) within the Eq. 45 bounds, with a pattern hysteresis, then
                   anti-slip (:mod:`baselines.exact_loss`); ``exact_loss_no_hysteresis`` without it
=================  ==================================================================================

Each is a torque policy (:class:`hubev_gym.policy.AllocationPolicy`) built from a setup:
``allocate(context)`` gives the torques, ``reset()`` starts an episode (the caller's signal),
``diagnostics`` holds κ_c, the QP status and the anti-slip flags of the last step. Attached to an
env, ``act(observation, info)`` maps the torques into its action space: exact in ``absolute``
mode, the nearest representable action in ``residual`` and ``nullspace`` envs (the nullspace
plane cannot express anti-slip's change of F_x). For a
:class:`~hubev_gym.envs.vector_env.HubEVVectorEnv`, ``make_batched_policy(name, vec_env)`` gives
the batched form of each of them (:mod:`baselines.batched`): one instance per copy, all N
allocated in one call per step.

**The allocation before anti-slip.** Every policy with an anti-slip stage (the reference and its
variants, ``exact_loss``) takes ``anti_slip=False`` (``make_policy(name, env, anti_slip=False)``):
its ``allocate`` then returns the allocation before Eq. 55-60, everything else unchanged. That is
the torque to give an env with ``safety_layer="asr"``, which applies the same stage (the setup's
gains and control period) itself: ``hubev-dataset`` builds its expert that way in such an env
(:mod:`agents.dataset`), so ASR runs once and a demand-meeting action mode (``pattern``) can
represent the expert's allocation.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from baselines.allocation_qp import (
    AllocationQP,
    AllocationResult,
    allocation_inputs,
    announced_bounds,
    input_constants,
)
from baselines.anti_slip import AntiSlip
from baselines.phase_plane import kappa_c
from baselines.uniform import uniform_torques
from hubev_gym import detmath
from hubev_gym._numba import compiled_entry
from hubev_gym.config import ConfigError, Setup
from hubev_gym.context import AllocationContext
from hubev_gym.control.effectiveness import even_split
from hubev_gym.plant.motor import MotorModel
from hubev_gym.policy import AllocationPolicy

POLICY_NAMES = ("reference", "stability_only", "uniform", "mpc_uniform", "no_control", "reference_no_asr",
                "reference_kappa_floor", "exact_loss", "exact_loss_no_hysteresis")
"""The names :func:`baselines.registration.register` gives these policies in the registry."""


class UniformPolicy(AllocationPolicy):
    """Even split of F_x and ΔM_z (min-norm torques), clipped to the motors' announced bounds
    (``torque_min_nm`` / ``torque_max_nm``: ∓Eq. 10 when healthy; a failed motor's announced
    bound after a fault, docs/design.md §14). What a dead motor cannot give is *not* moved to the
    others: the even split stays the paper's uniform strategy.

    ``require_mpc``: refuse, when attached, an env or closed loop whose upper layer is not the MPC
    (``mpc_uniform``: the paper's scheme 2, "MPC + uniform").
    """

    name = "uniform"
    batched_form = "hubev_gym.policy:RowwisePolicy"

    def __init__(self, setup: Setup, require_mpc: bool = False, name: str = "uniform"):
        super().__init__(setup)
        self.require_mpc = bool(require_mpc)
        self.name = name

    def attach(self, target: Any) -> None:
        layer = getattr(getattr(target, "unwrapped", target), "upper_layer", None)
        if self.require_mpc and layer != "mpc":
            raise ConfigError(f"policy {self.name!r} needs the upper layer 'mpc' (got upper_layer={layer!r})")
        super().attach(target)

    def allocate(self, ctx: AllocationContext) -> np.ndarray:
        return uniform_torques(ctx)


class NoControlPolicy(AllocationPolicy):
    """Even split of F_x only: no corrective yaw moment, no anti-slip; clipped to the announced
    bounds like :class:`UniformPolicy`."""

    name = "no_control"
    batched_form = "hubev_gym.policy:RowwisePolicy"

    def allocate(self, ctx: AllocationContext) -> np.ndarray:
        return even_split(ctx.effectiveness, ctx.fx_demand_n, 0.0, ctx.torque_min_nm, ctx.torque_max_nm)


class ReferencePolicy(AllocationPolicy):
    """The paper's lower layer: allocation QP + phase-plane κ_c (or a fixed κ_c) + anti-slip.

    Parameters
    ----------
    setup:
        The vehicle setup: ``controller`` gives ``allocation``, ``phase_plane`` and
        ``anti_slip``, ``vehicle`` the geometry and the motor map, ``scenario.simulation`` the
        control period (anti-slip's derivative).
    fixed_kappa_c:
        ``None`` for the adaptive Eq. 54 weight; a number in [0, 1] fixes κ_c (``1.0`` =
        stability-only).
    anti_slip:
        Apply Eq. 55-60 after the QP.
    name:
        The name it reports (``reference``, ``stability_only``, ``reference_no_asr``).
    """

    name = "reference"
    batched_form = "baselines.batched:BatchedReference"

    def __init__(self, setup: Setup, fixed_kappa_c: float | None = None, anti_slip: bool = True,
                 name: str = "reference"):
        super().__init__(setup)
        self.name = name
        veh, ctl = setup.vehicle, setup.controller
        ch = veh.chassis
        self.alloc_params = ctl.allocation
        self.phase_params = ctl.phase_plane
        if fixed_kappa_c is not None and not 0.0 <= fixed_kappa_c <= 1.0:
            raise ConfigError(f"fixed_kappa_c = {fixed_kappa_c}: must be in [0, 1]")
        self.fixed_kappa_c = fixed_kappa_c
        self.qp = AllocationQP(ctl.allocation, veh.motor.peak_torque_nm, ch.wheel_radius_m,
                               0.5 * ch.track_width_m)
        self._constants = input_constants(ctl.allocation, ch.wheel_radius_m, MotorModel(veh.motor).grid)
        z = np.ones(4)
        self._inputs = compiled_entry(allocation_inputs, z, z, z, z, z, self._constants)
        self._bounds = compiled_entry(announced_bounds, z, -z, z)
        self.asr = AntiSlip(ctl.anti_slip, setup.scenario.simulation.control_dt_s) if anti_slip else None

    def reset(self) -> None:
        self.qp.reset()
        if self.asr is not None:
            self.asr.reset()

    def kappa_c(self, ctx: AllocationContext) -> float:
        """κ_c of Eq. 54 from the context's phase-plane state (or the fixed value)."""
        return self.kappa_c_at(ctx.mu_hat, ctx.delta_rad, ctx.sideslip_rad, ctx.sideslip_rate_radps)

    def kappa_c_at(self, mu_hat: np.ndarray, delta_rad: float, beta_rad: float,
                   beta_dot_radps: float) -> float:
        """κ_c of Eq. 54 at μ̂ (4,), δ_f [rad], β [rad], β̇ [rad/s] (or the fixed value)."""
        if self.fixed_kappa_c is not None:
            return self.fixed_kappa_c
        mu_mean = 0.25 * float(mu_hat[0] + mu_hat[1] + mu_hat[2] + mu_hat[3])
        return kappa_c(self.phase_params, mu_mean, delta_rad, beta_rad, beta_dot_radps)

    def allocate(self, ctx: AllocationContext) -> np.ndarray:
        # Eq. 45 bound, Eq. 9 loss coefficients on both sides of zero, Eq. 39 weights
        hi, g_pos, g_neg, h = self._inputs(ctx.mu_hat, ctx.wheel_load_n, ctx.torque_limit_nm, ctx.torque_nm,
                                           ctx.omega_radps, self._constants)
        # ... within the announced motor bounds (docs/design.md §14): a stuck motor's known torque
        # leaves the QP (its share of the demand with it) and comes back after anti-slip
        lo, hi, fixed, n_fixed = self._bounds(hi, ctx.torque_min_nm, ctx.torque_max_nm)
        k_c = self.kappa_c(ctx)
        res = self.solve_qp(ctx.effectiveness, ctx.fx_demand_n, ctx.yaw_moment_demand_nm, lo, hi, fixed,
                            n_fixed, g_pos, g_neg, h, k_c)
        torque = res.torque_nm
        if self.asr is not None:
            torque = self.asr.apply(torque, ctx.slip_ratio)
        return self.finish(torque, fixed, n_fixed, k_c, res)

    # the stages of allocate, shared with the batched form (baselines.batched)
    def solve_qp(self, b_d: np.ndarray, fx: float, mz: float, lo: np.ndarray, hi: np.ndarray,
                 fixed: np.ndarray, n_fixed: int, g_pos: np.ndarray, g_neg: np.ndarray, h: np.ndarray,
                 k_c: float) -> AllocationResult:
        """The QP for demand (F_x [N], ΔM_z [N·m]) less the fixed motors' share, within the bounds
        ``lo``/``hi`` (4,) of :func:`announced_bounds` (``fixed`` (4,), ``n_fixed`` from it)."""
        if n_fixed:
            fx -= detmath.dot(b_d[0], fixed)   # in index order, not BLAS's
            mz -= detmath.dot(b_d[1], fixed)
        return self.qp.solve(b_d, fx, mz, lo, hi, g_pos, g_neg, h, k_c)

    def finish(self, torque: np.ndarray, fixed: np.ndarray, n_fixed: int, k_c: float,
               res: AllocationResult) -> np.ndarray:
        """The fixed motors' torques put back into ``torque`` (4,) (after anti-slip), the step's
        :attr:`diagnostics` set; returns the commands (4,) [N·m]."""
        if n_fixed:
            torque = np.where(fixed != 0.0, fixed, torque)
        self.diagnostics = {"kappa_c": max(k_c, self.alloc_params.kappa_c_min), "qp_status": res.status,
                            "qp_iterations": res.iterations,
                            "asr_active": None if self.asr is None else self.asr.active.copy()}
        return torque


def kappa_floor_policy(setup: Setup, name: str = "reference_kappa_floor",
                       anti_slip: bool = True) -> ReferencePolicy:
    """The reference with κ_c fixed at the setup's floor ``controller.allocation.kappa_c_min``: the
    loss-weighted allocation everywhere, whatever the phase plane says (the ESC series shows what
    the adaptive κ_c buys against it); ``anti_slip`` as :class:`ReferencePolicy`'s."""
    return ReferencePolicy(setup, fixed_kappa_c=setup.controller.allocation.kappa_c_min, anti_slip=anti_slip,
                           name=name)
