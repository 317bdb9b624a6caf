"""The leaderboard: every policy × every env id × a list of seeds, and the ``hubev-leaderboard`` command.

    hubev-leaderboard --policies reference stability_only uniform no_control \\
        agents/pretrained/bc_oracle_pattern/seed0/model.zip --envs HubEV-DLC-HighMu-v0 HubEV-Random-v0 \\
        --episodes 10 --out runs/leaderboard

Each (env, policy) pair is run by :func:`hubev_gym.tools.evaluation.evaluate`, the code path of
``hubev-eval``, for ``--episodes`` seeds from ``--seed`` (default 0; on ``HubEV-Random-v0`` the
held-out test seeds :data:`hubev_gym.envs.HELD_OUT_SEEDS`, which training never uses).
Statistics (:mod:`hubev_gym.tools.board_stats`; each metric's support is in :data:`METRICS`): the
completion and within-bounds rates are shares of episodes with their **Wilson 95 % interval**
(``90 [70, 97]``: binomial, inside [0, 100], finite at 0 and all episodes); a non-negative metric
(losses, |β|, |γ − γ_d|, slip, deviations, ms/step) is the mean and its 95 % **expanded percentile
bootstrap** interval (``1.25 [0.62, 2.11]``: inside the data's range, so never below 0, and
asymmetric where the data are skewed); a signed one (net battery energy and Wh/km, return) the
mean ± the half-width of the 95 % Student-t interval (``940 ± 148``). Below 6 samples a
continuous metric shows no interval but its n, ``1.99 (n=3)``. On a deterministic scenario
(every paper scenario: every seed gives the same episode) a policy's repeated episode is one
observation: the table says so and its row shows no interval (``100``; wall time aside); a
configuration's intervals there are over its training seeds.

**Ranking rule** (per env id): policies that complete every episode rank above any policy that
fails one. Among those that complete all: the share of episodes within the stability bounds —
max |γ − γ_d| and max |β| below the env's cost bounds (0.05 rad/s, 8°) — (higher first), then
the mean battery energy (lower first): what a driver's range sees, motor loss, the idle drag of
switched-off motors (paid back by the others) and the tire slip work of concentrated torque
included. Among those that fail an episode: completion rate, then within-bounds share (higher
first), and **never energy** (a car that leaves the road early also uses little energy, over a
shorter run): policies equal on both share a rank, printed ``5=``, listed by name.

**Energy against the oracle.** When the ``exact_loss`` oracle (baselines/exact_loss.py: the exact
per-step minimum of the true motor loss) is among the policies, the column ``motor loss vs
oracle %`` is 100 (L − L_oracle)/L_oracle, L the mean motor loss over the env seeds where both
the policy and the oracle completed (paired); a policy that failed an episode shows ``—`` (its
loss covers a shorter run). Without the oracle the column is absent.

**Training-seed configurations.** A policy argument naming a directory that holds
``seed<S>/model.zip`` (e.g. ``agents/pretrained/<config>/seed0``, ``seed1000``, ``seed2000``) is
one configuration, shown as ``<config> (3 seeds)``: every seed's model runs on the same env seeds;
each metric is the mean over training seeds of each seed's per-episode mean; the intervals are
over the pooled episodes (env-seed noise; on a deterministic scenario over the seeds, n = their
number, a rate the share of seeds); the spread over training seeds, ``(seeds min to max)`` of
the per-seed values, is shown for completion, within bounds, battery energy, motor loss and the
oracle comparison.
``leaderboard.json`` keeps every episode with its ``training_seed`` and each seed's means
(``per_seed``). This works with ``--jobs`` and with ``--suite`` (the suite summary pools the
episodes).

Outputs: ``leaderboard.md`` (one table per env), ``leaderboard.csv`` (one row per env × policy:
``<metric>_mean``, ``<metric>_lo``, ``<metric>_hi`` (the 95 % interval: Wilson in % for the rates,
bootstrap or Student t for the others; empty below 6 samples) and ``<metric>_n`` (its samples)
for every metric, ``<metric>_ci95`` (Student-t half-width) for the signed ones, ``deterministic``,
``motor_loss_vs_oracle_pct``, and for configurations the training seeds and
``<key>_seed_min``/``_seed_max``) and ``leaderboard.json`` (the same plus every episode, the
seeds, the command, the statistics' settings and the package versions). The terminal gets the same
tables as plain text (:func:`plain_text`: aligned columns, no Markdown escapes).

Policies are shown by :func:`display_names`: a baseline's name, a model file's ``<dir>/<stem>``
with more parent directories until no two models share a name (``a/best/model`` and
``b/best/model``). ``ctrl ms/step`` excludes first-use costs (JIT compile, lazy imports): every
evaluation starts with one untimed step (:func:`hubev_gym.tools.evaluation.warm_up`).

A model path is loaded without unpickling anything (:mod:`agents.model_files`); one that needs
unpickling is refused unless ``--trust-pickle`` (``trust_pickle=True``). Baselines are named; no
file is read unless its path is given (or it is a documented sidecar of a given model:
``<stem>_env.json``, ``<stem>_vecnormalize.json``).

The (env, policy, seeds) runs go to ``--jobs`` worker processes or, with ``--backend ray``, to Ray
tasks on a local instance or a cluster (``--address``; :mod:`hubev_gym.tools.backends`): the same
function, the results in the same order, the same tables.
"""

