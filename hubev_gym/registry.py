"""The policy registry, in the Gymnasium style: register a name, make a policy, inspect, extend.

    from hubev_gym import make_policy, policy_registry, register_policy

    register_policy("my_split", entry_point="my_pkg.policies:MySplit", kwargs={"rear_share": 0.7})
    policy = make_policy("my_split", env)          # or a Setup, or a ClosedLoop
    policy = make_policy("runs/ppo/model.zip", env)  # a file, through its registered loader
    batched = make_batched_policy("reference", vec_env)  # N copies, one call per step

An entry point is ``"module:attribute"`` (imported when first made) or a callable; it is called as
``entry_point(setup, **kwargs)`` — or ``entry_point(path, setup, **kwargs)`` for a file loader
(``file_pattern``, e.g. ``"*.zip"``) — and must return a policy (:mod:`hubev_gym.policy`): an
object with ``reset()`` and ``allocate(context)`` or ``predict(observation)``. Anything else is
refused when it is made, with the entry point named, not at the first step.

Packages add policies through the entry-point group :data:`ENTRY_POINT_GROUP`: each entry point
names a callable that takes no arguments and calls :func:`register_policy`. HubEV-Gym's own
``baselines`` and ``agents`` register that way (``pyproject.toml``); a third-party package adds,
in its ``pyproject.toml``::

    [project.entry-points."hubev_gym.policies"]
    my_pkg = "my_pkg.registration:register"

The group is read once, the first time the registry is looked at. This module's loader is the
only place in HubEV-Gym that imports by name.
"""

from __future__ import annotations

import dataclasses
import difflib
import fnmatch
import importlib
import importlib.metadata
import numbers
import os
import re
import typing
import warnings
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from types import MappingProxyType
from typing import Any

import gymnasium as gym

from hubev_gym.config import ConfigError, Setup
from hubev_gym.policy import BatchedPolicy, is_policy, is_torque_policy
from hubev_gym.simulation import ClosedLoop

ENTRY_POINT_GROUP = "hubev_gym.policies"
_ENTRY_POINT = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_][\w.]*$")
_NAME = re.compile(r"^[A-Za-z0-9_][\w.\-/]*$")


@dataclasses.dataclass(frozen=True)
class PolicySpec:
    """One registered policy: how to build it and with which default keyword arguments."""

    name: str
    entry_point: str | Callable[..., Any]
    kwargs: Mapping[str, Any] = dataclasses.field(default_factory=dict)
    file_pattern: str | None = None
    description: str = ""

    def load(self) -> Callable[..., Any]:
        """The entry point's callable (imported on first use)."""
        return _load_entry_point(self.entry_point, f"policy {self.name!r}")

    def policy_class(self) -> type | None:
        """The class the entry point builds, without building one: the entry point itself if it is
        a class, else its return annotation if that is a class (None when it says nothing)."""
        factory = self.load()
        if isinstance(factory, type):
            return factory
        try:
            ret = typing.get_type_hints(factory).get("return")
        except Exception:  # noqa: BLE001 - an unresolvable annotation says nothing
            return None
        return ret if isinstance(ret, type) else None


def _load_entry_point(entry_point: str | Callable[..., Any], who: str) -> Callable[..., Any]:
    """The callable of ``entry_point`` (``"module:attribute"``, imported, or a callable); ``who``
    names the owner in the :class:`ConfigError`."""
    if callable(entry_point):
        return entry_point
    module, _, attr = entry_point.partition(":")
    try:
        obj: Any = importlib.import_module(module)
    except ImportError as exc:
        raise ConfigError(f"{who}: cannot import {module!r} of entry point {entry_point!r} ({exc})") from exc
    for part in attr.split("."):
        if not hasattr(obj, part):
            raise ConfigError(f"{who}: entry point {entry_point!r}: {module} has no attribute {attr!r}")
        obj = getattr(obj, part)
    if not callable(obj):
        raise ConfigError(f"{who}: entry point {entry_point!r} is not callable")
    return obj


