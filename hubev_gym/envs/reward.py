"""Reward and safety costs of the HubEV environments (configurable through ``reward`` / ``cost``).

Reward per control step::

    r = alive − w_loss P_loss / P_ref − w_yaw min((e_γ / e_ref)², c) − w_beta min((β / β_ref)², c)
        − w_slip min(Σ_i max(κ_i − κ_th, 0) / κ_ref, c) − w_res min(|r_F| / F_ref + |r_M| / M_ref, c)

and ``− termination_penalty`` once when the episode ends by spin-out, road or lane departure.
P_loss is the motors' true loss power over the step: the energised motors' loss from the map (not
the linearised g_i) plus the idle drag power of switched-off motors (0 under ``ideal-off``),
e_γ = γ − γ_d, κ_i the wheels' slip ratios, r = B_d u − v_d the allocation residual of the
commanded torques; c = ``term_cap`` bounds each term so one bad step cannot dominate a return.
The ``alive`` bonus makes a step worth more than nothing, so ending an episode early never pays.

**Counterfactual energy signal** (``reward={"loss_baseline": "even_split"}``; default ``"none"``,
the reward above). The loss term becomes the step's loss *relative to the even split of the same
demand at the same state*::

    r_energy = − w_loss (P_loss(T) − P_loss(T_even)) / P_ref

with both losses from the motor map at the step's start state (each wheel's ω_i of the context
the action was chosen in), idle model included (:func:`~hubev_gym.plant.motor.command_loss_sum_w`:
a command below the switch-off threshold costs the idle model's zero-command loss where the motor
may switch off), T the torques sent to the plant (after the ``safety_layer``), T_even the
least-norm split of [F_x, ΔM_z] within the announced bounds (the ``uniform`` policy, the
``residual`` default base). It is dense, zero for the even split, negative (a reward) for an
allocation that loses less, and free of the scenario's variance: the traction work and the speed
the manoeuvre fixes cancel. The term may then be negative; ``info["reward_terms"]["loss"]`` is it,
``info["counterfactual_loss_w"]`` P_loss(T_even), ``info["loss_power_w"]`` stays the plant's
true loss over the step. Only the even split is offered as the counterfactual: the reference's
allocation is a stateful QP in ``baselines`` (κ_c filter, anti-slip), which ``hubev_gym`` does not
import, and running a second reference alongside the agent would double the step's cost.

Costs (Safety-Gymnasium convention: ``info["cost"]`` = their sum, ``info["costs"]`` per
constraint) are indicators, 1.0 on a step where the bound is violated: ``yaw_rate``
(|e_γ| > ``yaw_rate_error_radps``), ``sideslip`` (|β| > ``sideslip_deg``), ``slip``
(max κ_i > ``slip_ratio``).

Weights and references are :class:`RewardWeights`, bounds :class:`CostBounds`; the ``reward`` and
``cost`` options override some of them, validated by the parameter loader (``reward.loss_ref_w =
-1: must be > 0``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numba

from hubev_gym.params import bounded, build

LOSS_BASELINES = ("none", "even_split")
"""Choices of ``reward.loss_baseline`` (the counterfactual of the energy signal)."""


class _ByName:
    """``obj["name"]`` reads field ``name`` (the mapping-style access of earlier versions)."""

    def __getitem__(self, name: str) -> Any:
        return getattr(self, name)


@dataclass(frozen=True)
class RewardWeights(_ByName):
    """Weights (>= 0) and references (> 0) of the reward; the ``reward`` option overrides some.
    Bounds keep every term and the step reward finite: weights <= 1e6 times terms capped at
    ``term_cap``; references in physical ranges (at most 10 rad/s, 2 rad, slip 10; at least
    1 W, 1e-4 rad/s, rad or slip, 1e-3 N or N·m: a smaller reference only overflows a term)."""

    alive: float = bounded(ge=0, le=1e6, default=1.0)                 # bonus per step
    loss: float = bounded(ge=0, le=1e6, default=0.3)                  # w_loss
    loss_ref_w: float = bounded(ge=1, le=1e7, default=5000.0)         # P_ref [W]
    yaw_rate: float = bounded(ge=0, le=1e6, default=0.5)              # w_yaw
    yaw_rate_ref_radps: float = bounded(ge=1e-4, le=10, default=0.05)   # e_ref [rad/s]
    sideslip: float = bounded(ge=0, le=1e6, default=0.2)              # w_beta
    sideslip_ref_rad: float = bounded(ge=1e-4, le=2, default=0.05)     # β_ref [rad]
    slip: float = bounded(ge=0, le=1e6, default=0.5)                  # w_slip
    slip_threshold: float = bounded(ge=0, le=10, default=0.05)       # κ_th
    slip_ref: float = bounded(ge=1e-4, le=10, default=0.05)             # κ_ref
    residual: float = bounded(ge=0, le=1e6, default=0.5)              # w_res
    residual_fx_ref_n: float = bounded(ge=1e-3, le=1e6, default=500.0)   # F_ref [N]
    residual_mz_ref_nm: float = bounded(ge=1e-3, le=1e6, default=250.0)  # M_ref [N·m]
    term_cap: float = bounded(ge=1e-6, le=1e6, default=5.0)              # c: cap of each term
    termination_penalty: float = bounded(ge=0, le=1e9, default=100.0)  # once, on failure
    # "none": the loss term charges P_loss; "even_split": P_loss − P_loss(even split) (above)
    loss_baseline: str = bounded(choices=LOSS_BASELINES, default="none")


@dataclass(frozen=True)
class CostBounds(_ByName):
    """Bounds (> 0) of the Safety-Gymnasium cost indicators; the ``cost`` option overrides some."""

    yaw_rate_error_radps: float = bounded(ge=1e-4, le=10, default=0.05)
    sideslip_deg: float = bounded(ge=1e-3, le=90, default=8.0)
    slip_ratio: float = bounded(ge=1e-4, le=10, default=0.12)


TERM_NAMES = ("loss", "yaw_rate", "sideslip", "slip", "residual")
"""The reward's penalty terms, in order (``info["reward_terms"]``)."""
COST_NAMES = ("yaw_rate", "sideslip", "slip")
"""The cost indicators, in order (``info["costs"]``)."""


