"""HubEVVectorEnv: copy i of the batched env is, bit for bit, the single env with the same seed
and actions (every action mode, every id); autoreset modes; seeding; Gymnasium's vector API."""

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import hubev_gym  # noqa: F401  (registers the ids)
from hubev_gym.actions import checked_actions
from hubev_gym.config import ConfigError, load_scenario
from hubev_gym.context import AllocationContext
from hubev_gym.envs import ENV_SCENARIOS
from hubev_gym.envs.vector_env import HubEVVectorEnv, batch_contexts, batch_infos
from hubev_gym.plant.vehicle import Plant, PlantBatch

TIMING_METRICS = ("controller_ms_per_step",)  # wall time: the only metric that may differ


def _same_context(a: AllocationContext, b: AllocationContext) -> bool:
    return type(a) is type(b) and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))


def _same_info(single: dict, batched: dict, k: int) -> None:
    """Copy k's entries of the batched info equal the single env's info: every key (masked in)
    and value, the context's fields, the reward terms and costs, the metrics (wall time aside)."""
    ctx = batched["context"]
    for name, value in zip(AllocationContext._fields, single["context"], strict=False):
        assert np.array_equal(getattr(ctx, name)[k], value), name
    for key, value in single.items():
        assert batched[f"_{key}"][k], key
        if key == "context":
            assert _same_context(batched[key][k], value)  # element k: copy k's own context
            continue
        got = batched[key]
        if isinstance(value, dict):
            assert {t: got[t][k] for t in value} == value, key
        elif isinstance(value, np.ndarray):
            assert np.array_equal(got[k], value) and got.dtype == value.dtype, key
        else:
            assert got[k] == value and type(got[k]) in (type(value), np.dtype(type(value)).type), key
    present = {key for key in batched if not key.startswith("_") and batched[f"_{key}"][k]}
    assert present == set(single)  # nothing more either


def _same_metrics(single: dict, batched: dict) -> None:
    """An ended episode's metrics (``episode_metrics()``) of a copy equal the single env's."""
    assert single.keys() == batched.keys()
    for name, v in single.items():
        if name not in TIMING_METRICS:
            got = batched[name]
            assert got == v or (isinstance(v, float) and math.isnan(v) and math.isnan(got)), name


def _compare(env_id: str, n: int, steps: int, seed: int = 3, action_seed: int = 0,
             action: str = "random", **kwargs) -> int:
    """Step ``HubEVVectorEnv`` (n copies, next-step autoreset) and n single envs through
    ``gym.make`` side by side with the same actions; assert every copy's transition equals its
    single env's bit for bit. Returns the number of episode ends seen."""
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    singles = [gym.make(env_id, **kwargs) for _ in range(n)]
    obs, info = venv.reset(seed=seed)
    for k, env in enumerate(singles):
        o, i = env.reset(seed=seed + k)
        assert np.array_equal(obs[k], o)
        _same_info(i, info, k)
    rng = np.random.default_rng(action_seed)
    done = np.zeros(n, bool)
    ends = 0
    for _ in range(steps):
        shape = (n, *venv.single_action_space.shape)
        a = (rng.uniform(-1.0, 1.0, shape) if action == "random" else np.zeros(shape)).astype(np.float32)
        obs, rew, term, trunc, info = venv.step(a)
        for k, env in enumerate(singles):
            if done[k]:  # next-step autoreset: the single env's reset() (no seed: its own stream)
                o, i = env.reset()
                r, te, tr = 0.0, False, False
            else:
                o, r, te, tr, i = env.step(a[k])
            assert np.array_equal(obs[k], o)
            assert (rew[k], term[k], trunc[k]) == (r, te, tr)
            _same_info(i, info, k)
        done = term | trunc
        for k in np.flatnonzero(done):  # the summary of an ended episode, before the copy resets
            _same_metrics(singles[k].unwrapped.episode_metrics(), venv.call("episode_metrics")[k])
        ends += int(done.sum())
    venv.close()
    return ends


@pytest.mark.parametrize("mode", ["absolute", "residual", "nullspace", "axle_split", "pattern"])
def test_every_action_mode_matches_the_single_env_bit_for_bit(mode):
    # HubEV-Random-v0: every reset draws a new scenario, so the autoresets swap plants in the batch
    ends = _compare("HubEV-Random-v0", 3, 900, action_mode=mode)
    assert ends >= 1  # the run went through an autoreset (a new draw, a new plant in the batch)


