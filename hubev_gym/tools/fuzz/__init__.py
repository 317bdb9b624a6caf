"""``hubev-fuzz``: the permanent fault campaign (issue 15), tried as a hostile or careless user would.

Three categories, each with its invariants:

**actions** (``--steps N`` env steps, spread evenly over every registered id × every action mode
of :data:`~hubev_gym.actions.ACTION_MODES`). Each (id, mode) runs *programs*: a reset seed and
a list of segments drawn by hypothesis — ``uniform`` (in [−1, 1], as float32/float64/float16/int
arrays, lists and tuples), ``bang`` (±1), ``bounds`` (edge values: ±1, ±0, the next float past ±1,
subnormals, float32 max), ``outside`` (|a| up to 10³), ``huge`` (finite, at least one |a_i| ≥
1e300, e.g. ±1e308), ``nonfinite`` (NaN / ±inf in at least one entry), ``shape`` (short, long,
scalar, column, row, empty, ragged) and ``dtype`` (complex, numeric and text strings, bytes,
object arrays, a dict). Invariants: a valid or finite out-of-range action steps, with the
observation finite and inside ``observation_space``, the reward and ``info["cost"]`` finite, and
``info["action_clipped"]`` set when an entry lies outside [−1, 1]; a NaN/inf action raises
``ValueError``; a wrong shape or a complex / string / object / dict action raises ``ValueError`` or
``TypeError`` whose message names the action; a refused action leaves the env's state untouched
(a fingerprint of every array and number the env and its wrappers hold, and the RNG state, is
compared before and after).

**configs** (``--configs M`` generated ``gym.make`` calls). Each case is an id plus one to three
perturbed fields, drawn from the dataclass metadata (:func:`hubev_gym.config.fields.bounded`): a
top-level keyword of :class:`~hubev_gym.envs.options.EnvOptions`, a field of
``scenario_overrides`` / ``vehicle_overrides`` / ``controller_overrides`` (any leaf of
:class:`~hubev_gym.config.scenario.ScenarioParams`, ``VehicleParams``, ``ControllerParams``), of ``reward``
/ ``cost`` or of a ``randomize`` mapping; its value is of a class: ``in_range``, ``at_bound``
(exactly a bound, or the next float inside), ``out_of_range``, ``wrong_type``, ``nonfinite``,
``huge`` (±1e300, 1e308, 1e12 × the shipped value, 10⁴⁰⁰ for an int), ``tiny`` (1e−12 × the
shipped value, the smallest subnormal) or ``long`` (10⁵ items or characters); several fields
make the class ``combined``. Invariant: either ``gym.make`` raises
``ConfigError`` / ``ValueError`` whose message names the argument (the keyword, as a word, or the
override's dotted field or its leaf name) in at most 2,000 characters, or the env resets and steps
``--config-steps`` K steps with finite, in-space observations, finite rewards and costs, within
``--timeout`` seconds of wall time. A value that breaks its field's declared bounds or type must
be refused. Each case runs in a worker process killed at the timeout, so a hang in compiled code
(deaf to SIGINT) cannot freeze the campaign; a killed or dead worker is a failure (``hang``,
``worker_died``). Accepted extreme values that ran fine are listed as *notes* (not failures).

**determinism** (``--determinism D`` comparisons, ids round-robin): an episode of 150 seeded steps
is bit-identical (observations, rewards, flags) when repeated on the same env, after episodes with
other seeds, on an env rebuilt by ``pickle``, and in another worker process.

How the cases are drawn. A hypothesis property stops at its first failure and shrinks it, while
a campaign must count every case tried, passed and failed, so hypothesis's runner is used only to
*draw*: the action programs come from a ``@given`` property run with ``settings(max_examples=...,
phases=[Phase.generate], database=None)`` and a fixed ``@seed`` whose body only records the
example; hypothesis is good at what actions need (edge floats first: ±0, ±1, subnormals, NaN,
float extremes). Hypothesis also mixes constants of the loaded local modules into its draws, which
would make the cases depend on what the process imported before (a test session draws other cases
than the command): that is switched off during the draw. Each (id, mode) also runs a fixed
:func:`sweep_program` first, so every bad dtype and shape variant is reached at any budget. The
configurations come from a seeded generator over the metadata instead,
stratified over (field, value class) pairs: hypothesis's generation concentrates on the first
choices of a ``sampled_from`` (in a 300-case trial, 85 in-range cases and 6 huge ones, a third of
them near-duplicates), while every pair must be reached at a campaign's budget (about 1,600
pairs: pass p takes every pair in its variant p, so 2,000 configs try each pair once, in
its first variant, and a quarter of them in their second). Same
``--seed`` → same cases (for one hypothesis version).

Exit status 1 if any case failed, else 0. ``--json PATH`` writes the whole report; ``--replay
JSON`` reruns one action program (printed with each action failure) in this process.
"""

