"""Road friction kinds and the μ̂ estimate (lag, bias)."""

import math

import numpy as np
import pytest

from hubev_gym.config import ConfigError, RoadParams, build
from hubev_gym.plant.road import FrictionEstimator, Road

WX = np.array([1.04, 1.04, -1.63, -1.63])
WY = np.array([0.7825, -0.7825, 0.7825, -0.7825])


def test_uniform():
    road = Road(RoadParams(kind="uniform", mu=0.3))
    np.testing.assert_array_equal(road.mu_at_wheels(10.0, 2.0, 0.3, WX, WY), 0.3)


def test_split_mu_left_right_of_line():
    road = Road(RoadParams(kind="split", mu=0.5, mu_left=0.8, mu_right=0.2, split_line_y_m=0.0))
    # car centred on the split line, heading along +X: left wheels on μ_left
    np.testing.assert_array_equal(road.mu_at_wheels(0.0, 0.0, 0.0, WX, WY), [0.8, 0.2, 0.8, 0.2])
    # heading along −X (turned round): left wheels are now at negative Y
    np.testing.assert_array_equal(road.mu_at_wheels(0.0, 0.0, math.pi, WX, WY), [0.2, 0.8, 0.2, 0.8])


def test_segments_change_along_x():
    road = Road(RoadParams(kind="segments", mu=0.9, segment_starts_m=(50.0, 80.0),
                           segment_mu=(0.2, 0.6)))
    # front axle already on ice, rear still on dry road
    np.testing.assert_array_equal(road.mu_at_wheels(49.5, 0.0, 0.0, WX, WY), [0.2, 0.2, 0.9, 0.9])
    np.testing.assert_array_equal(road.mu_at(np.array([0.0, 60.0, 100.0]), np.zeros(3)),
                                  [0.9, 0.2, 0.6])


def test_bad_segments_rejected():
    with pytest.raises(ConfigError, match="strictly increasing"):
        build(RoadParams, {"kind": "segments", "mu": 0.8, "segment_starts_m": [50.0, 40.0],
                           "segment_mu": [0.2, 0.3]})
    with pytest.raises(ConfigError, match="same length"):
        build(RoadParams, {"kind": "segments", "mu": 0.8, "segment_starts_m": [50.0],
                           "segment_mu": [0.2, 0.3]})


def test_estimate_lags_a_surface_change_and_can_be_biased():
    est = FrictionEstimator(RoadParams(kind="uniform", mu=0.8, estimate_scale=1.25,
                                       estimate_time_constant_s=0.5))
    dry, ice = np.full(4, 0.8), np.full(4, 0.2)
    np.testing.assert_allclose(est.update(dry, 0.01), 1.0)  # primed at its input: 1.25 x 0.8
    for _ in range(50):  # 0.5 s = one time constant on ice
        est.update(ice, 0.01)
    expected = 0.25 + (1.0 - 0.25) * math.exp(-1.0)
    np.testing.assert_allclose(est.mu_hat, expected, rtol=1e-9)
    est.reset()
    np.testing.assert_allclose(est.update(ice, 0.01), 0.25)