def test_options_that_change_the_step_match_too():
    # the safety layer, the counterfactual energy signal, the speed noise of the reset
    ends = _compare("HubEV-DLC-LowMu-v0", 2, 1200, safety_layer="asr",
                    reward={"loss_baseline": "even_split"}, initial_speed_noise_kmh=3.0)
    assert ends >= 1


def test_randomised_motor_faults_match_too():
    # a fault drawn per episode: each plant's fault constants and fault state travel with it
    ends = _compare("HubEV-Random-v0", 2, 900, randomize={"fault": {"probability": 1.0}})
    assert ends >= 1


@pytest.mark.parametrize("env_id", sorted(ENV_SCENARIOS))
def test_every_id_matches_the_single_env(env_id):
    steps = gym.spec(env_id).max_episode_steps
    # zero action to the end of the first episode and into the second (coasting may end early)
    assert _compare(env_id, 2, min(steps, 700) + 2, action="zero") >= 0
    assert gym.spec(env_id).vector_entry_point == "hubev_gym.envs.vector_env:HubEVVectorEnv"


def test_next_step_autoreset_semantics():
    venv = HubEVVectorEnv(2, scenario="dlc_high_mu", max_episode_steps=5)
    assert venv.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    obs0, _ = venv.reset(seed=1)
    a = np.zeros((2, 4), np.float32)
    for _ in range(4):
        _, _, term, trunc, _ = venv.step(a)
        assert not (term | trunc).any()
    _, rew, term, trunc, info = venv.step(a)
    assert trunc.all() and not term.any()  # the time limit
    assert (info["termination_reason"] == "running").all()  # as gym.make's TimeLimit: the loop did not end
    keys = info.keys()
    obs, rew, term, trunc, info = venv.step(np.ones((2, 4), np.float32))  # ignored: reset step
    assert np.array_equal(obs, obs0)  # same scenario, no noise: the start again
    assert (rew == 0.0).all() and not (term | trunc).any()
    assert info.keys() == keys and not info["torque_cmd_nm"].any()  # a reset's info: the same keys, idle
    assert (info["context"].time_s == 0.0).all()


def test_same_step_autoreset_returns_the_final_observation():
    venv = HubEVVectorEnv(2, scenario="dlc_high_mu", max_episode_steps=3, autoreset_mode="same_step")
    assert venv.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    obs0, _ = venv.reset(seed=1)
    single = gym.make("HubEV-DLC-HighMu-v0", max_episode_steps=3)
    single.reset(seed=1)
    a = np.zeros((2, 4), np.float32)
    for _ in range(3):
        obs, rew, term, trunc, info = venv.step(a)
        last = single.step(a[0])
    assert trunc.all()
    assert np.array_equal(obs, obs0)  # already reset
    assert np.array_equal(info["final_obs"][0], last[0])
    assert info["final_info"]["_torque_cmd_nm"].all()  # the last step's info
    assert np.array_equal(info["final_info"]["torque_cmd_nm"][0], last[4]["torque_cmd_nm"])
    assert rew[0] == last[1]


def test_disabled_autoreset_needs_a_masked_reset():
    venv = HubEVVectorEnv(2, scenario="dlc_high_mu", max_episode_steps=2, autoreset_mode="disabled")
    venv.reset(seed=0)
    a = np.zeros((2, 4), np.float32)
    venv.step(a)
    venv.step(a)
    with pytest.raises(RuntimeError, match="reset them first"):
        venv.step(a)
    obs, info = venv.reset(options={"reset_mask": np.array([True, False])})
    assert info["_context"].tolist() == [True, False]
    with pytest.raises(RuntimeError, match=r"copies \[1\]"):
        venv.step(a)
    venv.reset(options={"reset_mask": np.array([False, True])})
    venv.step(a)


def test_seeding():
    kw = dict(num_envs=3, vectorization_mode="vector_entry_point")
    a, b = gym.make_vec("HubEV-Random-v0", **kw), gym.make_vec("HubEV-Random-v0", **kw)
    oa, ia = a.reset(seed=7)
    ob, ib = b.reset(seed=[7, 8, 9])  # an int seeds copy i with seed + i
    assert np.array_equal(oa, ob)
    assert a.np_random_seed == (7, 8, 9)
    draws = ia["scenario_draw"]["mu"]
    assert len(set(draws.tolist())) == 3  # the copies draw different scenarios
    single = gym.make("HubEV-Random-v0")
    _, info = single.reset(seed=8)
    assert draws[1] == info["scenario_draw"]["mu"]
    with pytest.raises(ValueError, match="2 seeds for num_envs = 3"):
        a.reset(seed=[1, 2])


