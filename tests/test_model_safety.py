"""Model files cannot run code: a payload in an SB3 zip's ``data`` JSON, in ``policy.pth``, in a
``*_vecnormalize.pkl`` or in a ``vecnormalize.pkl`` nobody named does not run without
``--trust-pickle``; with it, a warning; the shipped agents evaluate as before; a residual base is a
registered name, never a module path (env kwarg or sidecar)."""

from __future__ import annotations

import base64
import functools
import json
import pickle
import shutil
import zipfile
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from agents import pretrained_dir  # noqa: E402
from agents.model_files import (  # noqa: E402
    DESCRIPTION_ENTRY,
    UnsafeModelError,
    read_description,
)
from agents.sb3_policy import SB3Policy  # noqa: E402
from hubev_gym.cli.evaluate import main as eval_main  # noqa: E402
from hubev_gym.cli.leaderboard import main as leaderboard_main  # noqa: E402
from hubev_gym.cli.report import main as report_main  # noqa: E402
from hubev_gym.config import ConfigError  # noqa: E402
from hubev_gym.tools.evaluation import evaluate, policy_env_kwargs  # noqa: E402

ENV = "HubEV-DLC-HighMu-v0"
AGENT = "ppo_axle_split/seed0"
SHIPPED = sorted(str(p.relative_to(pretrained_dir()).parent)
                 for p in pretrained_dir().glob("*/seed*/model.zip"))
# SB3's own predict: bit-identical to SB3's load (the NumPy path, tests/test_fast_mlp.py, is
# equal to float32 round-off only)
TORCH = {"inference": "torch"}


@functools.cache
def shipped_episode(name: str = AGENT) -> tuple[int, float]:
    """(steps, battery kJ) of one HighMu episode of the shipped, unmodified agent ``name``."""
    summary, _ = evaluate(ENV, str(pretrained_dir() / name / "model.zip"), record=False, policy_kwargs=TORCH)
    return summary["episodes"][0]["steps"], summary["episodes"][0]["battery_energy_kj"]


class Payload:
    """Unpickling it writes ``marker`` and returns ``value`` (by default None)."""

    def __init__(self, marker: Path, value: bytes | None = None):
        self.marker, self.value = str(marker), value

    def __reduce__(self):
        tail = "None" if self.value is None else f"__import__('pickle').loads({self.value!r})"
        return (eval, (f"(__import__('pathlib').Path({self.marker!r}).write_text('ran'), {tail})[1]",))


def _serialized(payload: Payload) -> str:
    return base64.b64encode(pickle.dumps(payload)).decode()


def _copy_agent(tmp_path: Path, name: str = AGENT) -> Path:
    """The shipped agent's model, its sidecars, in ``tmp_path/<name>``; returns the model path."""
    src = pretrained_dir() / name
    dst = tmp_path / name
    dst.mkdir(parents=True)
    for f in ("model.zip", "model_env.json", "model_vecnormalize.json"):
        shutil.copy(src / f, dst / f)
    return dst / "model.zip"


def _rewrite_zip(path: Path, edit_data=None, drop=(), replace: dict | None = None) -> None:
    """Rewrite the zip: ``edit_data(dict)`` on its data JSON, entries dropped or replaced."""
    with zipfile.ZipFile(path) as src:
        entries = {n: src.read(n) for n in src.namelist() if n not in drop}
    if edit_data is not None:
        data = json.loads(entries["data"])
        edit_data(data)
        entries["data"] = json.dumps(data).encode()
    entries.update(replace or {})
    with zipfile.ZipFile(path, "w") as dst:
        for name, blob in entries.items():
            dst.writestr(name, blob)


def _poison_every_pickle(marker: Path):
    def edit(data: dict) -> None:
        for value in data.values():
            if isinstance(value, dict) and ":serialized:" in value:
                value[":serialized:"] = _serialized(Payload(marker))
    return edit


def _eval(model: Path, tmp_path: Path, *extra: str) -> int:
    return eval_main(["--env", ENV, "--policy", str(model), "--no-progress", *extra])


