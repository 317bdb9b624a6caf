"""The env ids of HubEV-Gym as data: one :class:`EnvIdSpec` per id in :data:`ENV_SPECS`.

Registration (:func:`register_envs`), the id tables of the manual (docs/environments.md) and of
:mod:`hubev_gym.envs` (:func:`markdown_table`, :func:`rst_table`) and the id lists of the
command-line tools are built from this table. It reads no config file: ``max_episode_steps``
(⌈max_duration_s / control_dt_s⌉ of the scenario), the family and the idle model are the scenario
files' values written down, and the near-limit ids' μ
(:func:`hubev_gym.families.near_limit.near_limit_overrides`, rounded to 1e-6) likewise;
tests/test_env_specs.py recomputes each from the files. A file that fails to load makes only the ids
that read it fail, when one is made (``gym.make`` raises the file's
:class:`~hubev_gym.config.errors.ConfigError`).

Adding an id: a row here (and its scenario YAML); the manual's table is :func:`markdown_table`
(``python -m hubev_gym.tools.docs_tables --write``).
"""

from __future__ import annotations

import copy
import textwrap
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

ENTRY_POINT = "hubev_gym.envs.hubev_env:HubEVEnv"
VECTOR_ENTRY_POINT = "hubev_gym.envs.vector_env:HubEVVectorEnv"

FAULT_DETECTION_DELAY_S = 0.15
"""Detection delay of the ``-Delayed`` fault ids [s] (docs/design.md §14): a vehicle-level
detector that compares each wheel's measured acceleration with the one its torque command
predicts must filter the residual over several control periods before it may declare a fault
without false alarms on bumps and slip; 15 control periods (0.15 s) is within the 0.1-0.2 s
such residual detectors need, and below the ~0.3 s a driver takes to react."""
HELD_OUT_SEEDS = tuple(range(100_000, 100_020))
"""The test seeds of ``HubEV-Random-v0`` (the leaderboard's); training never resets with them."""


@dataclass(frozen=True)
class EnvIdSpec:
    """One env id: what ``gym.make(id)`` builds (``HubEVEnv(scenario=scenario, **options)``) and
    how the id is documented."""

    id: str
    scenario: str
    """The scenario file's name (``configs/scenarios/<scenario>.yaml``)."""
    family: str
    """The scenario's test family (its file's ``family``, :mod:`hubev_gym.criteria`)."""
    max_episode_steps: int
    """Gymnasium's ``TimeLimit``: ⌈simulation.max_duration_s / simulation.control_dt_s⌉ of the file."""
    idle_loss: str
    """The idle-loss model the id runs by default (:mod:`hubev_gym.plant.motor`)."""
    doc: str
    """One line for the id tables."""
    options: Mapping[str, Any] = field(default_factory=dict)
    """``HubEVEnv`` options besides the scenario (the registered ``kwargs``)."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "options", MappingProxyType(copy.deepcopy(dict(self.options))))

    @property
    def kwargs(self) -> dict[str, Any]:
        """The registered keyword arguments of ``HubEVEnv`` (a fresh copy)."""
        return {"scenario": self.scenario, **copy.deepcopy(dict(self.options))}


NEAR_LIMIT_MU = {0.85: 0.484845, 1.00: 0.412118, 1.10: 0.374653, 1.20: 0.343432, 1.30: 0.317014,
                 1.40: 0.29437}
"""Peak path demand [μ g] → the road μ that makes it on ``dlc_near_limit``'s path at 100 km/h."""


HEAVY_FAULTS = {"Open": "open", "ShortCircuit": "short_circuit", "Generating": "generating",
                "Runaway": "runaway", "Reversed": "reversed", "Seized": "seized"}
"""Name in the id → fault mode of the ``HubEV-Fault-Accel-*-v0`` ids (``fault_straight_accel``: the
motor fails at ~600 N·m under 0.46 g on a straight, the driver holding the handwheel 1 s). They
run with ``end_on_boundary=False`` (only leaving the road ends an episode), so the score compares
whole 2 s windows of the faulted run and its healthy twin."""
HEAVY_FAULT_DOCS = {
    "open": "inverter off",
    "short_circuit": "three-phase winding short circuit (braking T_sc(ω))",
    "generating": "inverter off, diodes rectifying above the back-EMF speed",
    "runaway": "torque driven to +T_lim",
    "reversed": "torque command's sign flipped",
    "seized": "wheel locked (ω = 0, the tire slides)",
}


