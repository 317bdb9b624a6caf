"""Configurations that cannot hang or lie, isolation of a corrupt file, and actions (issue 15).

Each case the fault campaign found silently accepted, or crashing later with an unclear error, is
refused at make time by a ConfigError naming the argument the user gave (the gym.make keyword or
the dotted field of the overrides they wrote), never a field of a shipped file they did not touch.
"""

from __future__ import annotations

import dataclasses
import inspect
import os
import re
import shutil
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import hubev_gym  # noqa: F401  (registers the ids)
from agents import config as agent_config
from hubev_gym import config
from hubev_gym.config import (
    MAX_SUBSTEPS,
    ChassisParams,
    ConfigError,
    MotorFaultParams,
    PathParams,
    RoadParams,
    SpeedProfileParams,
    load_scenario,
    load_vehicle,
)
from hubev_gym.envs.options import EnvOptions
from hubev_gym.envs.randomization import FaultRandomization, Randomization
from hubev_gym.envs.reward import CostBounds, RewardWeights
from hubev_gym.plant.motor import generate_map, load_map, read_stored_map
from hubev_gym.tools.fuzz import artefacts as af

ENV = "HubEV-DLC-LowMu-v0"
NAN, INF = float("nan"), float("inf")


def _refused(texts, **kwargs) -> str:
    with pytest.raises(ConfigError) as err:
        gym.make(ENV, **kwargs)
    message = str(err.value)
    for text in texts:
        assert text in message, (text, message)
    return message


# ------------------------------------------------ silently accepted nonsense, crashes at a step
@pytest.mark.parametrize(("kwargs", "texts"), [
    # a 1 kg, 1e12 kg, 1e-12 kg car (the last one crashed at the first step)
    ({"mass_kg": 1.0}, ["HubEVEnv option mass_kg = 1.0: must be >= 200"]),
    ({"mass_kg": 1e12}, ["HubEVEnv option mass_kg = 1000000000000.0: must be <= 10000"]),
    ({"mass_kg": 1e-12}, ["HubEVEnv option mass_kg = 1e-12: must be >= 200"]),
    ({"vehicle_overrides": {"chassis": {"mass_kg": 1e-12}}},
     ["HubEVEnv option vehicle_overrides.chassis.mass_kg = 1e-12: must be >= 200"]),
    ({"vehicle_overrides": {"chassis": {"track_width_m": 1e300}}},
     ["HubEVEnv option vehicle_overrides.chassis.track_width_m = 1e+300: must be <= 3"]),
    ({"vehicle_overrides": {"chassis": {"cg_height_m": 1e12}}},
     ["HubEVEnv option vehicle_overrides.chassis.cg_height_m", "must be <= 2.5"]),
    ({"vehicle_overrides": {"chassis": {"yaw_inertia_kgm2": 1e-9}}},
     ["vehicle_overrides.chassis.yaw_inertia_kgm2", "must be >= 50"]),
    ({"vehicle_overrides": {"tire": {"long_stiffness_per_load": 1e9}}},
     ["vehicle_overrides.tire.long_stiffness_per_load", "must be <= 100"]),
    # NaN or inf inside a tuple field: item by item
    ({"controller_overrides": {"allocation": {"wheel_weights": [1.0, NAN, 1.25, 1.25]}}},
     ["HubEVEnv option controller_overrides.allocation.wheel_weights[1] = nan: must be finite"]),
    ({"controller_overrides": {"allocation": {"wheel_weights": [1.0, 1.0, INF, 1.25]}}},
     ["controller_overrides.allocation.wheel_weights[2] = inf: must be finite"]),
    ({"controller_overrides": {"allocation": {"wheel_weights": [1.0, 1.0, 1.0, 1e200]}}},
     ["controller_overrides.allocation.wheel_weights[3]", "must be <= 100"]),
    # initial-speed noise of a million km/h
    ({"initial_speed_noise_kmh": 1e6},
     ["HubEVEnv option initial_speed_noise_kmh = 1000000.0: must be <= 50"]),
    # randomisation ranges against the loader's bounds
    ({"randomize": {"max_speed_kmh": 1000}}, ["randomize.max_speed_kmh = 1000: must be <= 250"]),
    ({"randomize": {"accel_mps2": [0.0, 0.0]}}, ["randomize.accel_mps2 = [0.0, 0.0]: must be > 0"]),
    ({"randomize": {"mass_kg": [100, 1500]}}, ["randomize.mass_kg[0] = 100: must be >= 500"]),
    ({"randomize": True, "scenario": "split_mu_launch"},
     ["HubEVEnv option randomize = True", "'straight' path", "double lane change"]),
    # speeds: the option and what the scenario's ramp makes of it
    ({"speed_kmh": 1e6}, ["HubEVEnv option speed_kmh = 1000000.0: must be <= 250"]),
    ({"speed_kmh": 240.0}, ["HubEVEnv option speed_kmh = 240.0", "target_kmh = 260.0: must be <= 250"]),
    ({"mu": 1e9}, ["HubEVEnv option mu = 1000000000.0: must be <= 1.5"]),
    ({"mu_hat_scale": 0.0}, ["HubEVEnv option mu_hat_scale = 0.0: must be >= 0.1"]),
    # huge lengths and numbers (MemoryError / OverflowError before)
    ({"scenario_overrides": {"path": {"exit_length_m": 1e300}}},
     ["HubEVEnv option scenario_overrides.path.exit_length_m = 1e+300: must be <= 2000"]),
    ({"scenario_overrides": {"road": {"mu": 10**400}}},
     ["HubEVEnv option scenario_overrides.road.mu = ", "must be finite"]),
    ({"vehicle_overrides": {"motor": {"map_torque_points": 10**400}}},
     ["HubEVEnv option vehicle_overrides.motor.map_torque_points", "in magnitude"]),
    ({"scenario_overrides": {"simulation": {"max_duration_s": 1e9}}},
     ["HubEVEnv option scenario_overrides.simulation.max_duration_s", "must be <= 2000"]),
    ({"scenario_overrides": {"road": {"kind": "segments", "segment_starts_m": list(range(5000)),
                                      "segment_mu": [0.5] * 5000}}},
     ["scenario_overrides.road.segment_starts_m: a list of 5000 items, at most 1000"]),
    # wrong types: a ConfigError, not a TypeError traceback
    ({"mass_kg": "heavy"}, ["HubEVEnv option mass_kg = 'heavy': expected a number"]),
    ({"scenario_overrides": {"simulation": 0.001}}, ["scenario_overrides.simulation: expected a mapping"]),
    ({"vehicle_overrides": {"motor": {"map_file": "../../etc/passwd"}}}, ["map_file", "a file name"]),
    ({"config": "fast"}, ["HubEVEnv config = 'fast': expected a mapping"]),
])
def test_nonsense_is_refused_at_make_naming_the_users_argument(kwargs, texts):
    message = _refused(texts, **kwargs)
    shipped = str(config.config_dir())
    if "(on " not in message:  # a single value: named as given, no shipped file in the message
        assert shipped not in message, message
    assert len(message) < 400, message


