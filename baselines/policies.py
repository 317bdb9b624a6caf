"""Model-based allocation policies for the HubEV environments: the paper's reference and baselines.

``make_policy(name, env)`` with ``name`` one of :data:`POLICY_NAMES`:

=================  ==================================================================================
name               allocation
=================  ==================================================================================
``reference``      the paper's lower layer: QP of Eq. 35-48 with the adaptive κ_c of Eq. 49-54
                   (:mod:`baselines.phase_plane`), then anti-slip regulation Eq. 55-60
                   (:mod:`baselines.anti_slip`)
``stability_only`` the same with κ_c = 1 (paper scenario 1, strategy 2: adhesion use only)
``uniform``        F_x and ΔM_z shared evenly (least-norm, Eq. 36-37), no QP, no anti-slip
                   (scenario 1 strategy 1; scenario 2 scheme 2 "MPC + uniform")
``mpc_uniform``    ``uniform``, insisting that the env's upper layer is the MPC
``no_control``     F_x shared evenly, ΔM_z ignored, no anti-slip (scenario 2 scheme 1)
``reference_no_asr`` the reference without its anti-slip stage (an ablation, not in the paper)
=================  ==================================================================================

Every policy has ``act(observation, info) -> action`` (in the env's action space; torques are read
from ``info["context"]``) and SB3's ``predict(observation, state, episode_start, deterministic)``
for a single, unwrapped-reachable env. A policy recognises a new episode by the context's clock
going back, and resets its state (anti-slip flags, slip memory). ``allocate(context)`` gives the
torques directly; ``diagnostics`` holds κ_c, the QP status and the anti-slip flags of the last step.
Actions are exact in ``absolute`` mode; ``residual`` and ``nullspace`` envs get the nearest
representable action (the nullspace plane cannot express anti-slip's change of F_x).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from baselines.allocation_qp import AllocationQP, allocation_inputs
from baselines.anti_slip import AntiSlip
from baselines.phase_plane import kappa_c
from baselines.uniform import uniform_torques
from hubev_gym._numba import compiled_entry
from hubev_gym.control.effectiveness import even_split
from hubev_gym.simulation import AllocationContext

POLICY_NAMES = ("reference", "stability_only", "uniform", "mpc_uniform", "no_control", "reference_no_asr")


class AllocationPolicy:
    """Base: torques from the context, mapped to the env's action space."""

    name = "base"

    def __init__(self, env: Any):
        self.env = env.unwrapped
        self.setup = self.env.setup
        self.diagnostics: dict[str, Any] = {}
        self._last_time = math.inf

    @property
    def action_type(self):
        return self.env.action_type

    def reset(self) -> None:
        """Start of an episode."""

    def allocate(self, ctx: AllocationContext) -> np.ndarray:
        raise NotImplementedError

    def __call__(self, ctx: AllocationContext) -> np.ndarray:
        """Torques [N·m] (4,) for ``ctx``; resets itself when a new episode starts."""
        if ctx.time_s < self._last_time or ctx.time_s == 0.0:
            self.reset()
        self._last_time = ctx.time_s
        return self.allocate(ctx)

    def act(self, observation: np.ndarray, info: dict) -> np.ndarray:
        """Action for the env's action space from ``info["context"]`` (the observation is unused)."""
        ctx = info["context"]
        return self.action_type.action_for(self(ctx), ctx)

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = True) -> tuple[np.ndarray, None]:
        """SB3-style: reads the context from the env this policy was made for."""
        return self.act(observation, {"context": self.env.context}), None


class UniformPolicy(AllocationPolicy):
    """Even split of F_x and ΔM_z (min-norm torques), clipped to the motors' limits."""

    name = "uniform"

    def allocate(self, ctx: AllocationContext) -> np.ndarray:
        return uniform_torques(ctx)


class NoControlPolicy(AllocationPolicy):
    """Even split of F_x only: no corrective yaw moment, no anti-slip."""

    name = "no_control"

    def allocate(self, ctx: AllocationContext) -> np.ndarray:
        return even_split(ctx.effectiveness, ctx.fx_demand_n, 0.0, ctx.torque_limit_nm)


