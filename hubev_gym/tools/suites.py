"""Evaluation suites: named sets of (env id, seeds, env options) that ``hubev-leaderboard --suite``
runs as one leaderboard with a per-family summary (:func:`hubev_gym.tools.leaderboard.suite_summary`).

A suite is a YAML file in ``<config_dir()>/suites/`` (``configs/suites/standard.yaml``)::

    name: standard
    description: ...
    entries:
      - env: HubEV-DLC-HighMu-v0          # a registered env id
        group: paper                      # the summary's row group (default: the scenario family)
      - env: HubEV-Random-v0
        seed: 100000                      # first seed (default 0)
        episodes: 20                      # seeds seed, seed + 1, ... (default 1)
      - env: HubEV-ESC-SineWithDwell-v0
        label: ESC 5.0A left              # the entry's table heading (default: the env id)
        env_kwargs: {scenario_overrides: {steering: {amplitude_factor: 5.0}}}

Labels must be unique within a suite. Entries are checked when the suite is loaded (unknown keys,
bounds, duplicate labels) and every env is built once before any episode runs.
"""

from __future__ import annotations

from dataclasses import dataclass

from hubev_gym.config import ConfigError, bounded, config_names, load


@dataclass(frozen=True)
class SuiteEntryParams:
    """One (env id, seeds, env options) of a suite."""

    env: str = bounded()
    label: str = bounded(default="")
    group: str = bounded(default="")
    seed: int = bounded(ge=0, default=0)
    episodes: int = bounded(ge=1, le=10_000, default=1)
    env_kwargs: dict = bounded(factory=dict)

    @property
    def title(self) -> str:
        """The entry's heading: its label, or the env id."""
        return self.label or self.env


@dataclass(frozen=True)
class SuiteParams:
    """A named evaluation suite."""

    name: str = bounded()
    description: str = bounded()
    entries: tuple[SuiteEntryParams, ...] = bounded()

    def check(self) -> list[str]:
        if not self.entries:
            return ["entries must list at least one entry"]
        seen: set[str] = set()
        for i, e in enumerate(self.entries):
            if e.title in seen:
                return [f"entries[{i}] repeats the label {e.title!r} (give each entry a unique label)"]
            seen.add(e.title)
        return []


def load_suite(name_or_path: str) -> SuiteParams:
    """``configs/suites/<name>.yaml`` (or a path) as a :class:`SuiteParams`."""
    return load(SuiteParams, "suites", name_or_path)


def suite_names() -> list[str]:
    return config_names("suites")


__all__ = ["ConfigError", "SuiteEntryParams", "SuiteParams", "load_suite", "suite_names"]