from __future__ import annotations

import json
import math
import os
import sys
import time
from typing import Any

import numpy as np

from hubev_gym.tools.fuzz.actions import action_program_strategy, run_action_program, state_fingerprint
from hubev_gym.tools.fuzz.common import (
    ACTION_CATEGORIES,
    BAD_DTYPES,
    BAD_SHAPES,
    CATEGORIES,
    CONFIG_CATEGORIES,
    EDGE_VALUES,
    VALID_DTYPES,
    VALUE_CLASSES,
    Tally,
    hubev_env_ids,
)
from hubev_gym.tools.fuzz.configs import config_leaves, config_repro, draw_config_cases, value_for
from hubev_gym.tools.fuzz.workers import Pool


# ----------------------------------------------------------------------------------- campaign
def _draw(strategy: Any, n: int, seed: int) -> list:
    """``n`` examples of ``strategy`` from a ``@given`` property that records them (see the
    module docstring for why)."""
    import contextlib

    from hypothesis import HealthCheck, Phase, given, settings
    from hypothesis import seed as hseed

    out: list = []
    if n <= 0:
        return out
    # Hypothesis (>= 6.131) mixes constants found in the *loaded local modules* into its draws,
    # so the same @seed draws other cases in a test session that has imported more modules than
    # the command: switched off here (a private hook; skipped if a version lacks it) so that the
    # cases depend on --seed alone.
    try:
        from hypothesis.internal.conjecture import providers
        from hypothesis.internal.conjecture.providers import Constants

        constants = getattr(providers, "_get_local_constants", None)
        no_locals = contextlib.nullcontext() if constants is None else _patched(
            providers, "_get_local_constants", Constants)
    except ImportError:  # pragma: no cover
        no_locals = contextlib.nullcontext()

    @hseed(seed)
    @settings(max_examples=n, database=None, phases=[Phase.generate], deadline=None,
              suppress_health_check=list(HealthCheck), derandomize=False)
    @given(strategy)
    def record(example: Any) -> None:
        out.append(example)

    with no_locals:
        record()
    return out[:n]


class _patched:
    """Replace ``obj.name`` by ``value`` inside a ``with`` block."""

    def __init__(self, obj: Any, name: str, value: Any):
        self.obj, self.name, self.value = obj, name, value

    def __enter__(self) -> None:
        self.saved = getattr(self.obj, self.name)
        setattr(self.obj, self.name, self.value)

    def __exit__(self, *exc: Any) -> None:
        setattr(self.obj, self.name, self.saved)


def sweep_program(k: int, seed: int) -> dict:
    """A fixed program for the k-th (id, mode): one bad dtype and one bad shape (cycling over
    the variants with k), a NaN, an inf, a huge finite action and edge values, so every variant
    is reached at any budget whatever hypothesis draws."""
    return {"seed": seed + k, "segments": [
        {"kind": "uniform", "n": 2, "rng": k, "dtype": VALID_DTYPES[k % len(VALID_DTYPES)]},
        {"kind": "dtype", "variant": BAD_DTYPES[k % len(BAD_DTYPES)], "rng": k},
        {"kind": "shape", "variant": BAD_SHAPES[k % len(BAD_SHAPES)]},
        {"kind": "nonfinite", "values": [math.nan, 0.0, 0.0, 0.0]},
        {"kind": "nonfinite", "values": [0.5, -math.inf, 0.0, math.inf]},
        {"kind": "huge", "values": [1e308, -sys.float_info.max, 0.5, 1e300]},
        {"kind": "bounds", "n": 2, "values": list(EDGE_VALUES[k % 7:k % 7 + 4])},
    ]}