from __future__ import annotations

import csv
import json
import math
import platform
import re
import time
from collections import Counter
from fractions import Fraction
from pathlib import Path
from typing import NamedTuple

import numpy as np

from hubev_gym.config import ConfigError
from hubev_gym.criteria import criteria_prefixes, families, score_directions
from hubev_gym.registry import make_policy, policy_names
from hubev_gym.tools.backends import check_backend, run_tasks
from hubev_gym.tools.board_stats import (
    BINARY,
    BOOTSTRAP_RESAMPLES,
    BOOTSTRAP_SEED,
    MIN_N,
    NONNEGATIVE,
    REAL,
    SPREAD,
    VS_ORACLE,
    add_vs_oracle,
    combine_seeds,
    metric_stats,
    rank,
    ranking_key,
    wilson_interval,
)
from hubev_gym.tools.evaluation import (
    evaluate,
    loader_kwargs,
    make_env,
    policy_env_kwargs,
    policy_label,
    require_hubev_env,
)
from hubev_gym.tools.outputs import OutputSet
from hubev_gym.tools.suites import SuiteEntryParams


class Metric(NamedTuple):
    """A board column: its key, Markdown header, number format, 1 = higher is better / −1 =
    lower / 0 = neither, and its support (:data:`hubev_gym.tools.board_stats.SUPPORTS`), which sets
    its interval."""

    key: str
    header: str
    fmt: str
    better: int
    support: str


METRICS: tuple[Metric, ...] = (
    Metric("completed", "completed %", "{:.0f}", 1, BINARY),
    Metric("within_bounds", "within bounds %", "{:.0f}", 1, BINARY),
    Metric("battery_energy_kj", "battery kJ", "{:.1f}", -1, REAL),   # net: regeneration counts negative
    Metric("battery_wh_per_km", "battery Wh/km", "{:.1f}", -1, REAL),
    Metric("motor_loss_kj", "motor loss kJ", "{:.2f}", -1, NONNEGATIVE),
    Metric("idle_drag_kj", "of it idle drag kJ", "{:.2f}", -1, NONNEGATIVE),
    Metric("tire_slip_work_kj", "tire slip kJ", "{:.2f}", -1, NONNEGATIVE),
    Metric("max_abs_yaw_rate_error", "max \\|γ−γd\\| rad/s", "{:.4f}", -1, NONNEGATIVE),
    Metric("rms_yaw_rate_error", "RMS γ−γd rad/s", "{:.4f}", -1, NONNEGATIVE),
    Metric("max_abs_sideslip_deg", "max \\|β\\| °", "{:.2f}", -1, NONNEGATIVE),
    Metric("max_slip_ratio", "max slip", "{:.3f}", -1, NONNEGATIVE),   # driving slip, floored at 0
    Metric("max_lateral_deviation_m", "max lat. dev. m", "{:.2f}", -1, NONNEGATIVE),
    Metric("boundary_violations", "boundary viol.", "{:.1f}", -1, NONNEGATIVE),
    Metric("max_allocation_residual", "max \\|B u − v\\| N", "{:.0f}", -1, NONNEGATIVE),
    Metric("torque_smoothness_nm_per_s", "torque rate N·m/s", "{:.0f}", -1, NONNEGATIVE),
    Metric("controller_ms_per_step", "ctrl ms/step", "{:.3f}", -1, NONNEGATIVE),
    Metric("return", "return", "{:.0f}", 1, REAL),
)
SUPPORT = {m.key: m.support for m in METRICS}
PERCENT = tuple(m.key for m in METRICS if m.support == BINARY)
WALL_CLOCK = ("controller_ms_per_step",)
"""Metrics that measure the machine, not the episode: never part of "the same episode"; they
keep their interval over the episodes on a deterministic scenario."""
MD_COLUMNS = ("completed", "within_bounds", "battery_energy_kj", "battery_wh_per_km", "motor_loss_kj",
              "idle_drag_kj", "max_abs_yaw_rate_error",
              "max_abs_sideslip_deg", "max_slip_ratio", "max_lateral_deviation_m", "max_allocation_residual",
              "controller_ms_per_step", "return")
