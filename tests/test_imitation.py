"""Warm starts from the expert (issue 12): hubev-dataset, behaviour cloning, hubev-train --init-from."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")
minari = pytest.importorskip("minari")

from agents.dataset import expert_policy, load_dataset, replay_env, write_dataset  # noqa: E402
from agents.imitation import loss_weights, split_episodes  # noqa: E402
from agents.model_files import read_stats  # noqa: E402
from agents.sb3_policy import SB3Policy  # noqa: E402
from agents.train import VALIDATION_SEEDS, train  # noqa: E402
from hubev_gym.actions import pattern_index  # noqa: E402
from hubev_gym.cli.dataset import main as dataset_main  # noqa: E402
from hubev_gym.cli.train import main as train_main  # noqa: E402
from hubev_gym.config import ConfigError  # noqa: E402
from hubev_gym.tools.evaluation import evaluate, make_env  # noqa: E402

ENV = "HubEV-DLC-LowMu-v0"  # the oracle switches between the front pair and all four here
KWARGS = {"action_mode": "pattern", "safety_layer": "asr", "initial_speed_noise_kmh": 5.0}
"""Episodes differ by their start speed (a normal draw of σ 5 km/h), so a held-out one is new."""


@pytest.fixture(scope="module")
def dataset_dir(tmp_path_factory):
    """The oracle in the pattern mode behind the env's ASR: three training-seed episodes."""
    out = tmp_path_factory.mktemp("ds") / "exact_loss"
    write_dataset(out, "exact_loss", ENV, episodes=3, seed=7, env_kwargs=KWARGS)
    return out


def tiny_config(tmp_path, **extra) -> str:
    block = {"policy_kwargs": {"net_arch": [64, 64]}, "env_kwargs": KWARGS, "eval_freq": 0, "save_freq": 0,
             "normalize": {"norm_obs": True, "norm_reward": False}, "learning_starts": 100,
             "buffer_size": 5000, "batch_size": 64, "bc_epochs": 40, "bc_critic_warmup_steps": 20, **extra}
    path = tmp_path / "td3.yaml"
    path.write_text(yaml.safe_dump({"default": block}))
    return str(path)


def test_dataset_replays_in_a_fresh_env_from_its_metadata(dataset_dir):
    """Minari loads it; the stored actions, replayed from each episode's seed in an env made from
    the metadata alone, give the same observations and rewards bit for bit: the simulation is
    deterministic and the env was stepped with exactly the stored float32 arrays (float32
    observations and float64 rewards are stored without loss)."""
    ds = minari.MinariDataset(dataset_dir / "data")
    meta = ds.storage.metadata["hubev"]
    assert meta["env_id"] == ENV and meta["env_kwargs"] == KWARGS and meta["policy"] == "exact_loss"
    assert meta["seeds"] == [7, 8, 9] and ds.total_episodes == 3
    env = replay_env(meta)
    seeds = [m["seed"] for m in ds.storage.get_episode_metadata(range(3))]
    assert seeds == meta["seeds"]
    for seed, ep in zip(seeds, ds.iterate_episodes(), strict=True):
        obs, _ = env.reset(seed=seed)
        observations, rewards, dones = [obs], [], []
        for action in ep.actions:
            obs, reward, term, trunc, info = env.step(action)
            observations.append(obs)
            rewards.append(reward)
            dones.append((term, trunc))
        np.testing.assert_array_equal(np.asarray(observations), ep.observations)
        np.testing.assert_array_equal(np.asarray(rewards), ep.rewards)
        assert dones == list(zip(ep.terminations, ep.truncations, strict=True))
        assert dones[-1] == (False, True)  # the oracle completes the maneuver
        np.testing.assert_array_equal(info["torque_cmd_nm"], ep.infos["torque_cmd_nm"][-1])


def test_the_expert_allocates_before_the_envs_anti_slip(dataset_dir):
    """With safety_layer=asr the oracle runs without its own ASR: where its allocation meets the
    demand (the pattern mode represents it up to the float32 action's round-off, 6e-8 relative
    through a 2×2 solve: rtol 1e-6) and the
    env's stage did not act, the torques sent are the oracle's; where the stage acted it only
    lowered driving torques, and it does act on this low-μ maneuver."""
    data = load_dataset(dataset_dir)
    assert data.meta["policy_kwargs"] == {"anti_slip": False}
    infos = minari.MinariDataset(dataset_dir / "data").storage.get_episodes([0])
    ep = next(iter(infos))["infos"]
    sent, expert, acted = ep["torque_cmd_nm"][1:], ep["expert_torque_nm"][1:], ep["safety_layer_acted"][1:]
    met = np.all(np.abs(ep["expert_demand_residual"][1:]) < 1e-6, axis=1)
    assert acted.any() and met.mean() > 0.5  # 83 % here: the rest is scaled to the adhesion bounds
    np.testing.assert_allclose(sent[met & ~acted], expert[met & ~acted], rtol=1e-6, atol=1e-6)
    assert np.all(sent[met & acted] <= np.maximum(expert[met & acted], 0.0) + 1e-6)
    env = make_env(ENV, safety_layer="none")
    assert expert_policy("exact_loss", env)[0].asr is not None  # no safety layer: its own ASR stays
    asr_env = make_env(ENV, safety_layer="asr")
    for name in ("reference", "stability_only", "reference_kappa_floor", "exact_loss_no_hysteresis"):
        policy, kwargs = expert_policy(name, asr_env)
        assert policy.asr is None and kwargs == {"anti_slip": False}
    assert expert_policy("uniform", asr_env)[1] == {}  # no stage of its own: nothing to switch off


