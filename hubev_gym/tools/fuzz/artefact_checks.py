"""Running the artefact cases of ``hubev-fuzz`` (:mod:`hubev_gym.tools.fuzz`): the genuine
artefacts made once per campaign (:func:`prepare`), one case in a worker (:func:`task_artefact`)
and its invariants (:func:`problems_of`)."""

from __future__ import annotations

import importlib.util
import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

from hubev_gym.tools.fuzz import artefacts as af
from hubev_gym.tools.fuzz.artefact_cases import (
    CASE_BY_NAME,
    COMPILING,
    ENV,
    PPO_CONFIG,
    PPO_SPACE,
    PROBE,
    SAC_CONFIG,
    TD3_CONFIG,
    Spec,
    Where,
    child_env,
    mount_tmpfs,
    repro_of,
    run_command,
    unmount,
)
from hubev_gym.tools.fuzz.common import Tally

ORDER = ("hang", "code_ran", "crashed", "accepted", "traceback", "not_one_line", "does_not_name",
         "half_written", "staging_left", "control_failed", "stderr_says")
"""Failure kinds, the first found naming a case's failure (the detail lists all)."""


def problems_of(spec: Spec, run: dict, before: dict[str, dict], w: Where,
                timeout: float) -> list[tuple[str, str]]:
    """(kind, detail) of every invariant the run broke (sorted by :data:`ORDER`)."""
    if run["rc"] is None:
        return [("hang", f"no exit within {timeout:g} s (its process group was killed)")]
    err = run["stderr"]
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.startswith(COMPILING)]
    out: list[tuple[str, str]] = []
    if w.marker.exists():
        out.append(("code_ran", f"{w.marker} was written: a payload in the artefact ran"))
    left = af.staging_left(w.dir)
    if left:
        out.append(("staging_left", f"staging folders left: {left[:3]}"))
    if "Traceback" in err:
        out.append(("traceback", "stderr holds a traceback"))
    if spec.expect == "works":
        if run["rc"] != 0:
            out.append(("control_failed", f"exit status {run['rc']} for a legitimate input"))
        out += [("stderr_says", f"stderr says {s!r}") for s in spec.forbid if s in err]
        return sorted(out, key=lambda p: ORDER.index(p[0]))
    if run["rc"] == 0:
        out.append(("accepted", f"exit status 0 (stdout: {run['stdout'][-300:]!r})"))
    elif run["rc"] < 0 or run["rc"] > 128:
        out.append(("crashed", f"exit status {run['rc']} (killed by a signal)"))
    if len(lines) != 1 or not lines[0].startswith(f"{spec.prog}: "):
        out.append(("not_one_line", f"stderr is {len(lines)} line(s), not one starting {spec.prog + ': '!r}"))
    else:
        missing = [n for n in spec.names if n not in lines[0]]
        if missing:
            out.append(("does_not_name", f"the line does not name {missing}"))
    changed = [f"{p}: {diff}" for p in spec.watch if (diff := _changes(before[str(p)], af.snapshot(p)))]
    if changed:
        out.append(("half_written", f"changed by a refused command: {'; '.join(changed)[:600]}"))
    return sorted(out, key=lambda p: ORDER.index(p[0]))


def _changes(before: dict, after: dict) -> str:
    """What differs between two snapshots (added, removed, modified files), or ''."""
    parts = [(label, names) for label, names in (
        ("added", sorted(after.keys() - before.keys())), ("removed", sorted(before.keys() - after.keys())),
        ("modified", sorted(k for k in before.keys() & after.keys() if before[k] != after[k]))) if names]
    return ", ".join(f"{label} {names[:5]}" for label, names in parts)


def _detail(problems: list[tuple[str, str]], run: dict) -> str:
    lines = [ln for ln in run.get("stderr", "").splitlines() if ln.strip()]
    tail = " | ".join(lines[-3:])[-700:]
    said = f" -- stderr ({len(lines)} lines): {tail}" if lines else ""
    return "; ".join(f"{k}: {d}" for k, d in problems) + said