class _Registry(Mapping[str, PolicySpec]):
    """Name → :class:`PolicySpec`, read-only; the plugins of :data:`ENTRY_POINT_GROUP` are loaded
    on first access."""

    def __init__(self) -> None:
        self._specs: dict[str, PolicySpec] = {}
        self._plugins_loaded = False

    def _ensure_plugins(self) -> None:
        if not self._plugins_loaded:
            self._plugins_loaded = True
            load_plugins()

    def __getitem__(self, name: str) -> PolicySpec:
        self._ensure_plugins()
        return self._specs[name]

    def __iter__(self) -> Iterator[str]:
        self._ensure_plugins()
        return iter(list(self._specs))

    def __len__(self) -> int:
        self._ensure_plugins()
        return len(self._specs)

    def __repr__(self) -> str:
        return f"policy_registry({', '.join(self)})"

    def registered(self, name: str) -> PolicySpec | None:
        """The spec registered under ``name`` so far, or None, without loading the plugins (what
        :func:`register_policy` compares a new registration with)."""
        return self._specs.get(name)

    def store(self, spec: PolicySpec) -> None:
        """Put ``spec`` under ``spec.name``, replacing any spec there, unchecked:
        :func:`register_policy` checks a registration and stores it with this."""
        self._specs[spec.name] = spec

    def remove(self, name: str) -> PolicySpec:
        """Unregister ``name`` and return its spec (KeyError if it is not registered)."""
        return self._specs.pop(name)


policy_registry = _Registry()
"""Every registered policy by name (a read-only mapping of :class:`PolicySpec`)."""


def register_policy(name: str, entry_point: str | Callable[..., Any], kwargs: Mapping[str, Any] | None = None,
                    *, file_pattern: str | None = None, description: str = "",
                    override: bool = False) -> PolicySpec:
    """Register ``name`` → ``entry_point(setup, **kwargs)`` (see the module docstring).

    ``file_pattern`` makes the entry point the loader of files whose name matches it
    (``entry_point(path, setup, **kwargs)``). Registering an existing name again raises
    :class:`ConfigError` unless the spec is identical or ``override`` is true.
    """
    if not isinstance(name, str) or not _NAME.match(name):
        raise ConfigError(f"register_policy: name {name!r} must be a non-empty word "
                          "(letters, digits, _ . - /)")
    if not (callable(entry_point) or (isinstance(entry_point, str) and _ENTRY_POINT.match(entry_point))):
        raise ConfigError(f"register_policy({name!r}): entry_point {entry_point!r} must be "
                          "'module:attribute' or a callable")
    if kwargs is not None and not isinstance(kwargs, Mapping):
        raise ConfigError(f"register_policy({name!r}): kwargs must be a mapping, got {type(kwargs).__name__}")
    spec = PolicySpec(name, entry_point, MappingProxyType(dict(kwargs or {})), file_pattern, description)
    old = policy_registry.registered(name)
    if old is not None and not override and (old.entry_point, dict(old.kwargs), old.file_pattern) != \
            (spec.entry_point, dict(spec.kwargs), spec.file_pattern):
        raise ConfigError(f"policy {name!r} is already registered (entry point {old.entry_point!r}); "
                          "pass override=True to replace it")
    policy_registry.store(spec)
    return spec


def load_plugins() -> None:
    """Run the registration callables of every installed package's :data:`ENTRY_POINT_GROUP`
    entry points (a plugin that fails is reported with a warning and skipped)."""
    for ep in importlib.metadata.entry_points(group=ENTRY_POINT_GROUP):
        try:
            hook = ep.load()
            if callable(hook):
                hook()
        except Exception as exc:  # noqa: BLE001 - one broken plugin must not hide the others
            warnings.warn(f"hubev_gym policy plugin {ep.name!r} ({ep.value}) failed to load: {exc}",
                          RuntimeWarning, stacklevel=2)


def policy_names() -> tuple[str, ...]:
    """Names of the registered policies (file loaders excluded), in registration order."""
    return tuple(n for n, s in policy_registry.items() if s.file_pattern is None)


def find_spec(name_or_path: str | os.PathLike) -> PolicySpec:
    """The spec registered under a name, or the file loader whose pattern matches a path."""
    text = os.fspath(name_or_path)
    if text in policy_registry:
        return policy_registry[text]
    for spec in policy_registry.values():
        if spec.file_pattern and fnmatch.fnmatch(Path(text).name, spec.file_pattern):
            return spec
    close = difflib.get_close_matches(text, policy_names(), n=3)
    hint = f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""
    patterns = sorted({s.file_pattern for s in policy_registry.values() if s.file_pattern})
    files = f", or a file matching {', '.join(patterns)}" if patterns else ""
    if not policy_names():
        hint += (" (no policies are registered: the package's entry points are missing, so hubev-gym "
                 "is not installed — pip install -e . — or import baselines first)")
    raise ConfigError(f"unknown policy {text!r}{hint} (registered: {', '.join(policy_names())}{files})")


