"""The artefact cases of ``hubev-fuzz`` (categories ``artefacts.*``, :mod:`hubev_gym.tools.fuzz`):
hostile and careless-user files given to the real commands, each run as a subprocess
(``python -m hubev_gym.cli.<command>``), and the invariants every case is held to.

The genuine artefacts the hostile ones are built from (a small dataset by ``hubev-dataset``, a
128-step SAC run with its checkpoint by ``hubev-train``, a shipped agent of
``agents/pretrained``, a copy of the config folder) are made once per campaign by
:func:`prepare`, by subprocess too: this package imports nothing of ``agents`` (a higher layer).
"""

from __future__ import annotations

import dataclasses
import json
import os
import shlex
import shutil
import signal
import subprocess
import sys
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hubev_gym.tools.fuzz import artefacts as af

ENV = "HubEV-DLC-HighMu-v0"
CASE_TIMEOUT_S = 120.0
"""Wall time of one command [s]: past it the command's process group is killed (a ``hang``)."""
MODULES = {"hubev-train": "train", "hubev-eval": "evaluate", "hubev-sim": "sim",
           "hubev-dataset": "dataset", "hubev-tune": "tune"}
COMPILING = "hubev_gym: compiling kernels"
"""The one informational stderr line a first run may print (not counted as an error line)."""
TINY_VALUES = {"mpc.yaw_moment_increment_max_nm": 1e-205, "allocation.loss_eval_min_torque_nm": 1e-300,
               "phase_plane.half_width_radps": 5e-324}
"""Values of the issue that once slipped past a bare ``> 0``: each must be refused naming its field."""
DISK_FREE_BYTES = 16_000
"""What a disk-full case leaves free on its 2 MB tmpfs."""

TD3_CONFIG = """default:
  policy_kwargs: {net_arch: [16, 16]}
  eval_freq: 0
  save_freq: 0
  normalize: {norm_obs: true, norm_reward: false}
  bc_epochs: 1
  learning_starts: 64
  buffer_size: 2000
  batch_size: 32
"""
SAC_CONFIG = TD3_CONFIG + "  env_kwargs: {action_mode: nullspace}\n"
PPO_CONFIG = """default:
  policy_kwargs: {net_arch: [16, 16]}
  n_steps: 32
  batch_size: 16
  n_epochs: 1
  eval_episodes: 1
"""
PPO_SPACE = "learning_rate: {type: float, low: 1.0e-4, high: 1.0e-3, log: true}\n"
PROBE = ("import json; from agents import pretrained_dir; from agents.model_files import MAX_ENTRY_BYTES; "
         "from agents.checkpoints import BUFFER_FILE, LEGACY_BUFFER_FILE; print(json.dumps({"
         "'agent_dir': str(pretrained_dir() / 'ppo_axle_split' / 'seed0'), "
         "'max_entry_bytes': MAX_ENTRY_BYTES, 'buffer_file': BUFFER_FILE, "
         "'legacy_buffer_file': LEGACY_BUFFER_FILE}))")
"""What the commands know and this package may not import (``agents`` is a higher layer): the
shipped agent the model cases copy, the entry-size cap, the replay-buffer file names."""


@dataclasses.dataclass
class Spec:
    """One command to run on a built artefact, and what it must do."""

    prog: str
    args: list[str]
    expect: str = "refused"            # "refused": one line, non-zero; "works": exit status 0
    names: tuple[str, ...] = ()        # what the refusal's line must hold (the file, the field)
    watch: tuple[Path, ...] = ()       # folders a refusal must leave as they were
    env: dict[str, str] = dataclasses.field(default_factory=dict)
    forbid: tuple[str, ...] = ()       # what stderr must not hold


@dataclasses.dataclass(frozen=True)
class Where:
    """What a builder gets: the genuine artefacts (``ctx``) and the case's own folder."""

    ctx: dict
    dir: Path

    @property
    def marker(self) -> Path:
        return self.dir / "marker"


@dataclasses.dataclass(frozen=True)
class Case:
    family: str
    kind: str
    variant: str
    build: Callable[[Where], Spec]
    needs: frozenset[str] = frozenset({"rl"})

    @property
    def name(self) -> str:
        return f"{self.family}.{self.kind}" + (f".{self.variant}" if self.variant else "")