def test_eval_policy_kwarg_builds_the_expert_without_its_anti_slip():
    """``hubev-eval --policy-kwarg anti_slip=false`` is the registered ablation reference_no_asr
    (on the low-μ maneuver, where the reference's ASR does act: the results differ from it)."""
    runs = [evaluate("HubEV-DLC-LowMu-v0", name, seed=0, record=False, policy_kwargs=kwargs)[0]
            for name, kwargs in (("reference", {"anti_slip": False}), ("reference_no_asr", None),
                                 ("reference", None))]
    assert runs[0]["policy_kwargs"] == {"anti_slip": False}
    loss = [r["episodes"][0]["motor_loss_kj"] for r in runs]
    slip = [r["episodes"][0]["max_slip_ratio"] for r in runs]
    assert loss[0] == loss[1] and slip[0] == slip[1] and slip[2] < slip[1]


def test_dataset_refuses_evaluation_seeds_and_bad_ids(tmp_path):
    with pytest.raises(ConfigError, match="validation"):
        write_dataset(tmp_path / "a", "reference", ENV, episodes=20, seed=VALIDATION_SEEDS[0] - 10)
    with pytest.raises(ConfigError, match="held-out"):
        write_dataset(tmp_path / "b", "reference", ENV, episodes=1, seed=100_005)
    with pytest.raises(ConfigError, match="dataset-id"):
        write_dataset(tmp_path / "c", "reference", ENV, episodes=1, dataset_id="no version!")
    assert not (tmp_path / "a").exists()


def test_dataset_cli_refuses_a_used_directory(dataset_dir, capsys):
    assert dataset_main(["--policy", "uniform", "--env", ENV, "--episodes", "1", "--out", str(dataset_dir),
                         "--no-progress"]) == 2
    assert "not empty" in capsys.readouterr().err


def test_pattern_loss_ignores_the_unused_shares():
    actions = np.array([[-0.8, 0.3, -0.2], [0.0, 0.3, -0.2], [0.8, 0.0, 0.0]], np.float32)
    np.testing.assert_array_equal(loss_weights(actions, "pattern"), [[1, 0, 0], [1, 1, 1], [1, 0, 0]])
    assert loss_weights(actions, "absolute").min() == 1.0
    train_idx, val_idx = split_episodes(np.repeat(np.arange(5), 3), 0.2, 0)
    assert len(val_idx) == 3 and len(np.unique(np.repeat(np.arange(5), 3)[val_idx])) == 1
    assert set(train_idx).isdisjoint(val_idx)


@pytest.mark.slow
def test_supervised_allocator_clones_the_oracle_and_evaluates_as_a_model(dataset_dir, tmp_path):
    """``--timesteps 0``: BC alone. The validation MSE (a held-out episode) ends far below the
    untrained actor's. The saved model, loaded through SB3Policy (plain files, the dataset's
    statistics exactly), reproduces the oracle on its states (the dataset replayed: the same
    contexts): the same on/off pattern on >= 98 % of the steps, and wheel torques within 10 % RMS
    of the oracle's on every episode, the held-out one included (the shares a_1, a_2 weigh by the
    demand they split; a pattern missed at a switch costs up to a full pair's torque). It runs
    through evaluate like any model."""
    out = tmp_path / "bc"
    run = train("td3", ENV, tiny_config(tmp_path), timesteps=0, seed=0, out=out, progress=False,
                init_from=dataset_dir)
    bc = json.loads((out / "training.json").read_text())["init_from"]["bc"]
    assert run.summary["timesteps"] == 0 and bc["validation_episodes"] == 1
    assert bc["validation_mse"] < 0.1 * bc["initial_validation_mse"]
    data = load_dataset(dataset_dir)
    stats = read_stats(out / "model_vecnormalize.json")
    np.testing.assert_array_equal(stats["obs_rms"]["mean"], data.obs.astype(np.float64).mean(axis=0))
    env = replay_env(data.meta)
    policy = SB3Policy(out / "model.zip", env)
    action_type = env.unwrapped.action_type
    for k, seed in enumerate(data.meta["seeds"]):
        env.reset(seed=seed)
        expert, clone, same = [], [], []
        for obs, action in zip(data.obs[data.episode == k], data.actions[data.episode == k], strict=True):
            ctx, pred = env.unwrapped.context, policy.act(obs)
            same.append(pattern_index(float(pred[0])) == pattern_index(float(action[0])))
            expert.append(action_type.torques(action.astype(float), ctx).copy())
            clone.append(action_type.torques(pred.astype(float), ctx).copy())
            env.step(action)
        expert, clone = np.asarray(expert), np.asarray(clone)
        assert np.mean(same) >= 0.98
        assert np.sqrt(np.mean((clone - expert) ** 2)) < 0.1 * np.sqrt(np.mean(expert ** 2))
    summary, _ = evaluate(ENV, str(out / "model.zip"), episodes=1, seed=0,
                          env_kwargs={"safety_layer": "asr"}, record=False)
    assert summary["env_kwargs"]["action_mode"] == "pattern" and summary["episodes"][0]["steps"] > 100


