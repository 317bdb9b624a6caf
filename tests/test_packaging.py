"""The configs, the motor map and the pretrained agents are package resources (they ship in the
wheel, read through importlib.resources); ``$HUBEV_CONFIG_DIR`` replaces the configs; the
pyproject package list and package-data cover everything that has to ship."""

from __future__ import annotations

import importlib.resources
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
import yaml

import agents
import hubev_gym
from hubev_gym import config
from hubev_gym.config import (
    CONFIG_ENV,
    CONFIG_KINDS,
    CONFIG_PACKAGE,
    ConfigError,
    config_dir,
    config_file,
    config_names,
    load_scenario,
    load_vehicle,
)
from hubev_gym.plant.motor import load_map, map_path

ROOT = Path(__file__).resolve().parents[1]
SHIPPED_SCENARIOS = ["cycle_hwfet", "cycle_udds", "cycle_us06", "cycle_wltc", "dlc_high_mu", "dlc_low_mu",
                     "dlc_mu_drop", "dlc_near_limit", "esc_sine_with_dwell", "fault_dlc_accel",
                     "fault_dlc_high_mu", "fault_dlc_low_mu", "fault_straight_accel", "iso3888_1_dry",
                     "random_dlc", "split_mu_launch", "split_mu_launch_mirrored"]
PRETRAINED = ("bc_oracle_pattern", "ppo_axle_split", "ppo_pattern", "td3_bc_pattern")
TRAINING_SEEDS = ("seed0", "seed1000", "seed2000")
AGENT_FILES = ("config.yaml", "evaluations.csv", "model.zip", "model_env.json", "model_vecnormalize.json",
               "training.json", "validation_best.json")


@pytest.fixture
def default_dir(monkeypatch):
    """The configs folder in use with ``$HUBEV_CONFIG_DIR`` unset."""
    monkeypatch.delenv(CONFIG_ENV, raising=False)
    return Path(str(config_dir()))


@pytest.fixture
def shipped(default_dir):
    """The resource package of the shipped configs, ``$HUBEV_CONFIG_DIR`` unset."""
    try:
        return importlib.resources.files(CONFIG_PACKAGE)
    except ModuleNotFoundError:
        pytest.skip(f"{CONFIG_PACKAGE} is not importable: this environment's hubev-gym install predates "
                    "the configs mapping (pip install -e . again)")


@pytest.fixture
def override(tmp_path, monkeypatch, default_dir):
    """A copy of the shipped configs with dlc_low_mu's description changed, as ``$HUBEV_CONFIG_DIR``."""
    root = tmp_path / "my configs"
    for kind in CONFIG_KINDS:
        shutil.copytree(default_dir / kind, root / kind)
    path = root / "scenarios" / "dlc_low_mu.yaml"
    data = yaml.safe_load(path.read_text())
    data["description"] = "my own low-mu lane change"
    path.write_text(yaml.safe_dump(data))
    monkeypatch.setenv(CONFIG_ENV, str(root))
    return root


def test_configs_resolve_through_importlib_resources(shipped):
    assert config_dir() == shipped
    assert config_file("scenarios", "dlc_low_mu") == shipped / "scenarios" / "dlc_low_mu.yaml"
    # the loader reads (and names in its errors) the resource package's file
    with pytest.raises(ConfigError) as info:
        load_scenario("dlc_low_mu", {"no_such_key": 1})
    where = shipped / "scenarios" / "dlc_low_mu.yaml"
    assert str(info.value).startswith(f"{where}: no_such_key: unknown key"), str(info.value)


def test_config_names_lists_the_shipped_scenarios(default_dir):
    assert config_names("scenarios") == SHIPPED_SCENARIOS
    assert config_names("vehicles") == ["default"] and config_names("controllers") == ["default"]
    assert config_names("agents") == ["ppo", "ppo_pattern", "sac", "td3", "td3_pattern"]
    with pytest.raises(ValueError, match="unknown config kind 'scenario'"):
        config_names("scenario")


def test_unknown_scenario_lists_the_known_ones(default_dir):
    with pytest.raises(ConfigError, match=r"unknown scenario 'nope' \(known: cycle_hwfet, cycle_udds, "):
        load_scenario("nope")


def test_override_directory_wins(override):
    assert config_dir() == override
    assert load_scenario("dlc_low_mu").scenario.description == "my own low-mu lane change"
    assert load_scenario("dlc_high_mu").scenario.description != "my own low-mu lane change"
    shutil.copy(override / "scenarios" / "dlc_low_mu.yaml", override / "scenarios" / "mine.yaml")
    assert config_names("scenarios") == sorted([*SHIPPED_SCENARIOS, "mine"])
    assert load_scenario("mine").scenario.description == "my own low-mu lane change"


def test_override_is_read_at_call_time(override, monkeypatch):
    monkeypatch.delenv(CONFIG_ENV)
    assert load_scenario("dlc_low_mu").scenario.description != "my own low-mu lane change"
    monkeypatch.setenv(CONFIG_ENV, str(override))
    assert load_scenario("dlc_low_mu").scenario.description == "my own low-mu lane change"


def test_a_relative_override_is_shown_as_a_real_path(override, monkeypatch):
    monkeypatch.chdir(override.parent)
    monkeypatch.setenv(CONFIG_ENV, override.name)
    assert config_dir() == override and config_dir().is_absolute()
    assert load_scenario("dlc_low_mu").scenario.description == "my own low-mu lane change"


