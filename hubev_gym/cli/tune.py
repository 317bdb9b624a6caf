"""``hubev-tune``: Optuna studies over a hyper-parameter search space (:mod:`agents.tune`)."""

from __future__ import annotations

import json
import shlex
import sys
from pathlib import Path

from agents.config import ALGOS
from agents.tune import PRUNERS, TUNE_FILE, tune
from hubev_gym.cli import CliParser, cli


@cli("hubev-tune")
def main(argv: list[str] | None = None) -> int:
    ap = CliParser(
        prog="hubev-tune",
        description="Search the hyper-parameters of an SB3 allocator with Optuna: each trial is a "
                    "hubev-train run of --timesteps steps scored on the validation seeds (completion "
                    "first, then return), with median pruning; the best trial is written as a config "
                    "that hubev-train --config reads. Processes with the same --storage and "
                    "--study-name share one study. Needs the rl and scale extras.")
    ap.add_argument("--algo", required=True, choices=ALGOS, help="SB3 algorithm")
    ap.add_argument("--env", default="HubEV-Random-v0", help="env id (default: HubEV-Random-v0)")
    ap.add_argument("--config", type=Path, default=None, metavar="YAML",
                    help="base hyper-parameter file (default: configs/agents/<algo>.yaml)")
    ap.add_argument("--space", type=Path, default=None, metavar="YAML",
                    help="search space (default: configs/agents/tune/<algo>.yaml)")
    ap.add_argument("--n-trials", type=int, default=10, metavar="N",
                    help="trials this process runs (default 10); the study counts every process's")
    ap.add_argument("--timesteps", type=int, required=True, metavar="N", help="env steps per trial")
    ap.add_argument("--n-evaluations", type=int, default=4, metavar="N",
                    help="validations per trial, every timesteps/N steps (default 4); pruning looks at each")
    ap.add_argument("--eval-episodes", type=int, default=None, metavar="N",
                    help="validation episodes (seeds) per validation (default: the config's eval_episodes)")
    ap.add_argument("--storage", default=None, metavar="URL",
                    help="study storage, an SQLAlchemy URL: sqlite:///PATH.db, postgresql://... "
                         "(default: sqlite:///OUT/study.db)")
    ap.add_argument("--study-name", default=None, metavar="NAME", help="default: <algo>_<env id>")
    ap.add_argument("--seed", type=int, default=0, help="training seed of every trial (default 0)")
    ap.add_argument("--sampler-seed", type=int, default=None, metavar="N",
                    help="seed of the TPE sampler (default: random; give each process sharing a study "
                         "its own)")
    ap.add_argument("--pruner", choices=PRUNERS, default="median", help="trial pruning (default median)")
    ap.add_argument("--n-startup-trials", type=int, default=5, metavar="N",
                    help="finished trials before TPE sampling and pruning start (default 5)")
    ap.add_argument("--timeout", type=float, default=None, metavar="S",
                    help="start no trial after S seconds of this process")
    ap.add_argument("--threads", type=int, default=1, metavar="N", help="torch threads (default 1)")
    ap.add_argument("--out", type=Path, required=True, metavar="DIR",
                    help=f"output directory: trials/, best_config.yaml, trials.csv, {TUNE_FILE} (and the "
                         "default study.db); empty, or holding the study to continue")
    args = ap.parse_args(argv)
    command = "hubev-tune " + " ".join(shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv))
    result = tune(args.algo, args.env, args.timesteps, args.out, args.config, args.space, args.n_trials,
                  args.n_evaluations, args.eval_episodes, args.storage, args.study_name, args.seed,
                  args.sampler_seed, args.pruner, args.n_startup_trials, args.timeout, args.threads, command)
    doc = json.loads((args.out / TUNE_FILE).read_text())  # the study as written, not as it is now
    done = doc["trials"]
    running = f", {done['RUNNING']} running" if done.get("RUNNING") else ""
    line = (f"study {doc['study_name']!r}: {sum(done.values())} trials ({done['COMPLETE']} complete, "
            f"{done['PRUNED']} pruned, {done['FAIL']} failed{running})")
    if result.best_config is None:
        print(line + "; no finished trial yet")
        return 0
    print(f"{line}; best: trial {doc['best']['number']}, value {doc['best']['value']:.4f}; "
          f"wrote {result.best_config}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
