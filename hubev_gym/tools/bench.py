"""``hubev-bench``: speed figures (a benchmark, not a test).

Prints plant sub-steps per second; MPC solves per second on a stress sequence (native piqp, through
qpsolvers, and native piqp with the exact unconstrained shortcut, the default); the cost of one
full control step (10 plant sub-steps + road + driver + reference + MPC + context + metrics) of the
closed loop with an even torque split on both paper scenarios, with the share of steps on which
the MPC had to call piqp; env steps per second through ``gym.make`` with a zero action and with
the reference policy (QP + κ_c + anti-slip) acting; and the allocation QP's median solve time next
to piqp's own ``update`` + ``solve`` of the same problems. The first episode of each closed loop
is a warm-up (numba cache load). ``--scaling`` prints env steps/s against the number of envs per
vectorisation instead (:mod:`hubev_gym.tools.bench_scaling`). ``--vector`` prints instead the batched
env's zero-action steps/s (:class:`~hubev_gym.envs.vector_env.HubEVVectorEnv`) at N = 1, 4, 16,
64, 256 copies next to the single env's in the same run (:func:`bench_vector_env`);
``--vector-policy NAME`` the batched env driven by the batched form of a model-based policy
(e.g. ``reference``) at N = 1, 4, 16, 64 next to the single env driven by the single policy
(:func:`bench_vector_policy`).
"""

from __future__ import annotations

import math
import time

import numpy as np

from hubev_gym._numba import compiled_entry
from hubev_gym.config import load_controller, load_scenario, load_vehicle
from hubev_gym.control.effectiveness import even_split
from hubev_gym.control.mpc import SOLVERS, YawMomentMPC, build_qp
from hubev_gym.plant.vehicle import Plant
from hubev_gym.simulation import ClosedLoop