RANKING_RULE = ("rank: policies that complete every episode first, by share of episodes within the "
                "stability bounds (max |γ−γd| ≤ {yaw} rad/s and max |β| ≤ {beta}°, higher first), then "
                "mean battery energy (lower first); then the others by completion rate, then "
                "within-bounds share, never by energy (equal ones share a rank, 5=, listed by name)")
STATISTICS = ("Completed and within bounds: % of episodes [Wilson 95 % interval]; non-negative metrics: "
              "mean [95 % expanded percentile bootstrap interval of the mean, never below 0]; battery "
              "(net) and return: mean ± half-width of the 95 % Student-t interval; (n=3): fewer than "
              f"{MIN_N} samples, no interval.")
VS_ORACLE_HEADER = "motor loss vs oracle %"
BETTER: dict[str, int] = {**{m.header.replace("\\|", "|"): m.better for m in METRICS if m.better},
                          VS_ORACLE_HEADER: -1, "completed": 1, "passed": 1}
"""Printed header (no Markdown escapes) → which way is better, 1 higher / −1 lower: the arrows of
the terminal tables (:func:`hubev_gym.text_tables.plain_text`); the Markdown files keep their headers."""


def printed_better() -> dict[str, int]:
    """:data:`BETTER` and the families' graded columns (their metric names,
    :func:`~hubev_gym.criteria.score_directions`): what :func:`~hubev_gym.text_tables.plain_text`
    marks in the printed board."""
    graded = {k: 1 if d == "higher" else -1 for k, d in score_directions().items()}
    return {**graded, **BETTER}
SEED_DIR = re.compile(r"seed(\d+)")


def default_seed(env_id: str) -> int:
    """0, or the first held-out test seed on ``HubEV-Random-v0``."""
    from hubev_gym.envs import ENV_OPTIONS, HELD_OUT_SEEDS

    return HELD_OUT_SEEDS[0] if ENV_OPTIONS.get(env_id, {}).get("randomize") else 0


def configuration_models(policy: str) -> list[tuple[int, str]] | None:
    """[(training seed S, ``<policy>/seed<S>/model.zip``)] sorted by S when ``policy`` is a
    directory of training seeds (one configuration); ``None`` for a name or a model file.
    :class:`ConfigError` for a directory without any ``seed<S>/model.zip``."""
    if policy in policy_names():
        return None
    path = Path(policy)
    if not path.is_dir():
        return None
    found = sorted((int(m.group(1)), str(d / "model.zip")) for d in path.iterdir()
                   if (m := SEED_DIR.fullmatch(d.name)) and (d / "model.zip").is_file())
    if not found:
        raise ConfigError(f"policy {policy!r}: a directory without seed<S>/model.zip (a training-seed "
                          "configuration holds one model per seed: seed0/model.zip, seed1000/model.zip, ...)")
    return found


def display_names(policies: list[str]) -> dict[str, str]:
    """Unique names to show for ``policies`` (spec → name): a baseline's name; for a model file
    :func:`~hubev_gym.tools.evaluation.policy_label` (``<dir>/<stem>``) with parent directories added
    in front until no other policy has the same name (``a/best/model`` vs ``b/best/model``); a
    name still shared once the whole path is used becomes the spec as given. The same spec
    listed twice keeps one name. A training-seed configuration (:func:`configuration_models`) is
    its directory's name (parents added the same way) plus ``(N seeds)``."""
    baselines = set(policy_names())
    seeds = {p: configuration_models(p) for p in policies}
    names = {p: Path(p).name if seeds[p] else policy_label(p) for p in policies}
    depth = {p: names[p].count("/") + 1 for p in policies if p not in baselines}
    while True:
        count = Counter(names[p] for p in dict.fromkeys(policies))
        clashing = [p for p in depth if count[names[p]] > 1]
        grown = False
        for p in clashing:
            path = Path(p) if seeds[p] else Path(p).with_suffix("")
            parts = [q for q in path.parts if q != path.anchor]
            if depth[p] < len(parts):
                depth[p] += 1
                names[p] = "/".join(parts[-depth[p]:])
                grown = True
        if not grown:
            for p in clashing:
                names[p] = p
            return {p: f"{n} ({len(seeds[p])} seeds)" if seeds[p] else n for p, n in names.items()}


def _env_facts(env_id: str, env_kwargs: dict) -> tuple[float, float, str, tuple, bool]:
    """(yaw-rate bound, sideslip bound, scenario family, observation shape, deterministic: every
    seed the same episode, :attr:`~hubev_gym.envs.HubEVEnv.deterministic`) of an env; builds it
    once, so a bad env option fails here, before any episode runs."""
    env = make_env(env_id, **env_kwargs)
    b = env.unwrapped.reward_fn.bounds
    family = env.unwrapped.setup.scenario.family
    shape = env.observation_space.shape
    deterministic = env.unwrapped.deterministic
    env.close()
    return b.yaw_rate_error_radps, b.sideslip_deg, family, shape, deterministic