def _setup_of(target: Any) -> Setup:
    if isinstance(target, Setup):
        return target
    if isinstance(target, ClosedLoop):
        return target.setup
    if isinstance(target, gym.vector.VectorEnv):
        raise ConfigError(f"make_policy: got a vector env ({type(target).__name__}); a policy keeps "
                          "per-episode state, so make one per sub-env: [make_policy(name, e) for e in "
                          "vec_env.envs], or make_policy(name, setup) with the sub-envs' setup")
    setup = getattr(getattr(target, "unwrapped", None), "setup", None)
    if not isinstance(setup, Setup):
        raise ConfigError(f"make_policy: {type(target).__name__} is not a HubEV env, ClosedLoop or Setup")
    return setup


def make_policy(name_or_path: str | os.PathLike, env_or_setup: Any, **kwargs: Any) -> Any:
    """Build the policy ``name_or_path`` (a registered name or a file) for an env (any wrapper),
    a :class:`~hubev_gym.simulation.ClosedLoop` or a :class:`~hubev_gym.config.scenario.Setup`.

    ``kwargs`` update the registered ones. On an env the policy is attached to it (its action
    space for ``act``); on a closed loop it must be a torque policy. :class:`ConfigError` for an
    unknown name (with close matches), a missing file, or an entry point that does not build a
    policy.
    """
    setup = _setup_of(env_or_setup)
    spec = find_spec(name_or_path)
    factory = spec.load()
    if isinstance(factory, type) and not is_policy(factory):
        raise ConfigError(f"policy {spec.name!r}: entry point {spec.entry_point!r} is the class "
                          f"{factory.__name__}, not an allocation policy (it needs reset() and "
                          "allocate(context) or predict(observation))")
    args: tuple[Any, ...] = (setup,)
    if spec.file_pattern is not None:
        path = Path(name_or_path)
        if not path.is_file():
            raise ConfigError(f"policy {os.fspath(name_or_path)!r}: no such file (a {spec.file_pattern} "
                              f"file, loaded by {spec.name!r})")
        args = (path, setup)
    policy = factory(*args, **{**spec.kwargs, **kwargs})
    if not is_policy(policy):
        raise ConfigError(f"policy {spec.name!r}: entry point {spec.entry_point!r} returned "
                          f"{type(policy).__name__}, not an allocation policy (it needs reset() and "
                          "allocate(context) or predict(observation))")
    if isinstance(env_or_setup, ClosedLoop) and not is_torque_policy(policy):
        raise ConfigError(f"policy {spec.name!r} reads observations (predict); a bare ClosedLoop "
                          "needs a torque policy (allocate(context)): run it on an env")
    attach = getattr(policy, "attach", None)
    if callable(attach) and not isinstance(env_or_setup, Setup):
        attach(env_or_setup)
    return policy


def check_registered_name(name: Any, role: str) -> str:
    """``name`` if it is a registered policy name (not a file loader); :class:`ConfigError`
    otherwise — for a ``"module:attribute"`` string or a file path, which a name from a config or
    a model's sidecar must never make HubEV-Gym import or load."""
    if isinstance(name, str) and name in policy_names():
        return name
    text = repr(name) if len(repr(name)) <= 80 else repr(name)[:77] + "..."
    if isinstance(name, str) and ":" in name:
        why = "a 'module:attribute' path is never imported; pass the object itself in Python"
    elif isinstance(name, str) and any(s.file_pattern and fnmatch.fnmatch(Path(name).name, s.file_pattern)
                                       for s in policy_registry.values()):
        why = "a model file cannot be used here"
    else:
        why = "not a registered policy"
    raise ConfigError(f"{role}: unknown policy {text} ({why}; registered: {', '.join(policy_names())})")


def make_torque_policy(name: str, env_or_setup: Any, role: str = "policy") -> Any:
    """:func:`make_policy` for a role that needs ``allocate(context)`` (a residual base, a
    ``hubev-sim`` allocation); ``role`` names it in the error."""
    try:
        policy = make_policy(name, env_or_setup)
    except ConfigError as exc:
        raise ConfigError(f"{role}: {exc}") from exc
    if not is_torque_policy(policy):
        raise ConfigError(f"{role} {name!r}: needs a torque policy (reset() and allocate(context)), "
                          f"got {type(policy).__name__}")
    return policy


