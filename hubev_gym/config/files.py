"""Config files: the folder in use (the shipped configs or ``$HUBEV_CONFIG_DIR``), the names
of each kind, YAML read safely (no aliases, bounded size, cached), and the loaders of
vehicle, controller and scenario files."""

from __future__ import annotations

import copy
import dataclasses
import importlib.resources
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from hubev_gym.config.controller import ControllerParams
from hubev_gym.config.errors import ConfigError, short
from hubev_gym.config.fields import build, check_overrides, merge
from hubev_gym.config.limits import MAX_YAML_BYTES, MAX_YAML_DEPTH
from hubev_gym.config.scenario import ScenarioParams, Setup
from hubev_gym.config.vehicle import VehicleParams

if TYPE_CHECKING:
    from importlib.resources.abc import Traversable


CONFIG_ENV = "HUBEV_CONFIG_DIR"
"""Environment variable naming a folder that replaces the shipped configs (same layout)."""
CONFIG_KINDS = ("vehicles", "controllers", "scenarios", "agents", "suites")
"""The sub-folders of a config folder, one per kind of file (``agents``: ``hubev-train``'s; ``suites``:
``hubev-leaderboard --suite``'s)."""
CONFIG_PACKAGE = "hubev_gym.configs"
"""The resource package of the shipped configs: pyproject.toml maps the top-level ``configs/``
folder to it, so a wheel carries it and an editable install reads the checkout's files."""


def config_dir() -> Path | Traversable:
    """The config folder in use: ``$HUBEV_CONFIG_DIR`` if set, else the shipped configs.

    The shipped configs are the resource package :data:`CONFIG_PACKAGE`, read with
    :mod:`importlib.resources` (a real directory for a wheel or an editable install). A source
    checkout put on ``sys.path`` without installing it (or an editable install made before the
    package mapping existed) cannot import that package; it reads the checkout's ``configs/``, the
    same files. The environment variable is read at every call (no state to reset).
    """
    override = os.environ.get(CONFIG_ENV)
    if override:
        path = Path(override).expanduser().absolute()
        if not path.is_dir():
            raise ConfigError(f"${CONFIG_ENV} = {override!r}: {path} is not a directory "
                              f"(it must hold the folders {', '.join(f'{k}/' for k in CONFIG_KINDS)})")
        return path
    try:
        return importlib.resources.files(CONFIG_PACKAGE)
    except ModuleNotFoundError:
        checkout = Path(__file__).resolve().parents[2]
        if (checkout / "pyproject.toml").is_file() and (checkout / "configs" / "__init__.py").is_file():
            return checkout / "configs"
        raise ConfigError(f"the shipped configs (package {CONFIG_PACKAGE}) are not installed: "
                          f"reinstall hubev-gym, or set ${CONFIG_ENV}") from None


def _kind_dir(kind: str) -> Path | Traversable:
    if kind not in CONFIG_KINDS:
        raise ValueError(f"unknown config kind {kind!r} (one of {', '.join(CONFIG_KINDS)})")
    folder = config_dir() / kind
    if not folder.is_dir():
        if os.environ.get(CONFIG_ENV):
            raise ConfigError(f"${CONFIG_ENV} = {os.environ[CONFIG_ENV]!r}: no folder {folder} (the "
                              f"override replaces the shipped configs and needs their layout: "
                              f"{', '.join(f'{k}/' for k in CONFIG_KINDS)})")
        raise ConfigError(f"{folder}: the shipped {kind} configs are missing (a broken install?)")
    return folder


def config_names(kind: str) -> list[str]:
    """Sorted names of the ``kind`` files in :func:`config_dir` (``config_names("scenarios")``)."""
    return sorted(p.name[:-len(".yaml")] for p in _kind_dir(kind).iterdir()
                  if p.name.endswith(".yaml") and p.is_file())


def config_file(kind: str, name: str) -> Path | Traversable:
    """``<config_dir()>/<kind>/<name>.yaml`` (it need not exist)."""
    return _kind_dir(kind) / f"{name}.yaml"