def _unfit(policies: list[str], entry: SuiteEntryParams, trust_pickle: bool = False) -> dict[str, str]:
    """{policy: why} for the policies that cannot act on ``entry``'s env (a model whose
    observation shape is not the env's, e.g. a 43-entry agent on a 51-entry motor-fault id)."""
    out = {}
    for policy in policies:
        try:
            check_policies([policy], entry.env, entry.env_kwargs, trust_pickle)
        except ValueError as exc:
            out[policy] = str(exc)
    return out


def _run(env_id: str, policy: str, episodes: int, seed: int, env_kwargs: dict,
         trust_pickle: bool = False) -> dict:
    t0 = time.perf_counter()
    summary, _ = evaluate(env_id, policy, episodes, seed, env_kwargs, record=False, trust_pickle=trust_pickle)
    summary["wall_time_s"] = time.perf_counter() - t0
    return summary


def episode_stats(rows: list[dict], deterministic_scenario: bool = False) -> dict:
    """Statistics of episode rows (:mod:`hubev_gym.tools.board_stats`): each metric's mean, sample
    count and 95 % interval by its support (:func:`~hubev_gym.tools.board_stats.metric_stats`: the
    rates' share and Wilson interval in %), the family criteria's means, and ``deterministic``:
    the scenario gives every seed the same episode and these rows are that one episode
    (wall time aside; a policy that varies on its own is not deterministic)."""
    out: dict = {}
    for m in METRICS:
        out.update(metric_stats([r[m.key] for r in rows], m.key, m.support))
    known = {m.key for m in METRICS} | {"seed", "return", "cost"}
    prefixes = criteria_prefixes()
    for key, value in rows[0].items():  # a family's criteria (hubev_gym.criteria): means only
        if key not in known and key.startswith(prefixes) and isinstance(value, (bool, int, float)):
            out[f"{key}_mean"] = float(np.mean([float(r[key]) for r in rows]))
    out["deterministic"] = deterministic_scenario and all(
        len({round(float(r[m.key]), 9) for r in rows}) == 1 for m in METRICS if m.key not in WALL_CLOCK)
    return out


def score(summary: dict, yaw_bound: float, beta_bound_deg: float,
          deterministic_scenario: bool = False) -> dict:
    """Statistics (:func:`episode_stats`) of one (env, policy) evaluation and its episode rows,
    each with its ``within_bounds`` (0/1); ``deterministic_scenario``: the env gives every seed
    the same episode."""
    rows = summary["episodes"]
    for r in rows:
        r["within_bounds"] = float(r["max_abs_yaw_rate_error"] <= yaw_bound
                                   and r["max_abs_sideslip_deg"] <= beta_bound_deg)
        r["completed"] = float(r["completed"])
    out = {"env_id": summary["env_id"], "policy": policy_label(summary["policy"]),
           "policy_spec": summary["policy"],
           "episodes": len(rows), "seeds": [r["seed"] for r in rows], "wall_time_s": summary["wall_time_s"],
           "env_kwargs": summary["env_kwargs"],
           "failures": sorted({r["termination_reason"] for r in rows if not r["completed"]}),
           **episode_stats(rows, deterministic_scenario)}
    out["episode_rows"] = rows
    return out


def check_policies(policies: list[str], env_id: str, env_kwargs: dict | None = None,
                   trust_pickle: bool = False) -> None:
    """Build every policy once on ``env_id`` before any run: a typo, a missing file or extra, a
    model that needs ``trust_pickle``, or a bad plugin should not cost the runs before it
    (:class:`~hubev_gym.config.errors.ConfigError`)."""
    for policy in policies:
        probe = make_env(env_id, **{**policy_env_kwargs(policy), **(env_kwargs or {})})
        make_policy(policy, probe, **loader_kwargs(policy, trust_pickle))
        probe.close()


def leaderboard(policies: list[str], env_ids: list[str], episodes: int = 10, seed: int | None = None,
                env_kwargs: dict | None = None, jobs: int = 1, progress: bool = False,
                trust_pickle: bool = False, backend: str = "local",
                address: str | None = None) -> dict[str, list[dict]]:
    """{env id: ranked entries} for every policy on every env (see the module docstring);
    ``backend``, ``address``: where the runs go (:func:`hubev_gym.tools.backends.run_tasks`)."""
    if episodes < 1:
        raise ValueError(f"episodes = {episodes}: must be >= 1")
    if not env_ids:
        raise ValueError("need at least one policy and one env id")
    entries = [SuiteEntryParams(env=e, seed=default_seed(e) if seed is None else seed, episodes=episodes,
                                env_kwargs=dict(env_kwargs or {})) for e in env_ids]
    return run_entries(policies, entries, jobs, progress, trust_pickle, backend, address)