def run_campaign(steps: int = 2000, configs: int = 60, seed: int = 0, ids: list[str] | None = None,
                 modes: list[str] | None = None, determinism: int = 12, config_steps: int = 20,
                 timeout: float = 30.0, workers: int | None = None, progress: bool = False) -> dict:
    """Run the campaign; returns ``{"tried", "failed", "kinds", "failures", "notes", "seconds",
    "settings"}`` (``tried``/``failed`` per category of :data:`CATEGORIES`)."""
    import gymnasium as gym

    from hubev_gym.actions import ACTION_MODES

    t_start = time.perf_counter()
    all_ids = hubev_env_ids()
    ids = list(ids or all_ids)
    unknown = [i for i in ids if i not in all_ids]
    if unknown:
        raise ValueError(f"--ids: unknown id(s) {unknown} (known: {', '.join(all_ids)})")
    modes = list(modes or ACTION_MODES)
    workers = workers or max(1, min(os.cpu_count() or 1, 4))
    # warm the compiled kernels in this process: forked workers inherit them
    warm = gym.make(ids[0])
    warm.reset(seed=0)
    warm.step(warm.action_space.sample())
    tasks, labels = _action_tasks(ids, modes, steps, seed, timeout)
    cases = draw_config_cases(ids, configs, seed + 1)
    for j, case in enumerate(cases):
        tasks.append(("config", {"case": case, "steps": config_steps, "seed": seed + j}, timeout))
        labels.append({"category": case["category"], "repro": config_repro(case)})
    trace_pairs = _determinism_tasks(ids, modes, determinism, seed, timeout, tasks, labels)
    tally = Tally()
    traces = _run_tasks(tasks, labels, workers, tally, progress, t_start)
    for i, (j,) in trace_pairs.items():
        if i in traces and j in traces:
            if traces[i] == traces[j]:
                tally.ok("determinism")
            else:
                tally.fail("determinism", "differs_other_process", "the same seeded episode differs in "
                           "another process", labels[i]["repro"])
    report = tally.as_dict()
    report["seconds"] = round(time.perf_counter() - t_start, 1)
    report["settings"] = {"steps": steps, "configs": configs, "seed": seed, "ids": ids, "modes": modes,
                          "determinism": determinism, "config_steps": config_steps, "timeout": timeout,
                          "workers": workers, "configs_drawn": len(cases)}
    return report