def _resolve(kind: str, name_or_path: str | Path) -> Path | Traversable:
    """The file of a config name or path; ConfigError naming the kind (``scenario '...'``) when
    there is none, also for a name the file system refuses (too long, a NUL byte)."""
    what = kind[:-1]
    try:
        p = Path(name_or_path)
        if p.suffix in (".yaml", ".yml"):
            if not p.is_file():
                raise ConfigError(f"{what} {short(str(p))}: no such file")
            return p
        candidate = config_file(kind, str(name_or_path))
        found = candidate.is_file()
    except (OSError, ValueError) as exc:
        if isinstance(exc, ConfigError):
            raise
        raise ConfigError(f"{what} {short(str(name_or_path))}: not a usable file name "
                          f"({type(exc).__name__}: {short(str(exc))})") from None
    if not found:
        raise ConfigError(f"unknown {what} {short(name_or_path)} "
                          f"(known: {', '.join(config_names(kind))})")
    return candidate


_YAML_CACHE: dict[Path, tuple[int, int, dict]] = {}


class _Refused(yaml.YAMLError):
    """A file the loader refuses (too deep, a duplicate key); its message follows the file name."""


_COLLECTION_START = (yaml.MappingStartEvent, yaml.SequenceStartEvent)
_COLLECTION_END = (yaml.MappingEndEvent, yaml.SequenceEndEvent)


