"""HubEV-Random-v0: the per-episode scenario draw (ranges, followable paths, seeding, validation)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from hubev_gym.config import GRAVITY_MPS2
from hubev_gym.envs import HELD_OUT_SEEDS
from hubev_gym.envs.randomization import RANGES, Randomization
from hubev_gym.maneuvers.path import peak_lateral_accel_mps2


@pytest.fixture(scope="module")
def env():
    e = gym.make("HubEV-Random-v0")
    yield e
    e.close()


def test_draws_lie_in_the_documented_ranges():
    r = Randomization()
    rng = np.random.default_rng(0)
    draws = [r.draw(rng, 62.0) for _ in range(500)]
    for name in RANGES:
        lo, hi = getattr(r, name)
        vals = np.array([abs(d[name]) if name == "offset_m" else d[name] for d in draws])
        assert lo <= vals.min() and vals.max() <= hi, name
        assert vals.max() - vals.min() > 0.8 * (hi - lo), name   # the range is actually covered
    sides = np.sign([d["offset_m"] for d in draws])
    assert 0.4 < np.mean(sides > 0) < 0.6
    assert all(30.0 <= d["initial_kmh"] <= d["target_kmh"] <= 120.0 for d in draws)


def test_every_drawn_path_is_followable(env):
    """docs/design.md §8: the path itself asks at most 0.85 μ g at the final (highest) speed."""
    base = env.unwrapped
    for seed in range(40):
        base.reset(seed=seed)
        d = base.scenario_draw
        mu = base.setup.scenario.road.mu
        a_y = peak_lateral_accel_mps2(base.loop.path, d["target_kmh"] / 3.6)
        assert a_y <= 0.85 * mu * GRAVITY_MPS2 * (1 + 1e-9), (seed, d)
        if d["target_kmh"] < 120.0:   # not capped: the draw's own ratio (small-slope κ: an upper bound)
            assert a_y == pytest.approx(d["lateral_demand"] * mu * GRAVITY_MPS2, rel=0.01)


def test_the_env_runs_the_drawn_scenario(env):
    base = env.unwrapped
    _, info = base.reset(seed=HELD_OUT_SEEDS[0])
    d = info["scenario_draw"]
    sc = base.setup.scenario
    assert sc.road.mu == d["mu"] and sc.road.estimate_scale == d["mu_hat_scale"]
    assert sc.path.lateral_offset_m == d["offset_m"]
    assert base.setup.vehicle.chassis.mass_kg == d["mass_kg"]
    assert sc.speed.initial_kmh == d["initial_kmh"] and sc.speed.target_kmh == d["target_kmh"]
    assert base.context.speed_mps == pytest.approx(d["initial_kmh"] / 3.6)
    assert base.context.mu_hat[0] == pytest.approx(d["mu"] * d["mu_hat_scale"])


def test_same_seed_same_scenario_and_episode():
    a, b = gym.make("HubEV-Random-v0"), gym.make("HubEV-Random-v0")
    oa, ia = a.reset(seed=HELD_OUT_SEEDS[3])
    ob, ib = b.reset(seed=HELD_OUT_SEEDS[3])
    assert ia["scenario_draw"] == ib["scenario_draw"]
    for _ in range(50):
        oa, ra, *_ = a.step(np.zeros(4))
        ob, rb, *_ = b.step(np.zeros(4))
    np.testing.assert_array_equal(oa, ob)
    assert ra == rb
    _, ic = a.reset(seed=HELD_OUT_SEEDS[4])
    assert ic["scenario_draw"] != ia["scenario_draw"]


def test_spaces_stay_fixed_across_draws(env):
    spaces = []
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        assert env.observation_space.contains(obs)
        spaces.append((env.observation_space, env.action_space, tuple(env.unwrapped.observation_scales)))
    assert spaces[0] == spaces[1] == spaces[2]


@pytest.mark.parametrize(("value", "match"), [
    ({"mu": [0.9, 0.2]}, "randomize.mu"),
    ({"mu": [0.0, 1.0]}, "randomize.mu"),
    ({"mass_kg": [1400.0, float("nan")]}, "randomize.mass_kg"),
    ({"offset_m": [0.0, 3.0]}, "offset_m"),
    ({"frictoin": [0.2, 0.3]}, "frictoin"),
    ("yes", "randomize"),
])
def test_bad_ranges_are_named(value, match):
    with pytest.raises(ValueError, match=match):
        gym.make("HubEV-DLC-LowMu-v0", randomize=value)


def test_custom_ranges_apply():
    e = gym.make("HubEV-DLC-LowMu-v0", randomize={"mu": [0.3, 0.3], "mass_kg": [1500, 1500]})
    e.reset(seed=0)
    assert e.unwrapped.setup.scenario.road.mu == 0.3
    assert e.unwrapped.setup.vehicle.chassis.mass_kg == 1500.0