def run_entries(policies: list[str], entries: list[SuiteEntryParams], jobs: int = 1,
                progress: bool = False, trust_pickle: bool = False, backend: str = "local",
                address: str | None = None) -> dict[str, list[dict]]:
    """{entry title: ranked entries} for every policy on every suite entry (env id, seeds, env
    options; :class:`~hubev_gym.tools.suites.SuiteEntryParams`). Every env and policy is built once
    before the first episode. A training-seed directory (:func:`configuration_models`) runs each
    seed's model and becomes one entry (:func:`~hubev_gym.tools.board_stats.combine_seeds`); a spec
    listed twice runs once. The (env, policy, seeds) runs go to ``backend`` (``local``: this
    process or ``jobs`` worker processes; ``ray``: Ray tasks, at ``address`` if given;
    :func:`hubev_gym.tools.backends.run_tasks`); the board does not depend on where they ran."""
    if not policies or not entries:
        raise ValueError("need at least one policy and one env id")
    check_backend(backend, jobs, address)
    policies = list(dict.fromkeys(policies))
    members = {p: configuration_models(p) or [(None, p)] for p in policies}
    models = [m for p in policies for _, m in members[p]]
    titles = [e.title for e in entries]
    if len(set(titles)) != len(titles):
        raise ValueError(f"entry labels must be unique, got {titles}")
    for e in entries:
        require_hubev_env(e.env)
    facts = {e.title: _env_facts(e.env, e.env_kwargs) for e in entries}
    check_policies(models, entries[0].env, entries[0].env_kwargs, trust_pickle)  # a typo: now, not later
    not_run = _not_run(policies, members, entries, facts, trust_pickle)
    for e in entries:
        if len(not_run[e.title]) == len(policies):
            raise ValueError(f"{e.title}: no policy can act on it ({'; '.join(not_run[e.title].values())})")
    names = display_names(policies)
    runs = [(e, p, s, m) for e in entries for p in policies if p not in not_run[e.title]
            for s, m in members[p]]
    tasks = [(e.env, m, e.episodes, e.seed, dict(e.env_kwargs), trust_pickle) for e, _, _, m in runs]
    shown = ([f"{names[p]}{'' if s is None else f' (training seed {s})'} on {e.title}"
              for e, p, s, _ in runs] if progress else None)
    summaries = run_tasks(_run, tasks, jobs, backend, address, shown)
    board: dict[str, list[dict]] = {}
    for entry in entries:
        ours = [(run[1], run[2], summary) for run, summary in zip(runs, summaries, strict=True)
                if run[0].title == entry.title]
        board[entry.title] = _entry_board(entry, ours, facts[entry.title], names)
        if not_run[entry.title]:
            board[entry.title][0]["not_run"] = {names[p]: why for p, why in not_run[entry.title].items()}
    return board


def _not_run(policies: list[str], members: dict[str, list[tuple[int | None, str]]],
             entries: list[SuiteEntryParams], facts: dict[str, tuple],
             trust_pickle: bool) -> dict[str, dict[str, str]]:
    """{entry title: {policy: why}} of the policies that cannot act on an entry (its observation
    shape): those pairs are not run. Each shape is checked once."""
    models = [m for p in policies for _, m in members[p]]
    by_shape: dict[tuple, dict[str, str]] = {facts[entries[0].title][3]: {}}
    for e in entries:
        shape = facts[e.title][3]
        if shape not in by_shape:
            unfit = _unfit(models, e, trust_pickle)
            by_shape[shape] = {p: next(unfit[m] for _, m in members[p] if m in unfit) for p in policies
                               if any(m in unfit for _, m in members[p])}
    return {e.title: by_shape[facts[e.title][3]] for e in entries}


def _entry_board(entry: SuiteEntryParams, runs: list[tuple[str, int | None, dict]], facts: tuple,
                 names: dict[str, str]) -> list[dict]:
    """The ranked rows of one entry from its runs (policy spec, training seed or None, summary);
    a policy's training seeds pooled into one row (:func:`~hubev_gym.tools.board_stats.combine_seeds`)."""
    yaw, beta, family, _, deterministic = facts
    scored: dict[str, list[tuple[int | None, dict]]] = {}
    for p, s, summary in runs:
        scored.setdefault(p, []).append((s, score(summary, yaw, beta, deterministic)))
    rows = []
    for p, seeds in scored.items():
        row = (seeds[0][1] if seeds[0][0] is None
               else combine_seeds(seeds, episode_stats, pooled=WALL_CLOCK))
        row.update(policy_spec=p, policy=names[p], label=entry.title, family=family,
                   group=entry.group or family, deterministic_scenario=deterministic,
                   bounds={"yaw_rate_error_radps": yaw, "sideslip_deg": beta})
        rows.append(row)
    add_vs_oracle(rows)
    return rank(rows)


