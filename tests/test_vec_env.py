"""agents.vec_env: the Gymnasium VectorEnv -> SB3 VecEnv adapter, against SB3's own DummyVecEnv."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from stable_baselines3.common.monitor import Monitor  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize  # noqa: E402

import agents.vec_env as vec_env_module  # noqa: E402
import hubev_gym  # noqa: E402, F401  (registers the ids)
from agents.train import train  # noqa: E402
from agents.vec_env import GymVectorAdapter, check_batched, make_batched_env  # noqa: E402
from hubev_gym.config import ConfigError  # noqa: E402

TOY = "VecAdapterToy-v0"
MODES = ("NextStep", "SameStep")


class ToyEnv(gym.Env):
    """Episodes of random length (terminated with probability 0.08 a step, truncated at 15 steps
    by TimeLimit): ends that differ per env, of both kinds. Observation and reward depend on the
    action and on ``np_random``, so a wrong row, action or generator shows."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, render_mode: str | None = None):
        self.observation_space = gym.spaces.Box(-10.0, 10.0, (3,), np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.render_mode = render_mode
        self.t = 0
        self.tag = "toy"

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        offset = (options or {}).get("offset", 0.0)
        obs = self.np_random.normal(size=3).astype(np.float32) + np.float32(offset)
        return obs, {"first": float(obs[0])}

    def step(self, action):
        self.t += 1
        obs = (self.np_random.normal(size=3) + np.r_[action, 0.0]).astype(np.float32)
        terminated = bool(self.np_random.random() < 0.08)
        info = {"t": self.t, "vec": np.full(2, float(self.t)), "nested": {"a": float(action[0])}}
        return obs, float(action.sum() + obs[0]), terminated, False, info

    def render(self):
        return np.full((2, 3, 3), self.t, np.uint8)

    def scaled(self, k: float) -> float:
        return k * self.t


if TOY not in gym.registry:
    gym.register(TOY, entry_point=ToyEnv, max_episode_steps=15)


def _dummy(env_id: str, n: int, seed: int, **kwargs) -> DummyVecEnv:
    venv = DummyVecEnv([lambda: gym.make(env_id, **kwargs) for _ in range(n)])
    venv.seed(seed)
    return venv


def _adapter(env_id: str, n: int, seed: int, mode: str, vectorization: str = "sync", **kwargs):
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode=vectorization,
                        vector_kwargs={"autoreset_mode": mode}, **kwargs)
    adapter = GymVectorAdapter(venv)
    adapter.seed(seed)
    return adapter


def _assert_same(a, b, where: str = "info") -> None:
    """Equal values through dicts, sequences, arrays and dataclasses (Gymnasium's info batching
    turns Python scalars into NumPy scalars: equal values, other types)."""
    if isinstance(b, dict):
        assert isinstance(a, dict) and a.keys() == b.keys(), where
        for k in b:
            _assert_same(a[k], b[k], f"{where}.{k}")
    elif isinstance(b, (list, tuple)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b, strict=True)):
            _assert_same(x, y, f"{where}[{i}]")
    elif isinstance(b, np.ndarray):
        np.testing.assert_array_equal(a, b, err_msg=where)
    elif dataclasses.is_dataclass(b):
        assert type(a) is type(b), where
        _assert_same(vars(a), vars(b), where)
    else:
        assert a == b, where


def _compare(ours, theirs, steps: int, seed: int) -> int:
    """Step both with the same random actions; assert SB3's step results agree; return the
    number of episode ends seen (``reset_infos`` of the base VecEnvs: SB3's wrappers keep their own)."""
    np.testing.assert_array_equal(ours.reset(), theirs.reset())
    _assert_same(ours.unwrapped.reset_infos, theirs.unwrapped.reset_infos, "reset_infos")
    rng, ends = np.random.default_rng(seed), 0
    space = theirs.action_space
    for _ in range(steps):
        act = rng.uniform(space.low, space.high, (theirs.num_envs, *space.shape)).astype(np.float32)
        o1, r1, d1, i1 = ours.step(act)
        o2, r2, d2, i2 = theirs.step(act)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        assert r1.dtype == r2.dtype and d1.dtype == d2.dtype
        np.testing.assert_array_equal(d1, d2)
        _assert_same(i1, i2, "infos")  # terminal_observation and TimeLimit.truncated included
        _assert_same(ours.unwrapped.reset_infos, theirs.unwrapped.reset_infos, "reset_infos")
        ends += int(d2.sum())
    return ends


