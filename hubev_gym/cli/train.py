"""``hubev-train``: train an SB3 agent on an env id (:mod:`agents.train`)."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path

from agents.config import ALGOS, VEC_ENVS
from agents.train import TrainingInterrupted, done_line, train
from hubev_gym.actions import ACTION_MODES
from hubev_gym.cli import CliParser, cli
from hubev_gym.config import config_dir
from hubev_gym.tools.evaluation import parse_env_kwargs


@cli("hubev-train")
def main(argv: list[str] | None = None) -> int:
    ap = CliParser(
        prog="hubev-train",
        description="Train a Stable-Baselines3 allocator on a HubEV environment. Hyper-parameters come from "
                    f"an rl-zoo3-style YAML file ({config_dir() / 'agents'}/<algo>.yaml). Every run ends "
                    "with a checkpoint in DIR/checkpoints; --resume continues from the newest one, read as "
                    "data (weights, progress, replay buffer: nothing is unpickled).")
    ap.add_argument("--algo", required=True, choices=ALGOS, help="SB3 algorithm")
    ap.add_argument("--env", default="HubEV-Random-v0",
                    help="env id (default: HubEV-Random-v0, the training distribution)")
    ap.add_argument("--config", type=Path, default=None, metavar="YAML",
                    help=f"hyper-parameter file (default: {config_dir() / 'agents'}/<algo>.yaml)")
    ap.add_argument("--timesteps", type=int, default=None, metavar="N",
                    help="env steps in all, counting those of a resumed run (default: the file's "
                         "n_timesteps)")
    ap.add_argument("--seed", type=int, default=0,
                    help="training env i is first reset with SEED + i (default 0)")
    ap.add_argument("--out", type=Path, required=True, metavar="DIR",
                    help="output directory; must be empty for a new run (see --resume, --overwrite)")
    ap.add_argument("--action-mode", choices=ACTION_MODES, default=None,
                    help="override env_kwargs.action_mode (residual uses the reference policy as base)")
    ap.add_argument("--env-kwarg", action="append", default=[], metavar="KEY=VALUE",
                    help="override env_kwargs.KEY, repeatable (e.g. safety_layer=asr)")
    ap.add_argument("--n-envs", type=int, default=None, metavar="N", help="override n_envs")
    ap.add_argument("--vec-env", choices=VEC_ENVS, default=None,
                    help="override vec_env: dummy (in-process), subproc (a process per env), batched "
                         "(the id's batched vector env, gym.make_vec vector_entry_point)")
    ap.add_argument("--threads", type=int, default=1, metavar="N", help="torch threads (default 1)")
    ap.add_argument("--resume", action="store_true",
                    help="continue the run in DIR from its newest checkpoint, up to --timesteps (a run "
                         "already at --timesteps: says so, exit 2)")
    ap.add_argument("--overwrite", action="store_true",
                    help="start a new run in DIR, removing the run there first (its model, best/, "
                         "checkpoints/, tb/, logs)")
    ap.add_argument("--init-from", type=Path, default=None, metavar="DATASET",
                    help="a hubev-dataset directory: behaviour-clone the actor on it first (TD3/SAC: and "
                         "pre-fill the replay buffer, warm up the critic); --timesteps 0 = the "
                         "supervised allocator only")
    ap.add_argument("--trust-pickle", action="store_true",
                    help="--resume may unpickle what an older run kept only as a pickle (its "
                         "checkpoints/replay_buffer.pkl, *_vecnormalize.pkl): a pickle can run any code, "
                         "so only for runs you trust; a warning is printed")
    ap.add_argument("--no-progress", action="store_true",
                    help="no progress bar (it shows the steps done, the rate and the time left)")
    ap.add_argument("--verbose", type=int, default=0, choices=(0, 1, 2),
                    help="0: quiet (default); 1: SB3's training tables and a line per validation; "
                         "2: SB3 debug")
    args = ap.parse_args(argv)
    command = "hubev-train " + " ".join(shlex.quote(a) for a in (sys.argv[1:] if argv is None else argv))
    overrides = {"env_kwargs": parse_env_kwargs(args.env_kwarg)} if args.env_kwarg else None
    try:
        summary = train(args.algo, args.env, args.config, args.timesteps, args.seed, args.out,
                        args.action_mode, args.resume, args.n_envs, args.vec_env, not args.no_progress,
                        args.threads, args.verbose, command=command, overwrite=args.overwrite,
                        init_from=args.init_from, overrides=overrides,
                        trust_pickle=args.trust_pickle).summary
    except TrainingInterrupted:  # the checkpoint is written and named on stderr, in one line
        return 130
    print(done_line(summary, args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