def _rate(rows: list[dict], key: str, interval: bool = True) -> str:
    """``k/n (lo–hi %)`` with the Wilson 95 % interval, or ``k/n`` without one."""
    k, n = sum(bool(r[key]) for r in rows), len(rows)
    if not interval:
        return f"{k}/{n}"
    lo, hi = wilson_interval(k, n)
    return f"{k}/{n} ({100 * lo:.0f}–{100 * hi:.0f} %)"


def no_interval(e: dict) -> bool:
    """A single policy on a deterministic scenario (every seed its one episode): one observation,
    no interval (a configuration's training seeds are samples)."""
    return bool(e["deterministic"]) and "training_seeds" not in e


def _largest_passed(entries: list[tuple[dict, list[dict]]], key: str, fmt: str) -> str:
    """The largest swept value (``key``) whose episodes all pass, and the smallest that fails."""
    passed, failed = [], []
    for _, rows in entries:
        value = rows[0][key]
        (passed if all(r[_pass_key(r)] for r in rows) else failed).append(value)
    best = fmt.format(max(passed)) if passed else "none"
    first_fail = fmt.format(min(failed)) if failed else "none"
    return f"{best} (first failure: {first_fail})"


def _pass_key(row: dict) -> str | None:
    return next((k for k in row if k.endswith("_pass")), None)


def _mean(entries: list[tuple[dict, list[dict]]], key: str, fmt: str) -> str:
    return fmt.format(float(np.mean([r[key] for _, rows in entries for r in rows])))


def family_summary(name: str, entries: list[tuple[dict, list[dict]]]) -> str:
    """The suite table's cell of family ``name`` over its [(board entry, episode rows)] (the
    family's :class:`~hubev_gym.criteria.FamilySummary`; "—" for a family without one, or one not
    registered here, e.g. of a board written elsewhere)."""
    record = next((f for f in families() if f.name == name), None)
    summary = None if record is None else record.summary
    if summary is None:
        return "—"
    stat = {"mean": _mean, "largest_passed": _largest_passed}
    return f"{summary.header}: " + ", ".join(stat[p.statistic](entries, p.key, p.fmt) for p in summary.parts)


def suite_summary(board: dict[str, list[dict]]) -> list[dict]:
    """One row per (group, policy) of a suite's board: episodes, completion and the family's own
    pass rate with Wilson 95 % intervals (none where every entry of the group is a deterministic
    scenario and the policy is not a configuration, :func:`no_interval`: a fixed set of
    episodes, not a sample), mean battery energy and motor loss per episode, and the
    family's summary (:func:`family_summary`: e.g. the largest near-limit demand passed). Policies
    within a group are ordered by the leaderboard's ranking rule, with the family's pass rate for
    within bounds (:func:`~hubev_gym.tools.board_stats.ranking_key`: energy only among policies that
    complete every episode); a configuration's episodes are pooled over its training seeds."""
    groups: dict[str, dict[str, list[tuple[dict, list[dict]]]]] = {}
    for entries in board.values():
        for e in entries:
            groups.setdefault(e["group"], {}).setdefault(e["policy"], []).append((e, e["episode_rows"]))
    out = []
    for group, by_policy in groups.items():
        rows_out = []
        for policy, ent in by_policy.items():
            rows = [r for _, rs in ent for r in rs]
            family_name = ent[0][0]["family"]
            pkey = _pass_key(rows[0])
            sampled = not all(no_interval(e) for e, _ in ent)
            row = {"group": group, "family": family_name, "policy": policy, "entries": len(ent),
                   "episodes": len(rows), "completed": _rate(rows, "completed", sampled),
                   "passed": _rate(rows, pkey, sampled) if pkey else "—",
                   "battery_energy_kj": float(np.mean([r["battery_energy_kj"] for r in rows])),
                   "motor_loss_kj": float(np.mean([r["motor_loss_kj"] for r in rows])),
                   "_key": ranking_key(Fraction(sum(bool(r["completed"]) for r in rows), len(rows)),
                                       Fraction(sum(bool(r[pkey]) for r in rows), len(rows)) if pkey
                                       else Fraction(0),
                                       float(np.mean([r["battery_energy_kj"] for r in rows])))}
            row["family_summary"] = family_summary(family_name, ent)
            rows_out.append(row)
        rows_out.sort(key=lambda r: (r["_key"], r["policy"]))  # ties: by name, as on the board
        for r in rows_out:
            del r["_key"]
        out.extend(rows_out)
    return out