@pytest.mark.parametrize("mode", [*MODES, "Disabled"])  # Disabled: the adapter resets, as for NextStep
def test_matches_dummy_vec_env_on_toy_env(mode):
    """Episodes ending at different steps in different envs, terminated and truncated."""
    ours, theirs = _adapter(TOY, 3, 7, mode), _dummy(TOY, 3, 7)
    truncated = []
    orig = theirs.step_wait

    def record():
        out = orig()
        truncated.extend(info["TimeLimit.truncated"] for info, d in zip(out[3], out[2], strict=True) if d)
        return out

    theirs.step_wait = record
    ends = _compare(ours, theirs, 300, 1)
    assert ends > 50
    assert any(truncated) and not all(truncated)  # both kinds of ends occurred


@pytest.mark.parametrize("mode", MODES)
def test_matches_dummy_vec_env_on_hubev(mode):
    """The real env across episode ends (30-step episodes), its nested infos compared in full."""
    kw = {"max_episode_steps": 30}
    ours, theirs = _adapter("HubEV-Random-v0", 2, 11, mode, **kw), _dummy("HubEV-Random-v0", 2, 11, **kw)
    assert _compare(ours, theirs, 300, 2) == 2 * (300 // 30)


def test_async_vector_env():
    ours = _adapter(TOY, 2, 5, "NextStep", vectorization="async")
    try:
        assert _compare(ours, _dummy(TOY, 2, 5), 120, 3) > 5
        assert ours.get_attr("tag") == ["toy", "toy"]
        with pytest.raises(NotImplementedError, match="scaled"):
            ours.env_method("scaled", 2.0, indices=[1])
    finally:
        ours.close()


def test_attributes_methods_and_options():
    ours = _adapter(TOY, 3, 0, "NextStep", render_mode="rgb_array")
    ours.reset()
    ours.step(np.zeros((3, 2), np.float32))
    assert ours.env_method("scaled", 2.0) == [2.0, 2.0, 2.0]
    assert ours.env_method("scaled", 3.0, indices=[2]) == [3.0]
    assert ours.get_attr("t", indices=[0, 2]) == [1, 1]
    ours.set_attr("tag", "x", indices=1)
    assert ours.get_attr("tag") == ["toy", "x", "toy"]
    ours.set_attr("tag", "y")
    assert ours.get_attr("tag") == ["y", "y", "y"]
    assert ours.env_is_wrapped(gym.wrappers.TimeLimit) == [True] * 3
    assert ours.env_is_wrapped(Monitor, indices=[0]) == [False]
    assert ours.render_mode == "rgb_array"
    assert ours.render(mode="rgb_array").shape[-1] == 3
    ours.set_options({"offset": 100.0})
    assert (ours.reset() > 50).all()  # every env got the options, once
    assert (ours.reset() < 50).all()
    ours.set_options([{"offset": 1.0}, {}, {}])
    with pytest.raises(ValueError, match="one options dict"):
        ours.reset()


def test_seed_and_resume_rng():
    """seed(s) seeds env i with s + i at the next reset only; resume_rng continues saved
    generators, so a rebuilt adapter resets to what the original's next reset gives."""
    a, b = _adapter(TOY, 2, 3, "NextStep"), _dummy(TOY, 2, 3)
    first = a.reset()
    np.testing.assert_array_equal(first, b.reset())
    assert not np.array_equal(a.reset(), first)  # no seed the second time: the generators go on
    states = [g.bit_generator.state for g in a.get_attr("np_random")]
    c = _adapter(TOY, 2, 3, "NextStep")
    c.resume_rng(states)
    np.testing.assert_array_equal(c.reset(), a.reset())
    with pytest.raises(ValueError, match="3 generator states for 2 envs"):
        c.resume_rng(states + states[:1])


def test_batched_refused_without_vector_entry_point(tmp_path):
    with pytest.raises(ConfigError, match=f"{TOY} has no batched vector env"):
        check_batched(TOY)
    check_batched("HubEV-Random-v0")  # every HubEV id registers HubEVVectorEnv


def test_adapter_over_the_batched_hubev_env_matches_dummy_vec_env():
    """The real batched env (HubEVVectorEnv, next-step autoreset) behind the adapter gives SB3 the
    steps of a DummyVecEnv of single envs: observations, rewards, dones, every info (the context
    included) and the reset infos, across episode ends."""
    venv = gym.make_vec("HubEV-Random-v0", num_envs=2, vectorization_mode="vector_entry_point",
                        max_episode_steps=30)
    ours = GymVectorAdapter(venv)
    ours.seed(11)
    assert _compare(ours, _dummy("HubEV-Random-v0", 2, 11, max_episode_steps=30), 100, 0) >= 4


@pytest.fixture
def batched_over_sync(monkeypatch):
    """The ``batched`` training path over a SyncVectorEnv (for the toy env, which has no batched env)."""
    monkeypatch.setattr(vec_env_module, "BATCHED_VECTORIZATION", "sync")


def test_make_batched_env_monitor_and_normalize(batched_over_sync):
    venv = VecNormalize(make_batched_env(TOY, 2, {}, seed=0))
    assert isinstance(venv.venv, VecMonitor) and isinstance(venv.unwrapped, GymVectorAdapter)
    venv.reset()
    episodes = []
    for _ in range(60):
        _, _, dones, infos = venv.step(np.zeros((2, 2), np.float32))
        episodes += [info["episode"] for info, d in zip(infos, dones, strict=True) if d]
    assert episodes and all(1 <= e["l"] <= 15 for e in episodes)
    assert venv.unwrapped.env_time_s > 0


def test_ppo_trains_on_batched(batched_over_sync, tmp_path):
    """hubev-train's batched path: PPO with VecNormalize for a few hundred steps, then resumed
    (the generators continue through the adapter)."""
    over = {"n_envs": 2, "n_steps": 64, "batch_size": 64, "n_epochs": 1, "eval_freq": 0, "save_freq": 0,
            "policy_kwargs": {"net_arch": [16, 16]}}
    run = train("ppo", "HubEV-DLC-HighMu-v0", timesteps=256, vec_env="batched", out=tmp_path / "run",
                progress=False, eta=False, overrides=over)
    s = run.summary
    assert s["vec_env"] == "batched" and s["timesteps"] == 256
    assert 0 < s["env_share_of_wall_time"] < 1
    resumed = train("ppo", "HubEV-DLC-HighMu-v0", timesteps=384, vec_env="batched", out=tmp_path / "run",
                    progress=False, eta=False, overrides=over, resume=True)
    assert resumed.summary["timesteps"] == 384


def test_rejects_non_box_observations():
    venv = gym.make_vec("CartPole-v1", 1, vectorization_mode="sync")
    venv.single_observation_space = gym.spaces.Discrete(3)
    with pytest.raises(TypeError, match="Box observation spaces"):
        GymVectorAdapter(venv)


def _toy_batched(num_envs: int, max_episode_steps: int = 15, **kwargs) -> gym.vector.VectorEnv:
    """A stand-in for a batched vector_entry_point (SAME_STEP, as a batched env may declare)."""
    return gym.vector.SyncVectorEnv(
        [lambda: gym.wrappers.TimeLimit(ToyEnv(**kwargs), max_episode_steps) for _ in range(num_envs)],
        autoreset_mode="SameStep")


TOY_BATCHED = "VecAdapterToyBatched-v0"
if TOY_BATCHED not in gym.registry:
    gym.register(TOY_BATCHED, entry_point=ToyEnv, vector_entry_point=_toy_batched, max_episode_steps=15)


def test_make_batched_env_through_a_vector_entry_point():
    """The path hubev-train takes once an id registers its batched env."""
    check_batched(TOY_BATCHED)
    ours = make_batched_env(TOY_BATCHED, 3, {}, seed=4).unwrapped  # the adapter, inside VecMonitor
    assert ours.autoreset_mode.name == "SAME_STEP"
    assert _compare(ours, _dummy(TOY, 3, 4), 100, 5) > 10


@pytest.mark.slow
def test_training_scaling_adds_dummy_vec_env_and_ppo_rows(monkeypatch, capsys):
    """hubev-bench-train --scaling: hubev-bench's table with SB3's DummyVecEnv, then PPO per
    vec_env (the runs stubbed here, except batched: a real PPO run on HubEVVectorEnv)."""
    import agents.bench as bench
    import hubev_gym.cli.bench_train as bench_train_cli

    real = bench.bench_training
    calls = []

    def fake(algo, timesteps, env_id, threads=1, vec_env=None, **kw):
        calls.append((algo, vec_env))
        if vec_env == "batched":
            return real(algo, timesteps, env_id, threads=threads, vec_env=vec_env)
        return {"n_envs": 8, "timesteps": 4096, "wall_time_s": 2.0, "env_steps_per_s": 2048.0,
                "env_share_of_wall_time": 0.25 if vec_env == "dummy" else None}

    monkeypatch.setattr(bench, "bench_training", fake)
    monkeypatch.setattr(bench_train_cli, "bench_training", fake)
    assert bench_train_cli.main(["--scaling", "--ns", "1", "2", "--env-steps", "10", "--async-max", "1",
                                 "--scaling-env", "HubEV-DLC-HighMu-v0", "--ppo-timesteps", "64"]) == 0
    lines = capsys.readouterr().out.splitlines()
    dummy = next(line for line in lines if line.startswith("SB3 DummyVecEnv, random action"))
    assert all(float(v.replace(",", "")) > 0 for v in dummy.split()[-2:])
    assert calls == [("ppo", "dummy"), ("ppo", "subproc"), ("ppo", "batched")]
    ppo = {line.split()[0]: line.split()[1:] for line in lines[lines.index("") + 2:]}
    assert ppo["dummy"][-1] == "25.0%" and ppo["subproc"][-1] == "-"
    assert ppo["batched"][0] == "8" and ppo["batched"][-1].endswith("%")  # the real batched run


@pytest.mark.parametrize("config", ["ppo", "ppo_pattern"])
def test_training_on_the_batched_env_is_training_on_dummy(tmp_path, config):
    """The shipped PPO configs train on ``vec_env: batched``: the same run as on ``dummy`` (SB3's
    DummyVecEnv of single envs), weight for weight (the configs' env options, the reset's speed
    noise drawn from each copy's generator)."""
    from stable_baselines3 import PPO

    over = {"n_envs": 3, "n_steps": 64, "batch_size": 64, "n_epochs": 2, "eval_freq": 0, "save_freq": 0,
            "policy_kwargs": {"net_arch": [16, 16]}}
    weights = {}
    for vec in ("dummy", "batched"):
        out = tmp_path / vec
        train("ppo", "HubEV-Random-v0", config=f"configs/agents/{config}.yaml", timesteps=384, vec_env=vec,
              out=out, progress=False, eta=False, overrides={**over, "env_kwargs": {
                  **_config_env_kwargs(config), "initial_speed_noise_kmh": 2.0}})
        model = PPO.load(out / "model.zip", device="cpu")
        weights[vec] = np.concatenate([p.detach().numpy().ravel() for p in model.policy.parameters()])
    assert np.array_equal(weights["dummy"], weights["batched"])


def _config_env_kwargs(config: str) -> dict:
    from agents.config import load_agent_config

    return dict(load_agent_config(f"configs/agents/{config}.yaml", "ppo", "HubEV-Random-v0")["env_kwargs"])