def test_an_override_that_does_not_exist_is_a_clear_error(tmp_path, monkeypatch):
    missing = tmp_path / "nowhere"
    monkeypatch.setenv(CONFIG_ENV, str(missing))
    for call in (config_dir, lambda: config_names("scenarios"), lambda: load_scenario("dlc_low_mu")):
        with pytest.raises(ConfigError) as info:
            call()
        assert f"${CONFIG_ENV} = '{missing}'" in str(info.value), str(info.value)
        assert "is not a directory" in str(info.value)


def test_an_override_without_the_layout_is_a_clear_error(tmp_path, monkeypatch, default_dir):
    shutil.copytree(default_dir / "scenarios", tmp_path / "scenarios")  # no vehicles/, ...
    monkeypatch.setenv(CONFIG_ENV, str(tmp_path))
    assert "dlc_low_mu" in config_names("scenarios")
    with pytest.raises(ConfigError) as info:
        load_scenario("dlc_low_mu")  # names vehicle "default": there is no vehicles/ folder
    text = str(info.value)
    assert text.startswith(f"${CONFIG_ENV} = '{tmp_path}': no folder {tmp_path / 'vehicles'}"), text
    assert "vehicles/, controllers/, scenarios/, agents/" in text and "known: )" not in text
    with pytest.raises(ConfigError, match=r"no folder .*vehicles"):
        load_vehicle("default")


def test_import_with_a_bad_override_names_the_variable(tmp_path):
    """The reported failure mode: ``import hubev_gym`` (it registers the envs) with a config folder
    that has no scenarios gave ``unknown scenario 'dlc_high_mu' (known: )``. The import works (it
    reads no config file; a config error affects only the ids that read the files, docs/design.md
    §12 isolation); making an id names the variable."""
    env = {"HUBEV_CONFIG_DIR": str(tmp_path), "PATH": "", "PYTHONPATH": str(ROOT)}
    run = subprocess.run([sys.executable, "-c", "import gymnasium, hubev_gym; "
                          "gymnasium.make('HubEV-DLC-HighMu-v0')"], env=env, cwd=tmp_path,
                         capture_output=True, text=True, timeout=120)
    assert run.returncode != 0
    last = run.stderr.strip().splitlines()[-1]
    assert last.startswith(f"hubev_gym.config.errors.ConfigError: $HUBEV_CONFIG_DIR = "
                           f"'{tmp_path}': no folder {tmp_path / 'scenarios'}"), run.stderr


def test_an_uninstalled_checkout_reads_its_own_configs(monkeypatch):
    """On ``sys.path`` without an install, the resource package cannot be imported: the checkout's
    ``configs/`` serves; outside a checkout that is an error, not an empty folder."""
    monkeypatch.delenv(CONFIG_ENV, raising=False)

    def not_installed(package):
        raise ModuleNotFoundError(f"No module named {package!r}")

    monkeypatch.setattr(importlib.resources, "files", not_installed)
    assert config_dir() == ROOT / "configs"
    assert config_names("scenarios") == SHIPPED_SCENARIOS
    monkeypatch.setattr(config.files, "__file__", "/nowhere/hubev_gym/config/files.py")
    with pytest.raises(ConfigError, match=rf"package {CONFIG_PACKAGE}\) are not installed.*\${CONFIG_ENV}"):
        config_dir()


def test_motor_map_is_package_data():
    motor = load_vehicle("default").motor
    path = map_path(motor)
    assert Path(str(path)) == Path(hubev_gym.__file__).parent / "data" / motor.map_file
    assert path.is_file() and load_map(motor).loss_w.shape == (2 * motor.map_torque_points - 1,
                                                              motor.map_speed_points)


def test_pretrained_files_are_reachable_through_the_helper():
    root = agents.pretrained_dir()
    assert root == Path(agents.__file__).parent / "pretrained"
    assert (root / "README.md").is_file()
    for name in PRETRAINED:
        for seed in TRAINING_SEEDS:
            for f in AGENT_FILES:
                assert (root / name / seed / f).is_file(), f"{name}/{seed}/{f}"
            assert zipfile.is_zipfile(root / name / seed / "model.zip")


# ------------------------------------------------------------------- what the wheel carries
def _setuptools_config() -> dict:
    tomllib = pytest.importorskip("tomllib")  # Python >= 3.11
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]


def _git_files(folder: str) -> list[str]:
    try:
        out = subprocess.run(["git", "ls-files", folder], cwd=ROOT, capture_output=True, text=True,
                             check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    return out.split()


def test_the_package_list_names_every_package():
    cfg = _setuptools_config()
    assert cfg["package-dir"] == {CONFIG_PACKAGE: "configs"}
    found = {".".join(p.parent.relative_to(ROOT).parts)
             for top in ("hubev_gym", "baselines", "agents") for p in (ROOT / top).rglob("__init__.py")}
    assert set(cfg["packages"]) == found | {CONFIG_PACKAGE}
    assert (ROOT / "configs" / "__init__.py").is_file()  # the editable install imports it


@pytest.mark.parametrize("package, folder", [(CONFIG_PACKAGE, "configs"), ("agents", "agents/pretrained"),
                                             ("hubev_gym", "hubev_gym/data")])
def test_package_data_covers_every_shipped_file(package, folder):
    src = ROOT / _setuptools_config()["package-dir"].get(package, package.replace(".", "/"))
    patterns = _setuptools_config()["package-data"][package]
    covered = {p.relative_to(ROOT).as_posix() for pattern in patterns for p in src.glob(pattern)}
    tracked = {f for f in _git_files(folder) if not f.endswith(".py")}
    assert tracked, folder
    assert tracked <= covered, f"not in package-data of {package}: {sorted(tracked - covered)}"
