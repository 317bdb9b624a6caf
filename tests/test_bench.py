"""hubev-bench runs and reports its figures (a smoke test: no timing is asserted here)."""

import pytest

from hubev_gym.cli.bench import main
from hubev_gym.control.mpc import SOLVERS
from hubev_gym.tools.bench import benchmark_mpc
from hubev_gym.tools.bench_scaling import ACTIONS, bench_scaling, format_scaling, gym_vectorisations


def test_mpc_benchmark_reports_every_back_end():
    r = benchmark_mpc(n=200)
    for name in (*SOLVERS, "piqp_shortcut"):
        assert r[name]["failures"] == 0
        assert r[name]["median_us"] > 0
        assert 0 < r[name]["saturated_fraction"] < 1  # both QP forms were timed


@pytest.mark.slow
def test_hubev_bench_prints_the_figures(capsys):
    assert main(["--quick"]) == 0
    out = capsys.readouterr().out
    for key in ("plant_substeps_per_s", "mpc_piqp_solves_per_s", "closed_loop_us_per_step_dlc_low_mu",
                "allocation_qp_exact_speedup_HubEV-DLC-LowMu-v0", "allocation_qp_max_torque_diff_rel_"):
        assert key in out


def test_scaling_table(capsys):
    """hubev-bench --scaling: a row per vectorisation and action, a column per N; the batched env
    (HubEVVectorEnv), AsyncVectorEnv stops at --async-max."""
    env_id = "HubEV-DLC-HighMu-v0"
    table = bench_scaling(env_id, gym_vectorisations(env_id, async_max=1), ns=(1, 2), env_steps=20)
    for action in ACTIONS:
        assert all(v > 0 for v in table["batched (vector_entry_point)"][action].values())
        assert all(v > 0 for v in table["gymnasium SyncVectorEnv"][action].values())
        assert table["gymnasium AsyncVectorEnv"][action][2] == "- (N > 1)"
        assert table["gymnasium AsyncVectorEnv"][action][1] > 0
    text = format_scaling(table, env_id).splitlines()
    assert text[0].split()[-2:] == ["N=1", "N=2"] and len(text) == 1 + 3 * len(ACTIONS)
    assert main(["--scaling", "--ns", "1", "--env-steps", "10", "--async-max", "1",
                 "--scaling-env", env_id]) == 0
    out = capsys.readouterr().out
    assert "gymnasium AsyncVectorEnv, random action" in out and "hubev-bench-train --scaling" in out


def test_scaling_refuses_bad_options(capsys):
    assert main(["--scaling", "--ns", "0"]) == 2
    assert "--ns 0: every N must be >= 1" in capsys.readouterr().err


@pytest.mark.slow
def test_vector_benchmark_reports_every_size_next_to_the_single_env(capsys):
    from hubev_gym.tools.bench import VECTOR_VARIANTS, bench_vector_env

    r = bench_vector_env(sizes=(1, 3), vehicle_steps=60)
    for n in (1, 3):
        for v in VECTOR_VARIANTS:  # the batched step, the per-copy step, the batch on threads
            assert r[f"vector_env_{v}steps_per_s_{n}"] > 0
            assert r[f"speedup_{v}{n}"] == r[f"vector_env_{v}steps_per_s_{n}"] / r["single_env_steps_per_s"]
            assert r[f"speedup_window_{v}{n}"] == (r[f"vector_env_{v}steps_per_s_{n}"]
                                                   / r[f"single_env_window_steps_per_s_{n}"])
    assert r["plant_batch_steps_per_s_3"] > 0


@pytest.mark.slow
def test_vector_policy_benchmark_reports_every_size_next_to_the_single_policy(capsys):
    from hubev_gym.tools.bench import VECTOR_VARIANTS, bench_vector_policy

    r = bench_vector_policy("reference", env_id="HubEV-DLC-LowMu-v0", sizes=(1, 3), vehicle_steps=60,
                            episodes=1)
    for n in (1, 3):
        assert r[f"single_env_window_steps_per_s_{n}"] > 0
        for v in VECTOR_VARIANTS:
            assert r[f"vector_env_{v}steps_per_s_{n}"] > 0
            assert r[f"speedup_{v}{n}"] == (r[f"vector_env_{v}steps_per_s_{n}"]
                                            / r["single_env_episode_steps_per_s"])
            assert r[f"speedup_window_{v}{n}"] == (r[f"vector_env_{v}steps_per_s_{n}"]
                                                   / r[f"single_env_window_steps_per_s_{n}"])
    assert main(["--vector-policy", "referense", "--quick"]) != 0  # an error before any timing
    assert "did you mean 'reference'" in capsys.readouterr().err
