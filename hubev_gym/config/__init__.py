"""Typed, validated parameter sets built from YAML.

Every parameter lives in a frozen dataclass. One loader (:func:`build`) turns a mapping into
those dataclasses; it rejects unknown keys (suggesting close matches), missing keys, wrong types and
out-of-range values with a :class:`ConfigError` that names where the mapping came from and the
dotted field (``configs/vehicles/x.yaml: chassis.mass_kg = -1.0: must be > 0``). The same loader
validates the environment's options (:mod:`hubev_gym.envs.options`), reward weights, randomisation
ranges and the agents' hyper-parameter files. Units are in the field names (SI inside, ``_kmh`` /
``_deg`` only where a config file is friendlier that way).

The package, by concern (every public name is importable from ``hubev_gym.config`` itself):

- :mod:`~hubev_gym.config.errors`: :class:`ConfigError` and how errors are worded;
- :mod:`~hubev_gym.config.fields`: :func:`bounded` fields, :func:`build`, override checks, :func:`merge`;
- :mod:`~hubev_gym.config.limits`: physical constants, the wheel order and the shared limits;
- :mod:`~hubev_gym.config.vehicle`, :mod:`~hubev_gym.config.controller`,
  :mod:`~hubev_gym.config.scenario`: the schema of each file kind (and :class:`Setup`);
- :mod:`~hubev_gym.config.files`: the config folder, YAML reading, the ``load_*`` loaders.
"""

from hubev_gym.config.controller import (
    AllocationParams,
    AntiSlipParams,
    ControllerParams,
    MPCParams,
    PhasePlaneParams,
    ReferenceModelParams,
)
from hubev_gym.config.errors import (
    MAX_MESSAGE,
    REPR_LIMIT,
    ConfigError,
    UnknownOptionError,
    one_line,
    short,
    unknown_key,
    unknown_option,
)
from hubev_gym.config.fields import (
    as_dict,
    bounded,
    bounded_like,
    build,
    check_overrides,
    check_value,
    field_defaults,
    merge,
    type_hints,
)
from hubev_gym.config.files import (
    CONFIG_ENV,
    CONFIG_KINDS,
    CONFIG_PACKAGE,
    config_dir,
    config_file,
    config_names,
    load,
    load_controller,
    load_scenario,
    load_vehicle,
    parse_yaml,
    read_yaml,
)
from hubev_gym.config.limits import (
    GRAVITY_MPS2,
    MAX_DURATION_S,
    MAX_INT,
    MAX_ITEMS,
    MAX_LENGTH_M,
    MAX_ROAD_HALF_WIDTH_M,
    MAX_SECTION_M,
    MAX_SPEED_KMH,
    MAX_STEPS,
    MAX_SUBSTEPS,
    MAX_YAML_BYTES,
    MAX_YAML_DEPTH,
    MIN_PLANT_DT_S,
    MU_MAX,
    MU_MIN,
    WHEELS,
)
from hubev_gym.config.scenario import (
    DRIVER_REACTION_S,
    FAULT_MODES,
    LAST_MEASURING_TIME_AFTER_COS_S,
    LEGACY_FAULT_MODES,
    SCENARIO_FAMILIES,
    STEERING_KINDS,
    DriverParams,
    MotorFaultParams,
    PathParams,
    RoadParams,
    ScenarioParams,
    Setup,
    SimulationParams,
    SpeedProfileParams,
    SteeringParams,
    whole_multiple,
)
from hubev_gym.config.vehicle import (
    IDLE_LOSS_MODELS,
    BatteryParams,
    BrakeParams,
    ChassisParams,
    MotorParams,
    ResistanceParams,
    TireParams,
    VehicleParams,
)

__all__ = ["AllocationParams", "AntiSlipParams", "BatteryParams", "BrakeParams", "CONFIG_ENV", "CONFIG_KINDS",
           "CONFIG_PACKAGE", "ChassisParams", "ConfigError", "ControllerParams", "DRIVER_REACTION_S",
           "DriverParams", "FAULT_MODES", "GRAVITY_MPS2", "LEGACY_FAULT_MODES",
           "IDLE_LOSS_MODELS", "LAST_MEASURING_TIME_AFTER_COS_S", "MAX_DURATION_S", "MAX_INT", "MAX_ITEMS",
           "MAX_LENGTH_M", "MAX_MESSAGE", "MAX_ROAD_HALF_WIDTH_M", "MAX_SECTION_M", "MAX_SPEED_KMH",
           "MAX_STEPS", "MAX_SUBSTEPS", "MAX_YAML_BYTES", "MAX_YAML_DEPTH",
           "MIN_PLANT_DT_S", "MPCParams", "MU_MAX", "MU_MIN",
           "MotorFaultParams", "MotorParams", "PathParams", "PhasePlaneParams", "REPR_LIMIT",
           "ReferenceModelParams", "ResistanceParams", "RoadParams", "SCENARIO_FAMILIES", "STEERING_KINDS",
           "ScenarioParams", "Setup", "SimulationParams", "SpeedProfileParams", "SteeringParams",
           "TireParams", "UnknownOptionError", "VehicleParams", "WHEELS", "as_dict", "bounded",
           "bounded_like", "build",
           "check_overrides", "check_value", "config_dir", "config_file", "config_names", "field_defaults",
           "load", "load_controller", "load_scenario", "load_vehicle", "merge", "one_line", "parse_yaml",
           "read_yaml", "short", "type_hints", "unknown_key", "unknown_option",
           "whole_multiple"]
