"""The scenario families: one :class:`Family` record each, registered by its module.

A scenario names its test ``family`` (``ScenarioParams.family``, one of
:data:`~hubev_gym.config.scenario.SCENARIO_FAMILIES`). A family's record says what the rest of the
package needs of it:

- its criteria (:class:`EpisodeCriteria`, built as ``cls(setup)`` by :func:`criteria_for`), which
  :class:`~hubev_gym.simulation.ClosedLoop` resets with the episode, updates after every control
  step (reading the loop's public state, :class:`LoopView`) and merges into
  :meth:`~hubev_gym.simulation.ClosedLoop.episode_metrics`; the names all start with the family's
  ``prefix`` (:func:`criteria_prefixes`, the leaderboard's columns);
- the suite table's summary of its entries (:class:`FamilySummary`, read by
  :func:`hubev_gym.tools.leaderboard.suite_summary`);
- whether a motor of its scenarios can fail (``motor_faults``: the observation then carries the
  announced torque bounds, :class:`~hubev_gym.envs.hubev_env.HubEVEnv`);
- the steering programs whose reference angle it finds on the plant (``calibrations``, used by
  :func:`~hubev_gym.simulation.steering_program`);
- its own figure in a report, if it has one (``figure``, an entry-point string);
- its graded metrics: a criteria class's ``directions`` (metric → ``"higher"`` / ``"lower"`` is
  better), collected by :func:`score_directions`; ``<prefix>score`` is the family's graded score
  (:func:`family_score`), ``<prefix>margin_<limit>`` the distance to one limit in its units.

The records are found, not listed: the first lookup imports every module of the package
:mod:`hubev_gym.families` (each calls :func:`register_family` at its import), so a new family is
one module there plus its scenario file. Its env ids are rows of the env-spec table
(:func:`hubev_gym.envs.specs.env_ids` with ``family=``). Families without criteria
(``path_following``) add nothing and cost nothing per step.
"""

from __future__ import annotations

import functools
import importlib
import importlib.util
import pkgutil
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Literal, NamedTuple, Protocol

from hubev_gym.config import ConfigError, Setup

FAMILY_PACKAGE = "hubev_gym.families"


class LoopView(Protocol):
    """What criteria may read of a closed loop (:class:`~hubev_gym.simulation.ClosedLoop`): its
    public state after a reset or a step."""

    context: Any
    plant: Any
    driver: Any
    path: Any
    speed_profile: Any
    steering: Any
    metrics: Any

    @property
    def termination_reason(self) -> Any: ...


class EpisodeCriteria(Protocol):
    """What a family's criteria do over one episode."""

    names: tuple[str, ...]
    """The metric names :meth:`result` returns (stable: the leaderboard's columns)."""

    def reset(self, loop: LoopView) -> None:
        """Start an episode (after the loop's reset: the first context is available)."""

    def update(self, loop: LoopView) -> None:
        """After one control step (``loop.context``, ``loop.plant``, ``loop.driver`` are the new state)."""

    def result(self) -> dict:
        """The criteria's metrics so far (finite floats, bools or ints)."""


class SummaryPart(NamedTuple):
    """One value of a family's suite summary over a (group, policy)'s entries: ``mean`` of the
    metric ``key`` over every episode, or ``largest_passed``: the largest value of ``key`` (a
    swept quantity) whose entry's episodes all pass, and the smallest that fails. ``fmt`` formats
    the value (``"{:.2f} m"``)."""

    statistic: Literal["mean", "largest_passed"]
    key: str
    fmt: str


class FamilySummary(NamedTuple):
    """The suite table's family cell: ``header: part, part, ...``."""

    header: str
    parts: tuple[SummaryPart, ...]