def test_a_check_between_fields_names_the_options_and_the_file():
    message = _refused(["HubEVEnv option scenario_overrides (on ", "dlc_low_mu.yaml): ",
                        "control_dt_s = 0.01 must be an integer multiple of plant_dt_s = 0.003"],
                       scenario_overrides={"simulation": {"plant_dt_s": 0.003}})
    assert "HubEVEnv option" in message.split(":")[0]
    _refused(["HubEVEnv option target_speed_kmh (on ", "dlc_high_mu.yaml): speed.accel_mps2 = 0"],
             scenario="dlc_high_mu", target_speed_kmh=120.0)


@pytest.mark.parametrize("overrides", [
    {"plant_dt_s": 1e-12},                                  # 10^10 sub-steps: hung the first step
    {"plant_dt_s": 1e-5},                                   # below MIN_PLANT_DT_S
    {"plant_dt_s": 1e-4, "control_dt_s": 0.1},              # 1000 sub-steps > MAX_SUBSTEPS
])
def test_tiny_plant_steps_are_refused_fast(overrides):
    t0 = time.perf_counter()
    message = _refused(["HubEVEnv option scenario_overrides", "plant_dt_s"],
                       scenario_overrides={"simulation": overrides})
    assert time.perf_counter() - t0 < 5.0  # a hang guard, generous: it takes milliseconds
    if "control_dt_s" in overrides:
        assert f"at most {MAX_SUBSTEPS}" in message


