"""The compiled inference path (agents/fast_mlp.py) acts as SB3's ``predict(deterministic=True)``.

Tolerance. The kernel sums each layer in float64 in a fixed order and rounds the output to
float32 once; torch computes the same network in float32 with its own summation order. They
differ by torch's round-off (the kernel's float64 error is ~2^29 times smaller), bit-identical
only by chance. Round-off in a sum scales with the magnitude of the terms summed, not with the
result (cancellation), so the tolerance per action component is ``64 u M`` (:func:`tolerance`),
``u = 2**-24``, with ``M`` the magnitude of the output layer's terms ``|W|·|h| + |b|`` carried
through the output map's slope (``tanh'`` times ``(high - low) / 2`` for SAC / TD3, 1 for the
clip of PPO / A2C), plus ``|action|``. The errors of the hidden layers reach the output through
``h`` with the same relative size. Over the models here the difference is at most ~16 u M
(~4e-6 on an action in [-1, 1]); 64 leaves a factor of four. (The rigorous worst case,
Higham's ``γ_n = n u / (1 - n u)`` per dot product carried through ``|W|``, exceeds the action
range on the shipped SAC network: no test.) The tolerance is also checked to be below 1e-3 of
the action range, so a wrong weight, bias, activation, squash or clip fails.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import torch  # noqa: E402
from gymnasium import spaces  # noqa: E402
from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize  # noqa: E402

from agents import pretrained_dir  # noqa: E402
from agents.fast_mlp import UnsupportedNetwork, numpy_actor  # noqa: E402
from agents.model_files import stats_path, write_description, write_stats  # noqa: E402
from agents.sb3_policy import SB3Policy  # noqa: E402
from hubev_gym.tools.evaluation import policy_env_kwargs  # noqa: E402

ENV = "HubEV-DLC-HighMu-v0"
U = 2.0**-24  # float32 unit round-off
SHIPPED = sorted(pretrained_dir().glob("**/model.zip"))


def tolerance(policy: SB3Policy, x: np.ndarray) -> np.ndarray:
    """``64 u M`` (module docstring) per action component, for normalised float32 inputs ``x``
    (n, obs_dim); shape (n, action_dim)."""
    actor = policy.numpy_actor
    h = x.astype(np.float64)
    for w, b, acts in actor.layers:
        w64 = w.astype(np.float64)
        b64 = np.zeros(w.shape[1]) if b is None else b.astype(np.float64)
        m = np.abs(h) @ np.abs(w64) + np.abs(b64)  # the terms the layer sums
        h = h @ w64 + b64
        for act in acts:
            h = act(h)
    if actor.squash:  # h = tanh(y), action = low + (h + 1) (high - low) / 2
        assert actor.layers[-1][2][-1].name == "tanh"
        r = (actor.high - actor.low).astype(np.float64)
        a = actor.low + 0.5 * (h + 1.0) * r
        m = m * (1.0 - h**2) * 0.5 * r
    else:
        a = np.clip(h, actor.low, actor.high)
    return 64.0 * U * (m + np.abs(a))


def observations(policy: SB3Policy, env_id: str, env_kwargs: dict, seed: int = 0) -> np.ndarray:
    """~350 observations: 100 of an env run with random actions, 250 about the normaliser's
    mean at 0.3 / 3 / 30 / 1e4 standard deviations (the last far outside its clip range), and
    the extremes ±1e6 and 0."""
    env = gym.make(env_id, **env_kwargs)
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    rows = []
    for _ in range(100):
        rows.append(obs)
        obs, _, term, trunc, _ = env.step(env.action_space.sample())
        if term or trunc:
            obs, _ = env.reset()
    rng = np.random.default_rng(seed)
    mean = policy.normalizer.mean
    std = np.sqrt(policy.normalizer.var)
    for scale in (0.3, 3.0, 30.0, 1e4):
        rows.extend(mean + scale * std * rng.standard_normal((62, mean.size)))
    rows.extend(np.full((3, mean.size), v) for v in (1e6, -1e6, 0.0))
    return np.vstack(rows).astype(np.float32)


def assert_numpy_matches_torch(path, env_id: str = ENV, env_kwargs: dict | None = None) -> tuple:
    """NumPy path = torch path within :func:`tolerance` on :func:`observations`, one by
    one and as a batch; returns (observations, normalised inputs, actions)."""
    fast, slow = SB3Policy(path), SB3Policy(path, inference="torch")
    assert (fast.inference, fast.inference_note) == ("numpy", "")
    assert slow.inference == "torch"
    obs = observations(fast, env_id, env_kwargs or {})
    x = fast.normalizer.normalize_obs(obs)
    assert (np.abs(x) == fast.normalizer.clip_obs).any()  # the normaliser's clip is exercised
    expected = np.array([slow.predict(o)[0] for o in obs])
    got = np.array([fast.act(o) for o in obs])
    assert got.dtype == expected.dtype == np.float32 and got.shape == expected.shape
    tol = tolerance(fast, x)
    space = fast.model.action_space
    assert tol.max() < 1e-3 * (space.high - space.low).min()  # a tolerance that can fail
    assert np.all(np.abs(got - expected) <= tol), np.max(np.abs(got - expected) / tol)
    batch = fast.predict(obs)[0]
    assert batch.shape == expected.shape
    assert np.all(np.abs(batch - expected) <= tol)
    return obs, x, expected


def first_layer_tanh(policy: SB3Policy, x: np.ndarray) -> np.ndarray:
    w, b, _ = policy.numpy_actor.layers[0]
    return np.tanh(x @ w + b)


# ----------------------------------------------------------------- tiny untrained models
def _output_layer(policy) -> torch.nn.Linear:
    if hasattr(policy, "action_net"):
        return policy.action_net                      # PPO, A2C
    mu = policy.actor.mu
    return mu if isinstance(mu, torch.nn.Linear) else mu[-2]  # SAC; TD3's ends in its tanh


def _save_tiny(tmp_path, algo: str, activation: type, output_gain: float = 1.0, **algo_kwargs):
    """A tiny untrained model saved as hubev-train saves one (zip + description + statistics);
    ``output_gain`` scales its output layer (large outputs: the Box clip / final tanh saturate)."""
    import stable_baselines3 as sb3

    env = gym.make(ENV)
    model = getattr(sb3, algo)("MlpPolicy", env, seed=1, device="cpu", **algo_kwargs,
                               policy_kwargs={"net_arch": [32, 24], "activation_fn": activation})
    with torch.no_grad():
        _output_layer(model.policy).weight.mul_(output_gain)
    path = tmp_path / "model.zip"
    model.save(path)
    write_description(path, model)
    vecnorm = VecNormalize(DummyVecEnv([lambda: gym.make(ENV)]), clip_obs=10.0)
    rng = np.random.default_rng(2)
    n = env.observation_space.shape[0]
    vecnorm.obs_rms.mean, vecnorm.obs_rms.var = rng.standard_normal(n), rng.uniform(0.01, 4.0, n)
    write_stats(vecnorm, stats_path(path))
    return path


@pytest.mark.filterwarnings("error::RuntimeWarning")  # no overflow (ELU's expm1 of a large input)
@pytest.mark.parametrize(("algo", "activation"), [("PPO", torch.nn.Tanh), ("PPO", torch.nn.ELU),
                                                  ("SAC", torch.nn.ReLU), ("SAC", torch.nn.LeakyReLU),
                                                  ("TD3", torch.nn.ReLU), ("TD3", torch.nn.Tanh)])
def test_tiny_models_act_as_sb3_predict(tmp_path, algo, activation):
    path = _save_tiny(tmp_path, algo, activation, output_gain=50.0 if algo == "PPO" else 10.0)
    obs, x, actions = assert_numpy_matches_torch(path)
    policy = SB3Policy(path)
    if activation is torch.nn.Tanh:  # inputs that saturate the hidden tanh (float32 tanh = ±1)
        assert (np.abs(first_layer_tanh(policy, x)) == 1.0).any()
    space = policy.model.action_space
    at_bound = np.isclose(actions, space.low) | np.isclose(actions, space.high)
    assert 0.0 < at_bound.mean() < 1.0  # the clip (PPO) or the final tanh (SAC, TD3) saturates


def test_a2c_and_ddpg_take_the_numpy_path(tmp_path):
    for algo in ("A2C", "DDPG"):
        (tmp_path / algo).mkdir()
        assert_numpy_matches_torch(_save_tiny(tmp_path / algo, algo, torch.nn.ReLU))


@pytest.mark.filterwarnings("error::RuntimeWarning")
@pytest.mark.parametrize("module", [torch.nn.ReLU(), torch.nn.Tanh(), torch.nn.ELU(), torch.nn.ELU(alpha=0.5),
                                    torch.nn.LeakyReLU(), torch.nn.LeakyReLU(0.2), torch.nn.Identity()],
                         ids=repr)
def test_each_activation_is_torchs(module):
    """On [-200, 200] (tanh saturated, ELU's expm1 beyond float32 overflow at 88): within 4 ulp
    of torch's (each library's tanh / expm1 within 2 ulp), keeping torch's parameters."""
    from agents.fast_mlp import _activation

    x = np.concatenate([np.linspace(-200, 200, 4001), np.linspace(-3, 3, 4001)]).astype(np.float32)
    expected = module(torch.from_numpy(x)).numpy()
    act = _activation(module)
    got = x.copy() if act is None else act(x.copy())
    assert got.dtype == np.float32
    assert np.all(np.abs(got - expected) <= 4 * np.spacing(np.abs(expected)) + 1e-45)