# --------------------------------------------------------------- 1. the SB3 zip's data JSON
@pytest.mark.parametrize("described", [True, False], ids=["with-description", "data-json-only"])
def test_a_payload_in_the_data_json_never_runs(tmp_path, capsys, described):
    """Every pickled entry of ``data`` replaced by a payload: the model still loads (from its
    description, or the plain parts of ``data``) and evaluates like the shipped one; the payload
    never runs, with or without --trust-pickle (nothing needs unpickling)."""
    model, marker = _copy_agent(tmp_path), tmp_path / "marker"
    _rewrite_zip(model, _poison_every_pickle(marker), drop=() if described else (DESCRIPTION_ENTRY,))
    summary, _ = evaluate(ENV, str(model), record=False, policy_kwargs=TORCH)
    assert not marker.exists()
    steps, energy = shipped_episode()
    assert (summary["episodes"][0]["steps"], summary["episodes"][0]["battery_energy_kj"]) == (steps, energy)
    assert _eval(model, tmp_path, "--trust-pickle") == 0
    assert not marker.exists()
    assert "unpickling" not in capsys.readouterr().err


def test_a_zip_that_needs_its_pickles_is_refused_without_the_flag(tmp_path, capsys):
    """No description and a policy class only its pickle names: refused in one line naming the
    file and the flag; with --trust-pickle it is unpickled (the payload runs: the user trusted
    it) after a warning on stderr."""
    model, marker = _copy_agent(tmp_path), tmp_path / "marker"

    def edit(data: dict) -> None:
        data["policy_class"]["__module__"] = "my_plugin.policies"  # not one SB3's MLP policies
        data["ep_info_buffer"][":serialized:"] = _serialized(Payload(marker))
    _rewrite_zip(model, edit, drop=(DESCRIPTION_ENTRY,))
    with pytest.raises(UnsafeModelError, match="--trust-pickle"):
        SB3Policy(model)
    assert _eval(model, tmp_path) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(model) in err and "--trust-pickle" in err
    assert not marker.exists()
    assert _eval(model, tmp_path, "--trust-pickle") == 0
    assert "warning: unpickling" in capsys.readouterr().err
    assert marker.exists()


def test_policy_pth_is_read_as_tensors_only(tmp_path):
    """A payload pickled into policy.pth is refused by ``torch.load(weights_only=True)``."""
    import io

    import torch

    model, marker = _copy_agent(tmp_path), tmp_path / "marker"
    buf = io.BytesIO()
    torch.save({"weights": Payload(marker)}, buf)
    _rewrite_zip(model, replace={"policy.pth": buf.getvalue()})
    with pytest.raises(ValueError, match="policy.pth holds more than tensors"):
        SB3Policy(model, gym.make(ENV, action_mode="axle_split"))
    assert not marker.exists()


# --------------------------------------------------------------- 2. <stem>_vecnormalize.pkl
def test_a_pickled_vecnormalize_needs_the_flag(tmp_path, capsys):
    """Statistics only in the old pickle: refused without the flag (one line naming the file and
    the flag, the payload not run), for every command; unpickled with a warning with it."""
    model, marker = _copy_agent(tmp_path), tmp_path / "marker"
    stats = model.with_name("model_vecnormalize.json")
    stats.unlink()
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from agents.model_files import read_stats, vecnormalize_from_stats

    venv = DummyVecEnv([lambda: gym.make(ENV, action_mode="axle_split")])
    genuine = vecnormalize_from_stats(read_stats(pretrained_dir() / AGENT / "model_vecnormalize.json"), venv)
    assert isinstance(genuine, VecNormalize)  # pickled as VecNormalize.save pickles it
    legacy = model.with_name("model_vecnormalize.pkl")
    legacy.write_bytes(pickle.dumps(Payload(marker, pickle.dumps(genuine))))

    assert _eval(model, tmp_path) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and str(legacy) in err and "--trust-pickle" in err
    assert leaderboard_main(["--policies", str(model), "--envs", ENV, "--episodes", "1",
                             "--out", str(tmp_path / "lb")]) == 2
    assert report_main(["--env", ENV, "--policies", str(model), "--out", str(tmp_path / "rep")]) == 2
    assert "--trust-pickle" in capsys.readouterr().err
    assert not marker.exists()

    summary, _ = evaluate(ENV, str(model), record=False, trust_pickle=True, policy_kwargs=TORCH)
    assert f"warning: unpickling {legacy}" in capsys.readouterr().err
    assert marker.exists()
    steps, energy = shipped_episode()  # the same statistics: the same episode
    assert (summary["episodes"][0]["steps"], summary["episodes"][0]["battery_energy_kj"]) == (steps, energy)