# ------------------------------------------------------------------------ datasets (--init-from)
def _init_from(w: Where, dataset: Path, *names: str, expect: str = "refused") -> Spec:
    out = w.dir / "out"
    return Spec("hubev-train", ["--algo", "td3", "--env", ENV, "--config", w.ctx["td3_config"], "--timesteps",
                                "0", "--out", str(out), "--init-from", str(dataset), "--no-progress"],
                expect, (str(dataset / "data"), *names), (out, dataset))


def _dataset(tamper: Callable[[Path, Where], Any], *names: str, expect: str = "refused") -> Callable:
    def build(w: Where) -> Spec:
        dataset = Path(shutil.copytree(w.ctx["dataset"], w.dir / "dataset"))
        tamper(dataset, w)
        return _init_from(w, dataset, *names, expect=expect)
    return build


def _dataset_cases() -> list[Case]:
    def edit(fn: Callable) -> Callable:
        return lambda d, w: af.edit_metadata(d, fn)

    def content(blob: bytes) -> Callable:
        return lambda d, w: af.metadata_path(d).write_bytes(blob)

    def array(name: str, index: tuple, value: float) -> Callable:
        return lambda d, w: af.set_array(d, name, index, value)

    nothing: Callable = lambda d, w: None  # noqa: E731
    cases = [Case("datasets", "control", "", _dataset(nothing, expect="works")),
             Case("datasets", "env_spec_entry_point", "os_system", _dataset(
                 lambda d, w: af.os_system_env_spec(d, w.marker), "env_spec.entry_point", "os:system")),
             Case("datasets", "env_spec_entry_point", "script", _dataset(
                 lambda d, w: af.script_env_spec(d, w.marker), "env_spec.entry_point", "runpy:run_path"))]
    cases += [Case("datasets", "metadata_field", k, _dataset(edit(fn), field))
              for k, (fn, field) in af.METADATA_EDITS.items()]
    cases += [Case("datasets", "metadata_content", k, _dataset(content(blob), "metadata.json"))
              for k, blob in af.METADATA_CONTENTS.items()]
    cases += [Case("datasets", "array_value", k, _dataset(
        array(name, index, value), why, f"episode_1: {name}[{', '.join(map(str, index))}]"))
        for k, (name, index, value, why) in af.ARRAY_EDITS.items()]
    cases.append(Case("datasets", "external_link", "", _dataset(
        lambda d, w: af.external_link(d), "episode_0: rewards is a link (ExternalLink)")))
    return cases


# ---------------------------------------------------------------------------- runs (--resume)
def _resume(w: Where, run: Path, *names: str, expect: str = "refused", flags: tuple[str, ...] = (),
            forbid: tuple[str, ...] = ()) -> Spec:
    return Spec("hubev-train", ["--algo", "sac", "--env", ENV, "--config", w.ctx["sac_config"], "--seed", "1",
                                "--out", str(run), "--timesteps", "256", "--no-progress", "--resume", *flags],
                expect, names, (run,), forbid=forbid)


def _run(tamper: Callable[[Path, Where], Any], names: Callable[[Path, Where], tuple[str, ...]],
         expect: str = "refused", forbid: tuple[str, ...] = ()) -> Callable:
    def build(w: Where) -> Spec:
        run = Path(shutil.copytree(w.ctx["run"], w.dir / "run", symlinks=True))
        tamper(run, w)
        return _resume(w, run, *names(run, w), expect=expect, forbid=forbid)
    return build


def _latest(run: Path, w: Where) -> tuple[str, ...]:
    return (str(af.latest_path(run)),)


def _poison_checkpoint(run: Path, w: Where) -> None:
    if af.poison_pickles(af.checkpoint_path(run), w.marker) == 0:
        raise AssertionError("the genuine checkpoint holds no pickled entry to replace")


def _symlink_file(key: str) -> Callable:
    def tamper(run: Path, w: Where) -> None:
        name = w.ctx["buffer_file"] if key == "buffer" else \
            af.checkpoint_path(run).name.replace(".zip", "_vecnormalize.json")
        af.move_outside(af.latest_path(run).parent / name, w.dir / name)
    return tamper


