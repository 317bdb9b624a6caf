"""Criteria of the split-μ launch family (``ScenarioParams.family: split_mu_launch``).

A full-pedal straight-line launch with the wheels of one side on low μ (``configs/scenarios/
split_mu_launch.yaml``, ``split_mu_launch_mirrored.yaml``). The drive force that the high-μ side
transmits and the low-μ side does not is a yaw moment ΔF c / 2; the driver holds the lane by
steering, the MPC's ΔM_z (Eq. 11-34) and anti-slip (Eq. 55-60) act on the same torques. Per episode:

=====================================  ==========================================================
name                                   definition (sampled at the end of every control step)
=====================================  ==========================================================
split_mu_max_abs_lateral_deviation_m   max |e|, e the driver's lateral error of the CG from the
                                       straight path (left positive) [m]
split_mu_peak_abs_yaw_rate_radps       max |γ| [rad/s] (the path asks γ = 0)
split_mu_max_abs_heading_error_deg     max |ψ − ψ_path| [deg] (deg like ``max_abs_sideslip_deg``)
split_mu_time_to_target_s              the first time v_x ≥ the profile's target speed [s] from
                                       the start of full demand (t = 0); not reached: the episode's
                                       duration so far (finite; then ``reached_target`` is False)
split_mu_reached_target                v_x reached the target speed
split_mu_lane_limit_m                  the pass limit of |e|: ``path.lane_half_width_m`` −
                                       ``path.vehicle_width_m`` / 2 (0.85 m for the 3.5 m lane
                                       and the 1.8 m body: the body stays inside its lane)
split_mu_pass                          reached_target and max |e| ≤ lane limit and the episode did
                                       not end in a failure (spin-out, off-road, boundary)
split_mu_steer_correction_2s_deg       max |δ_sw(t) − δ_sw(0)| over the first 2 s [deg], δ_sw the
                                       handwheel angle = the driver's road-wheel δ × 16 (the
                                       steering ratio every scenario's driver assumes)
split_mu_steer_correction_deg          the same over the whole run [deg]
split_mu_traction_bound_n              Σ_i min(μ_i F_z,i, T_peak / R): the largest drive force the
                                       four contact patches can transmit, F_z,i the static loads
                                       from m, a, b (longitudinal load transfer moves load between
                                       the axles of a side, not between the sides, so the sum is
                                       unchanged for equal-μ axles) [N]
split_mu_time_bound_s                  the shortest time from the initial to the target speed at
                                       that force: ∫ m_eff dv / (F_bound − f_r m g − ½ρC_dA v²),
                                       m_eff = m + 4 J_w / R² [s]
split_mu_traction_utilisation          time bound / time to target [-] (1: the physical limit)
=====================================  ==========================================================

**Graded score** (larger is better), with the limits of UN R13-H's split-μ braking test (Annex 6:
a steering correction of at most 120° in the first 2 s and 240° in total) and the lane:

- ``split_mu_margin_lane_m`` = lane limit − max |e| [m];
- ``split_mu_margin_steer_2s_deg`` = 120° − correction in the first 2 s [deg];
- ``split_mu_margin_steer_total_deg`` = 240° − correction [deg];
- ``split_mu_score`` = traction utilisation × the smallest margin as a fraction of its limit
  when every margin is ≥ 0 and the launch passed (in (0, 1]: fast and straight); otherwise the
  smallest fraction minus 1 (< 0). The first 2 s count from the start of full demand (t = 0).

Why this pass rule: ISO 14512 (split-μ straight-line braking) is an open-loop test *method*: it
says what to measure (yaw rate, lateral deviation, heading, the steering needed) and sets no
limits, so there is no standard threshold to take over. The lane criterion is the benchmark's own,
the same body-in-lane test that counts ``boundary_violations`` (:mod:`hubev_gym.maneuvers.path`),
and reaching the target speed keeps a policy from passing by not accelerating (select-low without
using the high side is still a pass: it is slow, which ``time_to_target_s`` shows).
"""

from __future__ import annotations

import math

from hubev_gym.config import GRAVITY_MPS2, Setup
from hubev_gym.criteria import Family, FamilySummary, LoopView, SummaryPart, register_family