def test_init_from_fine_tunes_td3_from_the_clone(dataset_dir, tmp_path):
    """BC, the replay buffer holding the dataset, the critic warm-up (actor unchanged by it), then
    RL at a tiny budget; training.json records it all."""
    out = tmp_path / "ft"
    train("td3", ENV, tiny_config(tmp_path), timesteps=200, seed=0, out=out, progress=False,
          init_from=dataset_dir)
    summary = json.loads((out / "training.json").read_text())
    warm = summary["init_from"]
    assert summary["finished"] and summary["timesteps"] == 200
    assert warm["dataset_id"] == "hubev/exact_loss-pattern-asr-v0" and warm["episodes"] == 3
    assert warm["replay_buffer_prefill"] == warm["steps"] == len(load_dataset(dataset_dir).obs)
    assert warm["critic_warmup"]["steps"] == 20
    assert yaml.safe_load((out / "config.yaml").read_text())["learning_starts"] == 0
    SB3Policy(out / "model.zip", make_env(ENV, **KWARGS))


def test_init_from_refuses_what_does_not_fit(dataset_dir, tmp_path, capsys):
    cfg = tiny_config(tmp_path)
    with pytest.raises(ConfigError, match="no Minari dataset"):
        train("td3", ENV, cfg, timesteps=0, out=tmp_path / "a", progress=False,
              init_from=tmp_path / "nothing")
    with pytest.raises(ConfigError, match="action_mode 'pattern'.*'nullspace'"):
        train("td3", ENV, cfg, timesteps=0, out=tmp_path / "b", progress=False, init_from=dataset_dir,
              action_mode="nullspace")
    with pytest.raises(ConfigError, match="safety_layer"):
        train("td3", ENV, tiny_config(tmp_path, env_kwargs={"action_mode": "pattern"}), timesteps=0,
              out=tmp_path / "c", progress=False, init_from=dataset_dir)
    with pytest.raises(ConfigError, match=r"observations have shape \(43,\), the training env's \(51,\)"):
        train("td3", ENV, tiny_config(tmp_path, env_kwargs={**KWARGS, "fault_features": True}), timesteps=0,
              out=tmp_path / "d", progress=False, init_from=dataset_dir)
    with pytest.raises(ConfigError, match="--timesteps 0"):
        train("td3", ENV, cfg, timesteps=0, out=tmp_path / "e", progress=False)
    assert train_main(["--algo", "td3", "--env", ENV, "--config", cfg, "--timesteps", "0", "--out",
                       str(tmp_path / "f"), "--init-from", str(tmp_path / "nothing")]) == 2
    assert "no Minari dataset" in capsys.readouterr().err


@pytest.mark.parametrize("algo", ["sac", "ppo"])
def test_sac_mean_and_ppo_gaussian_mean_are_cloned(dataset_dir, tmp_path, algo):
    """SAC's squashed mean and PPO's Gaussian mean are the regressed outputs: the held-out MSE
    falls well below the untrained actor's (a quarter of it, at 15 epochs on [64, 64])."""
    path = tmp_path / f"{algo}.yaml"
    block = {"policy_kwargs": {"net_arch": [64, 64]}, "env_kwargs": KWARGS, "eval_freq": 0, "save_freq": 0,
             "normalize": {"norm_obs": True, "norm_reward": False}, "bc_epochs": 15,
             **({"buffer_size": 1000} if algo == "sac" else {})}
    path.write_text(yaml.safe_dump({"default": block}))
    run = train(algo, ENV, str(path), timesteps=0, out=tmp_path / "run", progress=False,
                init_from=dataset_dir)
    bc = run.summary["init_from"]["bc"]
    assert bc["validation_mse"] < 0.25 * bc["initial_validation_mse"]
