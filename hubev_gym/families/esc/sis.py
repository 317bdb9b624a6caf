"""The slowly increasing steer (SIS): the handwheel angle A that gives 0.3 g, found on the plant.

FMVSS No. 126 S7.6 (UN R140 Annex 3, 3.6): at 80 km/h the handwheel is turned at 13.5 deg/s
until the lateral acceleration is about 0.5 g; "A" is the handwheel angle that produces a
steady-state lateral acceleration of 0.3 g, calculated "utilizing linear regression" from each
SIS run to the nearest 0.1°; the absolute values of the runs are averaged and rounded to the
nearest 0.1° (S7.6.1). The regression uses the lateral acceleration data between 0.1 g and
0.375 g (the NHTSA test procedure TP-126 and S7.11's data processing); the lateral acceleration
is the one at the centre of gravity, which S7.11.3 corrects for the accelerometer's roll — the
plant has no roll, so its body a_y at the CG (v̇_y + r v_x, :class:`~hubev_gym.plant.vehicle.
BodyState`) is used as is.

Here, on the scenario's vehicle: a dry road (μ = 1.0), the speed held at 80 km/h by the driver's
PI, the handwheel program of kind ``ramp`` (:mod:`hubev_gym.maneuvers.steering`) with the
scenario's steering ratio, no corrective yaw moment (upper layer ``none``) and the driver's
F_x split evenly over the four wheels (:func:`~hubev_gym.control.effectiveness.even_split`),
one run to the left and one to the right (the plant is deterministic and symmetric, so the
standard's three repetitions per direction would repeat the same run). Each sample pairs the
body's a_y at the end of a control step with the handwheel angle applied during that step.
Off-road, spin-out and heading limits are switched off for the run: the car drives a circle.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import NamedTuple

import numpy as np

from hubev_gym.config import (
    GRAVITY_MPS2,
    ConfigError,
    ControllerParams,
    DriverParams,
    PathParams,
    RoadParams,
    ScenarioParams,
    Setup,
    SimulationParams,
    SpeedProfileParams,
    SteeringParams,
    VehicleParams,
)
from hubev_gym.control.effectiveness import even_split

SIS_SPEED_KMH = 80.0          # S7.6.1: 80 ± 2 km/h
SIS_RATE_DEG_PER_S = 13.5     # S7.6.1: 13.5 deg/s
SIS_STOP_G = 0.5              # S7.6.1: "until a lateral acceleration of approximately 0.5 g"
FIT_RANGE_G = (0.1, 0.375)    # the regression's data range
TARGET_G = 0.3                # A gives 0.3 g
SETTLE_S = 1.0                # straight running at 80 km/h before the ramp starts
MAX_HANDWHEEL_DEG = 300.0     # give up (no 0.5 g) beyond this angle: the standard's amplitude cap
DEFAULT_STEERING_RATIO = 16.0


class SisRun(NamedTuple):
    """One slowly increasing steer run: the samples (handwheel [deg], a_y [g], both signed with the
    steer direction positive) and the regression over :data:`FIT_RANGE_G`."""

    handwheel_deg: np.ndarray
    ay_g: np.ndarray
    slope_g_per_deg: float
    intercept_g: float
    angle_deg: float          # A of this run: the line's angle at 0.3 g, to 0.1°


def sis_setup(vehicle: VehicleParams, controller: ControllerParams, driver: DriverParams,
              plant_dt_s: float, control_dt_s: float, steering_ratio: float, direction: str,
              rate_deg_per_s: float = SIS_RATE_DEG_PER_S) -> Setup:
    """The SIS run's setup (module docstring); ``rate_deg_per_s`` other than the standard's 13.5
    deg/s only to measure the ramp's lag (tests/test_sine_with_dwell.py)."""
    duration = SETTLE_S + MAX_HANDWHEEL_DEG / rate_deg_per_s
    scenario = ScenarioParams(
        name="slowly_increasing_steer", description="FMVSS No. 126 S7.6 on the plant",
        vehicle=vehicle.name, controller=controller.name,
        road=RoadParams(kind="uniform", mu=1.0),
        path=PathParams(kind="straight", length_m=1e4, road_half_width_m=1e6, lane_half_width_m=1e6),
        speed=SpeedProfileParams(initial_kmh=SIS_SPEED_KMH, target_kmh=SIS_SPEED_KMH, accel_mps2=0.0,
                                 start_time_s=0.0),
        driver=dataclasses.replace(driver, longitudinal="speed_control"),
        simulation=SimulationParams(plant_dt_s=plant_dt_s, control_dt_s=control_dt_s,
                                    max_duration_s=duration, sideslip_limit_deg=90.0,
                                    heading_error_limit_deg=180.0),
        steering=SteeringParams(kind="ramp", start_time_s=SETTLE_S, direction=direction,
                                steering_ratio=steering_ratio, ramp_rate_deg_per_s=rate_deg_per_s))
    return Setup(scenario=scenario, vehicle=vehicle, controller=controller)


