"""``hubev-leaderboard``: policies x envs x seeds, ranked (:mod:`hubev_gym.tools.leaderboard`)."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path

from hubev_gym.cli import CliParser, add_overwrite, cli
from hubev_gym.config import as_dict
from hubev_gym.registry import policy_names
from hubev_gym.text_tables import plain_text
from hubev_gym.tools.backends import BACKENDS
from hubev_gym.tools.evaluation import add_trust_pickle_argument, parse_env_kwargs
from hubev_gym.tools.leaderboard import (
    leaderboard,
    markdown,
    printed_better,
    run_entries,
    suite_markdown,
    suite_summary,
    write_outputs,
)
from hubev_gym.tools.outputs import check_output_dir, removed_if_left_empty
from hubev_gym.tools.suites import SuiteEntryParams, load_suite, suite_names


def _parser() -> CliParser:
    import hubev_gym  # noqa: F401  (registers the envs)
    from hubev_gym.envs import ENV_SCENARIOS

    ap = CliParser(
        prog="hubev-leaderboard",
        description="Rank allocation policies (baseline names and saved SB3 models) on HubEV environments: "
                    "completion and within-bounds rates with Wilson 95 % intervals, non-negative metrics "
                    "with 95 % bootstrap intervals, signed ones mean ± 95 % Student-t CI over seeds (none "
                    "below 6 seeds, nor for a policy on a deterministic scenario), Markdown + CSV + JSON. "
                    "Model files are loaded without unpickling anything (one that needs unpickling is "
                    "refused unless --trust-pickle). No file is loaded unless you list its path.")
    ap.add_argument("--policies", nargs="+", default=["reference", "stability_only", "uniform", "no_control"],
                    help=f"baseline names ({', '.join(policy_names())}), SB3 model paths "
                         "(.zip; they need the rl extra) and/or training-seed directories (holding "
                         "seed<S>/model.zip: one row over the seeds); add exact_loss for the "
                         "'motor loss vs oracle %%' column")
    ap.add_argument("--envs", nargs="+",
                    default=["HubEV-DLC-HighMu-v0", "HubEV-DLC-LowMu-v0", "HubEV-Random-v0"],
                    help=f"env ids ({', '.join(ENV_SCENARIOS)})")
    ap.add_argument("--suite", default=None, metavar="NAME",
                    help=f"run a named evaluation suite instead of --envs/--episodes/--seed "
                         f"({', '.join(suite_names())}; configs/suites/NAME.yaml, or a path): its "
                         "entries' tables plus a summary per family")
    ap.add_argument("--episodes", type=int, default=10, help="seeds per env and policy (default 10)")
    ap.add_argument("--seed", type=int, default=None,
                    help="first seed (default 0; HubEV-Random-v0: the held-out test seeds from 100000)")
    ap.add_argument("--env-kwarg", action="append", default=[], metavar="KEY=VALUE",
                    help="env option for every run, repeatable")
    ap.add_argument("--jobs", type=int, default=1,
                    help="worker processes (default 1); with --backend ray and no --address, the CPUs "
                         "of the local Ray instance")
    ap.add_argument("--backend", choices=BACKENDS, default="local",
                    help="where the runs go: local (this process, or --jobs worker processes; "
                         "default) or ray (Ray tasks; needs the scale extra); the tables are the same")
    ap.add_argument("--address", default=None, metavar="ADDR",
                    help="with --backend ray: the cluster to join (auto: the one running on this "
                         "machine; ray://HOST:10001: Ray Client); default: start a local instance")
    ap.add_argument("--out", type=Path, default=Path("runs/leaderboard"), metavar="DIR",
                    help="output directory (default runs/leaderboard); checked before the first episode, "
                         "refused if not empty")
    add_overwrite(ap, "the board there")
    add_trust_pickle_argument(ap)
    return ap


@cli("hubev-leaderboard")
def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    given = sys.argv[1:] if argv is None else argv
    command = "hubev-leaderboard " + " ".join(shlex.quote(a) for a in given)
    kwargs = parse_env_kwargs(args.env_kwarg)
    suite = load_suite(args.suite) if args.suite is not None else None
    with removed_if_left_empty(args.out):
        check_output_dir(args.out, overwrite=args.overwrite)
        return _run(args, kwargs, suite, command)


def _run(args, kwargs: dict, suite, command: str) -> int:
    """The board of the parsed ``args`` written to ``--out`` (checked) and printed."""
    where = {"backend": args.backend, "address": args.address}
    if suite is not None:
        entries = [SuiteEntryParams(**{**as_dict(e), "env_kwargs": {**e.env_kwargs, **kwargs}})
                   for e in suite.entries]
        board = run_entries(args.policies, entries, jobs=args.jobs, progress=True,
                            trust_pickle=args.trust_pickle, **where)
    else:
        board = leaderboard(args.policies, args.envs, args.episodes, args.seed, kwargs, jobs=args.jobs,
                            progress=True, trust_pickle=args.trust_pickle, **where)
    suite_name = None if args.suite is None else suite.name
    paths = write_outputs(board, args.out, command, suite=suite_name)
    better = printed_better()
    if suite_name is not None:
        print(plain_text(suite_markdown(suite_summary(board), suite_name), better=better))
    print(plain_text(markdown(board, command), better=better))
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


if __name__ == "__main__":
    sys.exit(main())