def suite_markdown(summary: list[dict], suite: str) -> str:
    """The suite summary as a Markdown table."""
    lines = [f"## Suite `{suite}`: summary per group", "",
             "Completed and passed: episodes (Wilson 95 % interval; none for a group of "
             "deterministic scenarios, whose episodes are a fixed set, not a sample); passed is the "
             "family's own criterion (near-limit: completed inside the lane; ESC: the standard's "
             "yaw-rate and displacement limits; ...). Energy: mean per episode.", "",
             "| group | policy | episodes | completed | passed | battery kJ | motor loss kJ | family |",
             "|---|---|---|---|---|---|---|---|"]
    for r in summary:
        lines.append(f"| {r['group']} | {r['policy']} | {r['episodes']} | {r['completed']} | {r['passed']} "
                     f"| {r['battery_energy_kj']:.1f} | {r['motor_loss_kj']:.2f} | {r['family_summary']} |")
    return "\n".join(lines + [""])


def _spread(e: dict, key: str, fmt: str) -> str:
    """`` (seeds min to max)`` of a configuration's per-seed values, or nothing."""
    lo, hi = e.get(f"{key}_seed_min"), e.get(f"{key}_seed_max")
    return "" if lo is None else f" (seeds {fmt.format(lo)} to {fmt.format(hi)})"


def _cell(e: dict, key: str, fmt: str) -> str:
    """A metric's cell, by its support (:data:`SUPPORT`): a rate with its Wilson interval
    ``90 [70, 97]``; a non-negative metric with its bootstrap interval ``1.25 [0.62, 2.11]``; a
    signed one as mean ± Student-t half-width ``940 ± 148``; an interval that rounds to the mean
    is not shown; a continuous metric over fewer than :data:`~hubev_gym.tools.board_stats.MIN_N`
    samples shows ``1.99 (n=3)``; a single policy on a deterministic scenario shows the mean
    only (:func:`no_interval`; wall time keeps its interval); a configuration's training-seed
    spread comes last."""
    text = fmt.format(e[f"{key}_mean"])
    if no_interval(e) and key not in WALL_CLOCK:
        return text + _spread(e, key, fmt)
    if SUPPORT[key] != BINARY and e[f"{key}_n"] < MIN_N:
        text += f" (n={e[f'{key}_n']})"
    elif SUPPORT[key] == REAL:
        ci = e[f"{key}_ci95"]
        if math.isfinite(ci) and float(fmt.format(ci)) != 0.0:
            text += " ± " + fmt.format(ci)
    else:
        lo, hi = fmt.format(e[f"{key}_lo"]), fmt.format(e[f"{key}_hi"])
        if not lo == hi == text:
            text += f" [{lo}, {hi}]"
    return text + _spread(e, key, fmt)


def _vs_oracle_cell(e: dict) -> str:
    value = e.get(VS_ORACLE)
    return "—" if value is None else f"{value:+.1f}" + _spread(e, VS_ORACLE, "{:+.1f}")


def rank_text(e: dict) -> str:
    """``5`` or, for a rank shared with another entry, ``5=``."""
    return f"{e['rank']}=" if e.get("rank_shared") else str(e["rank"])


def _deterministic_note(entries: list[dict]) -> str:
    """What a table of a deterministic scenario says about its intervals; nothing otherwise."""
    if not entries[0].get("deterministic_scenario"):
        return ""
    varying = [e["policy"] for e in entries if not e["deterministic"]]
    rule = ("a policy's row has no interval (ctrl ms/step aside), a configuration's intervals are over "
            "its training seeds")
    if not varying:
        return f" Deterministic scenario and policies: every seed gives the same episode; {rule}."
    return (f" Deterministic scenario: every seed gives the same episode of a deterministic policy; {rule}; "
            f"{', '.join(varying)}: episodes differ, intervals over them.")