@dataclass(frozen=True)
class Family:
    """One scenario family (module docstring)."""

    name: str
    module: str
    """The module that registers it (its documentation)."""
    doc: str
    """One line: what the family tests."""
    criteria: type | None = None
    """The criteria class, built as ``criteria(setup)``; None: no metrics of its own."""
    prefix: str = ""
    """The prefix of every criteria metric's name (``esc_``)."""
    summary: FamilySummary | None = None
    motor_faults: bool = False
    """A motor of its scenarios can fail (their observation carries the announced torque bounds)."""
    calibrations: Mapping[str, Callable[[Setup], float]] = field(default_factory=dict)
    """Steering kind → the function that finds its reference handwheel angle A [deg] on the
    setup's vehicle, when the scenario file gives none."""
    figure: str = ""
    """``"module:function"``: the family's own figure, which ``hubev-report`` adds to the paper's
    (:func:`hubev_gym.tools.report.scenario_figures`), called as ``function(runs, out_dir, loop, *,
    title, outcomes)`` with the episode's closed loop; imported only when a report is drawn."""

    def __post_init__(self) -> None:
        object.__setattr__(self, "calibrations", MappingProxyType(dict(self.calibrations)))
        names = getattr(self.criteria, "names", ())
        if self.criteria is not None and not (self.prefix and all(n.startswith(self.prefix) for n in names)):
            raise ValueError(f"family {self.name!r}: every criteria name must start with prefix "
                             f"{self.prefix!r}, got {names}")


_FAMILIES: dict[str, Family] = {}


def register_family(family: Family) -> Family:
    """Register ``family`` (a family module calls this at its import); registering a name again
    replaces that record."""
    _FAMILIES[family.name] = family
    return family


@functools.cache
def _discover() -> None:
    """Import every module of :data:`FAMILY_PACKAGE` once (each registers its families)."""
    spec = importlib.util.find_spec(FAMILY_PACKAGE)
    for info in pkgutil.iter_modules(spec.submodule_search_locations):
        importlib.import_module(f"{FAMILY_PACKAGE}.{info.name}")


def families() -> tuple[Family, ...]:
    """Every registered family, by name."""
    _discover()
    return tuple(_FAMILIES[n] for n in sorted(_FAMILIES))


def family(name: str) -> Family:
    """The family ``name``; :class:`ConfigError` naming the registered ones if there is none."""
    _discover()
    try:
        return _FAMILIES[name]
    except KeyError:
        raise ConfigError(f"unknown scenario family {name!r} (registered: "
                          f"{', '.join(sorted(_FAMILIES))})") from None


def criteria_for(setup: Setup) -> list[EpisodeCriteria]:
    """The criteria of ``setup``'s scenario family (an empty list when it has none)."""
    cls = family(setup.scenario.family).criteria
    return [] if cls is None else [cls(setup)]


def score_directions() -> dict[str, str]:
    """Every family's graded metrics (``<prefix>score``, ``<prefix>margin_*``, ...) → which way is
    better, ``"higher"`` or ``"lower"``: the criteria classes' ``directions`` (their docstrings
    give each metric's limit and units)."""
    out: dict[str, str] = {}
    for f in families():
        out.update(getattr(f.criteria, "directions", {}))
    return out


def family_score(name: str) -> str | None:
    """The name of family ``name``'s graded score metric (``<prefix>score``; None: it has none)."""
    f = family(name)
    key = f"{f.prefix}score"
    return key if key in getattr(f.criteria, "directions", {}) else None


def criteria_prefixes() -> tuple[str, ...]:
    """The metric-name prefixes of every family's criteria."""
    return tuple(f.prefix for f in families() if f.criteria is not None)


def steering_calibration(kind: str) -> Callable[[Setup], float] | None:
    """The registered function that finds steering programs of ``kind``'s reference angle A
    [deg] (None: programs of that kind need none)."""
    found = [f.calibrations[kind] for f in families() if kind in f.calibrations]
    return found[0] if found else None


def family_figure(name: str) -> Callable[..., Any] | None:
    """The function of family ``name``'s own figure (:attr:`Family.figure`; None: it has none)."""
    path = family(name).figure
    if not path:
        return None
    module, _, function = path.partition(":")
    return getattr(importlib.import_module(module), function)


def family_table() -> str:
    """The families as a reStructuredText simple table (the :mod:`hubev_gym.families` docstring)."""
    rows = [("family", "module", "prefix")]
    rows += [(f"``{f.name}``", f":mod:`{f.module}`", f.prefix or "—") for f in families()]
    widths = [max(len(r[k]) for r in rows) for k in range(3)]
    rule = "  ".join("=" * w for w in widths)

    def line(r: tuple[str, ...]) -> str:
        return "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip()

    return "\n".join([rule, line(rows[0]), rule, *(line(r) for r in rows[1:]), rule])
