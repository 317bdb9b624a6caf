"""Episode criteria of the ``motor_fault`` family (docs/design.md §14): how the car fares after
one motor fails.

The *after-fault window* starts at the first control-step boundary at or after the fault's
``time_s`` (the fault's onset sub-step, on the plant's exact sub-step clock) and runs to the
episode's end. With ``mode: none`` the same window is measured on the healthy car (the
randomisation's no-fault episodes), so the metrics compare like with like. Every value is
finite: an episode that ends before the fault time reports ``fault_reached = False`` and zeros
for the window's maxima and energies.

=================================  =======================================================
name                               meaning
=================================  =======================================================
``fault_mode``, ``fault_wheel``    the configured fault (strings: ``open`` …, ``fl`` …)
``fault_time_s``                   when the motor fails [s]
``fault_detection_delay_s``        when, after it, the context announces it [s]
``fault_reached``                  the episode ran to the fault time
``fault_max_abs_lateral_error_m``  max |path lateral error| in the window [m]
``fault_max_abs_yaw_rate_error_radps``  max |γ − γ_d| in the window [rad/s]
``fault_completed``                the maneuver was completed (termination ``completed``)
``fault_battery_energy_kj``        battery energy drawn in the window [kJ]
``fault_motor_loss_kj``            motor loss (energised loss + idle drag) in the window [kJ]
``fault_pass``                     completed, and max |lateral error| in the window within
                                   the lane margin: lane half-width − half the body width
                                   (1.75 − 0.9 = 0.85 m in the paper paths: the body stays
                                   in its 3.5 m lane)
=================================  =======================================================
"""

from __future__ import annotations

import math

from hubev_gym.config import Setup
from hubev_gym.criteria import Family, FamilySummary, LoopView, SummaryPart, register_family
from hubev_gym.status import TerminationReason


class FaultCriteria:
    """The ``motor_fault`` family's criteria (module docstring); one per closed loop."""

    names = ("fault_mode", "fault_wheel", "fault_time_s", "fault_detection_delay_s", "fault_reached",
             "fault_max_abs_lateral_error_m", "fault_max_abs_yaw_rate_error_radps", "fault_completed",
             "fault_battery_energy_kj", "fault_motor_loss_kj", "fault_pass")

    def __init__(self, setup: Setup):
        sc = setup.scenario
        self.fault = sc.fault
        self.onset_substep = math.ceil(sc.fault.time_s / sc.simulation.plant_dt_s - 1e-9)
        self.lane_margin_m = sc.path.lane_half_width_m - 0.5 * sc.path.vehicle_width_m

    def reset(self, loop: LoopView) -> None:
        self._start: tuple[float, float] | None = None
        self._lat = self._yaw = 0.0
        self._battery_kj = self._loss_kj = 0.0
        self._completed = False
        self._begin_if_due(loop)

    def _energy(self, loop: LoopView) -> tuple[float, float]:
        e = loop.plant.energy_totals()
        return float(e.battery_j.sum()), float(e.motor_loss_j.sum())

    def _begin_if_due(self, loop: LoopView) -> None:
        if self._start is None and loop.plant.substeps >= self.onset_substep:
            self._start = self._energy(loop)

    def update(self, loop: LoopView) -> None:
        if self._start is not None:
            ctx = loop.context
            self._lat = max(self._lat, abs(ctx.lateral_error_m))
            self._yaw = max(self._yaw, abs(ctx.yaw_rate_radps - ctx.yaw_rate_ref_radps))
            battery, loss = self._energy(loop)
            self._battery_kj = (battery - self._start[0]) / 1e3
            self._loss_kj = (loss - self._start[1]) / 1e3
        self._begin_if_due(loop)
        self._completed = loop.termination_reason == TerminationReason.COMPLETED

    def result(self) -> dict:
        lat = self._lat if math.isfinite(self._lat) else 1e9
        return {
            "fault_mode": self.fault.mode, "fault_wheel": self.fault.wheel,
            "fault_time_s": float(self.fault.time_s),
            "fault_detection_delay_s": float(self.fault.detection_delay_s),
            "fault_reached": self._start is not None,
            "fault_max_abs_lateral_error_m": lat,
            "fault_max_abs_yaw_rate_error_radps": self._yaw if math.isfinite(self._yaw) else 1e9,
            "fault_completed": self._completed,
            "fault_battery_energy_kj": self._battery_kj, "fault_motor_loss_kj": self._loss_kj,
            "fault_pass": bool(self._completed and self._start is not None and lat <= self.lane_margin_m),
        }


MOTOR_FAULT = register_family(Family(
    name="motor_fault", module=__name__, doc="one motor fails during the maneuver (docs/design.md §14)",
    criteria=FaultCriteria, prefix="fault_", motor_faults=True,
    summary=FamilySummary("mean after-fault max \\|e\\|, max \\|γ−γd\\|", (
        SummaryPart("mean", "fault_max_abs_lateral_error_m", "{:.2f} m"),
        SummaryPart("mean", "fault_max_abs_yaw_rate_error_radps", "{:.3f} rad/s")))))
