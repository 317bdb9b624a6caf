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
``fault_window_max_abs_lateral_error_m``  max |lateral error| in the *score window*, the
                                   first ``fault.score_window_s`` of the after-fault window [m]
                                   (the ``fault_window_*`` keys only where it is > 0: 2 s,
                                   :data:`SCORE_WINDOW_S`, in the ``HubEV-Fault-Accel-*`` ids)
``fault_window_peak_abs_sideslip_deg``    peak |β| in the score window [deg]
``fault_window_max_abs_yaw_rate_error_radps``  max |γ − γ_d| in the score window [rad/s]
``fault_window_yaw_rate_budget_radps``  Σ D / (m v) at the window's start: the largest yaw
                                   rate the tires' friction limits D can hold at that speed
                                   (a_y = v γ ≤ Σ D / m) [rad/s]
=================================  =======================================================

**Graded score against the healthy twin** (:func:`fault_scores`, the same run with
``fault.mode: none``: same seed, path, driver hold and policy; :func:`evaluate_with_healthy_twin`
runs both in one call, with a 2 s score window where the id sets none). Over the score window:

=====================================  ===================================================
``fault_delta_lateral_m``              Δ max |e| = faulted − healthy [m] (smaller is better)
``fault_delta_sideslip_deg``           Δ peak |β| [deg] (smaller is better)
``fault_delta_yaw_rate_error_radps``   Δ max |γ − γ_d| [rad/s] (smaller is better)
``fault_margin_lateral_m``             lane margin (0.85 m) − Δ max |e| [m]
``fault_margin_sideslip_deg``          the spin-out limit (``simulation.sideslip_limit_deg``,
                                       15°) − Δ peak |β| [deg]
``fault_margin_yaw_rate_error_radps``  the yaw-rate budget Σ D / (m v) − Δ max |γ − γ_d| [rad/s]
``fault_score``                        min over the three of margin / budget: 1 = the fault
                                       made no difference, 0 = it used a whole budget, < 0
                                       beyond (larger is better)
=====================================  ===================================================

The margins are larger-is-better, in their limits' units: what the fault left of each budget
(the lane margin; the β at which an episode counts as spun out; the yaw rate the road can hold).
A fault that changes nothing scores 1 whatever the healthy run did; a faulted run better than its
twin has a margin above its budget (a score above 1 is possible, e.g. a braking fault that slows
the car before a bend).
"""

from __future__ import annotations

import math
from collections.abc import Mapping

from hubev_gym.config import Setup
from hubev_gym.criteria import Family, FamilySummary, LoopView, SummaryPart, register_family
from hubev_gym.status import TerminationReason

SCORE_WINDOW_S = 2.0
"""Length of the score window after the fault [s] (``fault.score_window_s`` of the heavy-fault ids,
and what :func:`evaluate_with_healthy_twin` sets where an id has none): the driver's ~1 s hold
(:data:`hubev_gym.config.DRIVER_REACTION_S`) and as long again for the correction."""
WINDOW_NAMES = ("fault_window_max_abs_lateral_error_m", "fault_window_peak_abs_sideslip_deg",
                "fault_window_max_abs_yaw_rate_error_radps", "fault_window_yaw_rate_budget_radps")
SCORE_NAMES = ("fault_delta_lateral_m", "fault_delta_sideslip_deg", "fault_delta_yaw_rate_error_radps",
               "fault_margin_lateral_m", "fault_margin_sideslip_deg", "fault_margin_yaw_rate_error_radps",
               "fault_score")


class FaultCriteria:
    """The ``motor_fault`` family's criteria (module docstring); one per closed loop."""

    base_names = ("fault_mode", "fault_wheel", "fault_time_s", "fault_detection_delay_s", "fault_reached",
                  "fault_max_abs_lateral_error_m", "fault_max_abs_yaw_rate_error_radps", "fault_completed",
                  "fault_battery_energy_kj", "fault_motor_loss_kj", "fault_pass")
    names = base_names  # + WINDOW_NAMES where fault.score_window_s > 0 (set per instance)

    def __init__(self, setup: Setup):
        sc = setup.scenario
        self.fault = sc.fault
        self.onset_substep = math.ceil(sc.fault.time_s / sc.simulation.plant_dt_s - 1e-9)
        dt, window = sc.simulation.plant_dt_s, sc.fault.score_window_s
        self.window_end_substep = math.floor((sc.fault.time_s + window) / dt + 1e-9)
        self.names = self.base_names + (WINDOW_NAMES if window > 0.0 else ())
        self.lane_margin_m = sc.path.lane_half_width_m - 0.5 * sc.path.vehicle_width_m
        self.mass_kg = setup.vehicle.chassis.mass_kg

    def reset(self, loop: LoopView) -> None:
        self._start: tuple[float, float] | None = None
        self._lat = self._yaw = 0.0
        self._window = [0.0, 0.0, 0.0, 0.0]
        self._battery_kj = self._loss_kj = 0.0
        self._completed = False
        self._begin_if_due(loop)

    def _energy(self, loop: LoopView) -> tuple[float, float]:
        e = loop.plant.energy_totals()
        return float(e.battery_j.sum()), float(e.motor_loss_j.sum())

    def _begin_if_due(self, loop: LoopView) -> None:
        if self._start is None and loop.plant.substeps >= self.onset_substep:
            self._start = self._energy(loop)
            grip = float(loop.plant.wheels.friction_limit_n.sum())
            self._window[3] = grip / (self.mass_kg * max(abs(loop.plant.speed_mps), 1.0))

    def _update_window(self, loop: LoopView) -> None:
        """The score window's maxima (the context after each step inside it)."""
        if loop.plant.substeps > self.window_end_substep:
            return
        ctx, w = loop.context, self._window
        w[0] = max(w[0], abs(ctx.lateral_error_m))
        w[1] = max(w[1], abs(ctx.sideslip_rad) * 180.0 / math.pi)
        w[2] = max(w[2], abs(ctx.yaw_rate_radps - ctx.yaw_rate_ref_radps))

    def update(self, loop: LoopView) -> None:
        if self._start is not None:
            ctx = loop.context
            self._lat = max(self._lat, abs(ctx.lateral_error_m))
            self._yaw = max(self._yaw, abs(ctx.yaw_rate_radps - ctx.yaw_rate_ref_radps))
            battery, loss = self._energy(loop)
            self._battery_kj = (battery - self._start[0]) / 1e3
            self._loss_kj = (loss - self._start[1]) / 1e3
            self._update_window(loop)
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
            **{k: (v if math.isfinite(v) else 1e9) for k, v in zip(WINDOW_NAMES, self._window, strict=True)
               if k in self.names},
        }