# ----------------------------------------------------------------- the shipped agents
@pytest.mark.parametrize("model", SHIPPED, ids=[str(m.parent.relative_to(pretrained_dir())) for m in SHIPPED])
def test_shipped_models_act_as_sb3_predict(model):
    kwargs = policy_env_kwargs(str(model))
    obs, x, _ = assert_numpy_matches_torch(model, "HubEV-Random-v0", kwargs)
    policy = SB3Policy(model)
    acts = policy.numpy_actor.layers[0][2]
    if acts and acts[0].name == "tanh":
        assert (np.abs(first_layer_tanh(policy, x)) > 1.0 - 1e-6).any()  # saturated hidden units


# ----------------------------------------------------------------- what stays on torch
def test_a_gelu_network_falls_back_to_torch(tmp_path):
    path = _save_tiny(tmp_path, "PPO", torch.nn.GELU)
    policy = SB3Policy(path)
    assert policy.inference == "torch" and "GELU" in policy.inference_note
    with pytest.raises(ValueError, match="no NumPy inference.*GELU"):
        SB3Policy(path, inference="numpy")
    obs = gym.make(ENV).reset(seed=0)[0]
    expected = policy.model.predict(policy.normalizer.normalize_obs(obs), deterministic=True)[0]
    np.testing.assert_array_equal(policy.act(obs), expected)