def _heavy_fault(name: str, mode: str) -> EnvIdSpec:
    return EnvIdSpec(f"HubEV-Fault-Accel-{name}-v0", "fault_straight_accel", "motor_fault", 1200, "pm",
                     f"rear-right motor at 3.8 s, 85 km/h under 0.46 g, μ 1.0: {HEAVY_FAULT_DOCS[mode]}; "
                     f"announced {FAULT_DETECTION_DELAY_S} s later, driver holds 1 s",
                     {"scenario_overrides": {"fault": {"mode": mode}}, "end_on_boundary": False})


def _near_limit(demand: float, mu: float) -> EnvIdSpec:
    return EnvIdSpec(f"HubEV-DLC-NearLimit-{round(100 * demand):03d}-v0", "dlc_near_limit", "near_limit",
                     1200, "pm", f"scenario 1's path at 100 km/h on μ {mu:.4f}: a peak path demand of "
                     f"{demand:.2f} μ g", {"scenario_overrides": {"road": {"mu": mu}}})


ENV_SPECS: tuple[EnvIdSpec, ...] = (
    EnvIdSpec("HubEV-DLC-HighMu-v0", "dlc_high_mu", "path_following", 1200, "ideal-off",
              "paper scenario 1: double lane change, μ 0.8, 100 km/h"),
    EnvIdSpec("HubEV-DLC-LowMu-v0", "dlc_low_mu", "path_following", 2500, "ideal-off",
              "paper scenario 2: double lane change, μ 0.2, accelerating 40 → 60 km/h"),
    EnvIdSpec("HubEV-ISO3888-Dry-v0", "iso3888_1_dry", "path_following", 1400, "pm",
              "ISO 3888-1 cone gates, μ 1.0, 60 km/h"),
    EnvIdSpec("HubEV-DLC-MuDrop-v0", "dlc_mu_drop", "path_following", 2000, "pm",
              "μ 0.8 → 0.25 at X = 45 m, the μ estimate 0.5 s late, 60 → 70 km/h"),
    EnvIdSpec("HubEV-SplitMu-Launch-v0", "split_mu_launch", "split_mu_launch", 2500, "pm",
              "split-μ launch: full pedal 15 → 60 km/h, left wheels on μ 0.2, right on 0.8"),
    EnvIdSpec("HubEV-SplitMu-Launch-Mirrored-v0", "split_mu_launch_mirrored", "split_mu_launch", 2500, "pm",
              "the split-μ launch with the sides swapped: left μ 0.8, right 0.2"),
    EnvIdSpec("HubEV-Random-v0", "random_dlc", "path_following", 3500, "pm",
              "the training distribution: a double lane change with μ, μ-estimate error, offset, "
              "speeds and mass drawn per episode", {"randomize": True}),
    EnvIdSpec("HubEV-ESC-SineWithDwell-v0", "esc_sine_with_dwell", "sine_with_dwell", 550, "pm",
              "the ESC sine with dwell (FMVSS 126 / UN R140): μ 1.0, 80 km/h coasting, 0.7 Hz, 500 ms dwell"),
    EnvIdSpec("HubEV-Fault-HighMu-v0", "fault_dlc_high_mu", "motor_fault", 1200, "ideal-off",
              "scenario 1 with the rear-left motor failing (open) at 2.5 s, announced at once"),
    EnvIdSpec("HubEV-Fault-LowMu-v0", "fault_dlc_low_mu", "motor_fault", 2500, "ideal-off",
              "scenario 2 with the rear-left motor failing (open) at 5.5 s, announced at once"),
    EnvIdSpec("HubEV-Fault-HighMu-Delayed-v0", "fault_dlc_high_mu", "motor_fault", 1200, "ideal-off",
              f"scenario 1's motor fault, announced {FAULT_DETECTION_DELAY_S} s after it",
              {"fault_detection_delay_s": FAULT_DETECTION_DELAY_S}),
    EnvIdSpec("HubEV-Fault-LowMu-Delayed-v0", "fault_dlc_low_mu", "motor_fault", 2500, "ideal-off",
              f"scenario 2's motor fault, announced {FAULT_DETECTION_DELAY_S} s after it",
              {"fault_detection_delay_s": FAULT_DETECTION_DELAY_S}),
    *(_heavy_fault(name, mode) for name, mode in HEAVY_FAULTS.items()),
    *(_near_limit(d, mu) for d, mu in NEAR_LIMIT_MU.items()),
    EnvIdSpec("HubEV-Cycle-WLTC-v0", "cycle_wltc", "drive_cycle", 180500, "pm",
              "WLTC class 3b (1800 s, 23.27 km) on a straight dry road: blended brakes, resistive pack"),
    EnvIdSpec("HubEV-Cycle-UDDS-v0", "cycle_udds", "drive_cycle", 137400, "pm",
              "US EPA UDDS (1369 s, 11.99 km) on a straight dry road: blended brakes, resistive pack"),
    EnvIdSpec("HubEV-Cycle-HWFET-v0", "cycle_hwfet", "drive_cycle", 77000, "pm",
              "US EPA HWFET (765 s, 16.51 km) on a straight dry road: blended brakes, resistive pack"),
    EnvIdSpec("HubEV-Cycle-US06-v0", "cycle_us06", "drive_cycle", 60500, "pm",
              "US EPA US06 (600 s, 12.89 km) on a straight dry road: blended brakes, resistive pack"),
)
"""Every id, in registration order."""