def _pickle_file(key: str) -> Callable:
    def tamper(run: Path, w: Where) -> None:
        if key == "replay_buffer":
            af.pickled_buffer(run, w.marker, w.ctx["buffer_file"], w.ctx["legacy_buffer_file"])
            return
        plain = af.checkpoint_path(run).with_name(af.checkpoint_path(run).stem + "_vecnormalize.json")
        plain.unlink()
        plain.with_suffix(".pkl").write_bytes(af.payload_bytes(w.marker))
    return tamper


def _pickle_names(key: str) -> Callable:
    def names(run: Path, w: Where) -> tuple[str, ...]:
        ckpt = af.checkpoint_path(run)
        path = ckpt.parent / w.ctx["legacy_buffer_file"] if key == "replay_buffer" else \
            ckpt.with_name(ckpt.stem + "_vecnormalize.pkl")
        return (str(path), "--trust-pickle")
    return names


def _run_cases() -> list[Case]:
    def latest_edit(patch: dict, field: str) -> Callable:
        return _run(lambda r, w: af.patch_latest(r, patch), lambda r, w: (*_latest(r, w), field))

    def latest_blob(blob: bytes) -> Callable:
        return _run(lambda r, w: af.latest_path(r).write_bytes(blob), _latest)

    def symlink_names(key: str) -> Callable:
        return lambda r, w: ("resolves to", str(w.dir / (w.ctx["buffer_file"] if key == "buffer" else
                                                         af.checkpoint_path(r).stem + "_vecnormalize.json")))

    cases = [Case("runs", "control", "", _run(lambda r, w: None, lambda r, w: (), "works")),
             Case("runs", "poisoned_checkpoint", "", _run(_poison_checkpoint, lambda r, w: (), "works",
                                                          forbid=("unpickling",)))]
    cases += [Case("runs", "latest_field", k, latest_edit(patch, field))
              for k, (patch, field) in af.LATEST_EDITS.items()]
    cases += [Case("runs", "latest_malformed", k, latest_blob(blob))
              for k, blob in af.MALFORMED_LATEST.items()]
    cases.append(Case("runs", "checkpoint_symlink_outside", "", _run(
        lambda r, w: af.checkpoint_symlinked_outside(r, w.dir / "elsewhere.zip", w.marker),
        lambda r, w: ("resolves to", str(w.dir / "elsewhere.zip")))))
    cases += [Case("runs", "file_symlink_outside", k, _run(_symlink_file(k), symlink_names(k)))
              for k in ("buffer", "vecnormalize")]
    cases += [Case("runs", "pickle_without_flag", k, _run(_pickle_file(k), _pickle_names(k)))
              for k in ("replay_buffer", "vecnormalize")]
    return cases


# ------------------------------------------------------------------------- model zips (hubev-eval)
def _model(tamper: Callable[[Path, Where], Any], names: Callable[[Path, Where], tuple[str, ...]],
           expect: str = "refused", flags: tuple[str, ...] = (), poison: bool = True) -> Callable:
    def build(w: Where) -> Spec:
        model = af.copy_agent(Path(w.ctx["agent_dir"]), w.dir / "agent")
        if poison:  # a loader that fell back on unpickling would run the payload
            af.poison_pickles(model, w.marker)
        tamper(model, w)
        out = w.dir / "out"
        return Spec("hubev-eval", ["--env", ENV, "--policy", str(model), "--no-progress", "--out", str(out),
                                   *flags], expect, names(model, w), (out, model.parent))
    return build


def _big(w: Where) -> int:
    return int(w.ctx["max_entry_bytes"]) + 2**20


def _over_cap(model: Path, w: Where) -> None:
    af.replace_entry(model, "policy.pth", _big(w), zipfile.ZIP_DEFLATED)


def _understated(model: Path, w: Where) -> None:
    _over_cap(model, w)
    af.declare_size(model, "policy.pth", 1000)


def _members_past_cap(model: Path, w: Where) -> None:
    pth = af.read_entries(model)["policy.pth"]
    af.replace_entry(model, "policy.pth", af.torch_file_past_cap(pth, _big(w)))