def test_values_at_the_bounds_step_without_crashing():
    """The bounds are what makes a value accepted at make safe to step: the extremes of the
    chassis bounds run an episode start."""
    corners = [{"mass_kg": 200.0}, {"mass_kg": 10_000.0}, {"track_width_m": 0.8},
               {"track_width_m": 3.0}, {"cg_height_m": 2.5}, {"cg_height_m": 0.1},
               {"wheel_inertia_kgm2": 0.1}, {"wheel_radius_m": 0.15}, {"wheel_radius_m": 0.8}]
    for chassis in corners:
        env = gym.make("HubEV-DLC-HighMu-v0", vehicle_overrides={"chassis": chassis})
        env.reset(seed=0)
        for _ in range(300):
            obs, reward, terminated, truncated, _ = env.step(np.full(4, 0.2))
            assert np.isfinite(obs).all() and np.isfinite(reward), chassis
            if terminated or truncated:
                break


# ---------------------------------------------------------------------- bounds everywhere
def _numeric_fields(cls):
    for f in dataclasses.fields(cls):
        tp = str(f.type)
        if dataclasses.is_dataclass(f.type) or f.name in ("residual_base", "randomize"):
            continue
        if "float" in tp or "int" in tp:
            yield f


def _range(meta):
    """(low, high) of a field's bounds; an open bound at zero (``gt=0``, ``lt=0``) is none: every
    float above zero passes it, down to 5e-324, which no physical quantity is."""
    low = meta["ge"] if meta.get("ge") is not None else meta.get("gt") or None
    high = meta["le"] if meta.get("le") is not None else meta.get("lt") or None
    return low, high


def _reason(cls, name) -> bool:
    """A comment on the field's line or right above it, or a docstring right below it."""
    lines = inspect.getsource(cls).splitlines()
    i = next(i for i, line in enumerate(lines) if re.match(rf"\s+{name}\s*:", line))
    below = lines[i + 1].strip() if i + 1 < len(lines) else ""
    return "  # " in lines[i] or lines[i - 1].strip().startswith("#") or below.startswith('"""')


PHYSICAL = [c for c in vars(config).values() if isinstance(c, type) and dataclasses.is_dataclass(c)
            and c.__module__.startswith(f"{config.__name__}.") and c is not config.Setup]
RECORDS = [*PHYSICAL, EnvOptions, Randomization, FaultRandomization, RewardWeights, CostBounds,
           agent_config.TrainingKeys, agent_config.NormalizeOptions, agent_config.PolicyKwargs,
           agent_config.PPOKeys, agent_config.SACKeys, agent_config.TD3Keys]


@pytest.mark.parametrize("cls", RECORDS, ids=lambda c: c.__name__)
def test_every_numeric_field_has_a_range_with_a_reason(cls):
    for f in _numeric_fields(cls):
        low, high = _range(f.metadata)
        assert low is not None and high is not None, f"{cls.__name__}.{f.name}: both bounds (gt=0 is none)"
        owner = next(c for c in cls.__mro__ if f.name in getattr(c, "__annotations__", {}))
        assert _reason(owner, f.name), f"{cls.__name__}.{f.name}: say why the bounds are what they are"


def test_an_open_bound_at_zero_does_not_count():
    assert _range({"gt": 0, "le": 1}) == (None, 1) and _range({"ge": 0, "lt": 0}) == (0, None)
    assert _range({"gt": 1, "lt": 2}) == (1, 2) and _range({"ge": 0.0, "le": 1}) == (0.0, 1)


@pytest.mark.parametrize(("name", "target"), [
    ("mu", (RoadParams, "mu")), ("mu_hat_scale", (RoadParams, "estimate_scale")),
    ("mass_kg", (ChassisParams, "mass_kg")), ("offset_m", (PathParams, "lateral_offset_m")),
    ("accel_mps2", (SpeedProfileParams, "accel_mps2")),
    ("min_speed_kmh", (SpeedProfileParams, "initial_kmh")),
    ("max_speed_kmh", (SpeedProfileParams, "target_kmh")),
    ("fault.time_s", (MotorFaultParams, "time_s")),
    ("fault.detection_delay_s", (MotorFaultParams, "detection_delay_s")),
    ("fault.derate_factor", (MotorFaultParams, "derate_factor")),
])
def test_randomization_ranges_lie_within_the_bounds_of_the_field_they_set(name, target):
    cls = FaultRandomization if name.startswith("fault.") else Randomization
    mine = {f.name: f.metadata for f in dataclasses.fields(cls)}[name.removeprefix("fault.")]
    theirs = {f.name: f.metadata for f in dataclasses.fields(target[0])}[target[1]]
    low, high = _range(mine)
    assert (theirs.get("ge") is None or low >= theirs["ge"]) and (theirs.get("gt") is None or
            low > theirs["gt"] or (low == theirs["gt"] and mine.get("gt") is not None)), name
    assert (theirs.get("le") is None or high <= theirs["le"]) and (theirs.get("lt") is None or
            high < theirs["lt"] or (high == theirs["lt"] and mine.get("lt") is not None)), name