def test_batched_context_has_a_leading_copy_axis():
    venv = HubEVVectorEnv(4, scenario="dlc_low_mu")
    _, info = venv.reset(seed=0)
    ctx = info["context"]
    # Gymnasium's batching of a value that is not a number: an object array of the copies' contexts
    assert isinstance(ctx, np.ndarray) and ctx.dtype == object and ctx.shape == (4,)
    assert all(isinstance(c, AllocationContext) for c in ctx) and _same_context(ctx[2], venv.envs[2].context)
    assert isinstance(ctx.batch, AllocationContext)  # and the same contexts as batched arrays
    assert ctx.speed_mps.shape == (4,) and ctx.omega_radps.shape == (4, 4)
    assert ctx.effectiveness.shape == (4, 2, 4)
    single = batch_contexts([venv.envs[2].context])
    assert np.array_equal(single.effectiveness[0], ctx.effectiveness[2])
    part = ctx[1:3]  # a slice stacks its batch from its elements
    assert np.array_equal(part.omega_radps, ctx.omega_radps[1:3])


def test_dict_info_to_list_gives_each_copy_its_single_env_info():
    venv = gym.make_vec("HubEV-Random-v0", num_envs=3, vectorization_mode="vector_entry_point")
    listed = gym.wrappers.vector.DictInfoToList(venv)
    singles = [gym.make("HubEV-Random-v0") for _ in range(3)]
    _, infos = listed.reset(seed=5)
    a = np.zeros((3, 4), np.float32)
    for step in range(3):
        for k, (info, env) in enumerate(zip(infos, singles, strict=True)):
            own = env.reset(seed=5 + k)[1] if step == 0 else env.step(a[k])[4]
            assert info.keys() == own.keys()
            assert _same_context(info["context"], own["context"])
            assert info["termination_reason"] == own["termination_reason"]
            assert info["scenario_draw"] == own["scenario_draw"]
            assert np.array_equal(info["allocation_residual"], own["allocation_residual"])
        _, _, _, _, infos = listed.step(a)


def test_bad_input_is_refused_with_the_state_untouched():
    venv = HubEVVectorEnv(2, scenario="dlc_high_mu")
    with pytest.raises(RuntimeError, match="before reset"):
        venv.step(np.zeros((2, 4), np.float32))
    venv.reset(seed=0)
    before = [env.loop.plant.state.copy() for env in venv.envs]
    bad = np.zeros((2, 4), np.float32)
    bad[1, 2] = np.nan
    with pytest.raises(ValueError, match=r"^action contains NaN or inf: copy 1, element 2 is nan \(1 of 2 "
                                         r"copies have NaN or inf\)$"):
        venv.step(bad)
    with pytest.raises(ValueError, match="shape"):
        venv.step(np.zeros((3, 4), np.float32))
    assert all(np.array_equal(b, env.loop.plant.state) for b, env in zip(before, venv.envs, strict=False))
    assert all(env.loop.steps == 0 for env in venv.envs)
    for kwargs, match in (({"num_envs": 0}, "num_envs"), ({"num_envs": 2.5}, "num_envs"),
                          ({"num_envs": 2, "max_episode_steps": 0}, "max_episode_steps"),
                          ({"num_envs": 2, "autoreset_mode": "sometimes"}, "autoreset_mode"),
                          ({"num_envs": 2, "action_mode": "torque"}, "action_mode")):
        with pytest.raises((ConfigError, ValueError), match=match):
            HubEVVectorEnv(scenario="dlc_high_mu", **kwargs)


def test_gymnasium_vector_api():
    venv = gym.make_vec("HubEV-DLC-HighMu-v0", num_envs=3, vectorization_mode="vector_entry_point")
    assert isinstance(venv, gym.vector.VectorEnv) and venv.num_envs == 3
    obs, info = venv.reset(seed=0)
    assert venv.observation_space.contains(obs)
    assert venv.single_observation_space.shape == (43,)
    act = venv.action_space.sample()
    assert act.shape == (3, 4)
    obs, rew, term, trunc, info = venv.step(act)
    assert venv.observation_space.contains(obs)
    assert rew.dtype == np.float64 and term.dtype == np.bool_ and trunc.dtype == np.bool_
    assert venv.spec.id == "HubEV-DLC-HighMu-v0"
    assert isinstance(gym.make_vec("HubEV-DLC-HighMu-v0", num_envs=2), HubEVVectorEnv)  # the default mode
    sync = gym.make_vec("HubEV-DLC-HighMu-v0", num_envs=2, vectorization_mode="sync")
    assert isinstance(sync, gym.vector.SyncVectorEnv)
    # Gymnasium's own wrappers run on it
    wrapped = gym.wrappers.vector.RecordEpisodeStatistics(venv)
    wrapped.reset(seed=0)
    wrapped.step(np.zeros((3, 4), np.float32))
    venv.close()