SPECS: Mapping[str, EnvIdSpec] = MappingProxyType({s.id: s for s in ENV_SPECS})
"""id → :class:`EnvIdSpec`."""


def env_ids(family: str | None = None) -> tuple[str, ...]:
    """The ids (of one scenario family, or all), in registration order."""
    return tuple(s.id for s in ENV_SPECS if family is None or s.family == family)


def register_envs() -> None:
    """Register every id of :data:`ENV_SPECS` with Gymnasium by entry-point strings (nothing is
    imported or read until an id is made); an id already registered is left as it is."""
    import gymnasium as gym

    for s in ENV_SPECS:
        if s.id not in gym.registry:
            gym.register(id=s.id, entry_point=ENTRY_POINT, vector_entry_point=VECTOR_ENTRY_POINT,
                         kwargs=s.kwargs, max_episode_steps=s.max_episode_steps)


def _idle_cell(idle_loss: str, code: str) -> str:
    return f"{code}{idle_loss}{code}" + (" (the paper's)" if idle_loss == "ideal-off" else "")


def markdown_table() -> str:
    """The manual's id table (Markdown; docs/environments.md)."""
    lines = ["| id | scenario | family | motor idle-loss model (default) | steps (limit) |",
             "|---|---|---|---|---|"]
    lines += [f"| `{s.id}` | {s.doc} | `{s.family}` | {_idle_cell(s.idle_loss, '`')} | "
              f"{s.max_episode_steps} |" for s in ENV_SPECS]
    return "\n".join(lines)


def rst_table(doc_width: int = 46) -> str:
    """The id table of :mod:`hubev_gym.envs`' docstring (a reStructuredText simple table, the
    scenario column wrapped at ``doc_width`` characters)."""
    rows = [("id", "scenario", "idle model", "steps")]
    for s in ENV_SPECS:
        doc = textwrap.wrap(s.doc, doc_width)
        rows.append((f"``{s.id}``", doc[0], f"``{s.idle_loss}``", str(s.max_episode_steps)))
        rows += [("", more, "", "") for more in doc[1:]]
    widths = [max(len(r[k]) for r in rows) for k in range(len(rows[0]))]
    rule = "  ".join("=" * w for w in widths)

    def line(r: tuple[str, ...]) -> str:
        return "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()

    return "\n".join([rule, line(rows[0]), rule, *(line(r) for r in rows[1:]), rule])


ENV_SCENARIOS: dict[str, str] = {s.id: s.scenario for s in ENV_SPECS}
"""id → scenario name (a copy of the table's column)."""
ENV_OPTIONS: dict[str, dict] = {s.id: copy.deepcopy(dict(s.options)) for s in ENV_SPECS if s.options}
"""id → its ``HubEVEnv`` options besides the scenario, for the ids that have any (a copy)."""