def test_gsde_and_stochastic_actions_stay_on_torch(tmp_path):
    path = _save_tiny(tmp_path, "PPO", torch.nn.Tanh, use_sde=True)
    policy = SB3Policy(path)
    assert policy.inference == "torch" and "StateDependentNoiseDistribution" in policy.inference_note
    stochastic = SB3Policy(_save_tiny(tmp_path, "SAC", torch.nn.ReLU), deterministic=False)
    assert stochastic.inference == "torch" and "deterministic=False" in stochastic.inference_note
    obs = gym.make(ENV).reset(seed=0)[0]
    assert not np.array_equal(stochastic.act(obs), stochastic.act(obs))  # sampled, not the mean
    assert stochastic.predict(obs, deterministic=True)[0].shape == stochastic.model.action_space.shape


def test_a_cnn_policy_is_not_supported():
    from stable_baselines3.common.policies import ActorCriticCnnPolicy

    policy = ActorCriticCnnPolicy(spaces.Box(0, 255, (3, 36, 36), np.uint8),
                                  spaces.Box(-1.0, 1.0, (2,), np.float32), lambda _: 0.0)
    with pytest.raises(UnsupportedNetwork, match="image observation"):
        numpy_actor(policy)


def test_bad_arguments_are_named(tmp_path):
    path = _save_tiny(tmp_path, "TD3", torch.nn.ReLU)
    with pytest.raises(ValueError, match="inference 'jax'"):
        SB3Policy(path, inference="jax")
    policy = SB3Policy(path)
    with pytest.raises(ValueError, match=r"observation of shape \(3,\)"):
        policy.act(np.zeros(3, np.float32))


# ----------------------------------------------------------------- hubev-bench-policy
def test_hubev_bench_policy_reports_both_paths(tmp_path, capsys):
    """The benchmark runs and reports (a smoke test: no timing is asserted)."""
    from agents.bench import bench_policy
    from hubev_gym.cli.bench_policy import main as policy_main

    path = _save_tiny(tmp_path, "SAC", torch.nn.ReLU)
    r = bench_policy(path, steps=30, env_id=ENV)
    assert r["inference"] == "numpy" and r["layers"][1:3] == [32, 24]
    assert r["torch_median_us"] > 0 and r["numpy_median_us"] > 0 and r["max_abs_diff"] < 1e-4
    assert policy_main(["--models", str(path), "--steps", "20", "--env", ENV]) == 0
    assert "numpy us" in capsys.readouterr().out
    assert policy_main(["--models", str(path), "--steps", "0"]) == 2
    assert "steps = 0" in capsys.readouterr().err
