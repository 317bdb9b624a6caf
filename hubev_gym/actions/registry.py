"""The action modes (option ``action_mode``), one record each.

A mode is **one module** in :mod:`hubev_gym.actions.modes`: its :class:`ActionType`, and an
:class:`ActionMode` record named ``MODE`` that this registry finds there (the package's modules
are imported in name order; ``rank`` orders :data:`ACTION_MODES <hubev_gym.actions.ACTION_MODES>`,
the option's choices, the docs). ``names`` and ``units`` say what each action entry is (the env's
``action_names`` and ``action_units``, beside ``observation_names``). The env builds the mode's
action type from ``make`` and the vector env maps a batch through ``rows`` where the mode has
one; a mode without (``rows=None``) maps per copy, through its own :meth:`ActionType.torques`.
"""

from __future__ import annotations

import functools
import importlib
import pkgutil
from collections.abc import Callable, Mapping
from typing import Any, NamedTuple

from hubev_gym.actions.core import ActionType
from hubev_gym.config import Setup


class ModeInputs(NamedTuple):
    """What a mode's ``make`` builds its action type from."""

    setup: Setup                                 # the env's scenario, vehicle and controller
    options: Mapping[str, Any]                   # the env's options (HubEVEnv.default_config keys)
    torque_policy: Callable[[Any], Any]          # a torque policy from a registered name, object or callable


class ActionMode(NamedTuple):
    """One action mode.

    ``rows`` is the mode's batched row kernel or None: a compiled
    ``rows(ks, actions, scalars, wheel_rows, b_d, a_m, half_track, torque, reachable, aux)`` that
    maps the float64 actions (N, *shape) of the copies ``ks`` in the contexts of the blocks
    (:mod:`hubev_gym.context`) with each copy's CG-to-front-axle distance ``a_m`` (N,) and
    half track ``half_track`` (N,) [m], writing ``torque`` (N, 4) [N·m], ``reachable`` (N,) and
    the mode's ``aux`` code (N,) (:meth:`ActionType.record_outcome`), row k bit for bit what
    ``make(...).torques`` gives copy k."""

    name: str
    make: Callable[[ModeInputs], ActionType]
    shape: tuple[int, ...]
    doc: str                                     # one line: the mode's torques
    reports_demand_reachable: bool               # info["demand_reachable"] from ActionType.last_feasible
    rank: int                                    # place among the modes (the option's choices, docs)
    rows: Any = None
    names: tuple[str, ...] = ()                  # each action entry's name (env.action_names)
    units: tuple[str, ...] = ()                  # what a_j = ±1 means, per entry (env.action_units)


@functools.cache
def _registry() -> dict[str, ActionMode]:
    from hubev_gym.actions import modes

    found = []
    for info in sorted(pkgutil.iter_modules(modes.__path__), key=lambda m: m.name):
        found.append(importlib.import_module(f"{modes.__name__}.{info.name}").MODE)
    found.sort(key=lambda m: m.rank)
    return {m.name: m for m in found}



def action_mode_names() -> tuple[str, ...]:
    """Every mode's name, in rank order."""
    return tuple(_registry())


def action_mode(name: str) -> ActionMode:
    """The record of mode ``name`` (a KeyError names the modes)."""
    try:
        return _registry()[name]
    except KeyError:
        raise KeyError(f"action mode {name!r}: one of {list(_registry())}") from None
