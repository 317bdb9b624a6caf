"""The one loader of the parameter dataclasses: :func:`bounded` fields (bounds, choices,
defaults), :func:`build` from a mapping, override checks and deep merges.

Field types the loader knows: ``float`` and ``int`` (bounds ``gt``/``ge``/``lt``/``le``; a bool is
not a number, a NumPy integer or floating scalar is), ``bool``, ``str`` (``choices``), ``X | None``,
``tuple[X, ...]`` and fixed-length ``tuple[X, X]`` (bounds apply to every item), ``dict`` (any
mapping, checked by its user), nested dataclasses, and ``Any`` (anything, checked elsewhere).
"""

from __future__ import annotations

import dataclasses
import difflib
import functools
import math
import types
import typing
from collections.abc import Callable
from dataclasses import field
from typing import Any

import numpy as np

from hubev_gym.config.errors import ConfigError, field_path, short, unknown_key
from hubev_gym.config.limits import MAX_INT, MAX_ITEMS


def bounded(*, gt: float | None = None, ge: float | None = None, lt: float | None = None,
       le: float | None = None, choices: tuple[str, ...] | None = None,
       renamed: dict[str, str] | None = None, default: Any = dataclasses.MISSING,
       factory: Callable[[], Any] | None = None):
    """A dataclass field with metadata checked by the loader: bounds, string ``choices`` (with
    ``renamed`` old names hinted at) and a ``default`` or a ``factory`` (a fresh mutable default)."""
    meta = {"gt": gt, "ge": ge, "lt": lt, "le": le, "choices": choices, "renamed": renamed or {}}
    if factory is not None:
        return field(default_factory=factory, metadata=meta)
    return field(default=default, metadata=meta)


def bounded_like(cls: type, name: str, default: Any = dataclasses.MISSING) -> Any:
    """A field with the bounds and choices of field ``name`` of dataclass ``cls`` (an option that
    replaces that field is checked, and named, where the user gives it)."""
    meta = next(f.metadata for f in dataclasses.fields(cls) if f.name == name)
    return field(default=default, metadata=dict(meta))


_BOUNDS = (("gt", float.__gt__, ">"), ("ge", float.__ge__, ">="), ("lt", float.__lt__, "<"),
           ("le", float.__le__, "<="))


def _check_value(value: Any, shown: Any, meta: dict, where: str) -> None:
    """Bounds and choices of one converted ``value`` (``shown`` as given); tuples item by item."""
    if value is None:
        return
    if isinstance(value, tuple):
        for i, (item, given) in enumerate(zip(value, shown, strict=True)):
            _check_value(item, given, meta, f"{where}[{i}]")
        return
    choices = meta.get("choices")
    if choices is not None and value not in choices:
        new = meta.get("renamed", {}).get(value)
        close = difflib.get_close_matches(value, choices, n=1) if isinstance(value, str) and not new else []
        hint = f" ({short(value)} is called {short(new)})" if new else (
            f" (did you mean {close[0]!r}?)" if close else "")
        raise ConfigError(f"{where} = {short(shown)}: must be one of {list(choices)}{hint}")
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if not math.isfinite(value):
            raise ConfigError(f"{where} = {short(shown)}: must be finite")
        for key, ok, text in _BOUNDS:
            bound = meta.get(key)
            if bound is not None and not ok(float(value), float(bound)):
                raise ConfigError(f"{where} = {short(shown)}: must be {text} {bound}")


def _string_hint(value: Any, tp: type) -> str:
    """A hint for a string that reads as a number of type ``tp``: quotes make a string, and YAML
    1.1 (PyYAML) reads ``1e-3``, with no dot in the mantissa, as one too."""
    if not isinstance(value, str) or len(value) > 40:
        return ""
    try:
        number = tp(value)
    except ValueError:
        return ""
    if not math.isfinite(number):
        return ""
    if tp is int or "e" not in value.lower() or "." in value:
        return " (a string: write it without quotes)"
    return " (a string: YAML reads an exponent without a dot as text, write 1.0e-3 for 1e-3)"


def _convert(tp: Any, value: Any, where: str) -> Any:
    """``value`` as type ``tp`` (lists become tuples, ints floats), or a ConfigError naming ``where``.
    A NumPy integer or floating scalar is a number (a Python ``int`` / ``float`` after conversion);
    a NumPy bool is not, as a Python bool is not."""
    origin = typing.get_origin(tp)
    if tp is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        (inner,) = [a for a in args if a is not type(None)]  # only ``X | None``
        return _convert(inner, value, where)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: expected a mapping, got {type(value).__name__}")
        return build(tp, value, where=where)
    if tp is dict or origin is dict:
        if not isinstance(value, dict):
            raise ConfigError(f"{where} = {short(value)}: expected a mapping")
        return value
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where} = {short(value)}: expected a list")
        if len(value) > MAX_ITEMS:
            raise ConfigError(f"{where}: a list of {len(value)} items, at most {MAX_ITEMS}")
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            args = (args[0],) * len(value)
        elif len(value) != len(args):
            raise ConfigError(f"{where} = {short(list(value))}: expected a list of {len(args)}")
        return tuple(_convert(a, v, f"{where}[{i}]")
                     for i, (a, v) in enumerate(zip(args, value, strict=True)))
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where} = {short(value)}: expected true or false")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise ConfigError(f"{where} = {short(value)}: expected a number{_string_hint(value, float)}")
        try:
            return float(value)
        except OverflowError:  # an int beyond float range
            raise ConfigError(f"{where} = {short(value)}: must be finite") from None
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise ConfigError(f"{where} = {short(value)}: expected an integer{_string_hint(value, int)}")
        value = int(value)
        if abs(value) > MAX_INT:
            raise ConfigError(f"{where} = {short(value)}: must be <= {MAX_INT} in magnitude")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where} = {short(value)}: expected a string")
        return value
    raise TypeError(f"unsupported field type {tp!r} at {where}")


