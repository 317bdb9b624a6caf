"""``hubev-fuzz``: the permanent fault campaign (issue 15), tried as a hostile or careless user would.

Four category families, each with its invariants:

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

**artefacts** (``--artefacts N`` command cases, ``--artefact-bounds K`` fields): hostile
and careless-user files given to the real commands, each case a subprocess ``python -m
hubev_gym.cli.<command>`` (:mod:`~hubev_gym.tools.fuzz.artefact_cases` lists them, built by
:mod:`~hubev_gym.tools.fuzz.artefacts`). The genuine artefacts they are made from are built once
per campaign in a temporary folder, by subprocess too (this package imports nothing of
``agents``): a two-episode dataset (``hubev-dataset``), a 128-step SAC run with its checkpoint
and replay buffer (``hubev-train``), a shipped agent of ``agents/pretrained`` (copied), the config
folder (copied). Categories and cases:

- ``artefacts.datasets`` (``hubev-train --init-from``): a ``metadata.json`` without
  ``observation_space`` whose ``env_spec`` entry point is ``os:system`` or ``runpy:run_path``
  (Minari's own loader would make it), nine tampered fields (a non-HubEV or entry-point env id, a
  scenario path, a residual base ``os:system``, an option out of range, wrong types, no ``hubev``
  section), a metadata file that is no object, no JSON, or 5 MiB; actions of NaN, 1e30 or 1.5
  (outside the action space), an infinite observation or reward; an HDF5 external link.
- ``artefacts.runs`` (``hubev-train --resume``): every pickled entry of the checkpoint replaced
  by a payload (must resume, rc 0, nothing unpickled), ``latest.json`` naming a file outside the
  run (relative, absolute, a symlinked checkpoint), nine fields out of place, four malformed
  files (a list, ``{}``, no JSON, a null model); the replay buffer or statistics symlinked
  outside; a pickled replay buffer or statistics file without ``--trust-pickle``.
- ``artefacts.models`` (``hubev-eval --policy``): a ``policy.pth`` of 129 MiB of zeros (a small
  zip), a directory declaring 3 GiB (with and without ``--trust-pickle``) or understating the
  size, a ``.pth`` whose own member inflates past the cap, five sidecar values out of range; the
  shipped agent with its pickled entries replaced by payloads must still evaluate.
- ``artefacts.yaml``: a ``--config`` nested 500 lists deep and one with a duplicate key
  (``hubev-train``); a ``HUBEV_CONFIG_DIR`` whose ``dlc_high_mu.yaml`` is nested 500 deep, read by
  ``hubev-sim`` and by ``hubev-eval`` (refused), while another scenario of the folder runs; a
  scenario file with a duplicate key, of 10 MB (the cap is 1 MB), an alias bomb (``hubev-sim``).
- ``artefacts.tiny``: ``mpc.yaw_moment_increment_max_nm`` = 1e-205,
  ``allocation.loss_eval_min_torque_nm`` = 1e-300, ``phase_plane.half_width_radps`` = 5e-324, in
  the controller file of a ``HUBEV_CONFIG_DIR`` (``hubev-sim``) and as ``hubev-eval --env-kwarg
  controller_overrides=...``.
- ``artefacts.disk_full`` (only where a tmpfs can be mounted, else a note): ``hubev-dataset``
  writing into a 2 MB tmpfs left with 16 kB, ``hubev-tune`` with its ``--out`` there and with its
  ``--storage`` there.
- ``artefacts.bounds`` (in a worker, :mod:`~hubev_gym.tools.fuzz.bounds`; the whole sweep is
  tests/test_bounds_sweep.py): a seeded sample of K numeric fields of the vehicle, controller and
  scenario files, env options, reward and cost (all of them if K is large), each at each of its
  bounds (the next float inside an open one), where the env resets and the ``reference`` policy
  steps ``--artefact-steps`` times with finite observations and rewards (or a check between
  fields refuses it in one line), and just past each bound, where it is refused by a one-line
  ``ConfigError`` naming the field's dotted path.

Invariants of a command case: (a) a hostile or invalid input exits non-zero (not by a signal) with
stderr exactly one line starting ``<prog>: ``, no ``Traceback``, naming the file and the field
(the line ``hubev_gym: compiling kernels ...`` of a first run is not counted); a legitimate
control input exits 0; (b) no code ran: each pickle-bearing artefact carries a payload whose
unpickling writes a marker file (a stored env spec runs a command or a script that would), and the
marker is absent afterwards; (c) nothing half-written: the files of the output folder and of the
inputs (the run folder for a resume) are the same before and after a refused case (a snapshot of
every file's bytes and every symlink), and no ``.hubev-staging-*`` is left anywhere in the case's
folder; (d) each command exits within ``--artefact-timeout`` seconds, else its process group is
killed (a ``hang``). A case fails with the first broken invariant as its kind (``hang``,
``code_ran``, ``crashed``, ``accepted``, ``traceback``, ``not_one_line``, ``does_not_name``,
``half_written``, ``staging_left``, ``control_failed``, ``stderr_says``), all of them in the
detail. Budget: the first ``len(KINDS)`` cases are one of every kind (its first variant), then the
other variants follow in an order drawn from ``--seed`` (``--artefacts 100`` runs every case);
``--artefact-case NAME`` runs the cases whose name starts with NAME. Without the rl extra
(stable_baselines3, h5py, minari) the dataset, run, model, agent-config and disk-full cases are
skipped with a note, and without optuna the ``hubev-tune`` ones; a genuine artefact that cannot be
made is a failure (``setup_failed``). The artefact family runs only when asked for:
:func:`run_campaign`'s default is none, ``hubev-fuzz``'s :data:`DEFAULT_ARTEFACTS` cases and
:data:`DEFAULT_ARTEFACT_BOUNDS` fields (about 2 min on 2 cores).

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
from pathlib import Path
from typing import Any

import numpy as np

from hubev_gym.tools.fuzz.actions import action_program_strategy, run_action_program, state_fingerprint
from hubev_gym.tools.fuzz.artefact_cases import CASE_TIMEOUT_S, CASES, KINDS, select_cases
from hubev_gym.tools.fuzz.artefact_checks import cleanup, prepare
from hubev_gym.tools.fuzz.bounds import sample_fields
from hubev_gym.tools.fuzz.common import (
    ACTION_CATEGORIES,
    ALL_CATEGORIES,
    ARTEFACT_CATEGORIES,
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

DEFAULT_ARTEFACTS = 40
"""Artefact command cases at the default budget: every kind of :data:`KINDS` once, then further
variants (see :func:`~hubev_gym.tools.fuzz.artefact_cases.select_cases`)."""
DEFAULT_ARTEFACT_BOUNDS = 40
"""Fields of the bounds sweep at the default budget (a seeded sample)."""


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
                 timeout: float = 30.0, workers: int | None = None, progress: bool = False,
                 artefacts: int = 0, artefact_bounds: int = 0,
                 artefact_steps: int = 20, artefact_timeout: float = CASE_TIMEOUT_S,
                 artefact_cases: list[str] | None = None) -> dict:
    """Run the campaign; returns ``{"tried", "failed", "kinds", "failures", "notes", "artefacts",
    "seconds", "settings"}`` (``tried``/``failed`` per category of :data:`ALL_CATEGORIES`). The
    artefact cases run only when asked for (``hubev-fuzz`` asks for :data:`DEFAULT_ARTEFACTS`
    and :data:`DEFAULT_ARTEFACT_BOUNDS`)."""
    import gymnasium as gym

    from hubev_gym.actions import ACTION_MODES

    t_start = time.perf_counter()
    unknown = [p for p in artefact_cases or [] if not any(c.name.startswith(p) for c in CASES)]
    if unknown:
        raise ValueError(f"--artefact-case {unknown[0]!r}: no case's name starts so (the kinds: "
                         f"{', '.join(KINDS)})")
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
    art = _artefact_tasks(artefacts, artefact_bounds, seed, artefact_steps, artefact_timeout, tasks, labels,
                          tally, artefact_cases)
    try:
        traces = _run_tasks(tasks, labels, workers, tally, progress, t_start, art["cases"])
    finally:
        if art["root"] is not None:
            cleanup(art.pop("root"))
    for i, (j,) in trace_pairs.items():
        if i in traces and j in traces:
            if traces[i] == traces[j]:
                tally.ok("determinism")
            else:
                tally.fail("determinism", "differs_other_process", "the same seeded episode differs in "
                           "another process", labels[i]["repro"])
    report = tally.as_dict()
    report["artefacts"] = {k: v for k, v in art.items() if k != "root"}
    report["seconds"] = round(time.perf_counter() - t_start, 1)
    report["settings"] = {"steps": steps, "configs": configs, "seed": seed, "ids": ids, "modes": modes,
                          "determinism": determinism, "config_steps": config_steps, "timeout": timeout,
                          "workers": workers, "configs_drawn": len(cases), "artefacts": artefacts,
                          "artefact_bounds": artefact_bounds, "artefact_steps": artefact_steps,
                          "artefact_timeout": artefact_timeout}
    return report


def _artefact_tasks(n: int, k: int, seed: int, steps: int, timeout: float,
                    tasks: list[tuple[str, dict, float]], labels: list[dict], tally: Tally,
                    only: list[str] | None) -> dict:
    """Append the artefact tasks: ``n`` command cases (those whose name starts with one of
    ``only``, if given; after making the genuine artefacts in a temporary folder) and the bounds
    of ``k`` fields. Returns ``{"root": the folder or None, "cases": {case: {"status": "passed" |
    "failed", "seconds": ...}} (filled as they finish), "notes": [...], "fields": [...],
    "available": what the cases may need that is here (``rl``, ``mount``, ...)}``."""
    import tempfile

    out: dict = {"root": None, "cases": {}, "notes": [], "fields": [], "available": []}
    if n > 0:
        root = Path(tempfile.mkdtemp(prefix="hubev-fuzz-artefacts-"))
        out["root"] = root
        try:
            ctx, available, notes, failures = prepare(root, timeout)
        except BaseException:
            cleanup(root)
            raise
        out["notes"] += notes
        out["available"] = sorted(available)
        for category, detail in failures:
            tally.fail(category, "setup_failed", detail, f"making the genuine artefacts in {root}")
        chosen = select_cases(n, available, only, seed + 3)
        skipped = sorted({c.name for c in CASES if not c.needs <= available})
        if skipped:
            out["notes"].append(f"artefacts: {len(skipped)} case(s) cannot run here: "
                                f"{', '.join(skipped[:8])}{' ...' if len(skipped) > 8 else ''}")
        for case in chosen:
            tasks.append(("artefact", {"case": case.name, "ctx": ctx, "timeout": timeout}, timeout + 60))
            labels.append({"category": f"artefacts.{case.family}", "case": case.name,
                           "repro": f"[{case.name}] hubev-fuzz --steps 0 --configs 0 --determinism 0 "
                                    f"--artefact-bounds 0 --artefact-case {case.name}"})
    for path in sample_fields(k, seed + 2) if k > 0 else []:
        tasks.append(("bounds", {"path": path, "steps": steps}, timeout + 60))
        labels.append({"category": "artefacts.bounds", "repro": f"the bounds of {path}"})
        out["fields"].append(path)
    return out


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
               progress: bool, t_start: float, cases: dict[str, str]) -> dict[int, str]:
    """Run the tasks in ``workers`` killable processes, tallying each result (a hang, a dead
    worker, a campaign error, or the task's own tally) and each artefact case's outcome in
    ``cases``; returns the traces by task index."""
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
        if "case" in lab:
            failed = any(k in result for k in ("hang", "died", "error")) or bool(result.get("failed"))
            cases[lab["case"]] = {"status": "failed" if failed else "passed",
                                  "seconds": result.get("seconds")}

    Pool(workers).run(tasks, on_result)
    return traces


def format_report(report: dict, show: int = 12) -> str:
    s = report["settings"]
    lines = [f"hubev-fuzz: seed {s['seed']}, {s['steps']} action steps over {len(s['ids'])} ids x "
             f"{len(s['modes'])} action modes, {s['configs_drawn']} configs ({s['config_steps']} steps "
             f"each, timeout {s['timeout']:g} s), {s['determinism']} determinism comparisons, "
             f"{len(report['artefacts']['cases'])} artefact cases and the bounds of "
             f"{len(report['artefacts']['fields'])} fields, {s['workers']} workers, "
             f"{report['seconds']} s", "",
             f"{'category':<24} {'tried':>8} {'passed':>8} {'failed':>8}"]
    tot = [0, 0]
    for cat in CATEGORIES + (ARTEFACT_CATEGORIES if s["artefacts"] or s["artefact_bounds"] else ()):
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
    lines += [f"note: {n}" for n in report["artefacts"]["notes"]]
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


__all__ = ["ACTION_CATEGORIES", "ALL_CATEGORIES", "ARTEFACT_CATEGORIES", "BAD_DTYPES", "BAD_SHAPES",
           "CASES", "CASE_TIMEOUT_S", "CATEGORIES", "CONFIG_CATEGORIES", "DEFAULT_ARTEFACTS",
           "DEFAULT_ARTEFACT_BOUNDS", "EDGE_VALUES", "KINDS", "SOAK_GROWTH_LIMIT_MB", "VALID_DTYPES",
           "VALUE_CLASSES", "Pool", "Tally", "config_leaves", "config_repro", "draw_config_cases",
           "format_report", "hubev_env_ids", "replay", "run_action_program", "run_campaign",
           "select_cases", "soak", "state_fingerprint", "sweep_program", "value_for"]
