"""Gymnasium environments of HubEV-Gym, registered on ``import hubev_gym``.

====================================  =========================================================  =============
id                                    scenario                                                   idle model
====================================  =========================================================  =============
``HubEV-DLC-HighMu-v0``               paper scenario 1: double lane change, μ = 0.8, 100 km/h    ``ideal-off``
``HubEV-DLC-LowMu-v0``                paper scenario 2: μ = 0.2, accelerating 40 → 60 km/h       ``ideal-off``
``HubEV-ISO3888-Dry-v0``              ISO 3888-1 cone gates, μ = 1.0, 60 km/h                    ``pm``
``HubEV-DLC-MuDrop-v0``               μ 0.8 → 0.25 at X = 45 m, μ̂ lagging 0.5 s, 60 → 70 km/h   ``pm``
``HubEV-DLC-NearLimit-085-v0``        paper scenario 1's path at 100 km/h on a road whose μ      ``pm``
... ``-140-v0`` (six ids)             makes its peak demand d μ g, d = 0.85, 1.0, ..., 1.4
                                      (family ``near_limit``, :mod:`hubev_gym.families.near_limit`)
``HubEV-ESC-SineWithDwell-v0``        ESC sine with dwell (FMVSS No. 126 S7.9 / UN R140): μ =    ``pm``
                                      1.0, 80 km/h coasting, open-loop 0.7 Hz steer, 500 ms
                                      dwell; amplitude and direction by ``scenario_overrides=
                                      {"steering": {...}}``; ``esc_*`` metrics (:mod:`hubev_gym.families.esc`)
``HubEV-SplitMu-Launch-v0``           split-μ launch: straight line, full pedal 15 → 60          ``pm``
                                      km/h, left wheels on μ 0.2, right on 0.8 (family
                                      ``split_mu_launch``, :mod:`hubev_gym.families.split_mu`)
``HubEV-SplitMu-Launch-Mirrored-v0``  the same, sides swapped: left μ 0.8, right 0.2             ``pm``
``HubEV-Random-v0``                   the training distribution: a double lane change with       ``pm``
                                      μ, μ̂ error, offset, speeds and mass drawn per episode
                                      (:mod:`hubev_gym.envs.randomization`)
``HubEV-Fault-HighMu-v0``             scenario 1's path and speed with a motor fault (family     ``ideal-off``
                                      ``motor_fault``): rear-left ``open`` at 2.5 s, in the
                                      first lane change; announced at once
``HubEV-Fault-LowMu-v0``              scenario 2's path and ramp, rear-left ``open`` at 5.5 s,   ``ideal-off``
                                      in the first lane change; announced at once
``HubEV-Fault-HighMu-Delayed-v0``     as ``HubEV-Fault-HighMu-v0``, announced                    ``ideal-off``
                                      ``FAULT_DETECTION_DELAY_S`` (0.15 s) after the fault
``HubEV-Fault-LowMu-Delayed-v0``      as ``HubEV-Fault-LowMu-v0``, announced 0.15 s after the    ``ideal-off``
                                      fault
====================================  =========================================================  =============

The motor-fault ids (docs/design.md §14) take other modes, wheels and times through
``scenario_overrides={"fault": {"mode": "stuck", "wheel": "fl", "time_s": 3.0}}`` (modes
``open``, ``stuck``, ``derated`` with ``derate_factor``); their observation has 51 entries (the
announced torque bounds per wheel, :mod:`hubev_gym.envs.observations`), every other id keeps 43.

The idle model is what a switched-off motor costs (``idle_loss`` option,
:mod:`hubev_gym.plant.motor`): the paper's scenarios keep the paper's ``ideal-off`` reading of
Eq. 7 (an idealisation), every other id the vehicle's own permanent-magnet motor, ``pm``.

The test set of learned allocators is the two paper scenarios plus ``HubEV-Random-v0`` reset
with the fixed held-out seeds :data:`HELD_OUT_SEEDS`; training never resets with those seeds
(``hubev-train`` refuses a seed range that overlaps them).

Keyword arguments of ``gym.make`` are :meth:`HubEVEnv.default_config` keys. Every id's
``vector_entry_point`` is :class:`~hubev_gym.envs.vector_env.HubEVVectorEnv`:
``gym.make_vec(id, num_envs=N, vectorization_mode="vector_entry_point")`` steps N copies
together, the plants in one compiled call, each copy bit for bit the single env's episode.
"""

from __future__ import annotations

import math

import gymnasium as gym

