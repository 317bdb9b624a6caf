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
=====================================  ==========================================================

Why this pass rule: ISO 14512 (split-μ straight-line braking) is an open-loop test *method*: it
says what to measure (yaw rate, lateral deviation, heading, the steering needed) and sets no
limits, so there is no standard threshold to take over. The lane criterion is the benchmark's own,
the same body-in-lane test that counts ``boundary_violations`` (:mod:`hubev_gym.maneuvers.path`),
and reaching the target speed keeps a policy from passing by not accelerating (select-low without
using the high side is still a pass: it is slow, which ``time_to_target_s`` shows).
"""

from __future__ import annotations

import math

from hubev_gym.config import Setup
from hubev_gym.criteria import Family, FamilySummary, LoopView, SummaryPart, register_family

PREFIX = "split_mu_"


class SplitMuLaunchCriteria:
    """The split-μ launch criteria (module docstring), accumulated step by step.

    :meth:`observe` takes one sample (pure in its arguments: a hand-built sequence can be fed
    through it); :meth:`update` reads that sample from a :class:`~hubev_gym.simulation.ClosedLoop`.
    """

    names = tuple(PREFIX + n for n in (
        "max_abs_lateral_deviation_m", "peak_abs_yaw_rate_radps", "max_abs_heading_error_deg",
        "time_to_target_s", "reached_target", "lane_limit_m", "pass"))

    def __init__(self, setup: Setup):
        path = setup.scenario.path
        self.target_mps = setup.scenario.speed.target_kmh / 3.6
        self.lane_limit_m = path.lane_half_width_m - 0.5 * path.vehicle_width_m
        self.reset_state()

    def reset_state(self) -> None:
        self.max_lateral_m = 0.0
        self.max_yaw_rate_radps = 0.0
        self.max_heading_rad = 0.0
        self.time_s = 0.0
        self.time_to_target_s: float | None = None
        self.failed = False

    def observe(self, time_s: float, vx_mps: float, lateral_error_m: float, yaw_rate_radps: float,
                heading_error_rad: float, failed: bool = False) -> None:
        """One sample at the end of a control step (SI)."""
        self.time_s = float(time_s)
        self.max_lateral_m = max(self.max_lateral_m, abs(float(lateral_error_m)))
        self.max_yaw_rate_radps = max(self.max_yaw_rate_radps, abs(float(yaw_rate_radps)))
        self.max_heading_rad = max(self.max_heading_rad, abs(float(heading_error_rad)))
        if self.time_to_target_s is None and vx_mps >= self.target_mps:
            self.time_to_target_s = self.time_s
        self.failed = self.failed or bool(failed)

    # ------------------------------------------------------------- EpisodeCriteria protocol
    def reset(self, loop: LoopView) -> None:
        self.reset_state()

    def update(self, loop: LoopView) -> None:
        ctx = loop.context
        self.observe(loop.plant.time_s, ctx.speed_mps, ctx.lateral_error_m, ctx.yaw_rate_radps,
                     ctx.heading_error_rad, loop.termination_reason.failed)

    def result(self) -> dict:
        reached = self.time_to_target_s is not None
        within = self.max_lateral_m <= self.lane_limit_m
        values = (self.max_lateral_m, self.max_yaw_rate_radps, math.degrees(self.max_heading_rad),
                  self.time_to_target_s if reached else self.time_s, reached, self.lane_limit_m,
                  reached and within and not self.failed)
        return dict(zip(self.names, values, strict=True))


SPLIT_MU_LAUNCH = register_family(Family(
    name="split_mu_launch", module=__name__, doc="a full-pedal launch with the sides on different μ",
    criteria=SplitMuLaunchCriteria, prefix=PREFIX,
    summary=FamilySummary("mean time to target, peak \\|γ\\|, max \\|e\\|", (
        SummaryPart("mean", "split_mu_time_to_target_s", "{:.2f} s"),
        SummaryPart("mean", "split_mu_peak_abs_yaw_rate_radps", "{:.3f} rad/s"),
        SummaryPart("mean", "split_mu_max_abs_lateral_deviation_m", "{:.2f} m")))))