@numba.njit(cache=True)
def penalty_terms(k: tuple, loss_w: float, yaw_err: float, beta: float, s0: float, s1: float, s2: float,
                  s3: float, res_fx: float, res_mz: float) -> tuple[float, float, float, float, float]:
    """The :data:`TERM_NAMES` terms (>= 0, weighted) of one step, ``k`` = :attr:`Reward.constants`,
    slips ``s0..s3`` of the wheels fl, fr, rl, rr (module docstring)."""
    k_loss, w_yaw, i_yaw, w_beta, i_beta, w_slip, s_th, i_slip, w_res, i_fx, i_mz, cap = k
    excess = max(s0 - s_th, 0.0) + max(s1 - s_th, 0.0) + max(s2 - s_th, 0.0) + max(s3 - s_th, 0.0)
    q_yaw, q_beta = yaw_err * i_yaw, beta * i_beta  # squared by a product: x ** 2 is not x * x in CPython
    return (k_loss * loss_w,
            w_yaw * min(q_yaw * q_yaw, cap),
            w_beta * min(q_beta * q_beta, cap),
            w_slip * min(excess * i_slip, cap),
            w_res * min(abs(res_fx) * i_fx + abs(res_mz) * i_mz, cap))


@numba.njit(cache=True)
def cost_indicators(bounds: tuple, yaw_err: float, beta: float, s0: float, s1: float, s2: float,
                    s3: float) -> tuple[float, float, float]:
    """The :data:`COST_NAMES` indicators of one step (1.0 where the bound is violated), ``bounds``
    = (|e_γ| bound [rad/s], |β| bound [rad], κ bound)."""
    yaw_bound, beta_bound, slip_bound = bounds
    return (1.0 if abs(yaw_err) > yaw_bound else 0.0,
            1.0 if abs(beta) > beta_bound else 0.0,
            1.0 if max(s0, s1, s2, s3) > slip_bound else 0.0)


_penalty_terms = penalty_terms.py_func  # the same code in Python, for one env's step
_cost_indicators = cost_indicators.py_func


class Reward:
    """Reward terms and costs of one step; ``reward`` / ``cost`` mappings override some of
    :class:`RewardWeights` / :class:`CostBounds` (validated once: ConfigError naming the field)."""

    def __init__(self, reward: dict | None = None, cost: dict | None = None):
        self.w: RewardWeights = build(RewardWeights, {} if reward is None else reward, where="reward")
        self.bounds: CostBounds = build(CostBounds, {} if cost is None else cost, where="cost")
        self._beta_bound = math.radians(self.bounds.sideslip_deg)
        w = self.w  # per-step constants, looked up once
        self._k = (w.loss / w.loss_ref_w, w.yaw_rate, 1.0 / w.yaw_rate_ref_radps, w.sideslip,
                   1.0 / w.sideslip_ref_rad, w.slip, w.slip_threshold, 1.0 / w.slip_ref,
                   w.residual, 1.0 / w.residual_fx_ref_n, 1.0 / w.residual_mz_ref_nm, w.term_cap)
        self._k = tuple(float(v) for v in self._k)
        self._bounds = tuple(float(v) for v in (self.bounds.yaw_rate_error_radps, self._beta_bound,
                                                 self.bounds.slip_ratio))
        self.constants = self._k
        """The weights and references :func:`penalty_terms` reads (12 floats)."""
        self.cost_bounds = self._bounds
        """The bounds :func:`cost_indicators` reads (|e_γ| [rad/s], |β| [rad], κ)."""

    def terms(self, loss_w: float, yaw_err: float, beta: float, slip: list[float], res_fx: float,
              res_mz: float) -> dict[str, float]:
        """Penalty terms (>= 0, weighted) of one step; the reward is ``alive − Σ terms``
        (:func:`penalty_terms`)."""
        t_loss, t_yaw, t_beta, t_slip, t_res = _penalty_terms(self._k, loss_w, yaw_err, beta, *slip, res_fx,
                                                              res_mz)
        return {"loss": t_loss, "yaw_rate": t_yaw, "sideslip": t_beta, "slip": t_slip, "residual": t_res}

    def costs(self, yaw_err: float, beta: float, slip: list[float]) -> dict[str, float]:
        """Cost indicators of one step: 1.0 where the bound is violated, else 0.0
        (:func:`cost_indicators`)."""
        c_yaw, c_beta, c_slip = _cost_indicators(self._bounds, yaw_err, beta, *slip)
        return {"yaw_rate": c_yaw, "sideslip": c_beta, "slip": c_slip}
