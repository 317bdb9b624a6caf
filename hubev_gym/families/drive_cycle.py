"""Criteria of the drive-cycle family (``ScenarioParams.family: drive_cycle``).

The driver follows a standard cycle's speed trace (``ScenarioParams.cycle``,
:mod:`hubev_gym.maneuvers.cycle`) on a straight road, the scenario runs ``braking: blended``
(friction brakes and regeneration limits, :func:`hubev_gym.plant.vehicle.blend`) and
``battery: pack`` (the resistive pack), and the episode ends at the cycle's end. Per episode:

==============================  ================================================================
name                            definition
==============================  ================================================================
cycle_wh_per_km                 the pack's energy (bus + I²R, ``battery_energy_kj``) per distance
                                driven [Wh/km]
cycle_kwh_per_100km             the same in kWh/100 km
cycle_distance_km               distance driven (the station on the straight road) [km]
cycle_regenerated_kj            ∫ max(−P_bus, 0) dt: what the motors returned to the bus [kJ]
cycle_friction_brake_kj         the friction brakes' work (lost) [kJ]
cycle_ohmic_loss_kj             the pack's ∫ R I² dt [kJ]
cycle_braking_energy_kj         the braking energy available: Σ over control steps of
                                max(0, −(ΔKE + drag + rolling work)) [kJ]
cycle_recuperation_share        regenerated / available braking energy (0 when none)
cycle_soc_start, cycle_soc_end  the pack's state of charge at the start and now
cycle_trace_violation_s         time outside the WLTP tolerance, ±2 km/h around the trace within
                                ±1 s (UN GTR No. 15 Annex 6, 2.6.8.3), sampled every control step [s]
==============================  ================================================================
"""

from __future__ import annotations

from hubev_gym.config import Setup
from hubev_gym.criteria import Family, FamilySummary, LoopView, SummaryPart, register_family
from hubev_gym.maneuvers.cycle import WLTP_SPEED_TOLERANCE_MPS, WLTP_TIME_TOLERANCE_S, trace_outside
from hubev_gym.plant.vehicle import E_DRAG, E_ROLL

PREFIX = "cycle_"


class DriveCycleCriteria:
    """The drive-cycle criteria (module docstring), accumulated step by step."""

    names = tuple(
        PREFIX + n
        for n in (
            "wh_per_km",
            "kwh_per_100km",
            "distance_km",
            "regenerated_kj",
            "friction_brake_kj",
            "ohmic_loss_kj",
            "braking_energy_kj",
            "recuperation_share",
            "soc_start",
            "soc_end",
            "trace_violation_s",
        )
    )

    def __init__(self, setup: Setup):
        self.dt = setup.scenario.simulation.control_dt_s
        self.loop: LoopView | None = None
        self.reset_state()

    def reset_state(self) -> None:
        self.violation_s = 0.0
        self.braking_j = 0.0
        self.soc_start = 0.0
        self._resist_j = 0.0
        self._ke_j = 0.0

    def _resistance_j(self) -> float:
        e = self.loop.plant.energy
        return float(e[E_DRAG] + e[E_ROLL])

    # ------------------------------------------------------------- EpisodeCriteria protocol
    def reset(self, loop: LoopView) -> None:
        self.reset_state()
        self.loop = loop
        self.soc_start = loop.plant.soc
        self._ke_j = loop.plant.kinetic_energy_j()
        self._resist_j = self._resistance_j()

    def update(self, loop: LoopView) -> None:
        plant, prof = loop.plant, loop.speed_profile
        ke, resist = plant.kinetic_energy_j(), self._resistance_j()
        self.braking_j += max(0.0, -((ke - self._ke_j) + (resist - self._resist_j)))
        self._ke_j, self._resist_j = ke, resist
        if trace_outside(
            plant.time_s,
            plant.speed_mps,
            prof.trace_mps,
            prof.trace_step_s,
            WLTP_SPEED_TOLERANCE_MPS,
            WLTP_TIME_TOLERANCE_S,
        ):
            self.violation_s += self.dt

    def result(self) -> dict:
        plant = self.loop.plant
        e = plant.energy_totals()
        battery_j = e.pack_j if e.pack_j is not None else float(e.battery_j.sum())
        km = max(self.loop.driver.station_m, 1.0) / 1e3
        wh_km = battery_j / 3.6e3 / km
        share = e.regenerated_j / self.braking_j if self.braking_j > 0.0 else 0.0
        values = (
            wh_km,
            wh_km / 10.0,
            km,
            e.regenerated_j / 1e3,
            e.friction_brake_j / 1e3,
            e.ohmic_j / 1e3,
            self.braking_j / 1e3,
            share,
            self.soc_start,
            plant.soc,
            self.violation_s,
        )
        return dict(zip(self.names, (float(v) for v in values), strict=True))


DRIVE_CYCLE = register_family(
    Family(
        name="drive_cycle",
        module=__name__,
        doc="follow a standard drive cycle's speed trace (energy per km)",
        criteria=DriveCycleCriteria,
        prefix=PREFIX,
        summary=FamilySummary(
            "mean Wh/km, recuperation share, trace violations",
            (
                SummaryPart("mean", "cycle_wh_per_km", "{:.1f} Wh/km"),
                SummaryPart("mean", "cycle_recuperation_share", "{:.2f}"),
                SummaryPart("mean", "cycle_trace_violation_s", "{:.1f} s"),
            ),
        ),
    )
)
