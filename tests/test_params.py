"""The loader rejects bad parameter files with an error naming the file and the field."""

import pytest
import yaml

from hubev_gym.config import (
    ConfigError,
    config_file,
    load_controller,
    load_scenario,
    load_vehicle,
)


def _write(tmp_path, kind, overrides, name="bad.yaml"):
    data = yaml.safe_load(config_file(kind, "default").read_text())
    for dotted, value in overrides.items():
        node = data
        *parents, leaf = dotted.split(".")
        for p in parents:
            node = node[p]
        node[leaf] = value
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def test_default_files_load(vehicle, controller):
    assert vehicle.chassis.mass_kg == 1580.0
    assert controller.mpc.control_horizon <= controller.mpc.prediction_horizon
    for name in ("dlc_high_mu", "dlc_low_mu", "iso3888_1_dry", "dlc_mu_drop"):
        setup = load_scenario(name)
        assert setup.scenario.name == name


def test_negative_mass_names_field_and_file(tmp_path):
    path = _write(tmp_path, "vehicles", {"chassis.mass_kg": -1.0})
    with pytest.raises(ConfigError) as err:
        load_vehicle(path)
    assert "chassis.mass_kg" in str(err.value) and str(path) in str(err.value)
    assert ">= 200" in str(err.value)


def test_unknown_key_is_rejected(tmp_path):
    path = _write(tmp_path, "vehicles", {"tire.grip_boost": 2.0})
    with pytest.raises(ConfigError, match=r"tire\.grip_boost: unknown key"):
        load_vehicle(path)


def test_control_horizon_longer_than_prediction_horizon(tmp_path):
    path = _write(tmp_path, "controllers", {"mpc.control_horizon": 30, "mpc.prediction_horizon": 20})
    with pytest.raises(ConfigError, match="control_horizon") as err:
        load_controller(path)
    assert str(path) in str(err.value)


@pytest.mark.parametrize("field, value, match", [
    ("chassis.wheelbase_m", 3.0, "must equal wheelbase_m"),
    ("motor.rated_speed_rpm", 900.0, "Eq. 10 continuity"),
    ("motor.idle_loss", "sometimes", "must be one of"),
    ("motor.map_speed_points", 2.5, "expected an integer"),
    ("chassis.mass_kg", "heavy", "expected a number"),
    ("chassis.mass_kg", float("nan"), "must be finite"),
])
def test_invalid_values(tmp_path, field, value, match):
    path = _write(tmp_path, "vehicles", {field: value})
    with pytest.raises(ConfigError, match=match):
        load_vehicle(path)


def test_missing_key_and_unknown_name(tmp_path):
    data = yaml.safe_load(config_file("vehicles", "default").read_text())
    del data["chassis"]["yaw_inertia_kgm2"]
    path = tmp_path / "missing.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match=r"chassis\.yaw_inertia_kgm2: missing required key"):
        load_vehicle(path)
    with pytest.raises(ConfigError, match="unknown vehicle 'nope'"):
        load_vehicle("nope")


def test_overrides_are_validated():
    v = load_vehicle(overrides={"chassis": {"mass_kg": 1700.0}})
    assert v.chassis.mass_kg == 1700.0
    with pytest.raises(ConfigError, match="mass_kg"):
        load_vehicle(overrides={"chassis": {"mass_kg": 0.0}})


def test_params_are_frozen(vehicle):
    with pytest.raises(AttributeError):
        vehicle.chassis.mass_kg = 1.0


@pytest.mark.parametrize("section, value, match", [
    ("road", {"kind": "split", "mu": 0.5}, "needs mu_left and mu_right"),
    ("road", {"kind": "segments", "mu": 0.8, "segment_starts_m": [float("nan"), 50.0],
              "segment_mu": [0.2, 0.3]}, "finite"),
    ("speed", {"initial_kmh": 40.0, "target_kmh": 60.0, "accel_mps2": 0.0, "start_time_s": 1.0},
     "accel_mps2 = 0"),
])
def test_scenario_consistency_checks(section, value, match):
    from hubev_gym.config import load_scenario

    with pytest.raises(ConfigError, match=match):
        load_scenario("dlc_high_mu", overrides={section: value})


def test_cone_sections_must_fit_on_the_straights():
    from hubev_gym.config import load_scenario

    with pytest.raises(ConfigError, match="hold_length_m = 10.0 must be >= 25.0"):
        load_scenario("iso3888_1_dry", overrides={"path": {"hold_length_m": 10.0}})