def check_value(tp: Any, value: Any, where: str, **meta: Any) -> Any:
    """One value outside a dataclass: converted to ``tp`` and checked against ``meta`` (the
    keywords of ``_f``: bounds, ``choices``); ``where`` is the full label of the value."""
    converted = _convert(tp, value, where)
    _check_value(converted, value, meta, where)
    return converted


@functools.cache
def type_hints(cls: type) -> dict[str, Any]:
    """``typing.get_type_hints(cls)``, resolved once per class (a randomised env rebuilds its setup,
    dozens of dataclasses, every episode: resolving the string annotations was a third of that)."""
    return typing.get_type_hints(cls)


def build(cls: type, data: dict, where: str = "") -> Any:
    """Build dataclass ``cls`` from mapping ``data``; errors name ``where`` and the dotted field.

    ``where`` labels the mapping: a file ``x.yaml:`` (``x.yaml: a.b``), a parent field
    ``reward`` (``reward.a``) or a phrase ending in a space ``HubEVEnv option `` (``HubEVEnv
    option a``). A message of ``cls.check()`` that starts with a field name is reported at that
    field (``x.yaml: mpc.control_horizon = 30 must be ...``).
    """
    if not isinstance(data, dict):
        raise ConfigError(f"{where.rstrip(': ') or cls.__name__}: expected a mapping, got "
                          f"{type(data).__name__}")
    hints = type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = [key for key in data if key not in fields]
    if unknown:
        raise unknown_key(where, unknown[0], fields)
    kwargs = {}
    for name, f in fields.items():
        loc = field_path(where, name)
        if name not in data:
            if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
                raise ConfigError(f"{loc}: missing required key")
            continue
        value = _convert(hints[name], data[name], loc)
        _check_value(value, data[name], f.metadata, loc)
        kwargs[name] = value
    obj = cls(**kwargs)
    errors = obj.check() if hasattr(obj, "check") else []
    if errors:
        first = errors[0]
        if first.split(" ", 1)[0] in fields:
            raise ConfigError(field_path(where, first))
        label = where.rstrip(": ")
        raise ConfigError(f"{label}: {first}" if label else first)
    return obj


def field_defaults(cls: type) -> dict[str, Any]:
    """``{name: default}`` of every field of dataclass ``cls`` with a default (a factory's fresh value)."""
    out = {}
    for f in dataclasses.fields(cls):
        if f.default is not dataclasses.MISSING:
            out[f.name] = f.default
        elif f.default_factory is not dataclasses.MISSING:
            out[f.name] = f.default_factory()
    return out


def as_dict(obj: Any) -> dict[str, Any]:
    """Fields of dataclass instance ``obj`` as a shallow ``{name: value}`` (values not copied)."""
    return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}


def check_overrides(cls: type, overrides: Any, where: str) -> None:
    """Every value of ``overrides`` (some fields of dataclass ``cls``, nested mappings for nested
    dataclasses) converted and checked against its field, errors naming ``where`` and the dotted
    field the caller wrote (``HubEVEnv option scenario_overrides.simulation.plant_dt_s``).
    Missing keys and checks between fields are left to :func:`build` of the merged mapping."""
    if not isinstance(overrides, dict):
        raise ConfigError(f"{where} = {short(overrides)}: expected a mapping")
    hints = type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    for key, value in overrides.items():
        if key not in fields:
            raise unknown_key(where, key, fields)
        loc = field_path(where, key)
        tp = inner = hints[key]
        if typing.get_origin(tp) in (typing.Union, types.UnionType):
            (inner,) = [a for a in typing.get_args(tp) if a is not type(None)]
        if dataclasses.is_dataclass(inner) and isinstance(value, dict):
            check_overrides(inner, value, loc)
        elif dataclasses.is_dataclass(inner):
            _convert(tp, value, loc)  # None where allowed, else "expected a mapping"
        else:
            _check_value(_convert(tp, value, loc), value, fields[key].metadata, loc)


def merge(base: dict, overrides: dict) -> dict:
    """Deep-merge ``overrides`` into a copy of ``base`` (nested mappings merge, others replace)."""
    out = dict(base)
    for key, value in overrides.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge(out[key], value)
        else:
            out[key] = value
    return out
