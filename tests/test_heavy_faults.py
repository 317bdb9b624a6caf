"""Heavy motor faults (docs/design.md §14; hubev_gym/plant/motor_faults.py, hubev_gym/plant/vehicle.py
``_motor``): each new fault kind against an independent statement of its model, energy conserved
with the fault's work in a sink, the driver's hold, the graded score against the healthy twin and
the ``HubEV-Fault-Accel-*`` ids' measured difference healthy vs faulted for every allocation."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from hubev_gym.config import MotorFaultParams, load_scenario
from hubev_gym.plant.motor import MotorModel, idle_model, off_drag_torque_nm
from hubev_gym.plant.vehicle import (
    E_BATT,
    E_DRAG,
    E_IDLE,
    E_LOSS,
    E_ROLL,
    E_SLIP,
    W_DMAX,
    W_FX,
    W_FY,
    W_FZ,
    W_SLIP,
    Plant,
)

RL = 2
MU = np.full(4, 0.8)


def _with_idle(vehicle, idle):
    return dataclasses.replace(vehicle, motor=dataclasses.replace(vehicle.motor, idle_loss=idle))


def _machine(vehicle, pole_pairs, psi):
    """(R, L) of a surface-PM machine with ``pole_pairs`` and magnet flux linkage ``psi`` [Wb]
    whose copper loss is the vehicle's k T² ((3/2) R i_q², T = (3/2) p ψ i_q) and whose
    field-weakening loss P_fw (1 − ω_N/ω)² is (3/2) R i_d² with L i_d = −ψ (1 − ω_N/ω)."""
    m = vehicle.motor
    kt = 1.5 * pole_pairs * psi
    r = 2.0 * m.copper_loss_w_per_nm2 / 3.0 * kt * kt
    i_ch = math.sqrt(m.field_weakening_loss_w / (1.5 * r))
    return r, psi / i_ch


def _short_circuit_torque(omega, pole_pairs, psi, r, ell):
    """Steady three-phase short circuit from the d-q voltage equations with v_d = v_q = 0, solved
    as a linear system (not the closed form the plant uses)."""
    we = pole_pairs * omega
    i_d, i_q = np.linalg.solve(np.array([[r, -we * ell], [we * ell, r]]), np.array([0.0, -we * psi]))
    return 1.5 * pole_pairs * psi * i_q


def _first_substep_torque(vehicle, mode, speed_mps, cmd=0.0):
    plant = Plant(vehicle, fault=MotorFaultParams(mode=mode, wheel="rl", time_s=0.0))
    plant.reset(speed_mps)
    omega0 = plant.omega[RL]
    plant.step(np.full(4, cmd), 0.0, MU, 1)
    return plant, omega0


@pytest.mark.parametrize(("pole_pairs", "psi"), [(10, 0.05), (28, 0.02)])
def test_short_circuit_torque_follows_the_pm_short_circuit(vehicle, pole_pairs, psi):
    """The shorted motor's shaft torque at the sub-step's start speed equals the steady-state
    short-circuit torque of a PM machine built from the vehicle's loss data, for any pole pairs /
    flux linkage (1e-9: round-off); under pm the idle drag adds; it brakes (T ω < 0); by hand:
    K_t I_ch = √(1200 / 0.0075) = 400 N·m, ω_sc = 0.0075 · 400 = 3 rad/s, so −200 N·m at 3 rad/s
    and −400 x / (1 + x²) = −13.50 N·m at 100 km/h (x = 88.75 / 3)."""
    r, ell = _machine(vehicle, pole_pairs, psi)
    ideal = _with_idle(vehicle, "ideal-off")
    for v in (0.3, 0.939, 3.0, 10.0, 27.78, 45.0):
        plant, w0 = _first_substep_torque(ideal, "short_circuit", v)
        expected = _short_circuit_torque(w0, pole_pairs, psi, r, ell)
        assert plant.torque[RL] == pytest.approx(expected, rel=1e-9)
        assert plant.torque[RL] * w0 < 0.0
        assert plant.wheels.motor_on[RL] == 0.0
    plant, w0 = _first_substep_torque(ideal, "short_circuit", 3.0 * 0.313)
    assert plant.torque[RL] == pytest.approx(-200.0, rel=1e-9)
    plant, w0 = _first_substep_torque(ideal, "short_circuit", 27.78)
    assert plant.torque[RL] == pytest.approx(-400.0 * (w0 / 3) / (1 + (w0 / 3) ** 2), rel=1e-12)
    assert plant.torque[RL] == pytest.approx(-13.50, abs=0.01)
    pm = _with_idle(vehicle, "pm")
    plant, w0 = _first_substep_torque(pm, "short_circuit", 27.78)
    drag = off_drag_torque_nm(w0, idle_model(pm.motor))  # friction, windage, iron: the magnets spin
    assert drag > 0.0 and plant.torque[RL] == pytest.approx(
        _short_circuit_torque(w0, 10, 0.05, *_machine(vehicle, 10, 0.05)) - drag, rel=1e-9
    )


def test_generating_motor_rectifies_above_the_back_emf_speed(vehicle):
    """Uncontrolled generation, from the circuit (V + R I)² + (ω_e L I)² = (ψ ω_e)² with the bus's
    phase voltage V = ψ p ω_b (roots of the quadratic by numpy): the wheel feels −(3/2)(V I + R I²)/ω
    (1e-9), the battery takes (3/2) V I and the winding (3/2) R I² over the sub-step (1e-3: booked
    at the sub-step's mid speed), the motor counts as energised; below ω_b (611 rpm, 72 km/h)
    nothing flows: exactly 0 N·m under ideal-off, switched off."""
    p, psi = 20, 0.03
    r, ell = _machine(vehicle, p, psi)
    w_b = vehicle.motor.back_emf_limit_speed_radps
    ideal = _with_idle(vehicle, "ideal-off")
    for v in (25.0, 27.78, 40.0):
        plant, w0 = _first_substep_torque(ideal, "generating", v)
        we, volts = p * w0, psi * p * w_b
        x = we * ell
        roots = np.roots([r * r + x * x, 2 * volts * r, volts * volts - (psi * we) ** 2])
        current = max(roots.real)
        assert plant.torque[RL] == pytest.approx(-1.5 * (volts * current + r * current**2) / w0, rel=1e-9)
        assert plant.wheels.motor_on[RL] == 1.0
        dt = plant.dt
        assert -plant.energy[E_BATT + RL] == pytest.approx(1.5 * volts * current * dt, rel=1e-3)
        assert plant.energy[E_LOSS + RL] == pytest.approx(1.5 * r * current**2 * dt, rel=1e-3)
    plant, w0 = _first_substep_torque(ideal, "generating", 15.0)
    assert w0 < w_b and plant.torque[RL] == 0.0 and plant.wheels.motor_on[RL] == 0.0
    plant, w0 = _first_substep_torque(ideal, "generating", 27.78)
    assert -190.0 > plant.torque[RL] > -210.0  # the module docstring's ~−199 N·m at 100 km/h


def test_runaway_and_reversed_torque_through_the_lag(vehicle):
    """From the onset (0.1 s) the runaway motor's first sub-step is t + α (T_lim − t) with
    α = 1 − exp(−dt/τ) whatever the command (−300 N·m asked), the reversed motor's t + α (−c − t);
    after 10 τ the runaway torque sits at +T_lim(ω) and the reversed at −c (within e^−10 of the
    step: 1e-4 of it, 2e-3 with round-off in T_lim). μ 1.5 holds the 4 kN of 1250 N·m, so the
    wheel stays below ω_N, where T_lim is flat."""
    veh = _with_idle(vehicle, "ideal-off")
    tau = veh.motor.torque_time_constant_s
    mu = np.full(4, 1.5)
    for mode, cmd in (("runaway", -300.0), ("reversed", 400.0)):
        plant = Plant(veh, fault=MotorFaultParams(mode=mode, wheel="rl", time_s=0.1))
        plant.reset(16.7)
        plant.step(np.full(4, cmd), 0.0, mu, 100)
        t_prev = plant.torque[RL]
        assert t_prev == pytest.approx(cmd, rel=2e-3)  # healthy until now: 6.7 τ of the lag
        alpha = 1.0 - math.exp(-plant.dt / tau)
        tlim = MotorModel(veh.motor).torque_limit_nm(plant.omega)[RL]
        target = tlim if mode == "runaway" else -cmd
        plant.step(np.full(4, cmd), 0.0, mu, 1)
        assert plant.torque[RL] == pytest.approx(t_prev + alpha * (target - t_prev), rel=1e-12)
        plant.step(np.full(4, cmd), 0.0, mu, int(10 * tau / plant.dt))
        tlim = MotorModel(veh.motor).torque_limit_nm(plant.omega)[RL]
        target = tlim if mode == "runaway" else -cmd
        assert plant.omega[RL] < veh.motor.rated_speed_radps
        assert plant.torque[RL] == pytest.approx(target, rel=2e-3)
        assert plant.wheels.motor_on[RL] == 1.0
        assert np.all(np.abs(plant.torque[[0, 1, 3]] - cmd) <= 2e-3 * abs(cmd))  # the others obey


def test_seized_wheel_is_locked_and_its_tire_slides_within_friction(vehicle):
    """The seized wheel's ω is exactly 0 from the onset sub-step's end; its slip is −1 while the
    car moves; its force never exceeds the friction limit μ(F_z) F_z of the tire (load-sensitive
    μ, 1e-9 round-off) and brakes (F_x < 0); the lock absorbs the wheel's spin energy ½ J ω₀² at
    the onset (idle drag; 1 %: the tire's and rolling resistance's work in that sub-step, ~0.3 %,
    books there too) and takes nothing from the battery."""
    veh = _with_idle(vehicle, "ideal-off")
    tire = veh.tire
    plant = Plant(veh, fault=MotorFaultParams(mode="seized", wheel="rl", time_s=0.05))
    plant.reset(20.0)
    plant.step(np.full(4, 200.0), 0.0, MU, 50)
    w0 = plant.omega[RL]
    idle0, batt0 = plant.energy[E_IDLE + RL], plant.energy[E_BATT + RL]
    plant.step(np.full(4, 200.0), 0.02, MU, 1)
    assert plant.omega[RL] == 0.0
    spin_j = 0.5 * veh.chassis.wheel_inertia_kgm2 * w0**2
    assert plant.energy[E_IDLE + RL] - idle0 == pytest.approx(spin_j, rel=1e-2)
    for _ in range(500):
        plant.step(np.full(4, 200.0), 0.02, MU, 1)
        assert plant.omega[RL] == 0.0
        fz = plant.wheel[W_FZ, RL]
        mu_fz = (
            0.8
            * max(0.1, 1 + tire.friction_load_sensitivity * (fz - tire.nominal_load_n) / tire.nominal_load_n)
            * fz
        )
        assert math.hypot(plant.wheel[W_FX, RL], plant.wheel[W_FY, RL]) <= mu_fz + 1e-9 * fz
        assert plant.wheel[W_DMAX, RL] == pytest.approx(mu_fz, rel=1e-9)
        assert plant.wheel[W_FX, RL] < 0.0
    assert plant.wheel[W_SLIP, RL] == pytest.approx(-1.0, abs=1e-12)
    assert plant.energy[E_BATT + RL] == batt0


@pytest.mark.parametrize("mode", ["short_circuit", "generating", "runaway", "reversed", "seized"])
def test_energy_is_conserved_under_the_heavy_faults(vehicle, mode):
    """Full-scale random torques with steering at 30 m/s (above the back-EMF speed) then slower, μ
    0.8, pm idle model, rear left failing at 0.3 s: battery = ΔKE + drag + rolling + slip work +
    motor loss + idle drag to 1e-9 of the energy turned over, slip work never negative; the
    fault's work lands in a sink: the short circuit's and the lock's in the motor's idle drag
    (battery untouched after the onset), the diodes' generation charges the battery."""
    veh = _with_idle(vehicle, "pm")
    plant = Plant(veh, fault=MotorFaultParams(mode=mode, wheel="rl", time_s=0.3))
    plant.reset(30.0)
    ke0 = plant.kinetic_energy_j()
    rng = np.random.default_rng(5)
    batt_at_onset = idle_at_onset = None
    for k in range(1500):
        if k % 10 == 0:
            a = rng.uniform(-1, 1, 4)
            delta = rng.uniform(-0.05, 0.05)
        if k == 300:
            batt_at_onset, idle_at_onset = plant.energy[E_BATT + RL], plant.energy[E_IDLE + RL]
        slip_before = plant.energy[E_SLIP]
        plant.step(a * 1000.0, delta, MU, 1)
        assert plant.energy[E_SLIP] - slip_before >= -1e-9
    e = plant.energy
    rhs = (
        plant.kinetic_energy_j()
        - ke0
        + e[E_DRAG]
        + e[E_ROLL]
        + e[E_SLIP]
        + e[E_LOSS : E_LOSS + 4].sum()
        + e[E_IDLE : E_IDLE + 4].sum()
    )
    battery = e[E_BATT : E_BATT + 4].sum()
    turnover = e[E_LOSS : E_LOSS + 4].sum() + abs(e[0:4]).sum() + e[E_IDLE : E_IDLE + 4].sum()
    assert abs(battery - rhs) <= 1e-9 * turnover
    d_batt, d_idle = e[E_BATT + RL] - batt_at_onset, e[E_IDLE + RL] - idle_at_onset
    if mode in ("short_circuit", "seized"):
        assert d_batt == 0.0 and d_idle > 1.0
    elif mode == "generating":
        assert d_batt < -1.0


def test_driver_holds_the_handwheel_for_the_reaction_time():
    """``fault.driver_reaction_s`` = 1 s: every context from the fault time (3.8 s) to 4.8 s has
    the road-wheel angle of the last context before it, in the faulted run and in its healthy
    twin alike; after it the driver steers again (the angle moves); without the hold the angle
    moves inside that second."""
    from hubev_gym.simulation import ClosedLoop

    def angles(overrides):
        loop = ClosedLoop(load_scenario("fault_dlc_accel", overrides), record=False)
        ctx = loop.reset()
        out = []
        while ctx.time_s < 5.5:
            out.append((ctx.time_s, ctx.delta_rad))
            ctx = loop.step(np.full(4, 500.0)).context
        return np.array(out)

    for mode in ("seized", "none"):
        a = angles({"fault": {"mode": mode}})
        t, d = a[:, 0], a[:, 1]
        before = d[np.searchsorted(t, 3.8 - 1e-9) - 1]
        hold = (t >= 3.8 - 1e-9) & (t < 4.8 - 1e-9)
        assert hold.sum() == 100 and np.all(d[hold] == before)
        assert np.ptp(d[t >= 4.8 - 1e-9]) > 0.01
    free = angles({"fault": {"mode": "none", "driver_reaction_s": 0.0}})
    inside = (free[:, 0] >= 3.8 - 1e-9) & (free[:, 0] < 4.8 - 1e-9)
    assert np.ptp(free[inside, 1]) > 0.005


def test_fault_scores_against_the_twin_by_hand():
    """Δ = faulted − healthy; margins = budget − Δ; score = min margin / budget (larger is better):
    a twin identical to its run scores exactly 1 with zero deltas, a hand case scores as computed."""
    from hubev_gym.families.motor_fault import fault_scores

    run = {
        "fault_window_max_abs_lateral_error_m": 0.3,
        "fault_window_peak_abs_sideslip_deg": 2.0,
        "fault_window_max_abs_yaw_rate_error_radps": 0.05,
        "fault_window_yaw_rate_budget_radps": 0.4,
    }
    same = fault_scores(run, run)
    assert same["fault_score"] == 1.0 and same["fault_delta_lateral_m"] == 0.0
    worse = dict(
        run,
        fault_window_max_abs_lateral_error_m=0.81,
        fault_window_peak_abs_sideslip_deg=8.0,
        fault_window_max_abs_yaw_rate_error_radps=0.25,
    )
    s = fault_scores(worse, run, lane_margin_m=0.85, sideslip_limit_deg=15.0)
    assert s["fault_delta_lateral_m"] == pytest.approx(0.51)
    assert s["fault_margin_lateral_m"] == pytest.approx(0.34)
    assert s["fault_margin_sideslip_deg"] == pytest.approx(9.0)
    assert s["fault_margin_yaw_rate_error_radps"] == pytest.approx(0.2)
    assert s["fault_score"] == pytest.approx(min(0.34 / 0.85, 9.0 / 15.0, 0.2 / 0.4))


HEAVY_IDS = [
    f"HubEV-Fault-Accel-{name}-v0"
    for name in ("Open", "ShortCircuit", "Generating", "Runaway", "Reversed", "Seized")
]
ALLOCATIONS = ("reference", "stability_only", "uniform", "exact_loss", "no_control")
# what a test track resolves, x 2.5: an RTK GNSS/INS system (OxTS RT3000 class) measures lateral
# position to 0.02 m; 0.005 rad/s = 0.29 deg/s is ~30 x a yaw-rate sensor's resolution
RESOLVED_LATERAL_M = 0.05
RESOLVED_YAW_RATE_RADPS = 0.005


@pytest.mark.slow
@pytest.mark.parametrize("env_id", HEAVY_IDS)
def test_every_allocation_feels_the_heavy_fault(env_id):
    """Done-when of issue 28: on each heavy-fault id, every allocation's run is worse than its
    healthy twin (same seed, fault off, same driver hold) in the first 2 s after the fault by more
    than a test track resolves, both in max |e| and in max |γ − γ_d| (measured: at least +0.072 m
    and +0.022 rad/s, the reference on the open motor), and its score is below 1."""
    from hubev_gym.families.motor_fault import evaluate_with_healthy_twin

    for policy in ALLOCATIONS:
        _, faulted, _ = evaluate_with_healthy_twin(env_id, policy, 1, 0, record=False)
        m = faulted[0].metrics
        seen = (m["fault_delta_lateral_m"], m["fault_delta_yaw_rate_error_radps"], m["fault_score"])
        assert m["fault_delta_lateral_m"] >= RESOLVED_LATERAL_M, (policy, seen)
        assert m["fault_delta_yaw_rate_error_radps"] >= RESOLVED_YAW_RATE_RADPS, (policy, seen)
        assert math.isfinite(m["fault_score"]) and m["fault_score"] < 1.0, (policy, seen)