PREFIX = "split_mu_"
STEERING_RATIO = 16.0           # handwheel / road wheel (the drivers' comments in every scenario)
STEER_LIMIT_2S_DEG = 120.0      # UN R13-H Annex 6, split-μ: within the first 2 s
STEER_LIMIT_TOTAL_DEG = 240.0   # ... and in total
STEER_WINDOW_S = 2.0


def traction_bound_n(setup: Setup) -> float:
    """Σ_i min(μ_i F_z,i, T_peak / R) over the wheels (module docstring), the left wheels (fl, rl)
    on ``road.mu_left``, the right ones on ``mu_right`` (``road.mu`` for a uniform road)."""
    veh, road = setup.vehicle, setup.scenario.road
    ch = veh.chassis
    weight = ch.mass_kg * GRAVITY_MPS2
    front = 0.5 * weight * ch.cg_to_rear_axle_m / (ch.cg_to_front_axle_m + ch.cg_to_rear_axle_m)
    rear = 0.5 * weight - front
    left, right = (road.mu_left, road.mu_right) if road.kind == "split" else (road.mu, road.mu)
    cap = veh.motor.peak_torque_nm / ch.wheel_radius_m
    return sum(min(mu * fz, cap) for mu in (left, right) for fz in (front, rear))


def time_bound_s(setup: Setup, force_n: float) -> float:
    """∫ m_eff dv / (F − f_r m g − ½ρC_dA v²) from the initial to the target speed (midpoint
    rule, 200 steps); inf when the force cannot beat the resistances."""
    ch, res, sp = setup.vehicle.chassis, setup.vehicle.resistance, setup.scenario.speed
    m_eff = ch.mass_kg + 4.0 * ch.wheel_inertia_kgm2 / ch.wheel_radius_m ** 2
    v0, v1 = sp.initial_kmh / 3.6, sp.target_kmh / 3.6
    n = 200
    dv = (v1 - v0) / n
    total = 0.0
    for k in range(n):
        v = v0 + (k + 0.5) * dv
        rolling = res.rolling_resistance_coeff * ch.mass_kg * GRAVITY_MPS2
        net = force_n - rolling - res.drag_factor_kgpm * v * v
        if net <= 0.0:
            return math.inf
        total += m_eff * dv / net
    return total


