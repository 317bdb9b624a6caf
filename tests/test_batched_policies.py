"""Batched model-based policies (baselines.batched): row k of the batched allocation is, bit for
bit, the single policy's on copy k's context; the vector env driven by the batched policy runs the
single envs' episodes driven by the single policies; resets by mask; bad input."""

import gymnasium as gym
import numpy as np
import pytest

import baselines  # noqa: F401  (registers the policies)
from baselines.policies import POLICY_NAMES
from hubev_gym.actions import uniform_base
from hubev_gym.config import ConfigError
from hubev_gym.context import AllocationContext
from hubev_gym.policy import FunctionPolicy
from hubev_gym.registry import (
    batched_policy_names,
    make_batched_policy,
    make_policy,
    policy_registry,
    register_policy,
)


def _vec(env_id: str, n: int, **kwargs):
    return gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)


def _same_diagnostics(batched: dict, single: dict) -> None:
    assert batched.keys() == single.keys()
    for key, v in single.items():
        assert np.array_equal(batched[key], v) if isinstance(v, np.ndarray) else batched[key] == v, key


def _side_by_side(env_id: str, name: str, n: int, steps: int, seed: int = 5, **kwargs) -> tuple[int, dict]:
    """Drive ``HubEVVectorEnv`` (n copies, next-step autoreset) with the batched ``name`` and n
    single envs (``gym.make``, seeds seed + k) each with its own single policy, side by side;
    assert at every step that copy k's context is the single env's, that the batched torques,
    actions and diagnostics of row k are the single policy's, and that the transitions match, all
    bit for bit. ``kwargs``: env options. Returns (the number of episode ends, the last info)."""
    venv = _vec(env_id, n, **kwargs)
    batched = make_batched_policy(name, venv)
    singles = [gym.make(env_id, **kwargs) for _ in range(n)]
    pols = [make_policy(name, env) for env in singles]
    obs, info = venv.reset(seed=seed)
    batched.reset()
    infos = []
    for k, (env, pol) in enumerate(zip(singles, pols, strict=True)):
        o, i = env.reset(seed=seed + k)
        pol.reset()
        assert np.array_equal(obs[k], o)
        infos.append(i)
    autoreset = np.zeros(n, bool)
    ends = 0
    for _ in range(steps):
        ctx = info["context"]
        torques = batched.allocate_batch(ctx)
        actions = batched.action_for_batch(torques, ctx)
        assert actions.dtype == np.float32 and actions.shape == (n, 4)
        single_actions = []
        for k, pol in enumerate(pols):
            if autoreset[k]:  # the env ignores this copy's action (it resets); no single counterpart
                single_actions.append(None)
                continue
            c = infos[k]["context"]
            for field, value in zip(AllocationContext._fields, c, strict=True):
                assert np.array_equal(getattr(ctx, field)[k], value), field
            t = pol.allocate(c)
            assert np.array_equal(torques[k], t), (k, torques[k], t)
            _same_diagnostics(batched.diagnostics[k], pol.diagnostics)
            a = pol.action_type.action_for(t, c)
            assert np.array_equal(actions[k], a)
            single_actions.append(a)
        obs, rew, term, trunc, info = venv.step(actions)
        for k, (env, pol) in enumerate(zip(singles, pols, strict=True)):
            if autoreset[k]:
                o, infos[k] = env.reset()
                pol.reset()
                r, te, tr = 0.0, False, False
            else:
                o, r, te, tr, infos[k] = env.step(single_actions[k])
            assert np.array_equal(obs[k], o)
            assert (rew[k], term[k], trunc[k]) == (r, te, tr)
        batched.reset(mask=autoreset)  # these copies came back reset from this step
        autoreset = term | trunc
        ends += int(autoreset.sum())
    venv.close()
    return ends, info


@pytest.mark.parametrize("name", [pytest.param("reference", marks=pytest.mark.slow), "stability_only",
                                  pytest.param("exact_loss", marks=pytest.mark.slow)])
def test_batched_policy_runs_the_single_envs_episodes_on_the_paper_scenario(name):
    # HubEV-DLC-LowMu-v0 runs 1730 steps (the maneuver's end): the whole episode, then the
    # autoreset and the first steps of the next one (the policies reset by mask)
    ends, _ = _side_by_side("HubEV-DLC-LowMu-v0", name, 4, 1760)
    assert ends == 4