def batched_policy_names() -> tuple[str, ...]:
    """Names of the registered policies whose class has a batched form
    (:attr:`~hubev_gym.policy.AllocationPolicy.batched_form`), in registration order."""
    names = []
    for name in policy_names():
        try:
            cls = policy_registry[name].policy_class()
        except ConfigError:
            continue
        if cls is not None and getattr(cls, "batched_form", None):
            names.append(name)
    return tuple(names)


def _no_batched_form(name: str, why: str) -> ConfigError:
    supported = batched_policy_names()
    close = difflib.get_close_matches(name, supported, n=3)
    hint = f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""
    return ConfigError(f"policy {name!r} has no batched form ({why}){hint} (batched forms: "
                       f"{', '.join(supported) or 'none registered'}; learned policies are not supported: "
                       "call model.predict on the vector env's batched observations)")


def copy_setups(venv: Any) -> list[Setup] | None:
    """The setups of a batched vector env's copies (:class:`~hubev_gym.envs.vector_env.HubEVVectorEnv`:
    a ``VectorEnv`` whose :attr:`envs` are the HubEV envs it steps itself, each with its
    :class:`~hubev_gym.config.scenario.Setup`), or None for any other object (a ``SyncVectorEnv``'s copies
    are wrapped by ``gym.make`` and hand out no setup)."""
    envs = getattr(venv, "envs", None)
    if not isinstance(venv, gym.vector.VectorEnv) or not isinstance(envs, list) or len(envs) != venv.num_envs:
        return None
    setups = [getattr(env, "setup", None) for env in envs]
    return setups if setups and all(isinstance(s, Setup) for s in setups) else None


def make_batched_policy(name: str, target: Any, n: int | None = None, **kwargs: Any) -> BatchedPolicy:
    """The batched form of the registered torque policy ``name`` (:class:`~hubev_gym.policy.BatchedPolicy`):
    N instances built by :func:`make_policy` (``kwargs`` as there), allocated together.

    ``target`` is a :class:`~hubev_gym.envs.vector_env.HubEVVectorEnv` (any wrapper; N is its
    ``num_envs``, copy k's policy is built from copy k's setup, as ``make_policy(name, env)`` for
    each of ``vec_env.envs``, and the batched policy is attached: :meth:`BatchedPolicy.act`
    gives its actions) or a :class:`~hubev_gym.config.scenario.Setup` / single env / closed loop with
    ``n`` copies.
    :class:`ConfigError` for an unknown name (close matches, as :func:`make_policy`) or one
    without a batched form (close matches among those that have one); ``ValueError`` for a bad
    ``n``.
    """
    venv = getattr(target, "unwrapped", target)
    setups = copy_setups(venv)
    if setups is not None:
        if n is not None and n != venv.num_envs:
            raise ValueError(f"make_batched_policy: n = {n} for a vector env of num_envs = {venv.num_envs}")
        n = venv.num_envs
    else:
        if isinstance(venv, gym.vector.VectorEnv):
            raise ConfigError(f"make_batched_policy: {type(venv).__name__} has no batched context; use "
                              "HubEVVectorEnv (gym.make_vec(id, num_envs=N, vectorization_mode="
                              "'vector_entry_point'))")
        if isinstance(n, bool) or not isinstance(n, numbers.Integral) or n < 1:
            raise ValueError(f"make_batched_policy: n = {n!r}: the number of copies, an integer >= 1 "
                             "(or pass the HubEVVectorEnv itself)")
        n = int(n)
        setups = [_setup_of(target)] * n
        venv = None
    spec = find_spec(name)
    if spec.file_pattern is not None:
        raise _no_batched_form(os.fspath(name), f"a model file, loaded by {spec.name!r}")
    first = make_policy(name, setups[0], **kwargs)
    form = getattr(type(first), "batched_form", None)
    if not form:
        raise _no_batched_form(name, f"it builds a {type(first).__name__}, which declares none")
    policies = [first] + [make_policy(name, setup, **kwargs) for setup in setups[1:]]
    batched_class = _load_entry_point(form, f"batched form of policy {name!r}")
    batched = batched_class(policies)
    if not isinstance(batched, BatchedPolicy):
        raise ConfigError(f"policy {name!r}: batched form {form!r} built {type(batched).__name__}, not a "
                          "BatchedPolicy")
    if venv is not None:
        batched.attach(venv)
    return batched