class _NoAliasLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` that refuses aliases (``*name``): a config file has no use for them, and
    nested aliases expand exponentially (an "alias bomb" of a few lines is gigabytes of data);
    collections nested deeper than :data:`~hubev_gym.config.limits.MAX_YAML_DEPTH` (the composer
    recurses per level: a kilobyte of ``[[[...`` would exhaust Python's stack); and a key given twice
    in one mapping (YAML forbids it; PyYAML would keep the last value silently)."""

    def __init__(self, stream: Any):
        super().__init__(stream)
        self.depth = 0

    def compose_node(self, parent: Any, index: Any) -> Any:
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise yaml.composer.ComposerError(
                None, None, f"found the alias *{short(event.anchor)[1:-1]}: aliases (and anchors) "
                "are not accepted in config files, write the value out", event.start_mark)
        if not self.check_event(*_COLLECTION_START):
            return super().compose_node(parent, index)
        self.depth += 1
        if self.depth > MAX_YAML_DEPTH:
            line = self.peek_event().start_mark.line + 1
            raise _Refused(f"mappings and lists nested {self._deepest()} levels deep, at most "
                           f"{MAX_YAML_DEPTH} in a config file (level {self.depth} opens on line {line})")
        try:
            return super().compose_node(parent, index)
        finally:
            self.depth -= 1

    def _deepest(self) -> int:
        """The deepest nesting of the rest of the stream, the events read one by one (no recursion);
        as deep as read where the rest is not valid YAML."""
        depth = deepest = self.depth - 1
        try:
            while not self.check_event(yaml.StreamEndEvent):
                event = self.get_event()
                if isinstance(event, _COLLECTION_START):
                    depth += 1
                    deepest = max(deepest, depth)
                elif isinstance(event, _COLLECTION_END):
                    depth -= 1
        except yaml.YAMLError:
            pass
        return deepest

    def construct_mapping(self, node: Any, deep: bool = False) -> Any:
        if isinstance(node, yaml.MappingNode):
            seen: dict[Any, int] = {}
            for key_node, _ in node.value:
                if not isinstance(key_node, yaml.ScalarNode) or key_node.tag == "tag:yaml.org,2002:merge":
                    continue
                key, line = self.construct_object(key_node), key_node.start_mark.line + 1
                try:
                    first = seen.get(key)
                except TypeError:  # unhashable: the constructor's own error follows
                    continue
                if first is not None:
                    raise _Refused(f"duplicate key {short(key)} (lines {first} and {line}): a key may "
                                   "appear once in a mapping")
                seen[key] = line
        return super().construct_mapping(node, deep=deep)


def parse_yaml(text: str, where: str) -> Any:
    """``text`` parsed as YAML by the safe loader without aliases (:class:`_NoAliasLoader`), at most
    :data:`~hubev_gym.config.limits.MAX_YAML_BYTES` long and
    :data:`~hubev_gym.config.limits.MAX_YAML_DEPTH` deep, every key of a mapping once; a one-line
    ConfigError naming ``where`` (the file) otherwise."""
    if len(text) > MAX_YAML_BYTES:
        raise ConfigError(f"{where}: {len(text)} characters, at most {MAX_YAML_BYTES} in a config file")
    try:
        return yaml.load(text, Loader=_NoAliasLoader)  # noqa: S506 (a SafeLoader)
    except _Refused as exc:
        raise ConfigError(f"{where}: {exc}") from None
    except yaml.YAMLError as exc:
        detail = str(exc)
        if len(detail) > 400:
            detail = detail[:397] + "..."
        raise ConfigError(f"{where}: not valid YAML ({detail})") from exc


def read_yaml(path: Path | Traversable) -> dict:
    """Parse a mapping (:func:`parse_yaml`: safe, no aliases, bounded size), errors naming the file.

    Parsed files are cached by (path, modification time, size) and returned as deep copies:
    randomised environments rebuild their setup every episode, and parsing is most of that cost.
    (A resource that is not a file-system path, e.g. inside a zip, is parsed every time.)
    """
    key = None
    if isinstance(path, Path):
        st = path.stat()
        key = (st.st_mtime_ns, st.st_size)
        hit = _YAML_CACHE.get(path)
        if hit is not None and hit[:2] == key:
            return copy.deepcopy(hit[2])
    if key is not None and key[1] > MAX_YAML_BYTES:
        raise ConfigError(f"{path}: {key[1]} bytes, at most {MAX_YAML_BYTES} in a config file")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    data = parse_yaml(text, str(path))
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: top level must be a mapping")
    if key is not None:
        _YAML_CACHE[path] = (*key, data)
    return copy.deepcopy(data)


def load(cls: type, kind: str, name_or_path: str | Path, overrides: dict | None = None,
         labels: tuple[str, str] | None = None) -> Any:
    """Load ``<config_dir()>/<kind>/<name>.yaml`` (or a path) into ``cls``, deep-merging
    ``overrides``.

    ``labels`` = (``where``, ``who``) name the overrides by what the caller gave: each override
    value is checked first (:func:`~hubev_gym.config.fields.check_overrides`, errors at ``where`` + dotted
    field), and an error of the merged mapping (a check between fields) is reported as
    ``who (on <file>): ...`` unless the file alone has it (then it is the file's error). Without ``labels``
    every error names the file and the merged field.
    """
    path = _resolve(kind, name_or_path)
    data = read_yaml(path)
    if not overrides:
        return build(cls, data, where=f"{path}:")
    if labels is not None:
        check_overrides(cls, overrides, labels[0])
    try:
        return build(cls, merge(data, overrides), where=f"{path}:")
    except ConfigError as exc:
        if labels is None:
            raise
        build(cls, data, where=f"{path}:")  # the file's own error, if it has one
        text, prefix = str(exc), f"{path}: "
        raise ConfigError(f"{labels[1]} (on {path}): "
                          f"{text[len(prefix):] if text.startswith(prefix) else text}") from None


def load_vehicle(name: str | Path = "default", overrides: dict | None = None,
                 labels: tuple[str, str] | None = None) -> VehicleParams:
    return load(VehicleParams, "vehicles", name, overrides, labels)


def load_controller(name: str | Path = "default", overrides: dict | None = None,
                    labels: tuple[str, str] | None = None) -> ControllerParams:
    return load(ControllerParams, "controllers", name, overrides, labels)


def load_scenario(name: str | Path, overrides: dict | None = None,
                  vehicle_overrides: dict | None = None,
                  controller_overrides: dict | None = None,
                  labels: dict[str, tuple[str, str]] | None = None) -> Setup:
    """Load a scenario and the vehicle and controller files it names.

    The motor's idle-loss model is, in order of precedence: ``vehicle_overrides["motor"]
    ["idle_loss"]``, the scenario's ``motor_idle_loss``, the vehicle file's ``motor.idle_loss``.
    ``labels`` (keys ``scenario``, ``vehicle``, ``controller``) name each overrides mapping as the
    caller gave it (:func:`load`).
    """
    labels = labels or {}
    scenario = load(ScenarioParams, "scenarios", name, overrides, labels.get("scenario"))
    vehicle = load_vehicle(scenario.vehicle, vehicle_overrides, labels.get("vehicle"))
    explicit = isinstance((vehicle_overrides or {}).get("motor"), dict) and \
        "idle_loss" in vehicle_overrides["motor"]
    if scenario.motor_idle_loss != "vehicle" and not explicit:
        vehicle = dataclasses.replace(vehicle, motor=dataclasses.replace(
            vehicle.motor, idle_loss=scenario.motor_idle_loss))
    return Setup(scenario=scenario, vehicle=vehicle,
                 controller=load_controller(scenario.controller, controller_overrides,
                                            labels.get("controller")))
