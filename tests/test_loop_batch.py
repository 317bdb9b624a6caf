"""LoopBatch: the second half of N closed-loop steps in compiled calls is, loop by loop and bit
for bit, :meth:`ClosedLoop.finish_step` (contexts, MPC state and status, metrics, termination,
criteria), through the MPC's constrained solves and handwheel programs, and refuses a non-finite
state."""

import math

import numpy as np
import pytest

from hubev_gym.config import load_scenario
from hubev_gym.control.mpc import U_BATCH_SHORTCUT
from hubev_gym.loop_batch import LoopBatch, batchable
from hubev_gym.plant.vehicle import S_VX, PlantBatch
from hubev_gym.simulation import ClosedLoop

TIMING = ("controller_ms_per_step",)


def _pair(scenario: str, n: int, upper_layer: str = "mpc") -> tuple[list, list, LoopBatch, PlantBatch]:
    setup = load_scenario(scenario)
    single = [ClosedLoop(setup, upper_layer=upper_layer, record=False) for _ in range(n)]
    batched = [ClosedLoop(setup, upper_layer=upper_layer, record=False) for _ in range(n)]
    loops, plants = LoopBatch(n), PlantBatch(n)
    for k, loop in enumerate(batched):
        loops.set(k, loop)
        plants.set(k, loop.plant, loop.plant_mu)
    return single, batched, loops, plants


def _run(scenario: str, n: int = 3, upper_layer: str = "mpc", seed: int = 0) -> dict:
    """Bang-bang and random torques into n single loops and a batch of n; compare every step."""
    single, batched, loops, plants = _pair(scenario, n, upper_layer)
    rng = np.random.default_rng(seed)
    statuses: dict[str, int] = {}
    while not all(loop.done for loop in single):
        bang = rng.random() < 0.3
        torques = (np.sign(rng.normal(size=(n, 4))) * 900.0 if bang else rng.uniform(-600, 600, (n, 4)))
        ks = np.array([k for k in range(n) if not single[k].done], np.int64)
        cmd, delta, residual = np.zeros((n, 4)), np.zeros(n), np.zeros((n, 2))
        for k in ks:
            single[k].step(torques[k])
            p = batched[k].begin_step(torques[k])
            cmd[k], delta[k], residual[k] = p.torque_cmd_nm, p.delta_rad, (p.residual_fx_n, p.residual_mz_nm)
        active = np.zeros(n, bool)
        active[ks] = True
        plants.step(cmd, delta, active, batched[0].n_sub)
        loops.finish(ks, cmd, residual, np.zeros(n))
        for k in ks:
            a, b = single[k], batched[k]
            for name, x, y in zip(a.context._fields, a.context, b.context, strict=True):
                assert np.array_equal(x, y), (k, a.steps, name)
            assert a.termination_reason == b.termination_reason and a.steps == b.steps
            if a.mpc is not None:
                assert a.mpc.last_status == b.mpc.last_status
                numeric = slice(0, U_BATCH_SHORTCUT)  # ΔM_z, increment, failures (the last slot says "batch")
                assert np.array_equal(a.mpc.state[numeric], b.mpc.state[numeric])
                assert np.array_equal(a.mpc.last_solution_nm, b.mpc.last_solution_nm)
                statuses[a.mpc.last_status] = statuses.get(a.mpc.last_status, 0) + 1
    for a, b in zip(single, batched, strict=True):
        ma, mb = a.episode_metrics(), b.episode_metrics()
        same = [k for k in ma if k not in TIMING]
        assert {k: ma[k] for k in same} == {k: mb[k] for k in same} and ma.keys() == mb.keys()
    return statuses


def test_batch_matches_single_loops_through_constrained_mpc_solves():
    statuses = _run("dlc_high_mu")
    assert statuses.get("solved", 0) > 0  # piqp solved some samples (outside the batch) ...
    assert statuses.get("solved (unconstrained)", 0) > 0  # ... and the batch the others


@pytest.mark.parametrize("scenario", ["dlc_low_mu", "fault_dlc_low_mu", "split_mu_launch", "random_dlc",
                                      "esc_sine_with_dwell"])
def test_batch_matches_single_loops(scenario):
    # faults (announced bounds), criteria (updated per loop after the batch), split μ, the corridor,
    # a handwheel program (its δ handed to the stages)
    _run(scenario, n=2, seed=1)


def test_batch_without_an_mpc():
    assert _run("dlc_low_mu", n=2, upper_layer="none") == {}


def test_histories_are_not_batchable():
    assert batchable(ClosedLoop(load_scenario("dlc_low_mu"), record=False))
    assert not batchable(ClosedLoop(load_scenario("dlc_low_mu"), record=True))
    assert batchable(ClosedLoop(load_scenario("esc_sine_with_dwell"), record=False))


def test_a_non_finite_state_is_refused_by_name():
    _, batched, loops, plants = _pair("dlc_low_mu", 2)
    for loop in batched:
        loop.begin_step(np.zeros(4))
    batched[1].plant.state[S_VX] = math.nan
    with pytest.raises(ValueError, match=r"loops \[1\]"):
        loops.finish(np.array([0, 1], np.int64), np.zeros((2, 4)), np.zeros((2, 2)), np.zeros(2))
    with pytest.raises(ValueError, match="integer >= 1"):
        LoopBatch(0)