from hubev_gym.envs.hubev_env import HubEVEnv
from hubev_gym.envs.vector_env import HubEVVectorEnv
from hubev_gym.families.near_limit import (
    NEAR_LIMIT_DEMANDS,
    NEAR_LIMIT_SCENARIO,
    near_limit_env_id,
    near_limit_overrides,
)
from hubev_gym.params import ConfigError

ENV_SCENARIOS = {
    "HubEV-DLC-HighMu-v0": "dlc_high_mu",
    "HubEV-DLC-LowMu-v0": "dlc_low_mu",
    "HubEV-ISO3888-Dry-v0": "iso3888_1_dry",
    "HubEV-DLC-MuDrop-v0": "dlc_mu_drop",
    "HubEV-SplitMu-Launch-v0": "split_mu_launch",
    "HubEV-SplitMu-Launch-Mirrored-v0": "split_mu_launch_mirrored",
    "HubEV-Random-v0": "random_dlc",
    "HubEV-ESC-SineWithDwell-v0": "esc_sine_with_dwell",
    "HubEV-Fault-HighMu-v0": "fault_dlc_high_mu",
    "HubEV-Fault-LowMu-v0": "fault_dlc_low_mu",
    "HubEV-Fault-HighMu-Delayed-v0": "fault_dlc_high_mu",
    "HubEV-Fault-LowMu-Delayed-v0": "fault_dlc_low_mu",
}
FAULT_DETECTION_DELAY_S = 0.15
"""Detection delay of the ``-Delayed`` fault ids [s] (docs/design.md §14): a vehicle-level
detector that compares each wheel's measured acceleration with the one its torque command
predicts must filter the residual over several control periods before it may declare a fault
without false alarms on bumps and slip; 15 control periods (0.15 s) is within the 0.1-0.2 s
such residual detectors need, and below the ~0.3 s a driver takes to react."""
ENV_OPTIONS: dict[str, dict] = {
    "HubEV-Random-v0": {"randomize": True},
    "HubEV-Fault-HighMu-Delayed-v0": {"fault_detection_delay_s": FAULT_DETECTION_DELAY_S},
    "HubEV-Fault-LowMu-Delayed-v0": {"fault_detection_delay_s": FAULT_DETECTION_DELAY_S},
}
NEAR_LIMIT_IDS = {near_limit_env_id(_d): _d for _d in NEAR_LIMIT_DEMANDS}
for _id in NEAR_LIMIT_IDS:
    ENV_SCENARIOS[_id] = NEAR_LIMIT_SCENARIO
HELD_OUT_SEEDS = tuple(range(100_000, 100_020))


def _max_steps(scenario: str) -> int:
    from hubev_gym.params import load_scenario

    sim = load_scenario(scenario).scenario.simulation
    return int(math.ceil(sim.max_duration_s / sim.control_dt_s))


class UnavailableEnv:
    """Entry point of an id whose config files could not be read at ``import hubev_gym``: making
    it raises that ConfigError (every other id stays usable; docs/design.md §12, isolation)."""

    def __init__(self, env_id: str, error: Exception):
        self.env_id, self.error = env_id, error

    def __call__(self, **kwargs):
        raise ConfigError(f"{self.env_id}: {self.error}")


def register_envs() -> None:
    """Register every id. Each id's scenario is read here (``max_episode_steps``, the near-limit
    μ), one id at a time: a config file that fails to load makes only the ids that use it
    unavailable (:class:`UnavailableEnv`), never the import."""
    for env_id, scenario in ENV_SCENARIOS.items():
        if env_id in gym.registry:
            continue
        try:
            options = dict(ENV_OPTIONS.get(env_id, {}))
            if env_id in NEAR_LIMIT_IDS:
                options["scenario_overrides"] = near_limit_overrides(NEAR_LIMIT_IDS[env_id])
                ENV_OPTIONS[env_id] = options
            steps = _max_steps(scenario)
        except (ConfigError, OSError) as exc:  # OSError: an unreadable file
            unavailable = UnavailableEnv(env_id, exc)
            gym.register(id=env_id, entry_point=unavailable, vector_entry_point=unavailable)
            continue
        gym.register(id=env_id, entry_point="hubev_gym.envs.hubev_env:HubEVEnv",
                     vector_entry_point="hubev_gym.envs.vector_env:HubEVVectorEnv",
                     kwargs={"scenario": scenario, **options}, max_episode_steps=steps)


__all__ = ["ENV_OPTIONS", "ENV_SCENARIOS", "FAULT_DETECTION_DELAY_S", "HELD_OUT_SEEDS", "HubEVEnv",
           "HubEVVectorEnv", "UnavailableEnv", "register_envs"]
