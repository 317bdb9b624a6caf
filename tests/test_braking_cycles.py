"""Friction brakes, brake blending, regeneration limits, the resistive pack and the drive-cycle
ids (hubev_gym.plant.vehicle, hubev_gym.maneuvers.cycle, hubev_gym.families.drive_cycle)."""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path

import numpy as np
import pytest

os.environ.setdefault("HUBEV_CONFIG_DIR", str(Path(__file__).resolve().parents[1] / "configs"))

from hubev_gym.config import GRAVITY_MPS2, WHEELS, ConfigError, load_scenario, load_vehicle  # noqa: E402
from hubev_gym.maneuvers.cycle import CycleTrace, load_cycle  # noqa: E402
from hubev_gym.plant.vehicle import (  # noqa: E402
    E_BRAKE,
    E_CHEM,
    E_OHMIC,
    S_BRAKE_CMD,
    S_OMEGA,
    S_VX,
    Plant,
    blend,
)
from hubev_gym.simulation import ClosedLoop  # noqa: E402


def _uniform(radius: float):
    """The even split of the driver's F_x (braking too): T_i = F_x R / 4."""
    return lambda ctx: np.full(4, ctx.fx_demand_n * radius / 4.0)


def _window_loop(
    scenario: str, start_s: float, length_s: float, charge_max_w: float | None = None
) -> ClosedLoop:
    setup = load_scenario(scenario)
    if charge_max_w is not None:
        veh = setup.vehicle
        battery = dataclasses.replace(veh.battery, charge_power_max_w=charge_max_w)
        setup = dataclasses.replace(setup, vehicle=dataclasses.replace(veh, battery=battery))
    loop = ClosedLoop(setup, upper_layer="none", record=True)
    loop.set_speed_profile(CycleTrace(loop.cycle, start_s, length_s))
    return loop


# ------------------------------------------------------------------------------- blending
def test_blending_below_the_regen_limit_uses_no_friction_brake():
    v = load_vehicle("default")
    plant = Plant(v, braking="blended", battery="pack")
    plant.reset(15.0)  # 54 km/h: full regeneration (above regen_full_speed_kmh), envelope 1250 N m
    u = np.array([-200.0, -200.0, -100.0, -100.0])  # 6.5 kW of regeneration, far below 60 kW
    out = np.zeros(4)
    blend(u, plant.state, plant.pc, out)
    assert np.array_equal(out, u)
    assert np.all(plant.state[S_BRAKE_CMD : S_BRAKE_CMD + 4] == 0.0)
    plant.step(u, 0.0, np.full(4, 0.9), 200)  # 0.2 s
    assert plant.energy[E_BRAKE] == 0.0


@pytest.mark.parametrize("speed_mps, why", [(1.0, "below the cut-off"), (30.0, "above the charge limit")])
def test_blending_above_the_regen_limit_meets_the_demand(speed_mps, why):
    v = load_vehicle("default")
    plant = Plant(v, braking="blended", battery="pack")
    plant.reset(speed_mps)
    u = np.array([-700.0, -700.0, -300.0, -300.0])  # 2000 N m: 6.4 kN at the wheels, 190 kW at 30 m/s
    out = np.zeros(4)
    blend(u, plant.state, plant.pc, out)
    brake = plant.state[S_BRAKE_CMD : S_BRAKE_CMD + 4]
    assert np.all(brake > 0.0), why
    # each wheel's motor + friction torque is the allocation's command: the demand is met
    np.testing.assert_allclose(out - brake, u, rtol=0, atol=1e-9)
    omega = plant.state[S_OMEGA : S_OMEGA + 4]
    regen_w = float(np.sum(np.maximum(-out * omega, 0.0)))
    assert regen_w <= v.battery.charge_power_max_w * (1 + 1e-12)


def test_friction_brake_stops_a_wheel_and_never_drives_it_backwards():
    v = load_vehicle("default")
    plant = Plant(v, braking="blended", battery="ideal")
    plant.reset(1.0)  # below the cut-off: every braking command goes to the friction brakes
    mu = np.full(4, 0.9)
    u = np.full(4, -600.0)
    brake_j = [0.0]
    omega_min = math.inf
    for _ in range(300):  # 3 s: the car stops within ~0.3 s and is then held
        plant.step(u, 0.0, mu, 10)
        brake_j.append(float(plant.energy[E_BRAKE]))
        omega_min = min(omega_min, float(plant.state[S_OMEGA : S_OMEGA + 4].min()))
    assert np.all(np.diff(brake_j) >= 0.0)  # brake work never negative: it never adds energy
    assert omega_min >= 0.0
    assert np.all(plant.state[S_OMEGA : S_OMEGA + 4] == 0.0)  # held exactly at rest
    assert abs(plant.state[S_VX]) < 1e-6
    ke0 = 0.5 * (v.chassis.mass_kg + 4 * v.chassis.wheel_inertia_kgm2 / v.chassis.wheel_radius_m**2)
    assert brake_j[-1] <= ke0 * 1.0**2  # at most the kinetic energy it started with


