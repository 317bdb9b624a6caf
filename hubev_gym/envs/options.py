"""Options of :class:`~hubev_gym.envs.hubev_env.HubEVEnv`: one frozen dataclass, validated by the
parameter loader (:func:`hubev_gym.config.fields.build`), so a bad option is a
:class:`~hubev_gym.config.errors.ConfigError` naming it
(``HubEVEnv option residual_range = 3: must be <= 2``); an option that does not exist is an
:class:`~hubev_gym.config.errors.UnknownOptionError`, a ``ConfigError`` and a ``TypeError`` worded
as Python's own (``HubEVEnv() got an unexpected keyword argument 'frameskip' (...)``), so that
wrappers probing a keyword (TorchRL's ``frameskip``) work.

``None`` means the scenario file's value; those values, the overrides and the ``reward`` / ``cost``
mappings are checked where they are used (the scenario loader, :mod:`hubev_gym.envs.reward`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from hubev_gym.actions import ACTION_MODES
from hubev_gym.config import (
    IDLE_LOSS_MODELS,
    MAX_DURATION_S,
    ChassisParams,
    MotorFaultParams,
    RoadParams,
    SpeedProfileParams,
    as_dict,
    bounded,
    bounded_like,
    build,
    field_defaults,
    unknown_option,
)
from hubev_gym.simulation import UPPER_LAYERS

SAFETY_LAYERS = ("none", "asr")
"""Choices of the ``safety_layer`` option."""

WHERE = "HubEVEnv option "
"""Label of the options in error messages (a phrase: ``HubEVEnv option mu``)."""


@dataclass(frozen=True)
class EnvOptions:
    """Every option of the environment with its default (``gym.make`` keywords)."""

    scenario: str = bounded(default="dlc_low_mu")      # configs/scenarios/<name>.yaml or a path
    # the options that replace a file's field have that field's bounds (checked, and named, here)
    mu: float | None = bounded_like(RoadParams, "mu", None)  # uniform road friction (the road μ)
    # estimate μ̂ = scale · μ (road.estimate_scale)
    mu_hat_scale: float | None = bounded_like(RoadParams, "estimate_scale", None)
    # initial speed; a ramp keeps its speed gain
    speed_kmh: float | None = bounded_like(SpeedProfileParams, "initial_kmh", None)
    # final speed of the ramp
    target_speed_kmh: float | None = bounded_like(SpeedProfileParams, "target_kmh", None)
    mass_kg: float | None = bounded_like(ChassisParams, "mass_kg", None)  # vehicle mass
    # motor idle-loss model: ideal-off | induction | pm | spinning
    idle_loss: str | None = bounded(choices=IDLE_LOSS_MODELS, renamed={"de-energised": "ideal-off"},
                                    default=None)
    # motor-fault detection delay [s] (replaces the scenario's fault.detection_delay_s)
    fault_detection_delay_s: float | None = bounded_like(MotorFaultParams, "detection_delay_s", None)
    # the announced torque bounds in the observation (8 entries): None = where a motor can fail
    fault_features: bool | None = bounded(default=None)
    scenario_overrides: dict = bounded(factory=dict)   # any scenario field, nested mapping
    vehicle_overrides: dict = bounded(factory=dict)
    controller_overrides: dict = bounded(factory=dict)
    upper_layer: str = bounded(choices=UPPER_LAYERS, default="mpc")  # "mpc" or "none" (ΔM_z = 0)
    action_mode: str = bounded(choices=ACTION_MODES, default="absolute")
    # a registered torque policy's name, a torque policy or a callable(ctx) -> torques
    residual_base: Any = bounded(default="uniform")
    # residual: |ΔT_i| <= r T_lim,i; >= 1 % (12 N m of the default motor) .. twice the limit
    residual_range: float = bounded(ge=0.01, le=2, default=0.25)
    nullspace_range: float = bounded(ge=0.01, le=2, default=0.5)   # nullspace: |z_j| <= r T_peak; as above
    # residual: |a_i| < d gives exactly the base torque (a_i = 0); 0 = no deadband
    residual_deadband: float = bounded(ge=0, lt=1, default=0.0)
    # after the action's torques: "none" or "asr" (the reference's anti-slip stage, Eq. 55-60)
    safety_layer: str = bounded(choices=SAFETY_LAYERS, default="none")
    end_on_boundary: bool = bounded(default=True)
    # σ of the initial-speed draw; the drawn speeds are clipped to [1, 250] km/h (SpeedProfileParams)
    initial_speed_noise_kmh: float = bounded(ge=0, le=50, default=0.0)
    # a drive cycle's id: each reset runs a window of this many seconds from a uniformly drawn
    # start (np_random) instead of the whole cycle; 0 = the whole cycle (hubev_gym/maneuvers/cycle.py)
    cycle_window_s: float = bounded(ge=0, le=MAX_DURATION_S, default=0.0)
    # True or ranges (hubev_gym/envs/randomization.py): a new scenario per reset
    randomize: Any = bounded(default=False)
    reward: dict = bounded(factory=dict)               # weights and references (reward.RewardWeights)
    cost: dict = bounded(factory=dict)                 # cost bounds (reward.CostBounds)
    record_history: bool = bounded(default=False)      # keep the time history (ClosedLoop.history)
    # infos of numbers and arrays only (TorchRL, replay buffers): context a dict, no termination_reason
    numeric_info: bool = bounded(default=False)

    @classmethod
    def defaults(cls) -> dict[str, Any]:
        """Every option with its default, as a plain dict (fresh mappings each call)."""
        return field_defaults(cls)

    @classmethod
    def from_mapping(cls, given: Mapping[str, Any]) -> EnvOptions:
        """Options from a mapping of some of them (the rest default); ConfigError if invalid, an
        :class:`~hubev_gym.config.errors.UnknownOptionError` (a ``TypeError`` too) for an option
        that does not exist."""
        known = cls.__dataclass_fields__
        for key in given:
            if key not in known:
                raise unknown_option("HubEVEnv", key, known)
        return build(cls, dict(given), where=WHERE)

    def as_config(self) -> dict[str, Any]:
        """Every option as a plain dict (``HubEVEnv.config``); values are not copied."""
        return as_dict(self)