def markdown(board: dict[str, list[dict]], command: str | None = None) -> str:
    headers = {m.key: m.header for m in METRICS}
    fmts = {m.key: m.fmt for m in METRICS}
    lines = ["# HubEV-Gym leaderboard", ""]
    if command:
        lines += [f"Reproduce: `{command}`", ""]
    first = next(iter(board.values()))[0]
    every = [e for entries in board.values() for e in entries]
    bounds = first["bounds"]
    rule = RANKING_RULE.format(yaw=bounds["yaw_rate_error_radps"], beta=bounds["sideslip_deg"])
    lines += [f"{STATISTICS} {rule}."]
    if any(VS_ORACLE in e for e in every):
        lines += ["", f"{VS_ORACLE_HEADER}: 100 (L − L_oracle)/L_oracle, L the mean motor loss over the "
                  "seeds both this policy and the exact_loss oracle completed; — for a policy that "
                  "failed an episode."]
    if any("training_seeds" in e for e in every):
        lines += ["", "(N seeds): a configuration's training seeds, each evaluated on the same env seeds; "
                  "values are means over training seeds of each seed's mean, intervals over the pooled "
                  "episodes (on a deterministic scenario over the seeds), (seeds a to b) the smallest and "
                  "largest per-seed value."]
    lines.append("")
    for env_id, entries in board.items():
        seeds = entries[0]["seeds"]
        note = _deterministic_note(entries)
        lines += [f"## {env_id}", "", f"{len(seeds)} episodes, seeds {seeds[0]}..{seeds[-1]}.{note}", ""]
        extra = [k[:-5] for k in entries[0] if k.endswith("_mean") and k.startswith(criteria_prefixes())]
        oracle = VS_ORACLE in entries[0]
        cut = MD_COLUMNS.index("motor_loss_kj") + 1
        cols = (["rank", "policy"] + [headers[k] for k in MD_COLUMNS[:cut]] + [VS_ORACLE_HEADER] * oracle
                + [headers[k] for k in MD_COLUMNS[cut:]] + extra + ["failures"])
        lines += ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
        for e in entries:
            cells = [rank_text(e), e["policy"]] + [_cell(e, k, fmts[k]) for k in MD_COLUMNS[:cut]]
            cells += [_vs_oracle_cell(e)] * oracle + [_cell(e, k, fmts[k]) for k in MD_COLUMNS[cut:]]
            cells += [f"{e[k + '_mean']:.3g}" for k in extra]
            cells.append(", ".join(e["failures"]) or "—")
            lines.append("| " + " | ".join(cells) + " |")
        for policy, why in entries[0].get("not_run", {}).items():
            lines += ["", f"Not run: {policy} ({why})."]
        lines.append("")
    return "\n".join(lines)


BOARD_FILES = ("leaderboard.md", "leaderboard.csv", "leaderboard.json", "suite_summary.csv")
"""What ``hubev-leaderboard --out`` writes: ``--overwrite`` replaces all of them."""


def write_outputs(board: dict[str, list[dict]], out: Path, command: str | None = None,
                  suite: str | None = None) -> list[Path]:
    """``leaderboard.md``, ``.csv``, ``.json`` in ``out``; for a suite also ``suite_summary.csv``,
    the summary on top of the Markdown and under ``suite`` in the JSON. Written as one set
    (:class:`~hubev_gym.tools.outputs.OutputSet`): staged, renamed into place, ``manifest.json`` last."""
    with OutputSet(out, command=command, replaces=BOARD_FILES) as staged:
        _write_board_files(board, staged.dir, command, suite)
        return staged.commit()


def _write_board_files(board: dict[str, list[dict]], out: Path, command: str | None,
                       suite: str | None) -> list[Path]:
    md = out / "leaderboard.md"
    summary = suite_summary(board) if suite else None
    text = markdown(board, command)
    if summary is not None:
        head, _, rest = text.partition("\n## ")
        text = head + suite_markdown(summary, suite) + "\n## " + rest
    md.write_text(text)
    paths = [md]
    if summary is not None:
        sp = out / "suite_summary.csv"
        with sp.open("w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=list(summary[0]))
            writer.writeheader()
            writer.writerows(summary)
        paths.append(sp)
    rows = [{**e, "training_seeds": " ".join(map(str, e.get("training_seeds", [])))}
            for entries in board.values() for e in entries]
    head = ["label", "env_id", "group", "rank", "policy", "policy_spec", "episodes", "deterministic",
            "wall_time_s"]
    for m in METRICS:
        head += [f"{m.key}_{s}" for s in ("mean", "lo", "hi", "n")] + [f"{m.key}_ci95"] * (m.support == REAL)
    head += [VS_ORACLE, "training_seeds"] + [f"{k}_seed_{m}" for k in SPREAD for m in ("min", "max")]
    csv_path = out / "leaderboard.csv"
    with csv_path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=head, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    import scipy

    import hubev_gym

    meta = {"command": command, "ranking_rule": RANKING_RULE, "statistics": STATISTICS,
            "support": SUPPORT, "min_n": MIN_N, "bootstrap_resamples": BOOTSTRAP_RESAMPLES,
            "bootstrap_seed": BOOTSTRAP_SEED, "python": platform.python_version(),
            "hubev_gym": hubev_gym.__version__, "numpy": np.__version__, "scipy": scipy.__version__}
    js = out / "leaderboard.json"
    doc = {"meta": meta, "board": board} if summary is None else {
        "meta": {**meta, "suite": suite}, "suite": summary, "board": board}
    js.write_text(json.dumps(_finite(doc), indent=2))
    return paths + [csv_path, js]


def _finite(obj):
    """NaN and inf → None (strict JSON), numpy scalars → Python numbers."""
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj
