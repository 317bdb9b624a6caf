"""The env-spec table (hubev_gym.envs.specs) and the family registry (hubev_gym.criteria) against
what they describe: the scenario files, Gymnasium's registry, the generated docstring tables, and
what ``import hubev_gym`` costs."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import pytest

import hubev_gym
import hubev_gym.envs
import hubev_gym.families
from hubev_gym.config import SCENARIO_FAMILIES, ConfigError, load_scenario
from hubev_gym.criteria import criteria_prefixes, families, family, family_table, steering_calibration
from hubev_gym.envs.specs import (
    ENTRY_POINT,
    ENV_OPTIONS,
    ENV_SCENARIOS,
    ENV_SPECS,
    VECTOR_ENTRY_POINT,
    env_ids,
    rst_table,
)
from hubev_gym.families.near_limit import NEAR_LIMIT_DEMANDS, near_limit_env_id, near_limit_overrides

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("spec", ENV_SPECS, ids=lambda s: s.id)
def test_each_row_states_its_scenario_files_values(spec):
    setup = load_scenario(spec.scenario, spec.options.get("scenario_overrides"))
    sim = setup.scenario.simulation
    assert spec.max_episode_steps == math.ceil(sim.max_duration_s / sim.control_dt_s)
    assert spec.family == setup.scenario.family
    assert spec.idle_loss == setup.vehicle.motor.idle_loss


def test_near_limit_rows_are_the_demands_mu():
    rows = [s for s in ENV_SPECS if s.family == "near_limit"]
    assert [s.id for s in rows] == [near_limit_env_id(d) for d in NEAR_LIMIT_DEMANDS]
    for s, d in zip(rows, NEAR_LIMIT_DEMANDS, strict=True):
        assert dict(s.options) == {"scenario_overrides": near_limit_overrides(d)}, s.id


def test_registration_is_the_table():
    assert list(ENV_SCENARIOS) == [s.id for s in ENV_SPECS] == list(env_ids())
    for s in ENV_SPECS:
        spec = gym.spec(s.id)
        assert (spec.entry_point, spec.vector_entry_point) == (ENTRY_POINT, VECTOR_ENTRY_POINT)
        assert spec.kwargs == {"scenario": s.scenario, **ENV_OPTIONS.get(s.id, {})}
        assert spec.max_episode_steps == s.max_episode_steps
    assert sorted(i for f in families() for i in env_ids(f.name)) == sorted(ENV_SCENARIOS)


def test_docstring_tables_are_generated():
    assert rst_table() in hubev_gym.envs.__doc__
    assert family_table() in hubev_gym.families.__doc__


def test_family_choices_are_the_registered_families():
    assert set(SCENARIO_FAMILIES) == {f.name for f in families()}
    assert {s.family for s in ENV_SPECS} <= set(SCENARIO_FAMILIES)
    with pytest.raises(ConfigError, match="unknown scenario family 'drag_race'"):
        family("drag_race")


def test_family_records_say_what_the_branches_asked():
    assert [f.name for f in families() if f.motor_faults] == ["motor_fault"]
    assert set(criteria_prefixes()) == {"near_limit_", "esc_", "split_mu_", "fault_", "cycle_"}
    for f in families():
        names = getattr(f.criteria, "names", ())
        assert all(n.startswith(f.prefix) for n in names), f.name
        assert (f.summary is None) == (f.criteria is None), f.name
    assert steering_calibration("ramp") is None
    assert steering_calibration("sine_with_dwell").__module__ == "hubev_gym.families.esc.sis"


def _fresh(code: str, **env: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT), **env}
    return subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                          timeout=600, cwd=ROOT)


def test_import_registers_without_the_env_stack_or_a_config_file():
    run = _fresh("import sys, gymnasium as gym, hubev_gym\n"
                 "heavy = [m for m in ('numba', 'yaml', 'scipy', 'hubev_gym.config', "
                 "'hubev_gym.envs.hubev_env', 'hubev_gym.registry') if m in sys.modules]\n"
                 "print(heavy, gym.spec('HubEV-Random-v0').max_episode_steps)")
    assert run.returncode == 0, run.stderr
    assert run.stdout.split("\n")[0] == "[] 3500"


PROBE = """
import hubev_gym
from hubev_gym import detmath
print(type(detmath.exp._cache._impl.locator).__name__)
import numba
namespace = {"__name__": "hubev_gym.probe"}
exec("def probe(x):\\n    return x + 1\\n", namespace)
numba.njit(namespace["probe"])(1)
"""


def test_kernels_defined_after_the_import_are_keyed_on_the_project():
    """numba is imported after ``import hubev_gym``: the source stamp and the compile notice are
    installed as it loads, before any kernel of the project is defined."""
    run = _fresh(PROBE, HUBEV_COMPILE_NOTICE="1")
    assert run.returncode == 0, run.stderr
    assert run.stdout.startswith("Project"), run.stdout
    assert run.stderr.count("compiling kernels, first run only") == 1, run.stderr


def test_the_numba_helpers_import_first():
    """numba's first import from inside :mod:`hubev_gym._numba` (the hook then finds that module
    half-imported) still installs both hooks."""
    run = _fresh("import hubev_gym._numba as n\nfrom numba.core import caching\n"
                 "print(n.install_source_stamp(), caching.CacheImpl._locator_classes[0].__name__)")
    assert run.returncode == 0, run.stderr
    assert run.stdout.split() == ["True", "ProjectUserProvidedCacheLocator"]


def test_public_names_load_on_first_use():
    assert hubev_gym.make_policy.__module__ == "hubev_gym.registry"
    assert hubev_gym.envs.HubEVEnv.__module__ == "hubev_gym.envs.hubev_env"
    with pytest.raises(AttributeError):
        hubev_gym.no_such_name  # noqa: B018