def _bench_inputs(n: int, seed: int = 0) -> list[list[float]]:
    """Deterministic closed-loop-like inputs ``[beta, gamma, v, delta, beta_d, gamma_d]``:
    a 0.4 Hz slalom at 10-30 m/s with noisy states; a quarter of the samples ask for more yaw rate
    than the moment limit allows, so the saturated (full-constraint) QP is exercised too."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.01
    v = 20.0 + 8.0 * np.sin(0.1 * t)
    delta = 0.04 * np.sin(2.0 * np.pi * 0.4 * t) + 0.002 * rng.standard_normal(n)
    gamma_d = np.clip(v * delta / 2.67, -0.5, 0.5)
    gamma_d = np.where(np.sin(2.0 * np.pi * 0.25 * t) > 0.7, 3.0 * gamma_d, gamma_d)
    gamma = 0.8 * v * delta / 2.67 + 0.02 * rng.standard_normal(n)
    beta = 0.01 * rng.standard_normal(n)
    return np.column_stack([beta, gamma, v, delta, np.zeros(n), gamma_d]).tolist()


def benchmark_mpc(n: int = 2000, controller: str = "default", vehicle: str = "default",
                  seed: int = 0) -> dict:
    """Time :meth:`YawMomentMPC.step` (matrix build + QP + bookkeeping) per solver back-end.

    Returns ``{"n", "prediction_horizon", "control_horizon", "build_median_us",
    "<solver>": {"median_us", "p95_us", "solves_per_s", "median_box_only_us", "median_full_us",
    "saturated_fraction", "failures", "shortcut_fraction"}}`` for every name in :data:`SOLVERS`
    (solver always called) and ``"piqp_shortcut"`` (the default: solver skipped when the
    unconstrained optimum is feasible),
    ``solves_per_s = 1e6 / median_us``; ``median_full_us`` is over the steps that needed the
    cumulative constraints (``|Delta M_z(k-1)| > u_max - N_c Delta u_max``), ``median_box_only_us``
    over the others. The MPC runs in a
    closed loop on its own ``Delta M_z`` with the same deterministic input sequence for every
    back-end, so both see the same mix of box-only and full (saturated) QPs.
    """
    cp = load_controller(controller)
    ch = load_vehicle(vehicle).chassis
    inputs = _bench_inputs(int(n), seed)
    out: dict = {"n": int(n), "prediction_horizon": cp.mpc.prediction_horizon,
                 "control_horizon": cp.mpc.control_horizon}
    times = np.empty(len(inputs))
    mpc = YawMomentMPC(cp, ch, solver=SOLVERS[0])
    cst, ws = mpc.kernel_constants().model, mpc.kernel_state().workspace
    build = compiled_entry(build_qp, 20.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, cst, ws, False)  # as in step()
    perf = time.perf_counter_ns
    for i, (b, g, v, d, bd, gd) in enumerate(inputs):
        t0 = perf()
        build(v, d, b, g, 0.0, bd, gd, cst, ws, False)
        times[i] = perf() - t0
    out["build_median_us"] = float(np.median(times) * 1e-3)
    variants = [(name, name, False) for name in SOLVERS] + [("piqp_shortcut", "piqp", True)]
    for label, name, shortcut in variants:
        mpc = YawMomentMPC(cp, ch, solver=name, unconstrained_shortcut=shortcut)
        n_short = 0
        for row in inputs[:50]:                      # warm-up (lazy imports, caches)
            mpc.step(*row)
        mpc.reset()
        u_free = mpc.kernel_constants().u_free_nm
        full = np.zeros(len(inputs), dtype=bool)
        for i, (b, g, v, d, bd, gd) in enumerate(inputs):
            full[i] = abs(mpc.delta_mz_nm) > u_free
            t0 = perf()
            mpc.step(b, g, v, d, bd, gd)
            times[i] = perf() - t0
            n_short += mpc.last_status == "solved (unconstrained)"
        med = float(np.median(times) * 1e-3)
        out[label] = {"median_us": med, "p95_us": float(np.percentile(times, 95) * 1e-3),
                     "solves_per_s": 1e6 / med,
                     "median_box_only_us": float(np.median(times[~full]) * 1e-3)
                     if (~full).any() else math.nan,
                     "median_full_us": float(np.median(times[full]) * 1e-3)
                     if full.any() else math.nan,
                     "saturated_fraction": float(full.mean()), "failures": mpc.n_failures,
                     "shortcut_fraction": n_short / len(inputs)}
    return out


def bench_plant(n_calls: int = 20000, n_sub: int = 10) -> dict:
    setup = load_scenario("dlc_high_mu")
    plant = Plant(setup.vehicle)
    plant.reset(27.0)
    torque, mu = np.full(4, 60.0), np.full(4, 0.8)
    plant.step(torque, 0.01, mu, n_sub)  # compile / load cache
    t0 = time.perf_counter()
    for _ in range(n_calls):
        plant.step(torque, 0.01, mu, n_sub)
    dt = time.perf_counter() - t0
    return {"plant_substeps_per_s": n_calls * n_sub / dt, "plant_us_per_control_step": 1e6 * dt / n_calls}


def bench_closed_loop(scenario: str = "dlc_high_mu", episodes: int = 3) -> dict:
    loop = ClosedLoop(load_scenario(scenario), upper_layer="mpc", record=False)
    steps, wall, solver_steps = 0, 0.0, 0
    for episode in range(episodes + 1):  # episode 0 warms up (numba cache load, lazy imports)
        ctx = loop.reset()
        t0 = time.perf_counter()
        while not loop.done:
            ctx = loop.step(even_split(ctx.effectiveness, ctx.fx_demand_n, ctx.yaw_moment_demand_nm,
                                       ctx.torque_limit_nm)).context
            steps += episode > 0
            solver_steps += episode > 0 and loop.mpc.last_status != "solved (unconstrained)"
        wall += (time.perf_counter() - t0) * (episode > 0)
    return {"closed_loop_steps_per_s": steps / wall, "closed_loop_us_per_step": 1e6 * wall / steps,
            "closed_loop_mpc_solver_call_fraction": solver_steps / steps}


def _env_episodes(env_id: str, episodes: int, policy: str | None) -> tuple[int, float]:
    """(steps, wall seconds) of ``episodes`` episodes after one warm-up episode; zero action
    (coasting: every motor off) without a policy."""
    import gymnasium as gym

    import hubev_gym  # noqa: F401  (registers the ids)
    from hubev_gym.registry import make_policy

    env = gym.make(env_id)
    pol = make_policy(policy, env) if policy else None
    zero = np.zeros(env.action_space.shape, np.float32)
    steps, wall = 0, 0.0
    for episode in range(episodes + 1):
        obs, info = env.reset(seed=episode)
        if pol is not None:
            pol.reset()
        t0 = time.perf_counter()
        n = 0
        while True:
            obs, _, term, trunc, info = env.step(pol.act(obs, info) if pol else zero)
            n += 1
            if term or trunc:
                break
        if episode > 0:
            steps += n
            wall += time.perf_counter() - t0
    return steps, wall


def bench_env(env_id: str, episodes: int = 3, policy: str | None = None) -> dict:
    """Env steps per second through ``gym.make`` (its wrappers included)."""
    steps, wall = _env_episodes(env_id, episodes, policy)
    return {"steps_per_s": steps / wall, "us_per_step": 1e6 * wall / steps}


VECTOR_SIZES = (1, 4, 16, 64, 256)
"""Copy counts of :func:`bench_vector_env` (``hubev-bench --vector``)."""
VECTOR_POLICY_SIZES = (1, 4, 16, 64)
"""Copy counts of :func:`bench_vector_policy` (``hubev-bench --vector-policy NAME``)."""
WARM_UP_CALLS = 50
"""Untimed steps before each timing of the vector benchmarks (the window starts there)."""


def _steps_per_s(step, n_copies: int, vehicle_steps: int) -> float:
    """Vehicle steps per second of ``step()`` (one call steps ``n_copies`` vehicles), over at
    least ``vehicle_steps`` vehicle steps and 20 calls."""
    calls = max(20, vehicle_steps // n_copies)
    t0 = time.perf_counter()
    for _ in range(calls):
        step()
    return calls * n_copies / (time.perf_counter() - t0)


class _SingleRun:
    """``gym.make(env_id)`` stepped by a registered policy's ``act`` (the zero action without one),
    reset (env and policy) at every episode end."""

    def __init__(self, env_id: str, policy: str | None = None):
        import gymnasium as gym

        import hubev_gym  # noqa: F401  (registers the ids)
        from hubev_gym.registry import make_policy

        self.env = gym.make(env_id)
        self.policy = make_policy(policy, self.env) if policy else None
        self.zero = np.zeros(self.env.action_space.shape, np.float32)
        self.reset(0)

    def reset(self, seed: int | None = None) -> None:
        self.obs, self.info = self.env.reset(seed=seed)
        if self.policy is not None:
            self.policy.reset()

    def step(self) -> None:
        action = self.policy.act(self.obs, self.info) if self.policy is not None else self.zero
        self.obs, _, term, trunc, self.info = self.env.step(action)
        if term or trunc:
            self.reset()

    def rate(self, vehicle_steps: int) -> float:
        """Steps/s after :data:`WARM_UP_CALLS` untimed steps, from wherever the episode is."""
        for _ in range(WARM_UP_CALLS):
            self.step()
        return _steps_per_s(self.step, 1, vehicle_steps)

    def window_rate(self, n: int, vehicle_steps: int) -> float:
        """Steps/s over the vector run's window of each of its n copies: reset(seed=k),
        :data:`WARM_UP_CALLS` untimed steps, then max(20, vehicle_steps // n) timed ones, for
        k = 0 .. n − 1."""
        calls, steps, wall = max(20, vehicle_steps // n), 0, 0.0
        for k in range(n):
            self.reset(seed=k)
            for _ in range(WARM_UP_CALLS):
                self.step()
            t0 = time.perf_counter()
            for _ in range(calls):
                self.step()
            wall += time.perf_counter() - t0
            steps += calls
        self.reset(seed=0)
        return steps / wall


VECTOR_VARIANTS = {"": {}, "per_copy_": {"batched_step": False}, "threaded_": {"threaded": True}}
"""The :class:`~hubev_gym.envs.vector_env.HubEVVectorEnv` options each vector benchmark times, by
the prefix of its figures: the default (the step in compiled batch calls on one thread), the
per-copy step (each copy's own ``finish_step``, one plant call), and the batch on numba's threads."""


def _vector_rate(env_id: str, n: int, vehicle_steps: int, policy: str | None = None,
                 **options: bool) -> tuple[float, object]:
    """(vehicle steps/s, the env) of ``HubEVVectorEnv`` with n copies and ``options``
    (:data:`VECTOR_VARIANTS`), reset(seed=0), over :data:`WARM_UP_CALLS` untimed calls and then
    the window of :func:`_steps_per_s`; zero actions, or the batched ``policy``
    (:func:`~hubev_gym.registry.make_batched_policy`, the copies that the next-step autoreset
    restarted reset by mask)."""
    import gymnasium as gym

    import hubev_gym  # noqa: F401  (registers the ids)
    from hubev_gym.registry import make_batched_policy

    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **options)
    obs, info = venv.reset(seed=0)
    if policy is None:
        zero = np.zeros((n, *venv.single_action_space.shape), np.float32)

        def step():
            venv.step(zero)
    else:
        batched = make_batched_policy(policy, venv)
        batched.reset()
        state = {"info": info, "autoreset": np.zeros(n, np.bool_)}

        def step():
            _, _, term, trunc, state["info"] = venv.step(batched.act(None, state["info"]))
            batched.reset(mask=state["autoreset"])
            state["autoreset"] = term | trunc
    for _ in range(WARM_UP_CALLS):
        step()
    return _steps_per_s(step, n, vehicle_steps), venv


def _add_speedups(out: dict, sizes: tuple[int, ...], single_key: str) -> None:
    """``speedup_<variant><N>`` = vector / ``out[single_key]`` (the single env over whole
    episodes) and ``speedup_window_<variant><N>`` = vector / the single env over N's window, for
    each of :data:`VECTOR_VARIANTS` and ``sizes``."""
    for variant in VECTOR_VARIANTS:
        for n in sizes:
            out[f"speedup_{variant}{n}"] = out[f"vector_env_{variant}steps_per_s_{n}"] / out[single_key]
    for variant in VECTOR_VARIANTS:
        for n in sizes:
            out[f"speedup_window_{variant}{n}"] = (out[f"vector_env_{variant}steps_per_s_{n}"]
                                                   / out[f"single_env_window_steps_per_s_{n}"])


def bench_vector_env(env_id: str = "HubEV-DLC-HighMu-v0", sizes: tuple[int, ...] = VECTOR_SIZES,
                     vehicle_steps: int = 6000) -> dict:
    """Zero-action env steps per second (vehicle steps, autoresets included) of
    :class:`~hubev_gym.envs.vector_env.HubEVVectorEnv` through
    ``gym.make_vec(..., vectorization_mode="vector_entry_point")`` at each copy count of ``sizes``,
    next to the single env through ``gym.make`` in the same run (timed before and after the
    vector runs; its figure is the mean) and to the batched plant alone at the largest size
    (:class:`~hubev_gym.plant.vehicle.PlantBatch`: the ceiling while everything else is per copy).
    ``speedup_<N>`` = vector / single, for each of :data:`VECTOR_VARIANTS` (figures
    ``vector_env_<variant>steps_per_s_<N>``, ``speedup_<variant><N>``). Each timing follows a
    warm-up of 50 calls. A step's cost
    depends on the episode's phase (the first steps, straight ahead, are cheaper) and each N times
    a different window (steps 50 .. 50 + max(20, vehicle_steps // N)) while the single env's figure
    spans whole episodes, so ``single_env_window_steps_per_s_<N>`` times the single env over N's
    window (every copy's seed) and ``speedup_window_<N>`` = vector / that: the like-for-like
    ratio."""
    single = _SingleRun(env_id)
    before = single.rate(vehicle_steps)
    out: dict = {}
    for n in sizes:
        for variant, options in VECTOR_VARIANTS.items():
            if variant:
                rate = _vector_rate(env_id, n, vehicle_steps, **options)[0]
                out[f"vector_env_{variant}steps_per_s_{n}"] = rate
        out[f"vector_env_steps_per_s_{n}"], venv = _vector_rate(env_id, n, vehicle_steps)
        out[f"single_env_window_steps_per_s_{n}"] = single.window_rate(n, vehicle_steps)
        if n == max(sizes):
            plants = venv.unwrapped.plant_batch
            cmd, delta, active = np.zeros((n, 4)), np.zeros(n), np.ones(n, np.bool_)
            sub = venv.unwrapped.plant_substeps
            out[f"plant_batch_steps_per_s_{n}"] = _steps_per_s(
                lambda p=plants, c=cmd, d=delta, a=active, k=sub: p.step(c, d, a, k), n, vehicle_steps)
        venv.close()
    after = single.rate(vehicle_steps)
    out["single_env_steps_per_s"] = 0.5 * (before + after)
    out["single_env_drift"] = after / before
    _add_speedups(out, sizes, "single_env_steps_per_s")
    return out


def bench_vector_policy(policy: str = "reference", env_id: str = "HubEV-DLC-HighMu-v0",
                        sizes: tuple[int, ...] = VECTOR_POLICY_SIZES, vehicle_steps: int = 6000,
                        episodes: int = 3) -> dict:
    """Vehicle steps per second of :class:`~hubev_gym.envs.vector_env.HubEVVectorEnv` driven by the
    batched form of ``policy`` (:func:`~hubev_gym.registry.make_batched_policy`: one allocation
    call per step for all copies, then the ``absolute`` action mapping) at each copy count of
    ``sizes``, next to the single env through ``gym.make`` driven by the single policy in the
    same run: over whole episodes (``single_env_episode_steps_per_s``, :func:`bench_env`, after a
    warm-up episode) and over each N's window (steps 50 .. 50 + max(20, vehicle_steps // N) of
    every copy's seed, as :func:`bench_vector_env`). ``speedup_<N>`` = vector / whole episodes,
    ``speedup_window_<N>`` = vector / the same window (the like-for-like ratio), for each of
    :data:`VECTOR_VARIANTS` (``speedup_<variant><N>``)."""
    from hubev_gym.registry import make_batched_policy

    single = _SingleRun(env_id, policy)
    make_batched_policy(policy, single.env, n=1)  # a name without a batched form fails before any timing
    out: dict = {"single_env_episode_steps_per_s": bench_env(env_id, episodes, policy)["steps_per_s"]}
    for n in sizes:
        for variant, options in VECTOR_VARIANTS.items():
            rate, venv = _vector_rate(env_id, n, vehicle_steps, policy, **options)
            venv.close()
            out[f"vector_env_{variant}steps_per_s_{n}"] = rate
        out[f"single_env_window_steps_per_s_{n}"] = single.window_rate(n, vehicle_steps)
    _add_speedups(out, sizes, "single_env_episode_steps_per_s")
    return out


def _reference_qp_calls(env_id: str, max_problems: int) -> tuple[list, object]:
    """The arguments of every :meth:`AllocationQP.solve` of one reference episode (seed 0), and
    the policy's QP."""
    import gymnasium as gym

    import hubev_gym  # noqa: F401
    from hubev_gym.registry import make_policy

    env = gym.make(env_id)
    pol = make_policy("reference", env)
    qp = pol.qp
    calls = []
    solve = qp.solve

    def record(*args):
        calls.append(tuple(np.copy(a) if isinstance(a, np.ndarray) else a for a in args))
        return solve(*args)

    qp.solve = record
    obs, info = env.reset(seed=0)
    pol.reset()
    while len(calls) < max_problems:
        obs, _, term, trunc, info = env.step(pol.act(obs, info))
        if term or trunc:
            break
    qp.solve = solve
    env.close()
    return calls, qp


def bench_allocation_qp(env_id: str = "HubEV-DLC-LowMu-v0", max_problems: int = 2000) -> dict:
    """Median time of :meth:`baselines.allocation_qp.AllocationQP.solve` (feasibility test,
    prioritised scaling, data fill, solve, unscaling) over the QPs of one reference episode with
    the exact solver (``allocation.solver: exact``) and with piqp (``piqp``), next to piqp's own
    ``update`` + ``solve`` of exactly the same data on a separate workspace with the same
    settings, interleaved; ``overhead_ratio`` = piqp's AllocationQP / piqp native,
    ``exact_speedup`` = piqp's AllocationQP / the exact one, ``max_torque_diff_rel`` the largest
    |u_exact − u_piqp| / peak torque."""
    from hubev_gym.control.piqp_build import piqp_module
    from hubev_gym.status import AllocationStatus

    calls, ref = _reference_qp_calls(env_id, max_problems)
    exact, qp = ref.with_solver("exact"), ref.with_solver("piqp")
    native = piqp_module().DenseSolver()
    for name in ("verbose", "compute_timings", "max_iter", "check_duality_gap", "preconditioner_iter"):
        setattr(native.settings, name, getattr(qp.solver_settings, name))
    native.setup(qp.P, qp.c, qp.A, qp.b, None, None, None, qp.xl, qp.xu)
    t_exact, ours, theirs = np.empty(len(calls)), np.empty(len(calls)), np.empty(len(calls))
    n_scaled, diff = 0, 0.0
    for i, args in enumerate(calls):  # interleaved, so machine drift hits all alike
        t0 = time.perf_counter_ns()
        u_exact = exact.solve(*args).torque_nm
        t_exact[i] = time.perf_counter_ns() - t0
        t0 = time.perf_counter_ns()
        res = qp.solve(*args)
        ours[i] = time.perf_counter_ns() - t0
        n_scaled += res.status != AllocationStatus.OPTIMAL
        diff = max(diff, float(np.abs(u_exact - res.torque_nm).max()) / ref.t_scale)
        P, c, A, b, xl, xu = (np.copy(m) for m in (qp.P, qp.c, qp.A, qp.b, qp.xl, qp.xu))
        t0 = time.perf_counter_ns()
        native.update(P=P, c=c, A=A, b=b, x_l=xl, x_u=xu)
        native.solve()
        theirs[i] = time.perf_counter_ns() - t0
    med_exact, med_ours, med_theirs = (float(np.median(t) * 1e-3) for t in (t_exact, ours, theirs))
    return {"problems": len(calls), "exact_median_us": med_exact, "median_us": med_ours,
            "piqp_native_median_us": med_theirs, "overhead_ratio": med_ours / med_theirs,
            "exact_speedup": med_ours / med_exact, "max_torque_diff_rel": diff,
            "fallback_fraction": n_scaled / len(calls)}


def print_results(results: dict) -> None:
    width = max(len(k) for k in results)
    for k, v in results.items():
        if isinstance(v, float):  # a small figure (a relative difference) in scientific notation
            v = f"{v:.2e}" if v != 0.0 and abs(v) < 0.01 else f"{v:,.2f}"
        print(f"{k:<{width}}  {v}")
