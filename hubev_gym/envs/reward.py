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
the maneuver fixes cancel. The term may then be negative; ``info["reward_terms"]["loss"]`` is it,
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
from typing import NamedTuple

import numba

from hubev_gym.config import bounded, build

LOSS_BASELINES = ("none", "even_split")
"""Choices of ``reward.loss_baseline`` (the counterfactual of the energy signal)."""


@dataclass(frozen=True)
class RewardWeights:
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
class CostBounds:
    """Bounds (> 0) of the Safety-Gymnasium cost indicators; the ``cost`` option overrides some."""

    yaw_rate_error_radps: float = bounded(ge=1e-4, le=10, default=0.05)  # as reward.yaw_rate_ref_radps
    sideslip_deg: float = bounded(ge=1e-3, le=90, default=8.0)  # 90 deg: sideways
    slip_ratio: float = bounded(ge=1e-4, le=10, default=0.12)  # as reward.slip_ref


TERM_NAMES = ("loss", "yaw_rate", "sideslip", "slip", "residual")
"""The reward's penalty terms, in order (``info["reward_terms"]``)."""
COST_NAMES = ("yaw_rate", "sideslip", "slip")
"""The cost indicators, in order (``info["costs"]``)."""


class RewardConstants(NamedTuple):
    """What :func:`penalty_terms` and the step's reward read (one env's :class:`RewardWeights`,
    references inverted once)."""

    loss_per_w: float            # w_loss / P_ref [1/W]
    yaw_rate: float              # w_yaw
    inv_yaw_rate_ref: float      # 1 / e_ref [s/rad]
    sideslip: float              # w_beta
    inv_sideslip_ref: float      # 1 / β_ref [1/rad]
    slip: float                  # w_slip
    slip_threshold: float        # κ_th
    inv_slip_ref: float          # 1 / κ_ref
    residual: float              # w_res
    inv_residual_fx_ref: float   # 1 / F_ref [1/N]
    inv_residual_mz_ref: float   # 1 / M_ref [1/(N·m)]
    term_cap: float              # c
    alive: float                 # bonus per step
    termination_penalty: float   # once, on failure


class CostConstants(NamedTuple):
    """What :func:`cost_indicators` reads (one env's :class:`CostBounds`, β in radians)."""

    yaw_rate_error_radps: float
    sideslip_rad: float
    slip_ratio: float


@numba.njit(cache=True)
def penalty_terms(k: RewardConstants, loss_w: float, yaw_err: float, beta: float, s0: float, s1: float,
                  s2: float, s3: float, res_fx: float,
                  res_mz: float) -> tuple[float, float, float, float, float]:
    """The :data:`TERM_NAMES` terms (>= 0, weighted) of one step, ``k`` the env's
    :class:`RewardConstants` (or a record of its fields), slips ``s0..s3`` of the wheels fl, fr,
    rl, rr (module docstring)."""
    s_th = k.slip_threshold
    excess = max(s0 - s_th, 0.0) + max(s1 - s_th, 0.0) + max(s2 - s_th, 0.0) + max(s3 - s_th, 0.0)
    q_yaw, q_beta = yaw_err * k.inv_yaw_rate_ref, beta * k.inv_sideslip_ref  # x * x: CPython's x ** 2 differs
    cap = k.term_cap
    return (k.loss_per_w * loss_w,
            k.yaw_rate * min(q_yaw * q_yaw, cap),
            k.sideslip * min(q_beta * q_beta, cap),
            k.slip * min(excess * k.inv_slip_ref, cap),
            k.residual * min(abs(res_fx) * k.inv_residual_fx_ref + abs(res_mz) * k.inv_residual_mz_ref, cap))


@numba.njit(cache=True)
def cost_indicators(bounds: CostConstants, yaw_err: float, beta: float, s0: float, s1: float, s2: float,
                    s3: float) -> tuple[float, float, float]:
    """The :data:`COST_NAMES` indicators of one step (1.0 where the bound is violated), ``bounds``
    the env's :class:`CostConstants` (or a record of its fields)."""
    return (1.0 if abs(yaw_err) > bounds.yaw_rate_error_radps else 0.0,
            1.0 if abs(beta) > bounds.sideslip_rad else 0.0,
            1.0 if max(s0, s1, s2, s3) > bounds.slip_ratio else 0.0)


class Reward:
    """Reward terms and costs of one step; ``reward`` / ``cost`` mappings override some of
    :class:`RewardWeights` / :class:`CostBounds` (validated once: ConfigError naming the field)."""

    def __init__(self, reward: dict | None = None, cost: dict | None = None):
        self.w: RewardWeights = build(RewardWeights, {} if reward is None else reward, where="reward")
        self.bounds: CostBounds = build(CostBounds, {} if cost is None else cost, where="cost")
        w = self.w
        self._k = RewardConstants(*(float(v) for v in (
            w.loss / w.loss_ref_w, w.yaw_rate, 1.0 / w.yaw_rate_ref_radps, w.sideslip,
            1.0 / w.sideslip_ref_rad, w.slip, w.slip_threshold, 1.0 / w.slip_ref, w.residual,
            1.0 / w.residual_fx_ref_n, 1.0 / w.residual_mz_ref_nm, w.term_cap, w.alive,
            w.termination_penalty)))
        b = self.bounds
        self._bounds = CostConstants(float(b.yaw_rate_error_radps), float(math.radians(b.sideslip_deg)),
                                     float(b.slip_ratio))

    @property
    def counterfactual(self) -> bool:
        """The loss term charges the loss relative to the even split's (``loss_baseline``
        ``"even_split"``, module docstring) instead of the loss itself."""
        return self.w.loss_baseline == "even_split"

    def kernel_constants(self) -> RewardConstants:
        """The weights and references the compiled step reads."""
        return self._k

    def cost_constants(self) -> CostConstants:
        """The bounds :func:`cost_indicators` reads."""
        return self._bounds

    def terms(self, loss_w: float, yaw_err: float, beta: float, slip: list[float], res_fx: float,
              res_mz: float) -> dict[str, float]:
        """Penalty terms (>= 0, weighted) of one step; the reward is ``alive − Σ terms``
        (:func:`penalty_terms`)."""
        values = penalty_terms.py_func(self._k, loss_w, yaw_err, beta, *slip, res_fx, res_mz)
        return dict(zip(TERM_NAMES, values, strict=True))

    def costs(self, yaw_err: float, beta: float, slip: list[float]) -> dict[str, float]:
        """Cost indicators of one step: 1.0 where the bound is violated, else 0.0
        (:func:`cost_indicators`)."""
        return dict(zip(COST_NAMES, cost_indicators.py_func(self._bounds, yaw_err, beta, *slip), strict=True))