def test_plant_batch_is_the_plants_own_step():
    setup = load_scenario("dlc_high_mu")
    plants = [Plant(setup.vehicle) for _ in range(3)]
    twins = [Plant(setup.vehicle) for _ in range(3)]
    mus = [np.full(4, m) for m in (0.8, 0.3, 1.0)]
    batch = PlantBatch(3)
    for k, (p, t) in enumerate(zip(plants, twins, strict=False)):
        p.reset(20.0 + k)
        t.reset(20.0 + k)
        batch.set(k, p, mus[k])
    cmd = np.array([[300.0, 200.0, -100.0, 50.0], [0.0, 0.0, 0.0, 0.0], [900.0, 900.0, 900.0, 900.0]])
    delta = np.array([0.02, -0.05, 0.1])
    active = np.array([True, False, True])
    for _ in range(30):
        batch.step(cmd, delta, active, 10)
        for k, t in enumerate(twins):
            if active[k]:
                t.step_trusted(cmd[k].copy(), float(delta[k]), mus[k], 10)
    for p, t in zip(plants, twins, strict=False):
        assert np.array_equal(p.state, t.state) and np.array_equal(p.energy, t.energy)
        assert np.array_equal(p.wheel, t.wheel) and p.time_s == t.time_s
    assert plants[1].time_s == 0.0  # inactive: untouched
    with pytest.raises(ValueError, match="PlantBatch size"):
        PlantBatch(0)


def _same_batch(ours: dict, theirs: dict) -> None:
    """Two vector-env info dicts hold the same keys, dtypes, shapes and values."""
    assert list(ours) == list(theirs)
    for key, want in theirs.items():
        got = ours[key]
        if isinstance(want, dict):
            _same_batch(got, want)
        else:
            assert got.dtype == want.dtype and got.shape == want.shape, key
            assert all(np.array_equal(g, w) if isinstance(w, np.ndarray) else
                       _same_context(g, w) if isinstance(w, AllocationContext) else g == w
                       for g, w in zip(got, want, strict=True)), key


@pytest.mark.parametrize("present", ["all", "some"])
def test_info_batching_is_gymnasiums(present):
    """batch_infos (the usual step's gathered path and the general one) builds what Gymnasium's
    own ``VectorEnv._add_info`` builds copy by copy, the contexts' object array included."""
    env = gym.make("HubEV-DLC-HighMu-v0", safety_layer="asr")
    env.reset(seed=0)
    infos = []
    while True:
        obs, _, term, trunc, info = env.step(np.full(4, 0.3, np.float32))
        infos.append(info)
        if term or trunc:
            break
    picked = [infos[0], infos[1], infos[2]] if present == "all" else [infos[0], None, infos[-1]]
    if present == "some":
        picked[0] = {**picked[0], "final_obs": obs, "final_info": infos[1]}
    fake = type("Fake", (), {"num_envs": 3, "_add_info": gym.vector.VectorEnv._add_info})()
    theirs: dict = {}
    for k, info in enumerate(picked):
        if info is not None:
            theirs = fake._add_info(theirs, info, k)
    ours = batch_infos(picked, 3)
    assert present == "some" or isinstance(ours["context"].batch, AllocationContext)
    _same_batch(ours, theirs)


def _same_batched(a, b, where: str = "info") -> None:
    """Two vector infos are the same: keys in order, masks, dtypes and values (contexts field by
    field, object arrays element by element)."""
    if isinstance(a, dict):
        assert list(a) == list(b), where
        for key in a:
            if key not in TIMING_METRICS:
                _same_batched(a[key], b[key], f"{where}[{key!r}]")
    elif isinstance(a, AllocationContext):
        for name, x, y in zip(a._fields, a, b, strict=True):
            assert x.dtype == y.dtype and np.array_equal(x, y), f"{where}.{name}"
    else:
        assert isinstance(a, np.ndarray) and isinstance(b, np.ndarray), where
        assert a.dtype == b.dtype and a.shape == b.shape, where
        if a.dtype == object:
            for x, y in zip(a, b, strict=True):
                if isinstance(x, dict):
                    _same_batched(x, y, where)
                elif isinstance(x, AllocationContext):
                    assert _same_context(x, y), where
                else:
                    assert x == y and type(x) is type(y), where
        else:
            assert np.array_equal(a, b), where