def _model_cases() -> list[Case]:
    def file_names(*extra: str) -> Callable:
        return lambda m, w: (str(m), *extra)

    def sidecar(file: str, patch: dict, match: str) -> Callable:
        return _model(lambda m, w: af.patch_json(m.with_name(file), patch),
                      lambda m, w: (str(m.with_name(file)), match))

    declared = 3 * 2**30
    cases = [Case("models", "control", "", _model(lambda m, w: None, lambda m, w: (), "works", poison=False)),
             Case("models", "poisoned_data", "", _model(lambda m, w: None, lambda m, w: (), "works")),
             Case("models", "entry_over_cap", "", _model(_over_cap, lambda m, w: (
                 str(m), "entry policy.pth", f"holds {_big(w):,} bytes uncompressed")))]
    cases += [Case("models", "declared_size", k, _model(
        lambda m, w: af.declare_size(m, "policy.pth", declared),
        file_names("entry policy.pth", f"{declared:,} bytes"), flags=flags))
        for k, flags in (("plain", ()), ("trust_pickle", ("--trust-pickle",)))]
    cases += [Case("models", "understated_header", "", _model(_understated, file_names("policy.pth"))),
              Case("models", "torch_members_past_cap", "", _model(_members_past_cap,
                                                                  file_names("policy.pth (its members)")))]
    cases += [Case("models", "sidecar", k, sidecar(*v)) for k, v in af.SIDECAR_EDITS.items()]
    return cases


# ------------------------------------------------------------------------------------- YAML
def _config_dir(w: Where) -> Path:
    """A copy of the shipped config folder in the case's folder (for ``HUBEV_CONFIG_DIR``)."""
    root = w.dir / "configs"
    shutil.copytree(w.ctx["configs"], root, ignore=shutil.ignore_patterns("__pycache__", "*.py"))
    return root


def _train_config(text: str, *names: str) -> Callable:
    def build(w: Where) -> Spec:
        path = w.dir / "agent.yaml"
        path.write_text(text)
        out = w.dir / "out"
        return Spec("hubev-train", ["--algo", "td3", "--env", ENV, "--config", str(path), "--timesteps", "0",
                                    "--out", str(out), "--no-progress"], "refused",
                    (str(path), *names), (out, w.dir / "agent.yaml"))
    return build


def _corrupt_dir(prog: str, expect: str = "refused") -> Callable:
    """The shipped ``dlc_high_mu`` scenario nested 500 lists deep in a ``HUBEV_CONFIG_DIR``; a
    command reading it refuses in one line, one reading another file of the folder works."""
    def build(w: Where) -> Spec:
        root = _config_dir(w)
        bad = root / "scenarios" / "dlc_high_mu.yaml"
        bad.write_text(af.deep_yaml())
        out = w.dir / "out"
        if prog == "hubev-sim":
            scenario = "dlc_high_mu" if expect == "refused" else "dlc_low_mu"
            args = ["--scenario", scenario, "--no-progress", "--out", str(out)]
        else:
            args = ["--env", "HubEV-DLC-HighMu-v0", "--policy", "reference", "--no-progress",
                    "--out", str(out)]
        names = (str(bad), f"nested {af.DEEP_NESTING + 1} levels deep") if expect == "refused" else ()
        return Spec(prog, args, expect, names, (out, root), {"HUBEV_CONFIG_DIR": str(root)})
    return build


def _scenario_file(write: Callable[[Path], Any], *names: str) -> Callable:
    def build(w: Where) -> Spec:
        path = w.dir / "scenario.yaml"
        write(path)
        out = w.dir / "out"
        return Spec("hubev-sim", ["--scenario", str(path), "--no-progress", "--out", str(out)], "refused",
                    (str(path), *names), (out,))
    return build


def _yaml_cases() -> list[Case]:
    plain = frozenset()
    return [
        Case("yaml", "config_deep", "", _train_config(af.deep_yaml("default"),
                                                      f"nested {af.DEEP_NESTING + 1} levels deep")),
        Case("yaml", "config_duplicate_key", "", _train_config(
            "default:\n  gamma: 0.9\n  batch_size: 32\n  gamma: 0.8\n",
            "duplicate key 'gamma' (lines 2 and 4)")),
        Case("yaml", "config_dir_deep", "sim", _corrupt_dir("hubev-sim"), plain),
        Case("yaml", "config_dir_deep", "eval", _corrupt_dir("hubev-eval"), plain),
        Case("yaml", "config_dir_other_file_works", "", _corrupt_dir("hubev-sim", "works"), plain),
        Case("yaml", "scenario_duplicate_key", "", _scenario_file(
            lambda p: p.write_text(af.DUPLICATE_KEY_YAML), "duplicate key 'name' (lines 1 and 3)"), plain),
        Case("yaml", "oversized", "", _scenario_file(lambda p: af.big_yaml(p, 10 * 2**20), "at most"), plain),
        Case("yaml", "alias_bomb", "", _scenario_file(lambda p: p.write_text(af.ALIAS_BOMB), "alias"), plain),
    ]