def test_the_widest_randomization_never_crashes_a_reset():
    wide = {"mu": [0.05, 1.5], "mu_hat_scale": [0.1, 3.0], "mass_kg": [500, 5000], "offset_m": [0.01, 10],
            "lateral_demand": [0.01, 0.95], "speed_gain_kmh": [0, 100], "accel_mps2": [0.01, 10],
            "min_speed_kmh": 1.0, "max_speed_kmh": 250.0,
            "fault": {"probability": 0.5, "time_s": [0, 60], "detection_delay_s": [0, 10]}}
    env = gym.make("HubEV-Random-v0", randomize=wide)
    for seed in range(60):
        env.reset(seed=seed)
        for _ in range(3):
            env.step(env.action_space.sample())


def test_the_make_time_draw_leaves_the_env_stream_alone():
    a = gym.make("HubEV-Random-v0")
    b = gym.make("HubEV-Random-v0", randomize={"mu": [0.2, 1.0]})
    _, ia = a.reset(seed=3)
    _, ib = b.reset(seed=3)
    assert ia["scenario_draw"] == ib["scenario_draw"]


# ------------------------------------------------------------------------------- motor map
def test_motor_loss_parameters_are_not_ignored():
    """Decision: the map is regenerated from the parameters when they are not the stored map's
    (cached); the shipped vehicle runs on the stored file bit for bit."""
    motor = load_vehicle().motor
    stored = read_stored_map(motor)
    assert np.array_equal(load_map(motor).loss_w, stored.loss_w)
    hot = dataclasses.replace(motor, copper_loss_w_per_nm2=60 * motor.copper_loss_w_per_nm2)
    np.testing.assert_array_equal(load_map(hot).loss_w, generate_map(hot).loss_w)
    finer = dataclasses.replace(motor, map_torque_points=21, map_speed_points=11)  # another grid
    assert load_map(finer).loss_w.shape == (41, 11)

    def energy(**kwargs):
        env = gym.make("HubEV-DLC-HighMu-v0", **kwargs)
        env.reset(seed=0)
        return sum(env.step(np.full(4, 0.1))[4]["loss_power_w"] for _ in range(100))

    hot_copper = {"motor": {"copper_loss_w_per_nm2": 60 * motor.copper_loss_w_per_nm2}}
    assert energy(vehicle_overrides=hot_copper) > 2 * energy()


# ------------------------------------------------------------------------------ YAML files
ALIAS_BOMB = af.ALIAS_BOMB   # nine lists of nine aliases of nine ...: 10^9 strings if expanded


def test_a_yaml_alias_bomb_is_refused_fast_with_a_short_message(tmp_path):
    path = tmp_path / "bomb.yaml"
    path.write_text(ALIAS_BOMB)
    t0 = time.perf_counter()
    with pytest.raises(ConfigError) as err:
        load_scenario(path)
    assert time.perf_counter() - t0 < 5.0
    message = str(err.value)
    assert str(path) in message and "alias" in message and len(message) < 1000, message


def test_any_alias_is_refused_and_huge_files_too(tmp_path):
    path = tmp_path / "alias.yaml"
    path.write_text("x: &one 1\ny: *one\n")
    with pytest.raises(ConfigError, match="aliases"):
        config.read_yaml(path)
    big = tmp_path / "big.yaml"
    big.write_text("x: '" + "a" * (config.MAX_YAML_BYTES + 10) + "'\n")
    with pytest.raises(ConfigError, match="at most"):
        config.read_yaml(big)