@pytest.mark.parametrize("name", ["reference", pytest.param("stability_only", marks=pytest.mark.slow),
                                  pytest.param("exact_loss", marks=pytest.mark.slow)])
def test_batched_policy_runs_the_single_envs_episodes_on_random_draws(name):
    # HubEV-Random-v0 draws a scenario per reset: the copies end at different steps (825-1131 for
    # these seeds), so the autoresets happen while the other copies are mid-episode
    ends, _ = _side_by_side("HubEV-Random-v0", name, 6, 1300)
    assert ends >= 6


@pytest.mark.parametrize("name", ["reference", "exact_loss"])
def test_a_stuck_motor_is_taken_out_and_put_back_row_by_row(name):
    # rear-left stuck at 5.0 s in the low-μ ramp (a real drive torque held): from then on its known
    # torque leaves the QP / pattern search in every row and comes back after anti-slip
    fault = {"fault": {"mode": "stuck", "time_s": 5.0}}
    _, info = _side_by_side("HubEV-Fault-LowMu-v0", name, 2, 560, scenario_overrides=fault)
    ctx = info["context"]
    assert np.all(ctx.torque_min_nm[:, 2] == ctx.torque_max_nm[:, 2])
    assert np.all(np.abs(ctx.torque_max_nm[:, 2]) > 50.0)


def _stepped(env_id: str, n: int, name: str, steps: int):
    """A vector env, its batched policy and n independent single policies fed copy k's row of
    the batched context, ``steps`` steps in."""
    venv = _vec(env_id, n)
    batched = make_batched_policy(name, venv)
    pols = [make_policy(name, venv.unwrapped.envs[0].setup) for _ in range(n)]
    _, info = venv.reset(seed=1)
    for _ in range(steps):
        ctx = info["context"]
        torques = batched.allocate_batch(ctx)
        for k, pol in enumerate(pols):
            assert np.array_equal(torques[k], pol.allocate(_row(ctx, k)))
        _, _, _, _, info = venv.step(batched.action_for_batch(torques, ctx))
    return venv, batched, pols, info


def _row(ctx: AllocationContext, k: int) -> AllocationContext:
    """Copy k's context out of a batched one (floats as Python floats, as a single env's)."""
    ctx = getattr(ctx, "batch", ctx)  # a vector env's info["context"] (a ContextArray) or its batch
    return AllocationContext(*(v[k].item() if v.ndim == 1 else v[k] for v in ctx))


@pytest.mark.parametrize("name", ["uniform", "no_control"])
def test_the_stateless_baselines_run_row_by_row(name):
    ends, _ = _side_by_side("HubEV-Random-v0", name, 4, 900)
    assert ends >= 1


@pytest.mark.parametrize("name", ["reference", "exact_loss"])
def test_reset_mask_resets_exactly_those_copies(name):
    # 300 steps into HubEV-DLC-LowMu-v0 (ASR, solver workspace and pattern state are warm), reset
    # copies 0 and 2: from then on they allocate as fresh policies, 1 and 3 as continuing ones
    venv, batched, pols, info = _stepped("HubEV-DLC-LowMu-v0", 4, name, 300)
    mask = np.array([True, False, True, False])
    batched.reset(mask=mask)
    for k in np.flatnonzero(mask):
        pols[k].reset()
    fresh = [make_policy(name, venv.unwrapped.envs[0].setup) for _ in range(4)]
    for _ in range(20):
        ctx = info["context"]
        torques = batched.allocate_batch(ctx)
        for k in range(4):
            t = pols[k].allocate(_row(ctx, k))
            assert np.array_equal(torques[k], t)
            if mask[k]:
                assert np.array_equal(t, fresh[k].allocate(_row(ctx, k)))
        _, _, _, _, info = venv.step(batched.action_for_batch(torques, ctx))
    # the state itself: a reset copy's anti-slip restarts (first step, no flag), the others keep theirs
    batched.reset(mask=mask)
    for k, p in enumerate(batched.policies):
        assert bool(p.asr.first[0]) == bool(mask[k])
    batched.reset()
    assert all(p.asr.first[0] for p in batched.policies)
    assert not batched.asr.active.any() and not batched.asr.prev_slip.any()