class SplitMuLaunchCriteria:
    """The split-μ launch criteria (module docstring), accumulated step by step.

    :meth:`observe` takes one sample (pure in its arguments: a hand-built sequence can be fed
    through it); :meth:`update` reads that sample from a :class:`~hubev_gym.simulation.ClosedLoop`.
    """

    names = tuple(PREFIX + n for n in (
        "max_abs_lateral_deviation_m", "peak_abs_yaw_rate_radps", "max_abs_heading_error_deg",
        "time_to_target_s", "reached_target", "lane_limit_m", "pass", "steer_correction_2s_deg",
        "steer_correction_deg", "traction_bound_n", "time_bound_s", "traction_utilisation",
        "margin_lane_m", "margin_steer_2s_deg", "margin_steer_total_deg", "score"))
    directions = {PREFIX + "margin_lane_m": "higher", PREFIX + "margin_steer_2s_deg": "higher",
                  PREFIX + "margin_steer_total_deg": "higher", PREFIX + "traction_utilisation": "higher",
                  PREFIX + "score": "higher"}
    """Which way each graded metric is better (:func:`hubev_gym.criteria.score_directions`)."""

    def __init__(self, setup: Setup):
        path = setup.scenario.path
        self.target_mps = setup.scenario.speed.target_kmh / 3.6
        self.lane_limit_m = path.lane_half_width_m - 0.5 * path.vehicle_width_m
        self.traction_bound_n = traction_bound_n(setup)
        self.time_bound_s = time_bound_s(setup, self.traction_bound_n)
        self.reset_state()

    def reset_state(self) -> None:
        self.max_lateral_m = 0.0
        self.max_yaw_rate_radps = 0.0
        self.max_heading_rad = 0.0
        self.time_s = 0.0
        self.time_to_target_s: float | None = None
        self.failed = False
        self.steer0_rad: float | None = None
        self.steer_2s_rad = 0.0
        self.steer_rad = 0.0

    def observe(self, time_s: float, vx_mps: float, lateral_error_m: float, yaw_rate_radps: float,
                heading_error_rad: float, failed: bool = False, steer_rad: float = 0.0) -> None:
        """One sample at the end of a control step (SI); ``steer_rad`` the road-wheel angle δ."""
        self.time_s = float(time_s)
        self.max_lateral_m = max(self.max_lateral_m, abs(float(lateral_error_m)))
        self.max_yaw_rate_radps = max(self.max_yaw_rate_radps, abs(float(yaw_rate_radps)))
        self.max_heading_rad = max(self.max_heading_rad, abs(float(heading_error_rad)))
        if self.time_to_target_s is None and vx_mps >= self.target_mps:
            self.time_to_target_s = self.time_s
        self.failed = self.failed or bool(failed)
        if self.steer0_rad is None:
            self.steer0_rad = float(steer_rad)
        correction = abs(float(steer_rad) - self.steer0_rad)
        self.steer_rad = max(self.steer_rad, correction)
        if self.time_s <= STEER_WINDOW_S + 1e-9:
            self.steer_2s_rad = max(self.steer_2s_rad, correction)

    # ------------------------------------------------------------- EpisodeCriteria protocol
    def reset(self, loop: LoopView) -> None:
        self.reset_state()
        self.steer0_rad = float(loop.context.delta_rad)

    def update(self, loop: LoopView) -> None:
        ctx = loop.context
        self.observe(loop.plant.time_s, ctx.speed_mps, ctx.lateral_error_m, ctx.yaw_rate_radps,
                     ctx.heading_error_rad, loop.termination_reason.failed, ctx.delta_rad)

    def _score(self, passed: bool, time_s: float) -> dict:
        sw2, sw = (math.degrees(x) * STEERING_RATIO for x in (self.steer_2s_rad, self.steer_rad))
        margins = {PREFIX + "margin_lane_m": self.lane_limit_m - self.max_lateral_m,
                   PREFIX + "margin_steer_2s_deg": STEER_LIMIT_2S_DEG - sw2,
                   PREFIX + "margin_steer_total_deg": STEER_LIMIT_TOTAL_DEG - sw}
        fractions = [m / lim for m, lim in zip(margins.values(), (
            self.lane_limit_m, STEER_LIMIT_2S_DEG, STEER_LIMIT_TOTAL_DEG), strict=True)]
        use = min(self.time_bound_s / max(time_s, 1e-9), 1.0) if math.isfinite(self.time_bound_s) else 0.0
        worst = min(fractions)
        ok = passed and worst >= 0.0
        return {PREFIX + "steer_correction_2s_deg": sw2, PREFIX + "steer_correction_deg": sw,
                PREFIX + "traction_bound_n": self.traction_bound_n,
                PREFIX + "time_bound_s": self.time_bound_s if math.isfinite(self.time_bound_s) else 0.0,
                PREFIX + "traction_utilisation": use if self.time_to_target_s is not None else 0.0,
                **margins, PREFIX + "score": use * min(worst, 1.0) if ok else min(worst, 0.0) - 1.0}

    def result(self) -> dict:
        reached = self.time_to_target_s is not None
        within = self.max_lateral_m <= self.lane_limit_m
        time_s = self.time_to_target_s if reached else self.time_s
        passed = reached and within and not self.failed
        values = (self.max_lateral_m, self.max_yaw_rate_radps, math.degrees(self.max_heading_rad),
                  time_s, reached, self.lane_limit_m, passed)
        return {**dict(zip(self.names[:7], values, strict=True)), **self._score(passed, time_s)}


SPLIT_MU_LAUNCH = register_family(Family(
    name="split_mu_launch", module=__name__, doc="a full-pedal launch with the sides on different μ",
    criteria=SplitMuLaunchCriteria, prefix=PREFIX,
    summary=FamilySummary("mean time to target, peak \\|γ\\|, max \\|e\\|", (
        SummaryPart("mean", "split_mu_time_to_target_s", "{:.2f} s"),
        SummaryPart("mean", "split_mu_peak_abs_yaw_rate_radps", "{:.3f} rad/s"),
        SummaryPart("mean", "split_mu_max_abs_lateral_deviation_m", "{:.2f} m")))))
