"""The shipped pretrained agents load and run one full episode (not a benchmark of their score)."""

from __future__ import annotations

import json
import math

import pytest

pytest.importorskip("stable_baselines3")

from agents import pretrained_dir  # noqa: E402
from agents.sb3_policy import SB3Policy  # noqa: E402
from hubev_gym.tools.evaluation import evaluate  # noqa: E402

PRETRAINED = pretrained_dir()
MODELS = sorted(PRETRAINED.glob("*/seed*/model.zip"))
CONFIGS = sorted({m.parent.parent.name for m in MODELS})


def test_every_shipped_configuration_has_three_training_seeds():
    """Issue 12: every shipped learned configuration is trained on >= 3 seeds (seed<S>/ each)."""
    assert len(CONFIGS) >= 3
    for config in CONFIGS:
        seeds = sorted(p.parent.name for p in (PRETRAINED / config).glob("seed*/model.zip"))
        assert len(seeds) >= 3, f"{config}: {seeds}"
        trained = {json.loads((PRETRAINED / config / s / "training.json").read_text())["seed"]
                   for s in seeds}
        assert len(trained) == len(seeds), f"{config}: the seed directories hold runs of seeds {trained}"
    algos = {SB3Policy(m).algorithm for m in MODELS}
    assert {"TD3", "PPO"} <= algos, f"shipped: {[str(m) for m in MODELS]}"


@pytest.mark.parametrize("model", MODELS, ids=[f"{m.parent.parent.name}/{m.parent.name}" for m in MODELS])
def test_pretrained_model_runs_a_full_episode(model):
    for name in ("model_vecnormalize.json", "model_env.json", "training.json"):
        assert (model.parent / name).is_file(), name
    command = json.loads((model.parent / "training.json").read_text())["command"]
    assert command.startswith("hubev-train ")
    summary, episodes = evaluate("HubEV-DLC-HighMu-v0", str(model), record=False)
    ep = episodes[0]
    assert ep.steps > 100
    assert ep.metrics["termination_reason"] in ("completed", "time_limit", "spin_out", "off_road", "boundary")
    assert all(math.isfinite(ep.metrics[k]) for k in ("motor_loss_kj", "max_abs_yaw_rate_error"))