def fault_scores(faulted: Mapping, healthy: Mapping, lane_margin_m: float = 0.85,
                 sideslip_limit_deg: float = 15.0) -> dict:
    """The graded score of a faulted run against its healthy twin (module docstring): both are
    ``episode_metrics`` of the family (the ``fault_window_*`` keys); the budgets are the lane
    margin [m], the spin-out sideslip limit [deg] and the faulted run's yaw-rate budget."""
    d_lat = faulted["fault_window_max_abs_lateral_error_m"] - healthy["fault_window_max_abs_lateral_error_m"]
    d_beta = faulted["fault_window_peak_abs_sideslip_deg"] - healthy["fault_window_peak_abs_sideslip_deg"]
    d_yaw = (faulted["fault_window_max_abs_yaw_rate_error_radps"]
             - healthy["fault_window_max_abs_yaw_rate_error_radps"])
    budgets = (lane_margin_m, sideslip_limit_deg, max(faulted["fault_window_yaw_rate_budget_radps"], 1e-6))
    margins = tuple(b - d for b, d in zip(budgets, (d_lat, d_beta, d_yaw), strict=True))
    score = min(m / b for m, b in zip(margins, budgets, strict=True))
    return dict(zip(SCORE_NAMES, (d_lat, d_beta, d_yaw, *margins, score), strict=True))


MOTOR_FAULT = register_family(Family(
    name="motor_fault", module=__name__, doc="one motor fails during the maneuver (docs/design.md §14)",
    criteria=FaultCriteria, prefix="fault_", motor_faults=True,
    summary=FamilySummary("mean after-fault max \\|e\\|, max \\|γ−γd\\|", (
        SummaryPart("mean", "fault_max_abs_lateral_error_m", "{:.2f} m"),
        SummaryPart("mean", "fault_max_abs_yaw_rate_error_radps", "{:.3f} rad/s")))))


def _with_fault(env_id: str, env_kwargs: Mapping | None, fault: dict) -> dict:
    """``env_kwargs`` with ``fault`` merged into the id's and the caller's ``scenario_overrides``."""
    import gymnasium as gym

    from hubev_gym.config.fields import merge

    kwargs = dict(env_kwargs or {})
    registered = dict(gym.spec(env_id).kwargs.get("scenario_overrides") or {})
    overrides = merge(merge(registered, dict(kwargs.get("scenario_overrides") or {})), {"fault": fault})
    return {**kwargs, "scenario_overrides": overrides}


def healthy_twin_kwargs(env_id: str, env_kwargs: Mapping | None = None) -> dict:
    """The env options of ``env_id``'s healthy twin: ``env_kwargs`` with ``fault.mode: none``
    merged into the id's and the caller's ``scenario_overrides`` (everything else the same)."""
    return _with_fault(env_id, env_kwargs, {"mode": "none"})


def evaluate_with_healthy_twin(env_id: str, policy: str, episodes: int = 1, seed: int = 0,
                               env_kwargs: dict | None = None, **evaluate_kwargs) -> tuple[dict, list, list]:
    """:func:`hubev_gym.tools.evaluation.evaluate` of ``policy`` on a fault id and on its healthy
    twin (:func:`healthy_twin_kwargs`: the same seeds, ``fault.mode: none``), in one call. Each
    faulted episode's metrics gain :func:`fault_scores` against the twin episode of its seed and
    the twin's window values (``fault_healthy_window_*``); returns (summary of the faulted
    episodes with the scores in its means, faulted episodes, twin episodes)."""
    from hubev_gym.tools.evaluation import evaluate, make_env, summarise

    env = make_env(env_id, **(env_kwargs or {}))
    sc = env.unwrapped.setup.scenario
    env.close()
    if not sc.fault.score_window_s > 0.0:  # an id without a score window: the standard one
        env_kwargs = _with_fault(env_id, env_kwargs, {"score_window_s": SCORE_WINDOW_S})
    summary, faulted = evaluate(env_id, policy, episodes, seed, env_kwargs, **evaluate_kwargs)
    twin_kwargs = healthy_twin_kwargs(env_id, summary["env_kwargs"])
    _, healthy = evaluate(env_id, policy, episodes, seed, twin_kwargs, **evaluate_kwargs)
    lane = sc.path.lane_half_width_m - 0.5 * sc.path.vehicle_width_m
    for f, h in zip(faulted, healthy, strict=True):
        f.metrics.update(fault_scores(f.metrics, h.metrics, lane, sc.simulation.sideslip_limit_deg))
        f.metrics.update({"fault_healthy_" + k.removeprefix("fault_"): h.metrics[k]
                          for k in WINDOW_NAMES[:3]})
    summary.update(summarise(faulted))
    summary["healthy_twin_env_kwargs"] = twin_kwargs
    return summary, faulted, healthy