# --------------------------------------------------------------- 3. a vecnormalize.pkl nobody named
@pytest.mark.parametrize("trust", [False, True])
def test_a_vecnormalize_pkl_the_user_never_named_is_not_read(tmp_path, capsys, trust):
    model, marker = _copy_agent(tmp_path), tmp_path / "marker"
    (model.parent / "vecnormalize.pkl").write_bytes(pickle.dumps(Payload(marker)))
    assert _eval(model, tmp_path, *(["--trust-pickle"] if trust else [])) == 0
    assert not marker.exists()
    assert "unpickling" not in capsys.readouterr().err


# --------------------------------------------------------------- nothing is unpickled at all
def test_loading_a_shipped_agent_unpickles_nothing(monkeypatch):
    """With pickle's and cloudpickle's load / loads replaced by a tripwire, and
    torch.load accepting only weights_only=True, every shipped agent loads and acts (the env is
    made and reset before: numba's cache index is a pickle of its own)."""
    import cloudpickle
    import torch

    def tripwire(*args, **kwargs):
        raise AssertionError("unpickled")

    real_load = torch.load

    def weights_only_load(*args, **kwargs):
        assert kwargs.get("weights_only") is True
        return real_load(*args, **kwargs)

    for name in SHIPPED:
        model = pretrained_dir() / name / "model.zip"
        env = gym.make(ENV, **policy_env_kwargs(str(model)))
        obs, _ = env.reset(seed=0)
        with monkeypatch.context() as m:
            for module in (pickle, cloudpickle):
                m.setattr(module, "loads", tripwire)
                m.setattr(module, "load", tripwire)
            m.setattr(torch, "load", weights_only_load)
            policy = SB3Policy(model, env)
            action = policy.act(obs)
        assert np.all(np.isfinite(action))


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_agents_act_as_sb3s_own_load(name):
    """Every shipped agent, loaded without unpickling, acts exactly as SB3's own (unpickling)
    load of the same zip with the same statistics."""
    import stable_baselines3 as sb3

    model = pretrained_dir() / name / "model.zip"
    policy = SB3Policy(model, gym.make(ENV, **policy_env_kwargs(str(model))), **TORCH)
    reference = getattr(sb3, policy.algorithm).load(model, device="cpu")  # trusted: the shipped file
    env = gym.make("HubEV-Random-v0", **policy_env_kwargs(str(model)))
    obs, _ = env.reset(seed=100_000)
    for _ in range(50):
        expected, _ = reference.predict(policy.normalizer.normalize_obs(obs), deterministic=True)
        np.testing.assert_array_equal(policy.act(obs), expected)
        obs, *_ = env.step(env.action_space.sample())
    assert read_description(model)["algorithm"] == policy.algorithm


# --------------------------------------------------------------- residual_base: names only
def test_residual_base_is_a_registered_name_never_a_module():
    for base in ("os:system", "builtins:print", "hubev_gym.registry:make_policy"):
        with pytest.raises(ConfigError, match="module:attribute.*never imported"):
            gym.make(ENV, action_mode="residual", residual_base=base)
    with pytest.raises(ConfigError, match="model file cannot be used"):
        gym.make(ENV, action_mode="residual", residual_base="agents/pretrained/x/seed0/model.zip")
    gym.make(ENV, action_mode="residual", residual_base="reference").close()  # names stay allowed
    gym.make(ENV, action_mode="residual", residual_base=lambda ctx: np.zeros(4)).close()  # callables too


@pytest.mark.parametrize("sidecar, match", [
    ({"action_mode": "residual", "residual_base": "os:system"}, "never imported"),
    ({"action_mode": "residual", "residual_base": "x/model.zip"}, "model file"),
    ({"action_mode": "residual", "residual_base": {"a": 1}}, "must be a string"),
    ({"action_mode": "axle_split", "scenario": "/etc/passwd"}, "not an action-interface option"),
    ({"action_mode": "residual", "residual_range": "0.1"}, "must be a number"),
])
def test_the_sidecar_names_only_registered_policies(tmp_path, capsys, sidecar, match):
    model, marker = _copy_agent(tmp_path), tmp_path / "marker"
    model.with_name("model_env.json").write_text(json.dumps(sidecar))
    with pytest.raises(ValueError, match=match):
        policy_env_kwargs(str(model))
    assert _eval(model, tmp_path) == 2
    err = capsys.readouterr().err
    assert "model_env.json" in err and not marker.exists()
