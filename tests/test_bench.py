"""hubev-bench runs and reports its figures (a smoke test: no timing is asserted here)."""

from hubev_gym.bench import benchmark_mpc, main
from hubev_gym.control.mpc import SOLVERS


def test_mpc_benchmark_reports_every_back_end():
    r = benchmark_mpc(n=200)
    for name in (*SOLVERS, "piqp_shortcut"):
        assert r[name]["failures"] == 0
        assert r[name]["median_us"] > 0
        assert 0 < r[name]["saturated_fraction"] < 1  # both QP forms were timed


def test_hubev_bench_prints_the_figures(capsys):
    assert main(["--quick"]) == 0
    out = capsys.readouterr().out
    for key in ("plant_substeps_per_s", "mpc_piqp_solves_per_s", "closed_loop_us_per_step_dlc_low_mu"):
        assert key in out


def test_vector_benchmark_reports_every_size_next_to_the_single_env(capsys):
    from hubev_gym.bench import bench_vector_env

    r = bench_vector_env(sizes=(1, 3), vehicle_steps=60)
    for n in (1, 3):
        assert r[f"vector_env_steps_per_s_{n}"] > 0
        assert r[f"speedup_{n}"] == r[f"vector_env_steps_per_s_{n}"] / r["single_env_steps_per_s"]
    assert r["plant_batch_steps_per_s_3"] > 0
