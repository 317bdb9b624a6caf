"""Hyper-parameter search with Optuna: the ``hubev-tune`` command.

    hubev-tune --algo ppo --env HubEV-Random-v0 --n-trials 20 --timesteps 200000 --out runs/tune_ppo
    hubev-tune --algo ppo ... --storage postgresql://user@host/hubev --study-name ppo_random  # shared
    hubev-train --algo ppo --env HubEV-Random-v0 --config runs/tune_ppo/best_config.yaml --out runs/ppo

**Trials.** Each trial is a ``hubev-train`` run (:func:`agents.train.train`, the same code path)
of ``--timesteps`` env steps, training seed ``--seed`` (the same for every trial: the trials
differ only in their hyper-parameters), in ``OUT/trials/trial_<number>/``. Its config is the
base file (``--config``, default ``configs/agents/<algo>.yaml``) with the trial's sample of the
search space on top, and validation every ``timesteps / --n-evaluations`` steps (and at the end)
on ``--eval-episodes`` of :data:`agents.train.VALIDATION_SEEDS` (default: the base file's
``eval_episodes``). A finished trial's ``checkpoints/`` are removed (an off-policy replay buffer
is up to a few hundred MB); its model, ``best/`` model and ``evaluations.csv`` stay.

**Search space** (``--space``, default ``configs/agents/tune/<algo>.yaml``, one per algorithm, after
rl-zoo3's ``hyperparams_opt.py``): each key is a key of a config block (dotted inside a mapping:
``policy_kwargs.net_arch``) mapped to :class:`SearchParam`: ``{type: float|int, low, high, log,
one_minus}`` (``one_minus``: the value is 1 − x, x searched in [low, high]: ``gamma`` on a log
scale of 1 − γ, as rl-zoo3 does), ``{type: categorical, choices: [...]}`` (scalars, or a mapping
``name: value`` for lists and mappings: ``net_arch``), or ``{same_as: KEY}`` (SAC's
``gradient_steps = train_freq``). Every bound and choice is checked with the base file through
:func:`agents.config.load_agent_config` before the first trial: a bad key or value is a
:class:`~hubev_gym.config.errors.ConfigError` naming the file and the key.

**Objective** (maximised): a validation's score is :func:`objective_value`: the number of
validation episodes completed, plus a tie-break in (0, 1) rising with the mean return: ordered
by completion rate first, then return, as ``hubev-train`` picks its best model. A trial's value
is its best validation (the model ``best/`` keeps). Each validation is reported to Optuna at step
k (the k-th validation; the step count of an on-policy rollout varies with ``n_steps``);
**pruning**: the median rule (``--pruner median``: after ``--n-startup-trials`` finished trials
and the first third of the validations, a trial whose score is below the median of the earlier
trials at the same validation stops there and is marked pruned; ``--pruner none``).

**Storage.** ``--storage`` is an SQLAlchemy URL (``sqlite:///path.db``, ``postgresql://...``,
``mysql://...``); default ``sqlite:///OUT/study.db``. Every process (or machine) started with the
same ``--storage`` and ``--study-name`` (default ``<algo>_<env id>``) adds ``--n-trials`` trials to
one study, and the sampler sees them all. The study records its algorithm, env id, budget,
validation, training seed and base config: joining it with other ones is a ConfigError (their
trials would not be comparable). Give each process its own ``--sampler-seed`` (default: none, a
random one): equal seeds propose equal first trials. A trial whose hyper-parameters the algorithm
rejects is marked failed and the study goes on. A running trial records a heartbeat every
:data:`HEARTBEAT_S`; one whose process was killed (no heartbeat for :data:`GRACE_S`) is marked
failed by the next process that opens the study (or starts a trial), not counted as running for
ever. A storage that cannot record a trial (a full disk) ends the run with one line naming it.

**Outputs** in ``--out`` (rewritten by each process at its end, from the whole study):
``best_config.yaml`` (the base block with the best trial's values, under ``default``: a file
``hubev-train --config`` reads), ``trials.csv`` (every trial: state, value, validation numbers,
parameters) and ``tune.json`` (the study, its storage without password, the best trial, the
command). A new study needs an empty ``--out``; one holding ``tune.json`` continues it.
``best_config.yaml`` is checked by :func:`agents.config.load_agent_config` (the bounds of a
hand-written config) before it is put in place: a study whose best values are not a valid config
(a tampered storage) is refused in one line and nothing is written. A full disk under ``--out`` is
one line naming it.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import math
import shutil
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from agents.config import default_config_path, load_agent_config
from agents.extras import TRAINING_MODULES, require_rl
from hubev_gym._startup import exception_chain
from hubev_gym.config import ConfigError, bounded, build, merge, one_line, parse_yaml, short
from hubev_gym.extras import TUNE_MODULES, require_scale
from hubev_gym.tools.outputs import (
    atomic_path,
    atomic_write_json,
    atomic_write_text,
    check_output_dir,
    full_device_error,
    full_device_reported,
)

RETURN_SCALE = 1000.0
"""Return [-] at which the tie-break of :func:`objective_value` is half-way between its centre and
its limit (episode returns of the HubEV envs are O(1000))."""
PARAM_TYPES = ("float", "int", "categorical")
PRUNERS = ("median", "none")
STUDY_KEYS = ("algo", "env_id", "timesteps", "n_evaluations", "eval_episodes", "seed", "base_block")
"""What a study records at its creation and every process joining it must match."""
TUNE_FILE = "tune.json"
TRIAL_STATES = ("COMPLETE", "PRUNED", "FAIL", "RUNNING", "WAITING")
OPEN_ATTEMPTS = 4
"""Tries to open the storage when processes starting together race to create its tables."""
HEARTBEAT_S = 60
"""A running trial's heartbeat period [s] (Optuna's ``heartbeat_interval``)."""
GRACE_S = 180
"""A running trial without a heartbeat for this long [s] is failed (its process is gone)."""


@dataclass(frozen=True)
class SearchParam:
    """One key of a search space (module docstring): a float or int range, categorical choices,
    or the value of another key."""

    type: str | None = bounded(choices=PARAM_TYPES, default=None)
    low: float | None = bounded(default=None)
    high: float | None = bounded(default=None)
    log: bool = bounded(default=False)        # sample log(x) uniformly (needs low > 0)
    one_minus: bool = bounded(default=False)  # the value is 1 - x (needs 0 < low < high < 1)
    choices: Any = bounded(default=None)      # a list of scalars, or a mapping name -> value
    same_as: str | None = bounded(default=None)

    def check(self) -> list[str]:
        """What is inconsistent, each message starting with the field it is about."""
        if self.same_as is not None:
            given = [k for k in ("type", "low", "high", "choices") if getattr(self, k) is not None]
            if given:
                return [f"same_as = {self.same_as!r}: takes no other key (got {', '.join(given)})"]
            return []
        if self.type is None:
            return [f"type: missing (one of {', '.join(PARAM_TYPES)}), or give same_as"]
        if self.type == "categorical":
            return self._check_choices()
        if self.choices is not None:
            return [f"choices: only for type categorical (type is {self.type})"]
        if self.low is None or self.high is None:
            return [f"{'low' if self.low is None else 'high'}: missing (type {self.type} needs low and high)"]
        if not self.low < self.high:
            return [f"low = {self.low:g}: must be below high = {self.high:g}"]
        if self.type == "int" and not (self.low.is_integer() and self.high.is_integer()):
            return [f"low = {self.low:g}, high = {self.high:g}: must be whole numbers for type int"]
        if self.log and self.low <= 0:
            return [f"low = {self.low:g}: must be > 0 with log: true"]
        if self.one_minus and not (self.low > 0 and self.high < 1):
            return [f"low = {self.low:g}, high = {self.high:g}: need 0 < low < high < 1 with one_minus"]
        return []

    def _check_choices(self) -> list[str]:
        extra = [k for k in ("low", "high") if getattr(self, k) is not None]
        extra += [k for k in ("log", "one_minus") if getattr(self, k)]
        if extra:
            return [f"{extra[0]}: not for type categorical (it takes choices)"]
        if isinstance(self.choices, dict):
            bad = [k for k in self.choices if not isinstance(k, str)]
            if not self.choices or bad:
                return [f"choices: a mapping needs names (strings) as keys, got {short(list(self.choices))}"]
            return []
        if not isinstance(self.choices, list) or not self.choices:
            return [f"choices = {short(self.choices)}: must be a non-empty list or a mapping name -> value"]
        bad = [c for c in self.choices if c is not None and not isinstance(c, (bool, int, float, str))]
        if bad:
            return [f"choices: {short(bad[0])} is not a scalar (use a mapping name -> value for lists "
                    "and mappings)"]
        if len(set(map(repr, self.choices))) != len(self.choices):
            return [f"choices = {short(self.choices)}: listed twice"]
        return []

    def values(self) -> list[Any]:
        """The config values at the edges of the range, or every choice (what is checked)."""
        if self.type == "categorical":
            return list(self.choices.values()) if isinstance(self.choices, dict) else list(self.choices)
        ends = [self.low, self.high]
        if self.type == "int":
            ends = [int(e) for e in ends]
        return [1.0 - e for e in ends] if self.one_minus else ends


def default_space_path(algo: str) -> Path:
    """The shipped (or ``$HUBEV_CONFIG_DIR``'s) ``agents/tune/<algo>.yaml``."""
    return Path(str(default_config_path(algo))).parent / "tune" / f"{algo}.yaml"


def nested(key: str, value: Any) -> dict:
    """``"a.b"``, v → ``{"a": {"b": v}}`` (a config override)."""
    head, _, rest = key.partition(".")
    return {head: nested(rest, value) if rest else value}


def load_search_space(path: str | Path, algo: str, env_id: str, config: str | Path) -> dict[str, SearchParam]:
    """{key: :class:`SearchParam`} of a search-space file, each bound and choice checked against
    the base config ``config`` (:func:`~agents.config.load_agent_config`); ConfigError naming the
    file and the key."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such search-space file")
    data = parse_yaml(path.read_text(encoding="utf-8"), str(path))
    if not isinstance(data, dict) or not data:
        raise ConfigError(f"{path}: must map config keys to search specs (type/low/high, choices or same_as)")
    space = {}
    for key, spec in data.items():
        if not isinstance(key, str):
            raise ConfigError(f"{path}: key {short(key)}: must be a string")
        space[key] = build(SearchParam, spec, where=f"{path}: {key}")
    for key, p in space.items():
        if p.same_as is not None and (p.same_as not in space or space[p.same_as].same_as is not None):
            raise ConfigError(f"{path}: {key}: same_as = {p.same_as!r}: must name a searched key of this "
                              f"file ({', '.join(k for k, q in space.items() if q.same_as is None)})")
        for value in (space[p.same_as] if p.same_as else p).values():
            try:
                load_agent_config(config, algo, env_id, nested(key, value))
            except ConfigError as exc:
                raise ConfigError(f"{path}: {key} = {short(value)}: {exc}") from None
    return space


def sample(trial: Any, space: dict[str, SearchParam]) -> dict:
    """The trial's config overrides (nested mappings) from ``space``; Optuna's parameter names are
    the keys (``one_minus_<key>`` for a 1 − x key, the choice's name for a mapping of choices)."""
    values: dict[str, Any] = {}
    for key, p in space.items():
        if p.same_as is not None:
            continue
        name = f"one_minus_{key}" if p.one_minus else key
        if p.type == "float":
            x = trial.suggest_float(name, p.low, p.high, log=p.log)
        elif p.type == "int":
            x = trial.suggest_int(name, int(p.low), int(p.high), log=p.log)
        else:
            named = isinstance(p.choices, dict)
            x = trial.suggest_categorical(name, list(p.choices) if named else p.choices)
            x = p.choices[x] if named else x
        values[key] = 1.0 - x if p.one_minus else x
    for key, p in space.items():
        if p.same_as is not None:
            values[key] = values[p.same_as]
    overrides: dict = {}
    for key, value in values.items():
        overrides = merge(overrides, nested(key, value))
    return overrides


def objective_value(completion_rate: float, mean_return: float, episodes: int) -> float:
    """A validation's score: completed episodes (completion rate × ``episodes``) plus
    0.5 + atan(mean return / :data:`RETURN_SCALE`) / π, a tie-break in (0, 1) rising with the
    return. Ordered as ``hubev-train``'s best model: completion first, then return."""
    if not (math.isfinite(completion_rate) and math.isfinite(mean_return)):
        raise ValueError(f"validation completion rate {completion_rate!r}, mean return {mean_return!r}: "
                         "must be finite")
    return round(completion_rate * episodes) + 0.5 + math.atan(mean_return / RETURN_SCALE) / math.pi


class FullDeviceError(RuntimeError):
    """A trial found ``--out``'s device full: the study stops (not a failed trial to go on from)."""


@dataclass
class TuneResult:
    """What :func:`tune` returns: the study (all its trials, of every process) and the best
    trial's config file (``None`` while no trial has finished)."""

    study: Any
    best_config: Path | None


def tune(algo: str, env_id: str, timesteps: int, out: str | Path, config: str | Path | None = None,
         space: str | Path | None = None, n_trials: int = 10, n_evaluations: int = 4,
         eval_episodes: int | None = None, storage: str | None = None, study_name: str | None = None,
         seed: int = 0, sampler_seed: int | None = None, pruner: Any = "median", n_startup_trials: int = 5,
         timeout: float | None = None, threads: int = 1, command: str | None = None) -> TuneResult:
    """Run ``n_trials`` trials of ``timesteps`` env steps into the study (module docstring) and
    write ``out``. ``pruner``: ``"median"``, ``"none"`` or an Optuna pruner."""
    require_rl("tuning", TRAINING_MODULES)
    require_scale("tuning", TUNE_MODULES)
    import optuna

    import hubev_gym  # noqa: F401  (registers the envs)

    for name, value in (("timesteps", timesteps), ("n_trials", n_trials), ("n_evaluations", n_evaluations),
                        ("threads", threads)):
        if value < 1:
            raise ConfigError(f"{name} = {value}: must be >= 1")
    if n_startup_trials < 0:
        raise ConfigError(f"n_startup_trials = {n_startup_trials}: must be >= 0")
    out = Path(out)
    check_output_dir(out, resume=(out / TUNE_FILE).is_file(),
                     hint=f"a new study needs an empty --out (one holding {TUNE_FILE} continues its study)")
    config = Path(config) if config is not None else Path(str(default_config_path(algo)))
    base = load_agent_config(config, algo, env_id)
    space_path = Path(space) if space is not None else default_space_path(algo)
    search = load_search_space(space_path, algo, env_id, config)
    eval_episodes = base["eval_episodes"] if eval_episodes is None else eval_episodes
    if eval_episodes < 1:
        raise ConfigError(f"eval_episodes = {eval_episodes}: must be >= 1")
    trial_keys = {"eval_freq": math.ceil(timesteps / n_evaluations), "eval_episodes": eval_episodes,
                  "save_freq": 0}
    own_db = _new_sqlite_file(storage, out)
    storage = storage or f"sqlite:///{(out / 'study.db').resolve()}"
    study_name = study_name or f"{algo}_{env_id}"
    attrs = {"algo": algo, "env_id": env_id, "timesteps": timesteps, "n_evaluations": n_evaluations,
             "eval_episodes": eval_episodes, "seed": seed, "base_block": json.loads(json.dumps(base))}
    optuna.logging.set_verbosity(optuna.logging.ERROR)  # one line per trial instead (_report_trial)
    study = _open_study(storage, study_name, attrs, sampler_seed, n_startup_trials,
                        _pruner(pruner, n_startup_trials, n_evaluations), own_db)

    def objective(trial: Any) -> float:
        return _run_trial(trial, algo, env_id, config, search, trial_keys, timesteps, seed, out, threads)

    with full_device_reported(out):
        write_outputs(study, out, storage, command)  # tune.json now: a killed run's --out continues
        try:
            _optimize(study, objective, n_trials, timeout, storage, own_db)
        except BaseException:  # also Ctrl-C: the trials finished so far, if they can be written
            with contextlib.suppress(Exception):
                write_outputs(study, out, storage, command)
            raise
        best = write_outputs(study, out, storage, command)
    return TuneResult(study, best)


def _new_sqlite_file(storage: str | None, out: Path) -> Path | None:
    """The SQLite file this run creates: ``OUT/study.db`` or a ``sqlite:///PATH`` storage that does
    not exist yet (``None``: it exists, or the storage is another database)."""
    if storage is None:
        path = out / "study.db"
    elif storage.startswith("sqlite:///"):
        path = Path(storage[len("sqlite:///"):].split("?", 1)[0])
    else:
        return None
    return None if path.exists() else path


def _remove_db(own_db: Path | None) -> None:
    """The SQLite file this run made (:func:`_new_sqlite_file`) and its journal, removed."""
    if own_db is not None:
        for path in (own_db, own_db.with_name(own_db.name + "-journal")):
            path.unlink(missing_ok=True)


def _optimize(study: Any, objective: Any, n_trials: int, timeout: float | None, storage: str,
              own_db: Path | None = None) -> None:
    """``study.optimize``; a storage that fails to record a trial (Optuna then fails an internal
    assertion) is a ConfigError naming ``--storage`` and the database's own message. A database
    this run made (``own_db``) that holds no complete or pruned trial then is removed (nothing
    half-written)."""
    import optuna
    from sqlalchemy.exc import SQLAlchemyError

    try:
        study.optimize(objective, n_trials=n_trials, timeout=timeout, catch=(ConfigError,),
                       callbacks=[_report_trial])
    except (AssertionError, SQLAlchemyError, optuna.exceptions.StorageInternalError) as exc:
        cause = _storage_cause(exc)
        if cause is None:
            raise
        with contextlib.suppress(Exception):
            if not any(t.state.name in ("COMPLETE", "PRUNED") for t in study.get_trials(deepcopy=False)):
                _remove_db(own_db)
        raise ConfigError(f"--storage {_shown_url(storage)}: cannot record a trial: "
                          f"{one_line(cause)}") from exc


def _storage_cause(exc: BaseException) -> BaseException | None:
    """The innermost storage error ``exc`` was raised from or during (``None`` if there is none)."""
    import optuna
    from sqlalchemy.exc import SQLAlchemyError

    found = None
    for err in exception_chain(exc):
        if isinstance(err, (SQLAlchemyError, optuna.exceptions.StorageInternalError)):
            found = err.orig if isinstance(getattr(err, "orig", None), Exception) else err
    return found


def _pruner(pruner: Any, n_startup_trials: int, n_evaluations: int) -> Any:
    import optuna

    if pruner == "median":
        return optuna.pruners.MedianPruner(n_startup_trials=n_startup_trials,
                                           n_warmup_steps=n_evaluations // 3)
    if pruner == "none":
        return optuna.pruners.NopPruner()
    if isinstance(pruner, optuna.pruners.BasePruner):
        return pruner
    raise ConfigError(f"pruner {pruner!r}: one of {', '.join(PRUNERS)} or an Optuna pruner")


def _open_study(storage: str, name: str, attrs: dict, sampler_seed: int | None, n_startup_trials: int,
                pruner: Any, own_db: Path | None = None) -> Any:
    """The study ``name`` at ``storage`` (:func:`_connect`, :func:`_joined`). A storage error is a
    ConfigError naming ``--storage`` and the database's own message; ``own_db``: the SQLite file
    this run creates, removed if the study cannot be made (nothing half-written)."""
    import optuna
    from sqlalchemy.exc import SQLAlchemyError

    try:
        try:
            study = _connect(storage, name, sampler_seed, n_startup_trials, pruner)
            return _joined(study, name, storage, attrs)
        except (SQLAlchemyError, optuna.exceptions.StorageInternalError) as exc:
            cause = one_line(_storage_cause(exc) or exc)
            raise ConfigError(f"--storage {_shown_url(storage)}: {cause}") from None
    except BaseException:
        _remove_db(own_db)
        raise


def _connect(storage: str, name: str, sampler_seed: int | None, n_startup_trials: int, pruner: Any) -> Any:
    """``optuna.create_study(load_if_exists=True)`` on an RDB storage with Optuna's heartbeat;
    processes starting together race to create the tables: the loser retries."""
    import optuna
    from sqlalchemy.exc import IntegrityError, OperationalError, ProgrammingError

    engine = {"connect_args": {"timeout": 60}} if storage.startswith("sqlite") else {}  # wait for a lock
    sampler = optuna.samplers.TPESampler(seed=sampler_seed, n_startup_trials=n_startup_trials)
    attempt = 0
    while True:
        try:
            with warnings.catch_warnings():  # the heartbeat is an experimental argument
                warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
                rdb = optuna.storages.RDBStorage(
                    storage, engine_kwargs=engine, heartbeat_interval=HEARTBEAT_S, grace_period=GRACE_S,
                    heartbeat_stale_trial_callback=_report_stale_trial)
            return optuna.create_study(storage=rdb, study_name=name, direction="maximize", sampler=sampler,
                                       pruner=pruner, load_if_exists=True)
        except (OperationalError, IntegrityError, ProgrammingError) as exc:
            attempt += 1
            if attempt == OPEN_ATTEMPTS or not _is_creation_race(exc):
                raise
            time.sleep(attempt)
        except (ImportError, ValueError) as exc:
            raise ConfigError(f"--storage {_shown_url(storage)}: {one_line(exc)}") from None


def _joined(study: Any, name: str, storage: str, attrs: dict) -> Any:
    """A new ``study`` given ``attrs``; an existing one checked against them
    (:func:`_check_study`), the trials of killed processes failed (no heartbeat for :data:`GRACE_S`)."""
    import optuna

    held = study.user_attrs
    if not held:
        for key, value in attrs.items():
            study.set_user_attr(key, value)
        return study
    _check_study(study, name, storage, held, attrs)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        optuna.storages.fail_stale_trials(study)
    return study


def _check_study(study: Any, name: str, storage: str, held: dict, attrs: dict) -> None:
    """ConfigError if the study ``name`` was made with other :data:`STUDY_KEYS` than ``attrs``."""
    for key in STUDY_KEYS:
        if held.get(key) != attrs[key]:
            shown = "the base config block" if key == "base_block" else f"{key} = {held.get(key)!r}"
            raise ConfigError(f"study {name!r} at {_shown_url(storage)} was made with {shown}, this run has "
                              f"{'another' if key == 'base_block' else repr(attrs[key])}: its trials would "
                              "not be comparable (use another --study-name)")


def _is_creation_race(exc: Exception) -> bool:
    """Whether a storage error is another process creating the same tables at the same time."""
    text = str(exc).lower()
    return "already exists" in text or "duplicate" in text or "unique constraint" in text


def _shown_url(storage: str) -> str:
    """The storage URL without its password."""
    try:
        from sqlalchemy.engine import make_url

        return make_url(storage).render_as_string(hide_password=True)
    except Exception:  # not a URL SQLAlchemy can parse: its scheme only
        return storage.split("://", 1)[0] + "://..."


def _run_trial(trial: Any, algo: str, env_id: str, config: Path, search: dict[str, SearchParam],
               trial_keys: dict, timesteps: int, seed: int, out: Path, threads: int) -> float:
    """One trial: a hubev-train run with the trial's sample; reports each validation, stops at the
    pruner's word (``TrialPruned``), returns the best validation's score."""
    import optuna

    from agents.train import train

    overrides = sample(trial, search)
    trial.set_user_attr("overrides", overrides)
    run_dir = out / "trials" / f"trial_{trial.number:04d}"
    trial.set_user_attr("run_dir", str(run_dir))
    episodes = trial_keys["eval_episodes"]
    reports: list[float] = []
    pruned = False

    def report(row: dict) -> bool:
        nonlocal pruned
        reports.append(objective_value(row["completion_rate"], row["mean_return"], episodes))
        trial.report(reports[-1], step=len(reports))
        pruned = trial.should_prune()
        return not pruned

    t0 = time.perf_counter()
    try:
        run = train(algo, env_id, config, timesteps, seed, run_dir, progress=False, eta=False,
                    threads=threads, overrides=merge(overrides, trial_keys), on_validation=report)
    except ConfigError as exc:
        trial.set_user_attr("error", one_line(exc))
        if full_device_error(exc, out) is not None:  # every further trial would fail too
            raise FullDeviceError(one_line(exc)) from exc
        raise
    finally:
        shutil.rmtree(run_dir / "checkpoints", ignore_errors=True)
    completion, ret = run.summary["best_validation"]
    trial.set_user_attr("completion_rate", completion)
    trial.set_user_attr("mean_return", ret)
    trial.set_user_attr("timesteps", run.summary["timesteps"])
    trial.set_user_attr("wall_time_s", time.perf_counter() - t0)
    if pruned:
        trial.set_user_attr("pruned_at_validation", len(reports))
        raise optuna.TrialPruned(f"pruned at validation {len(reports)}")
    return objective_value(completion, ret, episodes)


def _report_stale_trial(study: Any, trial: Any) -> None:
    """One line on stderr for a trial failed because its process stopped (no heartbeat)."""
    print(f"hubev-tune: trial {trial.number}: failed: its process stopped (no heartbeat for {GRACE_S} s)",
          file=sys.stderr)


def _report_trial(study: Any, trial: Any) -> None:
    """One line on stderr per finished trial."""
    a, state = trial.user_attrs, trial.state.name
    if state == "COMPLETE":
        line = f"value {trial.value:.4f}"
    elif state == "PRUNED":
        line = f"pruned at validation {a.get('pruned_at_validation', '?')}"
    elif state == "FAIL":
        line = f"failed: {a.get('error', 'see --debug')}"
    else:
        line = state.lower()
    if "completion_rate" in a:
        line += f" (best validation: {a['completion_rate']:.0%} completed, return {a['mean_return']:.1f})"
    print(f"hubev-tune: trial {trial.number}: {line}", file=sys.stderr)


def best_trial(trials: list[Any]) -> Any | None:
    """The finished trial of highest value (the first of equals), ``None`` if none has finished."""
    done = [t for t in trials if t.state.name == "COMPLETE"]
    return max(done, key=lambda t: t.value) if done else None


def _best_config_text(study: Any, best: Any, path: Path) -> str:
    """``best_config.yaml``'s text: the base block with ``best``'s values (a ConfigError naming the
    trial if the study does not hold them as it records them: a tampered storage)."""
    attrs, a = study.user_attrs, best.user_attrs
    what = f"study {study.study_name!r}: the best trial ({best.number}): its values are not a valid config"
    for key, held in (("overrides", a.get("overrides")), ("base_block", attrs.get("base_block"))):
        if not isinstance(held, dict):
            raise ConfigError(f"{what} ({key} = {short(held)}: must be a mapping); {path} not written")
    for key in ("completion_rate", "mean_return"):
        if isinstance(a.get(key), bool) or not isinstance(a.get(key), (int, float)):
            raise ConfigError(f"{what} ({key} = {short(a.get(key))}: must be a number); {path} not written")
    block = merge(attrs["base_block"], a["overrides"])
    head = (f"# hubev-tune: the best trial ({best.number}) of study {study.study_name!r}, value "
            f"{best.value:.4f}:\n# {a['completion_rate']:.0%} of the validation "
            f"episodes completed, mean return {a['mean_return']:.1f},\n# after "
            f"{attrs['timesteps']} env steps on {attrs['env_id']} (seed {attrs['seed']}).\n"
            f"#   hubev-train --algo {attrs['algo']} --env {attrs['env_id']} --config {path} --out DIR\n")
    return head + yaml.safe_dump({"default": block}, sort_keys=False)


def _write_best_config(path: Path, text: str, attrs: dict, what: str) -> None:
    """``text`` to ``path``, read first as ``hubev-train --config`` reads it
    (:func:`~agents.config.load_agent_config`, the checks and bounds of a hand-written config):
    a ConfigError naming the key, and nothing written, if it is not a valid config."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)
        try:
            load_agent_config(tmp, attrs["algo"], attrs["env_id"])
        except ConfigError as exc:
            message = str(exc).replace(str(tmp), path.name)
            raise ConfigError(f"{what}: its values are not a valid config ({message}); {path} not "
                              "written") from None


def write_outputs(study: Any, out: Path, storage: str, command: str | None = None) -> Path | None:
    """``best_config.yaml``, ``trials.csv`` and ``tune.json`` in ``out`` (module docstring), from
    one snapshot of the study's trials; returns the config's path (``None`` while no trial has
    finished)."""
    attrs = study.user_attrs
    trials = study.get_trials(deepcopy=False)
    best = best_trial(trials)
    path = None
    if best is not None:
        path = out / "best_config.yaml"
        _write_best_config(path, _best_config_text(study, best, path), attrs,
                           f"study {study.study_name!r}: the best trial ({best.number})")
    names = sorted({k for t in trials for k in t.params})
    buf = io.StringIO(newline="")
    writer = csv.writer(buf)
    writer.writerow(["number", "state", "value", "completion_rate", "mean_return", "timesteps",
                     "wall_time_s", *names])
    for t in trials:
        a = t.user_attrs
        writer.writerow([t.number, t.state.name, t.value, a.get("completion_rate"), a.get("mean_return"),
                         a.get("timesteps"), a.get("wall_time_s"), *(t.params.get(n) for n in names)])
    atomic_write_text(out / "trials.csv", buf.getvalue())
    counts = {s: sum(t.state.name == s for t in trials) for s in TRIAL_STATES}
    doc = {"study_name": study.study_name, "storage": _shown_url(storage), "command": command,
           **{k: v for k, v in attrs.items() if k != "base_block"}, "trials": counts,
           "best": None if best is None else {"number": best.number, "value": best.value,
                                              "params": best.params, "config": str(path)}}
    atomic_write_json(out / TUNE_FILE, doc)
    return path