def run_sis(setup: Setup) -> SisRun:
    """Drive one SIS run of :func:`sis_setup` and fit A (module docstring)."""
    from hubev_gym.simulation import ClosedLoop

    loop = ClosedLoop(setup, upper_layer="none", record=False)
    program = loop.steering
    sign = program.sign
    ctx = loop.reset()
    angles, accels = [], []
    while not loop.done:
        applied = program.handwheel_rad(ctx.time_s)
        ctx = loop.step(even_split(ctx.effectiveness, ctx.fx_demand_n, 0.0, ctx.torque_limit_nm)).context
        ay_g = sign * loop.plant.body_state().ay_mps2 / GRAVITY_MPS2
        angles.append(sign * math.degrees(applied))
        accels.append(ay_g)
        if ay_g >= SIS_STOP_G:
            break
    hw, ay = np.array(angles), np.array(accels)
    fit = (ay >= FIT_RANGE_G[0]) & (ay <= FIT_RANGE_G[1])
    if fit.sum() < 10 or ay.max() < SIS_STOP_G:
        raise ConfigError(f"steering.reference_angle_deg: the slowly increasing steer (FMVSS 126 "
                          f"S7.6) that finds A on this vehicle reached {ay.max():.3f} g at most by "
                          f"{hw.max():.0f}° of handwheel ({fit.sum()} samples in {FIT_RANGE_G} g), so A "
                          "cannot be found: a vehicle (or tire) that cannot corner at "
                          f"{SIS_STOP_G} g on a dry road; give reference_angle_deg to run the test anyway")
    slope, intercept = np.polyfit(hw[fit], ay[fit], 1)
    angle = round((TARGET_G - intercept) / slope, 1)
    return SisRun(hw, ay, float(slope), float(intercept), float(angle))


@functools.lru_cache(maxsize=16)
def _reference_angle_deg(vehicle: VehicleParams, controller: ControllerParams, driver: DriverParams,
                         plant_dt_s: float, control_dt_s: float, steering_ratio: float) -> float:
    runs = [run_sis(sis_setup(vehicle, controller, driver, plant_dt_s, control_dt_s, steering_ratio, d))
            for d in ("left", "right")]
    return round(float(np.mean([abs(r.angle_deg) for r in runs])), 1)


def reference_angle_deg(setup: Setup) -> float:
    """A [deg]: the mean of a left and a right SIS run on ``setup``'s vehicle (module docstring),
    cached per (vehicle, controller, driver, step sizes, steering ratio): every amplitude of a
    series and every env of the same vehicle reuse it."""
    sc = setup.scenario
    ratio = sc.steering.steering_ratio if sc.steering is not None else DEFAULT_STEERING_RATIO
    return _reference_angle_deg(setup.vehicle, setup.controller, sc.driver, sc.simulation.plant_dt_s,
                                sc.simulation.control_dt_s, ratio)