def task_artefact(payload: dict) -> dict:
    """The worker task ``"artefact"``: build case ``payload["case"]`` from the genuine artefacts
    ``payload["ctx"]``, run its command and check the invariants. Returns the :class:`Tally` as
    a dict and the case's name."""
    case = CASE_BY_NAME[payload["case"]]
    tally = Tally()
    category = f"artefacts.{case.family}"
    w = Where(payload["ctx"], Path(payload["ctx"]["root"]) / "cases" / case.name)
    w.dir.mkdir(parents=True)
    try:
        spec = case.build(w)
        before = {str(p): af.snapshot(p) for p in spec.watch}
        t0 = time.perf_counter()
        run = run_command(spec, payload["ctx"], w.dir, payload["timeout"])
        problems = problems_of(spec, run, before, w, payload["timeout"])
    finally:
        if "mount" in case.needs:
            unmount(w.dir / "full")
    repro = (f"[{case.name}] {repro_of(spec)} (the files are removed after the campaign; rerun: hubev-fuzz "
             f"--steps 0 --configs 0 --determinism 0 --artefact-bounds 0 --artefact-case {case.name})")
    if problems:
        tally.fail(category, problems[0][0], _detail(problems, run), repro)
    else:
        tally.ok(category)
        shutil.rmtree(w.dir, ignore_errors=True)
    return {**tally.as_dict(), "case": case.name, "seconds": round(time.perf_counter() - t0, 2)}


# --------------------------------------------------------------------------- genuine artefacts
def _have(*modules: str) -> bool:
    return all(importlib.util.find_spec(m) is not None for m in modules)


def _start(ctx: dict, prog_module: str, args: list[str]) -> subprocess.Popen:
    command = [sys.executable, *(("-c",) if prog_module == "-c" else ("-m", prog_module)), *args]
    return subprocess.Popen(command, cwd=ctx["root"], env=child_env(ctx, {}), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True)


def prepare(root: Path, timeout: float) -> tuple[dict, set[str], list[str], list[tuple[str, str]]]:
    """Make the genuine artefacts in ``root`` (in parallel subprocesses): ``(ctx, what is
    available, notes, setup failures (category, detail))``."""
    import hubev_gym
    from hubev_gym.config import config_dir

    genuine = root / "genuine"
    genuine.mkdir(parents=True)
    ctx = {"root": str(root), "package_root": str(Path(hubev_gym.__file__).resolve().parents[1]),
           "configs": str(config_dir()), "dataset": str(genuine / "dataset"), "run": str(genuine / "run")}
    for name, text in (("td3_config", TD3_CONFIG), ("sac_config", SAC_CONFIG), ("ppo_config", PPO_CONFIG),
                       ("ppo_space", PPO_SPACE)):
        (genuine / f"{name}.yaml").write_text(text)
        ctx[name] = str(genuine / f"{name}.yaml")
    available, notes, failures = {"configs"}, [], []
    why = mount_tmpfs(root / "mount-probe")
    if why is None:
        unmount(root / "mount-probe")
        available.add("mount")
    else:
        notes.append(f"artefacts.disk_full skipped: cannot mount a tmpfs here ({why[:200]})")
    if not _have("stable_baselines3", "h5py", "torch", "minari"):
        notes.append("artefacts: the rl extra (stable_baselines3, h5py, minari) is missing: the dataset, "
                     "run, model, agent-config and disk-full cases are skipped")
        return ctx, available, notes, failures
    if _have("optuna"):
        available.add("optuna")
    else:
        notes.append("artefacts.disk_full: optuna (the scale extra) is missing: the hubev-tune cases are "
                     "skipped")
    procs = {"probe": _start(ctx, "-c", [PROBE]),
             "dataset": _start(ctx, "hubev_gym.cli.dataset", [
                 "--policy", "uniform", "--env", ENV, "--episodes", "2", "--seed", "3",
                 "--out", ctx["dataset"], "--no-progress"]),
             "run": _start(ctx, "hubev_gym.cli.train", [
                 "--algo", "sac", "--env", ENV, "--config", ctx["sac_config"], "--timesteps", "128",
                 "--seed", "1", "--out", ctx["run"], "--no-progress"])}
    ok = _wait_all(procs, ctx, timeout, failures)
    available |= {"rl"} if ok else set()
    return ctx, available, notes, failures


def _wait_all(procs: dict[str, subprocess.Popen], ctx: dict, timeout: float,
              failures: list[tuple[str, str]]) -> bool:
    """Wait for the setup commands; the probe's answer goes into ``ctx``. False if any failed."""
    ok = True
    for name, proc in procs.items():
        try:
            out, err = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            out, err = proc.communicate()
        if proc.returncode != 0:
            ok = False
            category = {"probe": "artefacts.models", "dataset": "artefacts.datasets",
                        "run": "artefacts.runs"}[name]
            failures.append((category, f"making the genuine {name} failed (exit status {proc.returncode}): "
                                       f"{err.strip()[-800:]}"))
        elif name == "probe":
            ctx.update(json.loads(out.strip().splitlines()[-1]))
    return ok


def cleanup(root: Path) -> None:
    """Unmount whatever a killed worker left mounted under ``root``, then remove it."""
    from hubev_gym.tools.fuzz.artefact_cases import mounts_under

    for point in mounts_under(root):
        unmount(point)
    shutil.rmtree(root, ignore_errors=True)