# ----------------------------------------------------------------------- tiny values of the issue
def _tiny_file(field: str, value: float) -> Callable:
    """The shipped controller file with ``field`` = ``value``, read by ``hubev-sim``."""
    def build(w: Where) -> Spec:
        import yaml

        root = _config_dir(w)
        path = root / "controllers" / "default.yaml"
        data = yaml.safe_load(path.read_text())
        section, leaf = field.split(".")
        data[section][leaf] = value
        path.write_text(yaml.safe_dump(data))
        out = w.dir / "out"
        return Spec("hubev-sim", ["--scenario", "dlc_low_mu", "--no-progress", "--out", str(out)], "refused",
                    (str(path), field), (out, root), {"HUBEV_CONFIG_DIR": str(root)})
    return build


def _tiny_kwarg(field: str, value: float) -> Callable:
    """``controller_overrides`` with ``field`` = ``value`` given to ``hubev-eval --env-kwarg``."""
    def build(w: Where) -> Spec:
        section, leaf = field.split(".")
        given = json.dumps({section: {leaf: value}})
        out = w.dir / "out"
        return Spec("hubev-eval", ["--env", "HubEV-DLC-LowMu-v0", "--policy", "reference", "--env-kwarg",
                                   f"controller_overrides={given}", "--no-progress", "--out", str(out)],
                    "refused", (f"controller_overrides.{field}",), (out,))
    return build


def _tiny_cases() -> list[Case]:
    plain = frozenset()
    return [Case("tiny", field.split(".")[1], how, build(field, value), plain)
            for field, value in TINY_VALUES.items()
            for how, build in (("controller_file", _tiny_file), ("env_kwarg", _tiny_kwarg))]


# ----------------------------------------------------------------------------------- disk full
def _disk_full(what: str) -> Callable:
    """A command writing into ``DIR/full``, a 2 MB tmpfs left with :data:`DISK_FREE_BYTES`."""
    def build(w: Where) -> Spec:
        full = w.dir / "full"
        fill(full, DISK_FREE_BYTES)
        if what == "dataset":
            target = full / "dataset"
            return Spec("hubev-dataset", ["--policy", "uniform", "--env", ENV, "--episodes", "2", "--seed",
                                          "3", "--out", str(target), "--no-progress"],
                        names=(str(target),), watch=(full,))
        out = w.dir / "out" if what == "tune_storage" else full / "tune"
        db = full / "study.db" if what == "tune_storage" else out / "study.db"
        args = ["--algo", "ppo", "--env", ENV, "--config", w.ctx["ppo_config"], "--space", w.ctx["ppo_space"],
                "--timesteps", "64",
                "--n-trials", "1", "--n-evaluations", "1", "--eval-episodes", "1", "--out", str(out)]
        if what == "tune_storage":
            args += ["--storage", f"sqlite:///{db}"]
        return Spec("hubev-tune", args, names=(str(full),), watch=(full, out))
    return build


def _disk_full_cases() -> list[Case]:
    return [Case("disk_full", what, "", _disk_full(what),
                 frozenset({"rl", "mount"} | ({"optuna"} if what.startswith("tune") else set())))
            for what in ("dataset", "tune_out", "tune_storage")]


CASES: list[Case] = [*_dataset_cases(), *_run_cases(), *_model_cases(), *_yaml_cases(), *_tiny_cases(),
                     *_disk_full_cases()]
CASE_BY_NAME = {c.name: c for c in CASES}
KINDS = tuple(dict.fromkeys(f"{c.family}.{c.kind}" for c in CASES))
"""Every case kind (a kind's variants differ in the field or the file only)."""