def test_friction_brakes_never_add_energy_under_random_commands():
    v = load_vehicle("default")
    plant = Plant(v, braking="blended", battery="pack")
    rng = np.random.default_rng(5)
    plant.reset(2.0)
    before = 0.0
    for k in range(600):  # bang-bang drive and brake around standstill, wheels reversing
        u = rng.choice([-900.0, 0.0, 400.0], size=4)
        plant.step(u, 0.0, np.full(4, 0.3 if k % 100 < 50 else 0.9), 10)
        now = float(plant.energy[E_BRAKE])
        assert now >= before
        before = now
    assert before > 0.0
    e = plant.energy_totals()
    # the pack's energy is the motors' bus energy plus its I²R loss, to round-off
    assert plant.energy[E_CHEM] == pytest.approx(e.battery_j.sum() + plant.energy[E_OHMIC], abs=1e-6)


# ------------------------------------------------------------------------ cycle windows
def test_energy_balance_with_brakes_and_battery_on_a_cycle_window():
    loop = _window_loop("cycle_us06", 0.0, 130.0)
    ke0 = loop.plant.kinetic_energy_j()
    loop.run(_uniform(loop.setup.vehicle.chassis.wheel_radius_m))
    p = loop.plant
    e = p.energy_totals()
    bus = float(e.battery_j.sum())
    # pack = bus + I²R (the pack's energy is what battery_energy_kj reports)
    assert e.pack_j == pytest.approx(bus + e.ohmic_j, rel=1e-9)
    assert loop.episode_metrics()["battery_energy_kj"] == pytest.approx(e.pack_j / 1e3, rel=1e-12)
    # bus = ΔKE + drag + rolling + tire slip + motor loss (idle drag included) + friction-brake work
    dke = p.kinetic_energy_j() - ke0
    rhs = dke + e.aero_drag_j + e.rolling_j + e.slip_work_j + float(e.motor_loss_j.sum()) + e.friction_brake_j
    assert bus == pytest.approx(rhs, abs=1e-6 * max(abs(bus), e.regenerated_j))
    assert e.friction_brake_j > 0.0 and e.regenerated_j > 0.0  # both sinks were used
    # SOC fell by the charge drawn: ΔSOC Q ≈ pack energy / mean OCV (within the OCV's spread)
    q_as = loop.setup.vehicle.battery.capacity_ah * 3600
    dsoc = 0.8 - p.soc
    assert dsoc * q_as * 340.0 < e.pack_j < dsoc * q_as * 410.0


def test_regeneration_never_exceeds_the_charge_limit():
    cycle = load_cycle("us06")
    v = cycle.speed_mps
    decel_power = -np.diff(v) * v[1:]  # ∝ the braking power the trace asks
    t_peak = float(np.argmax(decel_power))  # the hardest braking at speed: 1.4 m/s² at 114 km/h
    # there the even split regenerates ~56 kW at the wheels, below the default 60 kW: at 30 kW
    # the limit binds
    loop = _window_loop("cycle_us06", t_peak - 8.0, 14.0, charge_max_w=30_000.0)
    loop.run(_uniform(loop.setup.vehicle.chassis.wheel_radius_m))
    h = loop.history
    bus_w = np.diff(np.concatenate(([0.0], h["battery_energy_j"]))) / loop.dt
    limit = loop.setup.vehicle.battery.charge_power_max_w
    assert bus_w.min() >= -limit * (1 + 1e-9)
    # the limit bound: the motors' mechanical regeneration was held at it (the bus sees it less
    # the motor losses) and, all the time above full-regeneration speed, the brakes took the rest
    torque = np.stack([h[f"torque_{w}_nm"] for w in WHEELS])
    omega = np.stack([h[f"omega_{w}_radps"] for w in WHEELS])
    assert np.max(np.sum(np.maximum(-torque * omega, 0.0), axis=0)) == pytest.approx(limit, rel=0.01)
    assert h["vx_mps"].min() > loop.setup.vehicle.brakes.regen_full_speed_kmh / 3.6
    assert loop.plant.energy_totals().friction_brake_j > 0.0


def road_load_j(loop: ClosedLoop) -> tuple[float, np.ndarray]:
    """∫ (½ρC_dA v³ + f_r m g v) dt by the trapezoid rule over the recorded speed (from rest at
    t = 0), and that speed [m/s]: the road load computed without the plant."""
    veh = loop.setup.vehicle
    res = veh.resistance
    t = np.concatenate(([0.0], loop.history["t_s"]))
    vx = np.concatenate(([0.0], loop.history["vx_mps"]))
    drag_k = 0.5 * res.air_density_kgpm3 * res.drag_coefficient * res.frontal_area_m2
    power = drag_k * vx**3 + res.rolling_resistance_coeff * veh.chassis.mass_kg * GRAVITY_MPS2 * vx
    return float(np.sum(0.5 * (power[1:] + power[:-1]) * np.diff(t))), vx


