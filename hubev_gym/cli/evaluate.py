"""``hubev-eval``: evaluate a policy on an env (:mod:`hubev_gym.tools.evaluation`)."""

from __future__ import annotations

import sys
from pathlib import Path

from hubev_gym.cli import CliParser, UsageError, add_overwrite, cli, command_line
from hubev_gym.envs.specs import SPECS, env_ids
from hubev_gym.registry import policy_names
from hubev_gym.text_tables import plain_text
from hubev_gym.tools.evaluation import (
    add_trust_pickle_argument,
    evaluate,
    format_table,
    parse_env_kwargs,
    policy_label,
    write_eval_outputs,
)
from hubev_gym.tools.outputs import check_output_dir


def print_twin_scores(episodes: list) -> None:
    """One line per faulted episode: its graded score against the healthy twin."""
    for e in episodes:
        m = e.metrics
        print(f"seed {e.seed}: fault_score {m['fault_score']:.3f} (larger is better); against the "
              f"healthy twin, 0-2 s after the fault: Δ max |e| {m['fault_delta_lateral_m']:+.3f} m, "
              f"Δ peak |β| {m['fault_delta_sideslip_deg']:+.2f} deg, Δ max |γ−γd| "
              f"{m['fault_delta_yaw_rate_error_radps']:+.4f} rad/s")


def run_model(args, model: str, seed: int, kwargs: dict) -> tuple:
    """One model's episodes (and, with ``--healthy-twin``, each episode's fault-off twin)."""
    run = dict(progress=not args.no_progress, record=args.out is not None, trust_pickle=args.trust_pickle,
               policy_kwargs=parse_env_kwargs(args.policy_kwarg, "--policy-kwarg"))
    if not args.healthy_twin:
        return evaluate(args.env, model, args.episodes, seed, kwargs, **run)
    from hubev_gym.families.motor_fault import evaluate_with_healthy_twin

    summary, episodes, _ = evaluate_with_healthy_twin(args.env, model, args.episodes, seed, kwargs, **run)
    return summary, episodes


@cli("hubev-eval")
def main(argv: list[str] | None = None) -> int:
    import hubev_gym  # noqa: F401  (registers the envs)
    from hubev_gym.envs import ENV_SCENARIOS
    from hubev_gym.tools.leaderboard import configuration_models, default_seed  # scipy: not for --help

    ap = CliParser(
        prog="hubev-eval",
        description="Evaluate an allocation policy on a HubEV environment: per-episode metrics table, "
                    "summary.json and time-history CSVs. A model file is loaded without unpickling "
                    "anything; one that needs unpickling is refused unless --trust-pickle.")
    ap.add_argument("--env", default="HubEV-DLC-LowMu-v0",
                    help=f"env id ({', '.join(ENV_SCENARIOS)}; default HubEV-DLC-LowMu-v0)")
    ap.add_argument("--policy", default="reference",
                    help=f"baseline name ({', '.join(policy_names())}; default reference), path of a "
                         "saved SB3 model (.zip; needs the rl extra) or a training-seed configuration "
                         "folder (agents/pretrained/<config>: each seed<S>/model.zip in turn)")
    ap.add_argument("--episodes", type=int, default=1, metavar="N",
                    help="number of episodes, seeds SEED .. SEED+N-1 (default 1)")
    ap.add_argument("--seed", type=int, default=None,
                    help="seed of the first episode (default: the held-out test seeds, 100000, on "
                         "HubEV-Random-v0, as hubev-leaderboard; 0 elsewhere)")
    ap.add_argument("--out", type=Path, default=None, metavar="DIR",
                    help="directory for summary.json, the history CSVs and manifest.json (default: none "
                         "written); checked before the first episode, refused if not empty")
    add_overwrite(ap, "the files of the run there")
    ap.add_argument("--env-kwarg", action="append", default=[], metavar="KEY=VALUE",
                    help="env option, repeatable (e.g. mu=0.3, upper_layer=none)")
    ap.add_argument("--policy-kwarg", action="append", default=[], metavar="KEY=VALUE",
                    help="policy constructor option, repeatable (e.g. anti_slip=false: the reference's or "
                         "exact_loss's allocation before its anti-slip stage)")
    ap.add_argument("--no-progress", action="store_true", help="no progress bar")
    ap.add_argument("--healthy-twin", action="store_true",
                    help="motor-fault ids: run the same seeds with the fault off too and add the graded "
                         "score against that healthy twin (fault_score, fault_margin_*, fault_delta_*)")
    add_trust_pickle_argument(ap)
    args = ap.parse_args(argv)
    kwargs = parse_env_kwargs(args.env_kwarg)
    if args.healthy_twin and (args.env not in SPECS or SPECS[args.env].family != "motor_fault"):
        ap.error(f"--healthy-twin: {args.env} is not a motor-fault id ({', '.join(env_ids('motor_fault'))})")
    seeded = configuration_models(args.policy)
    models = [args.policy] if seeded is None else [model for _, model in seeded]
    if args.out is not None and len(models) > 1:
        raise UsageError(f"--out with the configuration {args.policy} of {len(models)} seeds: give one "
                         f"seed's model (e.g. {models[0]})")
    if args.out is not None:
        check_output_dir(args.out, overwrite=args.overwrite)
    seed = default_seed(args.env) if args.seed is None else args.seed
    seeds = seed_set(args.env, seed, args.episodes)
    for model in models:
        summary, episodes = run_model(args, model, seed, kwargs)
        print(f"{args.env}, policy {policy_label(model)}, {args.episodes} episode(s) from seed {seed}{seeds}")
        print(plain_text(format_table(summary)))
        if args.healthy_twin:
            print_twin_scores(episodes)
    if args.out is not None:
        paths = write_eval_outputs(summary, episodes, args.out, command_line("hubev-eval", argv))
        print(f"wrote {args.out / 'summary.json'} and {len(paths) - 1} history CSV(s)")
    return 0


def seed_set(env_id: str, seed: int, episodes: int) -> str:
    """Which seed set the episodes' seeds are in, where the env draws its scenario from the seed
    (`` (held-out test seeds)``, `` (training seeds)``); empty where the seed changes nothing."""
    from hubev_gym.envs import ENV_OPTIONS, HELD_OUT_SEEDS

    if not ENV_OPTIONS.get(env_id, {}).get("randomize"):
        return ""
    held = set(HELD_OUT_SEEDS)
    inside = sum(s in held for s in range(seed, seed + episodes))
    if inside == episodes:
        return " (held-out test seeds)"
    return " (training seeds)" if inside == 0 else f" ({inside} of them held-out test seeds)"


if __name__ == "__main__":
    sys.exit(main())
