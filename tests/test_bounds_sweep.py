"""Every numeric field at each of its bounds makes an env that steps.

Each numeric field of the vehicle, controller and scenario files, and of the env options, reward
and cost, is set on its own to its lower and to its upper bound (for an open bound ``gt`` / ``lt``
the next representable value inside), through the env's override options on
``HubEV-DLC-LowMu-v0``; the ``reference`` policy then drives 3 s. Each case ends in one of
two ways: a one-line ConfigError (a check between fields refuses the combination), or finite
observations and rewards. Never another exception, never a NaN: a value the loader accepts is one
the simulation can run. Just past each bound (an open bound itself, the next float or integer past
a closed one) the value is refused by a one-line ConfigError naming the field's dotted path.

The fields, their values and the context each needs are :mod:`hubev_gym.tools.fuzz.bounds`'s,
of which ``hubev-fuzz`` sweeps a seeded sample (category ``artefacts.bounds``).
"""

from __future__ import annotations

from typing import Any

import pytest

import hubev_gym  # noqa: F401  (registers the ids)
from hubev_gym.config import ControllerParams, ScenarioParams, SteeringParams, VehicleParams, type_hints
from hubev_gym.tools.fuzz import bounds
from hubev_gym.tools.fuzz.bounds import ENV, bound_values, inner_type, numeric_fields, outside_values

pytestmark = pytest.mark.filterwarnings("error::RuntimeWarning")  # an overflow is a failure too

STEPS = 300   # 3 s of driving: 0.03 s of work a case (a full episode at every bound runs too)
CASES = bounds.bound_cases()
PAST = [(path, end, bounds.as_given(path, tp, value)) for path, tp, meta in bounds.swept_fields()
        for end, value in outside_values(tp, meta)]


def test_the_sweep_covers_every_file_field():
    swept = {path for path, _, _ in CASES}
    assert "controller_overrides.mpc.yaw_moment_increment_max_nm" in swept
    assert "scenario_overrides.steering.hold_angle_deg" in swept
    for cls, prefix in ((VehicleParams, "vehicle_overrides."), (ControllerParams, "controller_overrides."),
                        (ScenarioParams, "scenario_overrides.")):
        for path, tp, meta in numeric_fields(cls):
            assert len(bound_values(tp, meta)) == 2, f"{prefix}{path} needs both bounds"
    assert len(CASES) > 250
    assert SteeringParams in {inner_type(h) for h in type_hints(ScenarioParams).values()}
    assert len(PAST) == len(CASES)


def test_the_value_past_a_bound_is_the_first_one_outside():
    assert outside_values(float, {"ge": 0.1, "le": 2.0}) == [("below", 0.09999999999999999),
                                                             ("above", 2.0000000000000004)]
    assert outside_values(float, {"gt": 0, "lt": 1}) == [("below", 0.0), ("above", 1.0)]
    assert outside_values(int, {"ge": 1, "le": 64}) == [("below", 0), ("above", 65)]
    assert bound_values(float, {"gt": 0, "le": 1}) == [("low", 5e-324), ("high", 1.0)]


def run_case(path: str, value: Any, steps: int = STEPS) -> str:
    """``ok`` (finite observations and rewards over ``steps`` reference steps or to the episode's
    end) or ``refused: <message>`` (a one-line ConfigError); anything else raises."""
    return bounds.run_case(path, value, steps, ENV)


SLOW_CASES = {("controller_overrides.mpc.control_horizon", "low")}
"""Cases of more than a minute on two cores (the slow tier)."""


@pytest.mark.parametrize(("path", "end", "value"), [
    pytest.param(p, e, v, id=f"{p}-{e}", marks=[pytest.mark.slow] if (p, e) in SLOW_CASES else [])
    for p, e, v in CASES])
def test_a_field_at_its_bound_steps_or_is_refused_in_one_line(path, end, value):
    run_case(path, value)


@pytest.mark.parametrize(("path", "end", "value"), PAST, ids=[f"{p}-{e}" for p, e, _ in PAST])
def test_a_value_just_past_a_bound_is_refused_in_one_line_naming_the_field(path, end, value):
    outcome = run_case(path, value, steps=0)
    assert outcome.startswith("refused: ") and path in outcome, outcome


def test_the_defaults_are_inside_the_bounds():
    """The shipped scenario runs with every default (none of them moved by the bounds)."""
    assert run_case("reward.alive", 1.0) == "ok"