def test_road_load_equals_the_integral_from_the_recorded_speed():
    """Net wheel energy ∫ Σ (T_motor + T_brake) ω dt over the first 150 s of the HWFET (from
    rest to 80 km/h and on) equals ∫ (½ρC_dA v³ + f_r m g v) dt + ½ m_eq Δ(v²), m_eq = m + 4 J/R²,
    computed here from the recorded speed alone, within 1 %; the rest is tire slip work."""
    loop = _window_loop("cycle_hwfet", 0.0, 150.0)
    loop.run(_uniform(loop.setup.vehicle.chassis.wheel_radius_m))
    e = loop.plant.energy_totals()
    wheel_j = float(e.mechanical_j.sum()) - e.friction_brake_j
    road_j, vx = road_load_j(loop)
    veh = loop.setup.vehicle
    m_eq = veh.chassis.mass_kg + 4 * veh.chassis.wheel_inertia_kgm2 / veh.chassis.wheel_radius_m**2
    dke = 0.5 * m_eq * (vx[-1] ** 2 - vx[0] ** 2)
    assert wheel_j == pytest.approx(road_j + dke, rel=0.01)
    # the remainder is the plant's tire slip work, to 0.1 % of the wheel energy (the trapezoid
    # rule on 10 ms samples, the wheels' kinetic energy taken at ω = v/R)
    assert abs(wheel_j - (road_j + dke) - e.slip_work_j) < 1e-3 * wheel_j
    assert loop.episode_metrics()["cycle_trace_violation_s"] == 0.0  # the driver holds the WLTP band


def test_a_wltc_micro_trip_recuperates_most_of_its_braking_energy():
    loop = _window_loop("cycle_wltc", 0.0, 100.0)  # at rest at 0-11 s and from 99 s
    m = loop.run(_uniform(loop.setup.vehicle.chassis.wheel_radius_m))
    assert m["cycle_trace_violation_s"] == 0.0
    # the motors regenerate above 10 km/h; the brakes stop the car below 5 km/h and hold it
    assert 0.5 < m["cycle_recuperation_share"] < 1.0
    assert 0.0 < m["cycle_friction_brake_kj"] < 0.1 * m["cycle_braking_energy_kj"]


@pytest.mark.slow
@pytest.mark.parametrize("name", ["wltc", "udds", "hwfet", "us06"])
def test_whole_cycle_road_load_and_trace(name):
    loop = ClosedLoop(load_scenario(f"cycle_{name}"), upper_layer="none", record=True)
    m = loop.run(_uniform(loop.setup.vehicle.chassis.wheel_radius_m))
    assert m["termination_reason"] == "completed"
    assert m["cycle_distance_km"] == pytest.approx(loop.cycle.distance_m / 1e3, rel=0.005)
    e = loop.plant.energy_totals()
    road_j, _ = road_load_j(loop)
    # the net wheel energy is the road load plus the tire slip work (1.05 % of it on the US06,
    # measured: its hard accelerations slip most; 0.2 % on the HWFET), within 1 %
    wheel_j = float(e.mechanical_j.sum()) - e.friction_brake_j
    assert wheel_j - e.slip_work_j == pytest.approx(road_j, rel=0.01)
    assert m["cycle_trace_violation_s"] <= 0.01 * loop.cycle.duration_s


# ------------------------------------------------------------------------------- the ids
def test_cycle_window_option_is_checked():
    import gymnasium as gym

    import hubev_gym  # noqa: F401

    with pytest.raises(ConfigError, match="follows no drive cycle"):
        gym.make("HubEV-DLC-HighMu-v0", cycle_window_s=10.0)
    with pytest.raises(ConfigError, match="longer than the cycle"):
        gym.make("HubEV-Cycle-US06-v0", cycle_window_s=900.0)


def test_batched_env_matches_the_single_env_on_cycle_windows():
    from test_vector_env import _compare

    # 12 s windows from drawn starts, random torques (friction brakes, regen limits, the pack),
    # through an autoreset into a new window
    assert _compare("HubEV-Cycle-US06-v0", 2, 1300, cycle_window_s=12.0) >= 1


@pytest.mark.parametrize(
    "overrides, expect",
    [
        ({"vehicle_overrides": {"brakes": {"pressure_time_constant_s": 0.0}}}, "pressure_time_constant_s"),
        (
            {"vehicle_overrides": {"brakes": {"regen_cutoff_speed_kmh": 12.0}}},
            "regen_full_speed_kmh = 10.0 must be >=",
        ),
        ({"vehicle_overrides": {"battery": {"ocv_v": [300.0] * 11}}}, "ocv_v must increase"),
        ({"vehicle_overrides": {"battery": {"internal_resistance_ohm": -0.1}}}, "internal_resistance_ohm"),
        ({"scenario_overrides": {"cycle": {"name": "nedc"}}}, "cycle.name"),
        ({"scenario_overrides": {"braking": "regen"}}, "braking"),
    ],
)
def test_brake_battery_and_cycle_fields_are_checked(overrides, expect):
    import gymnasium as gym

    import hubev_gym  # noqa: F401

    with pytest.raises(ConfigError, match=expect):
        gym.make("HubEV-Cycle-US06-v0", **overrides)