class ReferencePolicy(AllocationPolicy):
    """The paper's lower layer: allocation QP + phase-plane κ_c (or a fixed κ_c) + anti-slip.

    Parameters
    ----------
    env:
        The environment (its ``setup.controller`` gives ``allocation``, ``phase_plane`` and
        ``anti_slip``).
    fixed_kappa:
        ``None`` for the adaptive Eq. 54 weight; a number in [0, 1] fixes κ_c (``1.0`` =
        stability-only).
    anti_slip:
        Apply Eq. 55-60 after the QP.
    """

    name = "reference"

    def __init__(self, env: Any, fixed_kappa: float | None = None, anti_slip: bool = True):
        super().__init__(env)
        veh, ctl = self.setup.vehicle, self.setup.controller
        ch = veh.chassis
        self.alloc_params = ctl.allocation
        self.phase_params = ctl.phase_plane
        if fixed_kappa is not None and not 0.0 <= fixed_kappa <= 1.0:
            raise ValueError(f"fixed_kappa = {fixed_kappa}: must be in [0, 1]")
        self.fixed_kappa = fixed_kappa
        self.radius = ch.wheel_radius_m
        self.qp = AllocationQP(ctl.allocation, veh.motor.peak_torque_nm, ch.wheel_radius_m,
                               0.5 * ch.track_width_m)
        self.sigma = np.asarray(ctl.allocation.wheel_weights, float)
        a = ctl.allocation
        self._input_args = (self.sigma, self.radius, a.wheel_load_floor_n, a.loss_eval_min_torque_nm,
                            a.loss_coefficient_max_w_per_nm, *self.env.loop.plant.motor.grid)
        z = np.ones(4)
        self._inputs = compiled_entry(allocation_inputs, z, z, z, z, z, *self._input_args)
        self.asr = AntiSlip(ctl.anti_slip, self.setup.scenario.simulation.control_dt_s) if anti_slip else None

    def reset(self) -> None:
        self.qp.reset()
        if self.asr is not None:
            self.asr.reset()

    def kappa(self, ctx: AllocationContext) -> float:
        if self.fixed_kappa is not None:
            return self.fixed_kappa
        mu = ctx.mu_hat
        mu_mean = 0.25 * float(mu[0] + mu[1] + mu[2] + mu[3])
        return kappa_c(self.phase_params, mu_mean, ctx.delta_rad, ctx.sideslip_rad, ctx.sideslip_rate_radps)

    def allocate(self, ctx: AllocationContext) -> np.ndarray:
        p = self.alloc_params
        # Eq. 45 bound, Eq. 9 loss coefficients on both sides of zero, Eq. 39 weights
        hi, g_pos, g_neg, h = self._inputs(ctx.mu_hat, ctx.wheel_load_n, ctx.torque_limit_nm, ctx.torque_nm,
                                           ctx.omega_radps, *self._input_args)
        kappa = self.kappa(ctx)
        res = self.qp.solve(ctx.effectiveness, ctx.fx_demand_n, ctx.yaw_moment_demand_nm, -hi, hi,
                            g_pos, g_neg, h, kappa)
        torque = res.torque_nm
        if self.asr is not None:
            torque = self.asr.apply(torque, ctx.slip_ratio)
        self.diagnostics = {"kappa_c": max(kappa, p.kappa_min), "qp_status": res.status,
                            "qp_iterations": res.iterations,
                            "asr_active": None if self.asr is None else self.asr.active.copy()}
        return torque


def make_policy(name: str, env: Any) -> AllocationPolicy:
    """The policy called ``name`` (see :data:`POLICY_NAMES`) for ``env``."""
    if name == "reference":
        return ReferencePolicy(env)
    if name == "stability_only":
        pol = ReferencePolicy(env, fixed_kappa=1.0)
        pol.name = "stability_only"
        return pol
    if name in ("uniform", "mpc_uniform"):
        if name == "mpc_uniform" and env.unwrapped.loop.mpc is None:
            raise ValueError("policy 'mpc_uniform' needs the env's upper layer 'mpc' "
                             "(got upper_layer='none')")
        pol = UniformPolicy(env)
        pol.name = name
        return pol
    if name == "no_control":
        return NoControlPolicy(env)
    if name == "reference_no_asr":
        pol = ReferencePolicy(env, anti_slip=False)
        pol.name = name
        return pol
    raise ValueError(f"unknown policy {name!r} (known: {', '.join(POLICY_NAMES)})")


def reference_allocation(env: Any) -> ReferencePolicy:
    """Residual base for ``HubEVEnv(action_mode="residual", residual_base="reference")``: a
    callable(context) -> torques (the reference policy's :meth:`ReferencePolicy.allocate`)."""
    return ReferencePolicy(env)
