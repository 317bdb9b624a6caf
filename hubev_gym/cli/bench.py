"""``hubev-bench``: the simulator's speed benchmarks (:mod:`hubev_gym.tools.bench`)."""

from __future__ import annotations

import sys

from hubev_gym.cli import CliParser, cli
from hubev_gym.tools.bench import (
    VECTOR_POLICY_SIZES,
    VECTOR_SIZES,
    bench_allocation_qp,
    bench_closed_loop,
    bench_env,
    bench_plant,
    bench_vector_env,
    bench_vector_policy,
    benchmark_mpc,
    print_results,
)
from hubev_gym.tools.bench_scaling import (
    add_scaling_arguments,
    bench_scaling,
    check_scaling_arguments,
    format_scaling,
    gym_vectorisations,
)


@cli("hubev-bench")
def main(argv: list[str] | None = None) -> int:
    ap = CliParser(
        prog="hubev-bench",
        description="Speed figures: plant sub-steps/s, MPC solves/s per solver back-end, closed-loop "
                    "control steps/s, env steps/s (zero action and with the reference policy), and "
                    "the allocation QP's solve time next to piqp's own solve of the same problems; or, "
                    "with --scaling, env steps/s against the number of envs per vectorisation (batched "
                    "env, Gymnasium sync and async).")
    ap.add_argument("--quick", action="store_true", help="fewer repetitions (noisier figures)")
    add_scaling_arguments(ap)
    ap.add_argument("--vector", action="store_true",
                    help="only the batched env: HubEVVectorEnv zero-action steps/s at "
                         f"N = {', '.join(map(str, VECTOR_SIZES))} next to the single env's")
    ap.add_argument("--vector-policy", metavar="NAME", default=None,
                    help="only the batched env driven by the batched form of policy NAME (e.g. "
                         f"reference) at N = {', '.join(map(str, VECTOR_POLICY_SIZES))}, next to the "
                         "single env driven by the single policy")
    args = ap.parse_args(argv)
    if args.scaling:
        check_scaling_arguments(args)
        table = bench_scaling(args.scaling_env, gym_vectorisations(args.scaling_env, args.async_max),
                              args.ns, args.env_steps)
        print(format_scaling(table, args.scaling_env))
        print("SB3's DummyVecEnv and PPO training throughput per vectorisation: hubev-bench-train --scaling")
        return 0
    n = 2000 if args.quick else 20000
    results = {}
    if args.vector_policy:
        sizes = VECTOR_POLICY_SIZES[:3] if args.quick else VECTOR_POLICY_SIZES
        results.update(bench_vector_policy(args.vector_policy, sizes=sizes,
                                           vehicle_steps=1000 if args.quick else 6000,
                                           episodes=1 if args.quick else 3))
        print_results(results)
        return 0
    if args.vector:
        sizes = VECTOR_SIZES[:3] if args.quick else VECTOR_SIZES
        results.update(bench_vector_env(sizes=sizes, vehicle_steps=1000 if args.quick else 6000))
        print_results(results)
        return 0
    results.update(bench_plant(n_calls=n))
    for key, value in benchmark_mpc(n=n // 4).items():
        if isinstance(value, dict):  # per solver back-end
            results.update({f"mpc_{key}_{k}": v for k, v in value.items()})
        else:
            results[f"mpc_{key}"] = value
    episodes = 1 if args.quick else 3
    for scenario in ("dlc_high_mu", "dlc_low_mu"):
        res = bench_closed_loop(scenario, episodes=episodes)
        results.update({f"{k}_{scenario}": v for k, v in res.items()})
    for env_id in ("HubEV-DLC-HighMu-v0", "HubEV-DLC-LowMu-v0"):
        for label, policy in (("env_zero_action", None), ("reference_closed_loop", "reference")):
            res = bench_env(env_id, episodes, policy)
            results.update({f"{label}_{k}_{env_id}": v for k, v in res.items()})
    for env_id in ("HubEV-DLC-HighMu-v0", "HubEV-DLC-LowMu-v0"):
        res = bench_allocation_qp(env_id)
        results.update({f"allocation_qp_{k}_{env_id}": v for k, v in res.items()})
    print_results(results)
    return 0


if __name__ == "__main__":
    sys.exit(main())