def test_bad_input_is_refused_naming_the_problem():
    venv = _vec("HubEV-DLC-LowMu-v0", 3)
    batched = make_batched_policy("reference", venv)
    _, info = venv.reset(seed=0)
    ctx = info["context"]
    other = make_batched_policy("reference", venv.unwrapped.envs[0].setup, n=4)
    with pytest.raises(ValueError, match=r"field 'time_s': shape \(3,\), 3 rows for 4 copies"):
        other.allocate_batch(ctx)
    with pytest.raises(ValueError, match="single env's context"):
        batched.allocate_batch(venv.unwrapped.envs[0].context)
    with pytest.raises(ValueError, match=r"field 'effectiveness': shape \(3, 4\), expected \(3, 2, 4\)"):
        batched.allocate_batch(ctx.batch._replace(effectiveness=ctx.effectiveness[:, 0]))
    with pytest.raises(ValueError, match="dtype"):
        batched.allocate_batch(ctx.batch._replace(mu_hat=ctx.mu_hat.astype(object)))
    with pytest.raises(ValueError, match="expected the AllocationContext"):
        batched.allocate_batch(info)
    with pytest.raises(ValueError, match=r"torques of shape \(4, 4\), expected \(3, 4\)"):
        batched.action_for_batch(np.zeros((4, 4)), ctx)
    for mask in (np.ones(4, bool), np.ones(3), [True, False, True]):
        with pytest.raises(ValueError, match=r"mask must be a bool array of shape \(3,\)"):
            batched.reset(mask=mask)
    slip = ctx.slip_ratio.copy()
    slip[2, 1] = np.nan  # a non-finite measurement: anti-slip names the row, never a silent NaN
    with pytest.raises(ValueError, match="non-finite input in row 2"):
        batched.allocate_batch(ctx.batch._replace(slip_ratio=slip))


def test_make_batched_policy_names_and_targets():
    names = batched_policy_names()
    for name in ("reference", "stability_only", "reference_no_asr", "reference_kappa_floor", "exact_loss",
                 "exact_loss_no_hysteresis"):
        assert name in names
    assert set(names) == set(POLICY_NAMES)  # every model-based baseline has one
    venv = _vec("HubEV-DLC-LowMu-v0", 2)
    with pytest.raises(ConfigError, match="did you mean 'reference'"):
        make_batched_policy("referense", venv)
    register_policy("test_function_split", lambda setup: FunctionPolicy(setup, uniform_base), override=True)
    try:  # a torque policy whose class declares no batched form
        with pytest.raises(ConfigError, match="'test_function_split' has no batched form .it builds a "
                                              "FunctionPolicy.*learned policies are not"):
            make_batched_policy("test_function_split", venv)
    finally:
        policy_registry.remove("test_function_split")
    with pytest.raises(ConfigError, match="'model.zip' has no batched form .a model file"):
        make_batched_policy("model.zip", venv)
    with pytest.raises(ValueError, match="n = 3 for a vector env of num_envs = 2"):
        make_batched_policy("reference", venv, n=3)
    with pytest.raises(ValueError, match="n = None"):
        make_batched_policy("reference", venv.unwrapped.envs[0].setup)
    with pytest.raises(ConfigError, match="SyncVectorEnv has no batched context"):
        make_batched_policy("reference", gym.make_vec("HubEV-DLC-LowMu-v0", num_envs=2,
                                                      vectorization_mode="sync"))
    residual = _vec("HubEV-DLC-LowMu-v0", 2, action_mode="residual")
    with pytest.raises(ValueError, match="'absolute' action mode"):
        make_batched_policy("reference", residual)
    # the row kernels share the vehicle's constants: policies of another vehicle are refused
    from baselines.batched import BatchedReference
    from hubev_gym.config import load_scenario

    setup = venv.unwrapped.envs[0].setup
    heavy = load_scenario("dlc_low_mu", vehicle_overrides={"chassis": {"mass_kg": 1900.0}})
    other = load_scenario("dlc_low_mu", vehicle_overrides={"chassis": {"wheel_radius_m": 0.35}})
    pair = BatchedReference([make_policy("reference", setup), make_policy("reference", heavy)])
    assert pair.n == 2  # another mass (what a randomised draw changes): the same constants
    with pytest.raises(ValueError, match="policy 1's _constants differs"):
        BatchedReference([make_policy("reference", setup), make_policy("reference", other)])
    # kwargs reach every copy, as make_policy's
    b = make_batched_policy("exact_loss", venv, hysteresis_w=5.0)
    assert [p.hysteresis_w for p in b.policies] == [5.0, 5.0] and b.policies[0] is not b.policies[1]