def test_deep_nesting_is_refused_naming_the_file_and_the_depth():
    t0 = time.perf_counter()
    with pytest.raises(ConfigError) as err:
        config.parse_yaml("a: " + "[" * 500 + "]" * 500, "deep.yaml")
    assert time.perf_counter() - t0 < 5.0
    message = str(err.value)
    assert message.startswith("deep.yaml: mappings and lists nested 501 levels deep, at most 32"), message
    assert "\n" not in message
    block = "\n".join("  " * i + f"k{i}:" for i in range(40)) + " 1\n"  # block style, 40 levels
    with pytest.raises(ConfigError, match=r"b\.yaml: mappings and lists nested 40 levels deep"):
        config.parse_yaml(block, "b.yaml")
    ok = "a: " + "[" * 31 + "]" * 31    # the limit itself (the top mapping is level 1)
    assert config.parse_yaml(ok, "ok.yaml")["a"] is not None


def test_every_shipped_yaml_file_is_within_the_depth_and_has_no_duplicate_key():
    root = Path(__file__).resolve().parents[1]
    files = [*root.glob("configs/**/*.yaml"), *root.glob("agents/pretrained/**/*.yaml")]
    assert len(files) > 15
    for path in files:
        config.parse_yaml(path.read_text(encoding="utf-8"), str(path))


@pytest.mark.parametrize(("text", "said"), [
    ("a: 1\nb: 2\na: 3\n", "f.yaml: duplicate key 'a' (lines 1 and 3)"),
    ("outer:\n  x: 1\n  y: 2\n  x: 1\n", "f.yaml: duplicate key 'x' (lines 2 and 4)"),
    ("a: {x: 1, x: 2}\n", "f.yaml: duplicate key 'x' (lines 1 and 1)"),
    ("- {n: 1}\n- {n: 2, n: 3}\n", "f.yaml: duplicate key 'n' (lines 2 and 2)"),
    ("1: a\n1.0: b\n", "f.yaml: duplicate key 1.0 (lines 1 and 2)"),   # equal as keys
])
def test_a_duplicate_key_is_refused_naming_the_key_and_both_lines(text, said):
    with pytest.raises(ConfigError) as err:
        config.parse_yaml(text, "f.yaml")
    assert str(err.value).startswith(said) and "\n" not in str(err.value), str(err.value)


def test_a_duplicate_key_in_a_scenario_file_names_the_file(tmp_path):
    path = tmp_path / "twice.yaml"
    text = config.config_file("scenarios", "dlc_low_mu").read_text()
    path.write_text(text + "\nroad: {kind: uniform, mu: 0.9}\n")
    with pytest.raises(ConfigError, match=rf"{path}: duplicate key 'road' \(lines \d+ and \d+\)"):
        load_scenario(path)


def test_quoted_values_are_truncated():
    message = _refused(["HubEVEnv option scenario_overrides.road.kind = "],
                       scenario_overrides={"road": {"kind": "x" * 10**6}})
    assert len(message) < 300 and "..." in message
    message = _refused(["residual_base"], action_mode="residual", residual_base=["y" * 10**6])
    assert len(message) < 400


# ----------------------------------------------------------------------------- isolation
def _config_copy(tmp_path) -> Path:
    root = tmp_path / "configs"
    shutil.copytree(Path(__file__).resolve().parents[1] / "configs", root)
    return root


DEEP = af.deep_yaml("name", 500)   # a kilobyte that would exhaust Python's stack
TWICE = af.DUPLICATE_KEY_YAML


@pytest.mark.parametrize(("corrupt", "broken", "fine", "text", "said"), [
    ("dlc_high_mu.yaml", "HubEV-DLC-HighMu-v0", "HubEV-DLC-LowMu-v0", "name: [unclosed\n  : : :\n",
     "not valid YAML"),
    pytest.param("dlc_near_limit.yaml", "HubEV-DLC-NearLimit-100-v0", "HubEV-Random-v0",
                 "name: [unclosed\n  : : :\n", "not valid YAML", marks=pytest.mark.slow),
    pytest.param("dlc_high_mu.yaml", "HubEV-DLC-HighMu-v0", "HubEV-DLC-LowMu-v0", DEEP,
                 f"mappings and lists nested 501 levels deep, at most {config.MAX_YAML_DEPTH}",
                 marks=pytest.mark.slow),
    pytest.param("dlc_high_mu.yaml", "HubEV-DLC-HighMu-v0", "HubEV-DLC-LowMu-v0", TWICE,
                 "duplicate key 'name' (lines 1 and 3)", marks=pytest.mark.slow),
])
def test_a_corrupt_scenario_file_affects_only_its_ids(tmp_path, corrupt, broken, fine, text, said):
    root = _config_copy(tmp_path)
    (root / "scenarios" / corrupt).write_text(text)
    code = textwrap.dedent(f"""
        import gymnasium as gym
        import numpy as np
        import hubev_gym
        from hubev_gym.config import ConfigError
        env = gym.make({fine!r})
        env.reset(seed=0)
        env.step(np.zeros(env.action_space.shape))
        assert env.spec.max_episode_steps > 0
        try:
            gym.make({broken!r})
        except ConfigError as exc:
            assert {corrupt!r} in str(exc), exc
            print("REFUSED", exc)
        else:
            raise SystemExit("the corrupt id was made")
        """)
    env = dict(os.environ, HUBEV_CONFIG_DIR=str(root))
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-3000:]
    assert "REFUSED" in out.stdout and said in out.stdout, out.stdout


