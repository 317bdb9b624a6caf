"""The near-limit double lane change: paper scenario 1 swept past the friction limit.

Paper scenario 1's path and speed (the 3.5 m double lane change with L_c = 62 m at a constant
100 km/h: a peak path demand a = v² κ_max = 4.06 m/s²) on a road whose μ is lowered until that
demand is a given fraction ``d`` of μ g: μ = a / (d g), for the demands :data:`NEAR_LIMIT_DEMANDS`
(0.85 → 1.40; docs/design.md §8 keeps every other path at ≤ 0.85). Each demand is an env id
(:func:`near_limit_env_id`). The sweep changes μ, not the path: the driver's preview then sees
the same path at every demand. (A shorter L_c at μ = 0.8 does not load the car: the preview
driver cuts a short lane change's curvature peak, and the car needs at most 0.70 μg up to a path
demand of 1.6 μg; docs/results.md, "Near-limit double lane change".)

:class:`NearLimitCriteria` reports the built path's exact demand so that a suite can state the
largest demand each policy completes.
"""

from __future__ import annotations

import math

from hubev_gym.config import GRAVITY_MPS2, Setup, load_scenario
from hubev_gym.criteria import Family, FamilySummary, LoopView, SummaryPart, register_family
from hubev_gym.maneuvers.path import double_lane_change, peak_lateral_accel_mps2
from hubev_gym.status import TerminationReason

NEAR_LIMIT_SCENARIO = "dlc_near_limit"
NEAR_LIMIT_DEMANDS = (0.85, 1.00, 1.10, 1.20, 1.30, 1.40)
"""Peak path demand as a fraction of μ g, one env id each."""


def near_limit_env_id(demand_mu_g: float) -> str:
    """``HubEV-DLC-NearLimit-085-v0`` for 0.85 (the demand in hundredths of μ g)."""
    return f"HubEV-DLC-NearLimit-{round(100 * demand_mu_g):03d}-v0"


def mu_for_demand(demand_mu_g: float, scenario: str = NEAR_LIMIT_SCENARIO) -> float:
    """The road μ at which ``scenario``'s path, driven at its initial speed, demands
    ``demand_mu_g`` · μ g at its peak: max v² |κ| / (d g)."""
    if not 0.1 <= demand_mu_g <= 10.0:
        raise ValueError(f"demand_mu_g = {demand_mu_g!r}: must be in [0.1, 10]")
    sc = load_scenario(scenario).scenario
    return peak_lateral_accel_mps2(double_lane_change(sc.path), sc.speed.initial_kmh / 3.6) / (
        demand_mu_g * GRAVITY_MPS2)


def near_limit_overrides(demand_mu_g: float, scenario: str = NEAR_LIMIT_SCENARIO) -> dict:
    """``scenario_overrides`` for a peak demand of ``demand_mu_g`` μ g (:func:`mu_for_demand`,
    rounded to 1e-6)."""
    return {"road": {"mu": round(mu_for_demand(demand_mu_g, scenario), 6)}}


class NearLimitCriteria:
    """Criteria of family ``near_limit``: the path's exact peak demand ``near_limit_demand_mu_g``
    = max v_ref² |κ| / (μ g) over the built path, and ``near_limit_pass``: completed with the body
    inside the lane corridor throughout (``boundary_violations`` = 0).

    **Graded score** (larger is better):

    - ``near_limit_margin_lane_m`` [m]: the lane's slack (``path.lane_half_width_m`` −
      ``path.vehicle_width_m`` / 2, 0.85 m for the 3.5 m lane and the 1.8 m body) − max |e|, e
      the CG's lateral error: how close the body came to the lane edge (< 0: over it);
    - ``near_limit_margin_sideslip_deg`` [deg]: ``simulation.sideslip_limit_deg`` (the spin-out
      limit, 15°) − max |β|;
    - ``near_limit_score``: the smaller margin as a fraction of its limit (slack, sideslip limit);
      a run that did not complete scores min(that, 0) − (1 − the fraction of the path it covered)
      (≤ 0, lower the earlier it ended). > 0 ⇔ ``near_limit_pass``.
    """

    names = ("near_limit_demand_mu_g", "near_limit_pass", "near_limit_margin_lane_m",
             "near_limit_margin_sideslip_deg", "near_limit_score")
    directions = {"near_limit_margin_lane_m": "higher", "near_limit_margin_sideslip_deg": "higher",
                  "near_limit_score": "higher"}
    """Which way each graded metric is better (:func:`hubev_gym.criteria.score_directions`)."""

    def __init__(self, setup: Setup):
        sc = setup.scenario
        self._mu_g = sc.road.mu * GRAVITY_MPS2
        self._slack_m = sc.path.lane_half_width_m - 0.5 * sc.path.vehicle_width_m
        self._beta_limit_deg = sc.simulation.sideslip_limit_deg
        self._demand = float("nan")
        self._loop: LoopView | None = None

    def reset(self, loop: LoopView) -> None:
        speed = loop.speed_profile.v_ref(0.0)  # the family holds a constant speed
        self._demand = peak_lateral_accel_mps2(loop.path, speed) / self._mu_g
        self._loop = loop

    def update(self, loop: LoopView) -> None:
        """Nothing per step: the loop's own metrics hold what the criteria need."""

    def result(self) -> dict:
        loop = self._loop
        acc = loop.metrics.acc[0]
        done = loop.termination_reason == TerminationReason.COMPLETED
        lane = self._slack_m - float(acc["max_lat_err"])
        beta = self._beta_limit_deg - math.degrees(float(acc["max_beta"]))
        score = min(lane / self._slack_m, beta / self._beta_limit_deg)
        if not done:
            covered = min(max(loop.driver.station_m - loop.path.s_start_m, 0.0) / loop.path.length_m, 1.0)
            score = min(score, 0.0) - (1.0 - covered)
        return {"near_limit_demand_mu_g": float(self._demand),
                "near_limit_pass": bool(done and acc["violations"] == 0.0),
                "near_limit_margin_lane_m": lane, "near_limit_margin_sideslip_deg": beta,
                "near_limit_score": float(score)}


NEAR_LIMIT = register_family(Family(
    name="near_limit", module=__name__, doc="paper scenario 1's lane change with μ swept past the limit",
    criteria=NearLimitCriteria, prefix="near_limit_",
    summary=FamilySummary("largest demand passed (μ g)",
                          (SummaryPart("largest_passed", "near_limit_demand_mu_g", "{:.2f}"),))))
