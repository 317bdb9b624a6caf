"""A saved Stable-Baselines3 model as a HubEV policy (``hubev-eval --policy path/to/model.zip``).

Registered as the loader of ``*.zip`` files (:func:`register`, through the ``hubev_gym.policies``
entry point): ``hubev_gym.make_policy("runs/ppo/model.zip", env)``.

**Nothing is unpickled** (:mod:`agents.model_files`): the algorithm and the network come from the
zip's plain-JSON description (or the plain parts of its ``data`` JSON), the weights from
``policy.pth`` read with ``torch.load(weights_only=True)``; the pickled entries of ``data`` are
never decoded. If ``<stem>_vecnormalize.json`` lies next to the model (what ``hubev-train``
writes), observations are normalised with it exactly as in training; no other file is read (no
``vecnormalize.pkl`` the user did not name). A model that cannot be loaded that way (a policy
class or ``policy_kwargs`` that only its pickle describes) or whose statistics exist only as
SB3's pickle ``<stem>_vecnormalize.pkl`` is refused with one line naming the file and
``--trust-pickle``; ``trust_pickle=True`` loads it with SB3 (unpickling) and prints a warning on
stderr. Loading needs the ``rl`` extra (:func:`agents.extras.require_rl`: without it, one line
naming the extra).

Deterministic actions of the plain MLP policies (PPO, A2C, SAC, TD3, DDPG; ReLU, Tanh, ELU or
LeakyReLU) are computed by one fixed-order compiled kernel (:mod:`agents.fast_mlp`: the weights
copied out once, the observation normaliser in the same call, the same bits on every x86-64 CPU),
equal to SB3's ``predict(deterministic=True)`` to float32 round-off and 4-7x faster for one
observation (``hubev-bench-policy``: SB3's per-call
overhead, not the network, costs ~0.15-0.4 ms); ``inference="torch"`` keeps SB3's ``predict``,
which any other network (gSDE, a custom activation or extractor, a CNN) and stochastic actions
always use. The attribute
``inference`` says which path ``act`` takes (``"numpy"`` or ``"torch"``), ``inference_note`` why
not NumPy. For SB3's ``predict`` torch is set to one thread (``torch_threads``): for one
observation through a small MLP that is the fastest on a loaded CPU (0.4 ms per step here against
2.7 ms with two threads while other processes train), and it keeps the leaderboard's compute-time
column comparable; the compiled kernel runs on one thread and calls no BLAS.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from agents.extras import require_rl
from agents.model_files import (
    ALGORITHMS,
    ObsNormalizer,
    UnsafeModelError,
    check_zip_file,
    legacy_stats_path,
    needs_trust,
    read_description,
    read_stats,
    stats_path,
    unpickle_vecnormalize,
    warn_unpickling,
)

if TYPE_CHECKING:
    from agents.fast_mlp import NumpyActor

__all__ = ["ALGORITHMS", "INFERENCE", "SB3Policy", "algorithm_of", "register", "stats_path"]

INFERENCE = ("auto", "numpy", "torch")  # auto: numpy where the network allows it, else torch


def algorithm_of(path: Path) -> str:
    """The SB3 algorithm name a saved model was trained with (read from its plain JSON)."""
    return read_description(Path(path))["algorithm"]


def _unpickled_algorithm(path: Path) -> str:
    """The algorithm from the unpickled policy class (only for a model the user trusts)."""
    from stable_baselines3.common.save_util import load_from_zip_file

    check_zip_file(path)  # SB3 reads every entry whole
    data, _, _ = load_from_zip_file(path, device="cpu", load_data=True)
    module = getattr(data.get("policy_class"), "__module__", "")
    if module.endswith("sac.policies"):
        return "SAC"
    if module.endswith("td3.policies"):  # DDPG trains TD3's policy with one critic, no delay
        return "DDPG" if data.get("policy_delay") == 1 and data.get("target_noise_clip") == 0.0 else "TD3"
    if module.endswith("common.policies"):  # on-policy actor-critic: PPO has a clip range
        return "PPO" if "clip_range" in data else "A2C"
    raise ValueError(f"{path}: cannot tell the SB3 algorithm (policy class module {module!r}); "
                     f"pass algorithm= one of {ALGORITHMS}")


class _SafeModel:
    """What :class:`SB3Policy` needs of an SB3 model (spaces, ``predict``), around a policy
    network built without unpickling."""

    def __init__(self, policy: Any):
        self.policy = policy
        self.observation_space = policy.observation_space
        self.action_space = policy.action_space

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool = False) -> tuple[np.ndarray, Any]:
        return self.policy.predict(observation, state, episode_start, deterministic)


class SB3Policy:
    """``act(obs, info)`` / ``predict(obs)`` of a saved SB3 model, deterministic by default.

    Parameters
    ----------
    path:
        The model file (``.zip``).
    setup_or_env:
        The setup it is made for (unused: a model reads observations), or an env to check the
        model's observation and action shapes against (:meth:`attach`).
    inference:
        ``"auto"`` (NumPy for a supported network, else torch), ``"numpy"`` (ValueError naming
        what is not supported) or ``"torch"`` (SB3's ``predict``).
    """

    def __init__(self, path: str | Path, setup_or_env: Any = None, deterministic: bool = True,
                 algorithm: str | None = None, torch_threads: int | None = 1, trust_pickle: bool = False,
                 inference: str = "auto"):
        require_rl(f"loading the SB3 model {path}")
        import torch

        if torch_threads is not None:  # one sample through a small MLP: extra threads only contend
            torch.set_num_threads(torch_threads)
        self.path = Path(path)
        if not self.path.is_file():
            raise ValueError(f"{self.path}: no such model file")
        if algorithm is not None and algorithm not in ALGORITHMS:
            raise ValueError(f"algorithm {algorithm!r}: one of {ALGORITHMS}")
        if inference not in INFERENCE:
            raise ValueError(f"inference {inference!r}: one of {INFERENCE}")
        self.name = f"{self.path.parent.name}/{self.path.stem}"
        self.trust_pickle = bool(trust_pickle)
        env = setup_or_env if hasattr(setup_or_env, "observation_space") else None
        self.model = self._load_model(algorithm, env)
        self.deterministic = deterministic
        self.normalizer = self._load_normalizer()
        self._actor, self._why_torch = self._numpy_actor(inference)
        self.diagnostics: dict = {}
        if env is not None:
            self.attach(env)

    def _load_model(self, algorithm: str | None, env: Any) -> Any:
        """The network without unpickling; with ``trust_pickle``, SB3's ``load`` where that fails."""
        from agents.model_files import build_policy

        try:
            desc = read_description(self.path)
        except UnsafeModelError:
            if not self.trust_pickle:
                raise
            return self._unpickle_model(algorithm)
        if algorithm is not None and algorithm != desc["algorithm"]:
            raise ValueError(f"{self.path}: a {desc['algorithm']} model, not {algorithm}")
        self.algorithm = desc["algorithm"]
        obs_space = action_space = None
        if env is not None and self._shapes_fit(desc, env):  # the env's spaces (the bounds it acts in)
            obs_space, action_space = env.observation_space, env.action_space
        return _SafeModel(build_policy(self.path, desc, obs_space, action_space))

    def _numpy_actor(self, inference: str) -> tuple[Any, str]:
        """(the NumPy actor or None, why not NumPy: "" when it is used)."""
        from agents.fast_mlp import UnsupportedNetwork, numpy_actor

        if inference == "torch":
            return None, "inference='torch' asked for"
        try:
            return numpy_actor(self.model.policy, self.normalizer), ""
        except UnsupportedNetwork as exc:
            if inference == "numpy":
                raise ValueError(f"{self.path}: no NumPy inference for this network: {exc}") from exc
            return None, str(exc)

    @property
    def numpy_actor(self) -> NumpyActor | None:
        """The compiled NumPy actor (:class:`agents.fast_mlp.NumpyActor`) that :meth:`act` uses for
        deterministic actions; None when the network runs on torch only."""
        return self._actor

    @property
    def inference(self) -> str:
        """The path :meth:`act` takes: ``"numpy"`` (:mod:`agents.fast_mlp`) or ``"torch"``."""
        if self._actor is None:
            return "torch"
        return "numpy" if self.deterministic else "torch"

    @property
    def inference_note(self) -> str:
        """Why :attr:`inference` is torch (``""`` when it is NumPy)."""
        if self._actor is None:
            return self._why_torch
        return "" if self.deterministic else "stochastic actions (deterministic=False)"

    @staticmethod
    def _shapes_fit(desc: dict, env: Any) -> bool:
        """Whether the env's spaces have the described shapes (if not, :meth:`attach` says so)."""
        return all(desc.get(k) is None or tuple(desc[k]["shape"]) == getattr(env, k).shape
                   for k in ("observation_space", "action_space"))

    def _unpickle_model(self, algorithm: str | None) -> Any:
        import stable_baselines3 as sb3

        check_zip_file(self.path)
        warn_unpickling(self.path)
        self.algorithm = algorithm or _unpickled_algorithm(self.path)
        return getattr(sb3, self.algorithm).load(self.path, device="cpu")

    def _load_normalizer(self) -> Any:
        """``<stem>_vecnormalize.json``; else the old pickle ``<stem>_vecnormalize.pkl`` (only with
        ``trust_pickle``); else none."""
        stats, legacy = stats_path(self.path), legacy_stats_path(self.path)
        if stats.is_file():
            normalizer = ObsNormalizer(read_stats(stats))
            shape, ours = normalizer.mean.shape, self.model.observation_space.shape
            if shape != ours:
                raise ValueError(f"{stats}: obs_rms of shape {shape} for a model of observation shape {ours}")
            return normalizer
        if not legacy.is_file():
            return None
        if not self.trust_pickle:
            raise needs_trust(legacy, "observation statistics only as a pickle (convert them to "
                              f"{stats.name} with agents.model_files.convert_model)")
        normalizer = unpickle_vecnormalize(legacy)
        normalizer.training = False
        return normalizer

    def attach(self, env: Any) -> None:
        """Check that ``env``'s observation and action shapes are the model's (ValueError if not)."""
        if not hasattr(env, "observation_space"):
            return
        if env.observation_space.shape != self.model.observation_space.shape:
            builder = getattr(env.unwrapped, "obs_builder", None)
            hint = ""
            if builder is not None and builder.fault_features:
                hint = (" (a motor-fault env adds the announced torque bounds; env option "
                        "fault_features=False runs a model trained without them, blind to the announcement)")
            raise ValueError(f"{self.path}: model observation shape {self.model.observation_space.shape} "
                             f"does not match the env's {env.observation_space.shape}{hint}")
        if env.action_space.shape != self.model.action_space.shape:
            raise ValueError(f"{self.path}: model action shape {self.model.action_space.shape} does not "
                             f"match the env's {env.action_space.shape} (action_mode?)")

    def reset(self) -> None:
        """Start of an episode (the MLP policies trained here keep no state)."""

    def predict(self, observation: np.ndarray, state: Any = None, episode_start: Any = None,
                deterministic: bool | None = None) -> tuple[np.ndarray, Any]:
        det = self.deterministic if deterministic is None else deterministic
        if det and self._actor is not None:  # normaliser + network, the compiled kernel
            return self._actor(observation), state
        obs = observation
        if self.normalizer is not None:
            obs = self.normalizer.normalize_obs(np.asarray(observation, np.float32))
        return self.model.predict(obs, state=state, episode_start=episode_start, deterministic=det)

    def act(self, observation: np.ndarray, info: dict | None = None) -> np.ndarray:
        return self.predict(observation)[0]


def register() -> None:
    """Register :class:`SB3Policy` as the loader of ``*.zip`` model files (no torch import)."""
    from hubev_gym.registry import register_policy

    register_policy("sb3", "agents.sb3_policy:SB3Policy", file_pattern="*.zip",
                    description="a saved Stable-Baselines3 model (needs the rl extra)")
