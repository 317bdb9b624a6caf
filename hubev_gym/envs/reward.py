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

Costs (Safety-Gymnasium convention: ``info["cost"]`` = their sum, ``info["costs"]`` per
constraint) are indicators, 1.0 on a step where the bound is violated: ``yaw_rate``
(|e_γ| > ``yaw_rate_error_radps``), ``sideslip`` (|β| > ``sideslip_deg``), ``slip``
(max κ_i > ``slip_ratio``).
"""

from __future__ import annotations

import math

DEFAULT_REWARD = {
    "alive": 1.0,
    "loss": 0.3, "loss_ref_w": 5000.0,
    "yaw_rate": 0.5, "yaw_rate_ref_radps": 0.05,
    "sideslip": 0.2, "sideslip_ref_rad": 0.05,
    "slip": 0.5, "slip_threshold": 0.05, "slip_ref": 0.05,
    "residual": 0.5, "residual_fx_ref_n": 500.0, "residual_mz_ref_nm": 250.0,
    "term_cap": 5.0,
    "termination_penalty": 100.0,
}
DEFAULT_COST = {"yaw_rate_error_radps": 0.05, "sideslip_deg": 8.0, "slip_ratio": 0.12}
REF_KEYS = ("loss_ref_w", "yaw_rate_ref_radps", "sideslip_ref_rad", "slip_ref", "residual_fx_ref_n",
            "residual_mz_ref_nm", "term_cap")


def check_weights(name: str, given: dict, defaults: dict, positive: tuple[str, ...] = ()) -> dict:
    """Merge ``given`` into ``defaults``; unknown keys, non-numbers, negatives or NaN are errors."""
    if not isinstance(given, dict):
        raise ValueError(f"{name} must be a mapping, got {type(given).__name__}")
    unknown = sorted(set(given) - set(defaults))
    if unknown:
        raise ValueError(f"{name}.{unknown[0]}: unknown key (known: {', '.join(defaults)})")
    out = dict(defaults)
    for key, value in given.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ValueError(f"{name}.{key} = {value!r}: must be a finite number")
        if value < 0 or (key in positive and value == 0):
            raise ValueError(f"{name}.{key} = {value!r}: must be {'> 0' if key in positive else '>= 0'}")
        out[key] = float(value)
    return out


class Reward:
    """Reward terms and costs of one step; parameters validated once."""

    def __init__(self, reward: dict | None = None, cost: dict | None = None):
        self.w = check_weights("reward", reward or {}, DEFAULT_REWARD, positive=REF_KEYS)
        self.bounds = check_weights("cost", cost or {}, DEFAULT_COST, positive=tuple(DEFAULT_COST))
        self._beta_bound = math.radians(self.bounds["sideslip_deg"])
        w = self.w  # per-step constants, looked up once
        self._k = (w["loss"] / w["loss_ref_w"], w["yaw_rate"], 1.0 / w["yaw_rate_ref_radps"], w["sideslip"],
                   1.0 / w["sideslip_ref_rad"], w["slip"], w["slip_threshold"], 1.0 / w["slip_ref"],
                   w["residual"], 1.0 / w["residual_fx_ref_n"], 1.0 / w["residual_mz_ref_nm"], w["term_cap"])

    def terms(self, loss_w: float, yaw_err: float, beta: float, slip: list[float], res_fx: float,
              res_mz: float) -> dict[str, float]:
        """Penalty terms (>= 0, weighted) of one step; the reward is ``alive − Σ terms``."""
        k_loss, w_yaw, i_yaw, w_beta, i_beta, w_slip, s_th, i_slip, w_res, i_fx, i_mz, cap = self._k
        s0, s1, s2, s3 = slip
        excess = max(s0 - s_th, 0.0) + max(s1 - s_th, 0.0) + max(s2 - s_th, 0.0) + max(s3 - s_th, 0.0)
        return {
            "loss": k_loss * loss_w,
            "yaw_rate": w_yaw * min((yaw_err * i_yaw) ** 2, cap),
            "sideslip": w_beta * min((beta * i_beta) ** 2, cap),
            "slip": w_slip * min(excess * i_slip, cap),
            "residual": w_res * min(abs(res_fx) * i_fx + abs(res_mz) * i_mz, cap),
        }

    def costs(self, yaw_err: float, beta: float, slip: list[float]) -> dict[str, float]:
        b = self.bounds
        return {
            "yaw_rate": 1.0 if abs(yaw_err) > b["yaw_rate_error_radps"] else 0.0,
            "sideslip": 1.0 if abs(beta) > self._beta_bound else 0.0,
            "slip": 1.0 if max(slip) > b["slip_ratio"] else 0.0,
        }