def _action_tasks(ids: list[str], modes: list[str], steps: int, seed: int,
                  timeout: float) -> tuple[list[tuple[str, dict, float]], list[dict]]:
    """The action-program tasks (kind, payload, timeout [s]) and their labels: ``steps`` spread
    over every (id, mode) pair, each pair a sweep program plus its share of drawn programs."""
    tasks: list[tuple[str, dict, float]] = []
    labels: list[dict] = []
    combos = [(i, m) for i in ids for m in modes]
    if steps <= 0:
        return tasks, labels
    per = [steps // len(combos) + (1 if k < steps % len(combos) else 0) for k in range(len(combos))]
    n_programs = max(len(combos), steps // 60)
    programs = _draw(action_program_strategy(), n_programs, seed)  # plus one sweep_program per pair
    for k, ((env_id, mode), budget) in enumerate(zip(combos, per, strict=True)):
        if budget <= 0:
            continue
        mine = [sweep_program(k, seed)] + programs[k::len(combos)]
        tasks.append(("actions", {"id": env_id, "mode": mode, "budget": budget, "programs": mine},
                      timeout + 0.02 * budget))
        labels.append({"category": "actions.valid", "repro": f"gym.make({env_id!r}, action_mode={mode!r})"})
    return tasks, labels


def _determinism_tasks(ids: list[str], modes: list[str], determinism: int, seed: int, timeout: float,
                       tasks: list[tuple[str, dict, float]], labels: list[dict]) -> dict[int, list[int]]:
    """Append ``determinism`` comparison tasks (and their labels); returns {task index: [index of
    its trace in another process]} for the ``other_process`` ones."""
    hows = ("same_env", "after_other_seeds", "pickled", "other_process")
    trace_pairs: dict[int, list[int]] = {}
    for j in range(determinism):
        env_id = ids[j % len(ids)]
        payload = {"id": env_id, "mode": modes[j % len(modes)], "seed": seed + 1000 + j, "steps": 150,
                   "how": hows[j % len(hows)]}
        tasks.append(("determinism", payload, timeout + 60))
        labels.append({"category": "determinism", "repro": f"{payload}"})
        if payload["how"] == "other_process":
            trace_pairs[len(tasks) - 1] = [len(tasks)]
            tasks.append(("trace", payload, timeout + 60))
            labels.append({"category": "determinism", "repro": f"{payload}"})
    return trace_pairs


def _run_tasks(tasks: list[tuple[str, dict, float]], labels: list[dict], workers: int, tally: Tally,
               progress: bool, t_start: float) -> dict[int, str]:
    """Run the tasks in ``workers`` killable processes, tallying each result (a hang, a dead
    worker, a campaign error, or the task's own tally); returns the traces by task index."""
    traces: dict[int, str] = {}
    done = [0]

    def on_result(i: int, result: dict) -> None:
        done[0] += 1
        if progress and done[0] % 50 == 0:
            print(f"  ... {done[0]}/{len(tasks)} tasks, {time.perf_counter() - t_start:.0f} s",
                  file=sys.stderr, flush=True)
        lab = labels[i]
        if "hang" in result:
            tally.fail(lab["category"], "hang", f"no result within {result['hang']:.0f} s (worker killed)",
                       lab["repro"])
        elif "died" in result:
            tally.fail(lab["category"], "worker_died", f"the worker process died (exit code "
                       f"{result['died']})", lab["repro"])
        elif "error" in result:
            tally.fail(lab["category"], "campaign_error", result["error"], lab["repro"])
        else:
            if "trace" in result:
                traces[i] = result["trace"]
            if "tried" in result:
                tally.merge(result)

    Pool(workers).run(tasks, on_result)
    return traces


def format_report(report: dict, show: int = 12) -> str:
    s = report["settings"]
    lines = [f"hubev-fuzz: seed {s['seed']}, {s['steps']} action steps over {len(s['ids'])} ids x "
             f"{len(s['modes'])} action modes, {s['configs_drawn']} configs ({s['config_steps']} steps "
             f"each, timeout {s['timeout']:g} s), {s['determinism']} determinism comparisons, "
             f"{s['workers']} workers, {report['seconds']} s", "",
             f"{'category':<24} {'tried':>8} {'passed':>8} {'failed':>8}"]
    tot = [0, 0]
    for cat in CATEGORIES:
        t, f = report["tried"].get(cat, 0), report["failed"].get(cat, 0)
        tot[0] += t
        tot[1] += f
        lines.append(f"{cat:<24} {t:>8} {t - f:>8} {f:>8}")
    lines.append(f"{'total':<24} {tot[0]:>8} {tot[0] - tot[1]:>8} {tot[1]:>8}")
    if report["kinds"]:
        lines += ["", "failures by kind:"]
        lines += [f"  {n:>7}  {key}" for key, n in sorted(report["kinds"].items(), key=lambda kv: -kv[1])]
        lines += ["", f"first failures (one per kind, up to {show}):"]
        seen: set = set()
        shown = 0
        for f in report["failures"]:
            key = (f["category"], f["kind"])
            if key in seen or shown >= show:
                continue
            seen.add(key)
            shown += 1
            lines += [f"- [{f['category']}] {f['kind']}: {f['detail']}", f"    reproduce: {f['repro']}"]
    if report["notes"]:
        lines += ["", f"notes: {len(report['notes'])} extreme values accepted (ran fine), e.g.:"]
        lines += [f"    {n['accepted_and_ran']}" for n in report["notes"][:5]]
    return "\n".join(lines)


def replay(spec: str) -> int:
    """Rerun one action program in this process, printing every failure."""
    data = json.loads(spec)
    tally = Tally()
    used = run_action_program(data["id"], data["mode"], data["program"], 10**9, tally)
    print(f"{used} calls; failures: {sum(tally.failed.values())}")
    for f in tally.failures:
        print(f"- [{f['category']}] {f['kind']}: {f['detail']}")
    return 1 if tally.failed else 0


SOAK_GROWTH_LIMIT_MB = 20.0
"""Resident-memory growth allowed between 10 % and 100 % of a soak (the first 10 % warm caches)."""


def _rss_mb() -> float:
    """Resident set size of this process [MB] (Linux ``/proc``; the peak RSS elsewhere)."""
    try:
        with open("/proc/self/statm", encoding="ascii") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6
    except (OSError, ValueError, IndexError):
        import resource

        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3


def soak(steps: int, seed: int = 0, env_id: str = "HubEV-Random-v0") -> dict:
    """Memory over a long run: ``steps`` env steps of uniform random actions on ``env_id``
    (reset, with the next seed, whenever an episode ends); the resident memory after 10 % of the
    steps and at the end, and the episodes run. A leak per step shows as growth."""
    import gymnasium as gym

    if steps < 10:
        raise ValueError(f"soak: steps = {steps} must be >= 10")
    env = gym.make(env_id)
    rng = np.random.default_rng(seed)
    env.reset(seed=seed)
    episodes, start = 1, None
    for k in range(1, steps + 1):
        _, _, terminated, truncated, _ = env.step(rng.uniform(-1.0, 1.0, env.action_space.shape)
                                                  .astype(np.float32))
        if terminated or truncated:
            env.reset(seed=seed + episodes)
            episodes += 1
        if k == steps // 10:
            start = _rss_mb()
    end = _rss_mb()
    env.close()
    return {"steps": steps, "episodes": episodes, "rss_mb_at_10pct": start, "rss_mb_end": end,
            "growth_mb": end - start, "passed": end - start <= SOAK_GROWTH_LIMIT_MB}


__all__ = ["ACTION_CATEGORIES", "BAD_DTYPES", "BAD_SHAPES", "CATEGORIES", "CONFIG_CATEGORIES", "EDGE_VALUES",
           "SOAK_GROWTH_LIMIT_MB", "VALID_DTYPES", "VALUE_CLASSES", "Pool", "Tally", "config_leaves",
           "config_repro", "draw_config_cases", "format_report", "hubev_env_ids", "replay",
           "run_action_program", "run_campaign", "soak", "state_fingerprint", "sweep_program", "value_for"]