@pytest.mark.parametrize(("env_id", "options"), [
    ("HubEV-Random-v0", {"action_mode": "pattern"}),
    ("HubEV-DLC-HighMu-v0", {"safety_layer": "asr", "action_mode": "axle_split"}),
    ("HubEV-DLC-LowMu-v0", {"safety_layer": "asr", "reward": {"loss_baseline": "even_split"}}),
    ("HubEV-Random-v0", {"action_mode": "pattern", "safety_layer": "asr",
                         "reward": {"loss": 1.0, "loss_baseline": "even_split"}}),  # ppo_pattern's
    ("HubEV-Fault-LowMu-Delayed-v0", {"action_mode": "nullspace"}),
    ("HubEV-Fault-HighMu-v0", {"reward": {"loss_baseline": "even_split"}}),  # the even split in fault bounds
])
def test_the_batched_step_is_the_per_copy_step(env_id, options):
    # the compiled batch (LoopBatch + EnvOutputs, infos built from its arrays) against the per-copy
    # finish_step and batch_infos: observations, rewards, flags and the whole info, step by step,
    # through episode ends (irregular steps) and autoresets
    n = 3
    envs = [gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", batched_step=b,
                         **options) for b in (True, False)]
    outs = [e.reset(seed=11) for e in envs]
    _same_batched(outs[0][1], outs[1][1])
    rng = np.random.default_rng(5)
    ends = 0
    for _ in range(1000):
        a = rng.uniform(-1.0, 1.0, (n, *envs[0].single_action_space.shape)).astype(np.float32)
        (o1, r1, te1, tr1, i1), (o2, r2, te2, tr2, i2) = (e.step(a) for e in envs)
        assert np.array_equal(o1, o2) and np.array_equal(r1, r2)
        assert np.array_equal(te1, te2) and np.array_equal(tr1, tr2)
        _same_batched(i1, i2)
        ends += int((te1 | tr1).sum())
    assert ends >= 1
    # the two paths were the ones compared
    assert envs[0].batched_copies.all() and not envs[1].batched_copies.any()
    per_copy_begin = options.get("action_mode") in ("nullspace", "residual")
    assert envs[0].batched_mapping.all() != per_copy_begin  # the action mapping batched where it can be


def test_threads_give_the_same_steps():
    # the plants and the upper layers on numba's threads: each copy on its own arrays, in any order
    envs = [gym.make_vec("HubEV-Random-v0", num_envs=5, vectorization_mode="vector_entry_point", threaded=t,
                         action_mode="pattern") for t in (True, False)]
    assert envs[0].unwrapped.plant_batch.threaded and envs[0].unwrapped.loop_batch.threaded
    outs = [e.reset(seed=4) for e in envs]
    _same_batched(outs[0][1], outs[1][1])
    rng = np.random.default_rng(2)
    for _ in range(300):
        a = rng.uniform(-1.0, 1.0, (5, 3)).astype(np.float32)
        (o1, r1, te1, tr1, i1), (o2, r2, te2, tr2, i2) = (e.step(a) for e in envs)
        assert np.array_equal(o1, o2) and np.array_equal(r1, r2)
        assert np.array_equal(te1, te2) and np.array_equal(tr1, tr2)
        _same_batched(i1, i2)


@pytest.mark.parametrize("option", ["batched_step", "threaded"])
def test_step_options_must_be_bools(option):
    with pytest.raises(ConfigError, match=f"{option} = 'yes': must be True or False"):
        HubEVVectorEnv(2, **{option: "yes"})


def test_a_bad_batch_is_named_in_one_short_line():
    """N = 256 with NaN and inf in some copies: the first bad copy, its element and value, and how
    many copies are bad; never the batch itself."""
    actions = np.zeros((256, 4), np.float32)
    actions[37, 3] = np.inf
    actions[200, 0] = actions[201, 1] = np.nan
    with pytest.raises(ValueError) as info:
        checked_actions(actions, (256, 4))
    assert str(info.value) == ("action contains NaN or inf: copy 37, element 3 is inf (3 of 256 copies have "
                               "NaN or inf)")
    with pytest.raises(ValueError, match=r"^action contains NaN or inf: element 0 is -inf$"):
        checked_actions(np.array([-np.inf, 0.0, 0.0, 0.0]), (4,))