def test_a_too_deep_file_is_one_line_and_exit_2_of_the_command_that_reads_it(tmp_path, monkeypatch, capsys):
    from hubev_gym.cli.sim import main

    root = _config_copy(tmp_path)
    (root / "scenarios" / "dlc_high_mu.yaml").write_text(DEEP)
    monkeypatch.setenv("HUBEV_CONFIG_DIR", str(root))
    assert main(["--scenario", "dlc_high_mu", "--no-progress"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "Traceback" not in err, err
    assert err.startswith("hubev-sim: ") and str(root / "scenarios" / "dlc_high_mu.yaml") in err, err
    assert "nested 501 levels deep" in err and len(err) < 300, err
    assert load_scenario("dlc_low_mu").scenario.name == "dlc_low_mu"  # the folder's other files load


def test_valid_files_keep_their_registration():
    from hubev_gym.envs import ENV_OPTIONS, ENV_SCENARIOS

    for env_id, scenario in ENV_SCENARIOS.items():
        spec = gym.spec(env_id)
        sim = load_scenario(scenario).scenario.simulation
        assert spec.max_episode_steps == int(np.ceil(sim.max_duration_s / sim.control_dt_s)), env_id
        assert spec.kwargs == {"scenario": scenario, **ENV_OPTIONS.get(env_id, {})}
    assert "road" in gym.spec("HubEV-DLC-NearLimit-100-v0").kwargs["scenario_overrides"]


# -------------------------------------------------------------------------------- actions
@pytest.fixture(scope="module")
def env():
    e = gym.make(ENV)
    e.reset(seed=0)
    return e


@pytest.mark.parametrize("value", [1e308, -1e308, 1e30, np.finfo(np.float32).max])
def test_huge_finite_actions_are_clipped_and_flagged(env, value):
    _, reward, _, _, info = env.step(np.full(4, value))
    assert info["action_clipped"] and np.isfinite(reward)
    limit = info["context"].torque_limit_nm
    assert np.all(np.abs(info["torque_cmd_nm"]) <= limit + 1e-9)


@pytest.mark.parametrize(("action", "text"), [
    (np.array([0.1 + 1j, 0, 0, 0]), "dtype complex128"),
    (np.array(["0.5"] * 4), "dtype <U3"),
    (["a", "b", "c", "d"], "dtype <U1"),
    (np.array([None] * 4, dtype=object), "dtype object"),
    (np.array([True, False, True, False]), "dtype bool"),
    (np.array([0.1, np.nan, 0, 0]), "NaN or inf"),
    (np.array([np.inf, -np.inf, 0, 0]), "NaN or inf"),
    (np.zeros(3), "action shape (3,)"),
    ([[0.1, 0.2], [0.3]], "not an array of numbers"),
])
def test_bad_actions_are_refused_with_the_state_untouched(env, action, text):
    before = env.unwrapped.context.time_s
    with pytest.raises(ValueError, match=None) as err:
        env.step(action)
    assert text in str(err.value), str(err.value)
    assert env.unwrapped.context.time_s == before
    env.step(np.zeros(4))  # still usable


def test_integer_and_float32_actions_step_as_before(env):
    _, _, _, _, info = env.step([0, 0, 0, 0])
    assert not info["action_clipped"]
    _, _, _, _, info = env.step(np.full(4, 0.5, np.float32))
    assert not info["action_clipped"]