def select_cases(n: int, available: set[str], only: list[str] | None = None, seed: int = 0) -> list[Case]:
    """Up to ``n`` cases whose needs are met (and whose name starts with one of ``only``): every
    kind's first variant (so a budget of ``len(KINDS)`` tries every kind), then the other
    variants in an order drawn from ``seed``."""
    import numpy as np

    first: dict[str, Case] = {}
    rest: list[Case] = []
    for c in CASES:
        if c.needs <= available and (not only or any(c.name.startswith(p) for p in only)):
            if f"{c.family}.{c.kind}" in first:
                rest.append(c)
            else:
                first[f"{c.family}.{c.kind}"] = c
    order = np.random.default_rng(seed).permutation(len(rest)) if rest else []
    return [*first.values(), *(rest[i] for i in order)][:n]


# ------------------------------------------------------------------------------ mounts
def mount_tmpfs(path: Path, size: str = "2m") -> str | None:
    """Mount a tmpfs of ``size`` at ``path``; None, or why it could not be mounted."""
    path.mkdir(parents=True, exist_ok=True)
    try:
        run = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)],
                             capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError) as exc:
        return f"mount: {exc}"
    return None if run.returncode == 0 else (run.stderr.strip() or f"mount: exit status {run.returncode}")


def unmount(path: Path) -> None:
    subprocess.run(["umount", "-l", str(path)], capture_output=True, timeout=30, check=False)


def mounts_under(root: Path) -> list[Path]:
    """The mount points below ``root`` (``/proc/self/mounts``), deepest first."""
    try:
        lines = Path("/proc/self/mounts").read_text().splitlines()
    except OSError:
        return []
    points = [Path(line.split()[1].replace("\\040", " ")) for line in lines if len(line.split()) > 1]
    return sorted((p for p in points if p != root and root in p.parents), key=lambda p: -len(p.parts))


def fill(path: Path, free: int) -> None:
    """Mount a 2 MB tmpfs at ``path`` and fill it up to ``free`` bytes left."""
    why = mount_tmpfs(path)
    if why:
        raise OSError(f"cannot mount a tmpfs at {path}: {why}")
    st = os.statvfs(path)
    with (path / "filler").open("wb") as fh:
        fh.write(bytes(max(st.f_bavail * st.f_frsize - free, 0)))


# ------------------------------------------------------------------------ running a command
def child_env(ctx: dict, extra: dict[str, str]) -> dict[str, str]:
    """The commands' environment: this one, with this package first on ``PYTHONPATH``, one
    thread for the maths libraries, no ``HUBEV_CONFIG_DIR`` unless the case sets one."""
    env = {k: v for k, v in os.environ.items() if k != "HUBEV_CONFIG_DIR"}
    env["PYTHONPATH"] = os.pathsep.join([ctx["package_root"], *filter(None, [env.get("PYTHONPATH")])])
    env.update(OMP_NUM_THREADS="1", MKL_NUM_THREADS="1", **extra)
    return env


def _die_with_parent() -> None:  # pragma: no cover - runs in the child
    """Linux: the command is killed when the worker that started it dies (a worker killed at its
    timeout leaves no orphan)."""
    try:
        import ctypes

        ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def command_of(spec: Spec) -> list[str]:
    return [sys.executable, "-m", f"hubev_gym.cli.{MODULES[spec.prog]}", *spec.args]


def run_command(spec: Spec, ctx: dict, cwd: Path, timeout: float) -> dict:
    """Run the command of ``spec``; ``{"rc", "stdout", "stderr"}`` (``rc`` None: killed at the
    timeout, with its process group)."""
    proc = subprocess.Popen(command_of(spec), cwd=cwd, env=child_env(ctx, spec.env), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, start_new_session=True,
                            preexec_fn=_die_with_parent if sys.platform.startswith("linux") else None)
    try:
        out, err = proc.communicate(timeout=timeout)
        rc = proc.returncode
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        out, err = proc.communicate()
        rc = None
    return {"rc": rc, "stdout": out.decode(errors="replace")[-4000:], "stderr": err.decode(errors="replace")}


def repro_of(spec: Spec) -> str:
    env = " ".join(f"{k}={shlex.quote(v)}" for k, v in spec.env.items())
    return (env + " " if env else "") + shlex.join(["python", *command_of(spec)[1:]])
