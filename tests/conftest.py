import os

import numpy as np
import pytest

os.environ.setdefault("HUBEV_COMPILE_NOTICE", "0")  # no cold-start line in tests (tests/test_numba_cache.py)

from hubev_gym.config import load_controller, load_vehicle  # noqa: E402


@pytest.fixture(scope="session")
def vehicle():
    return load_vehicle("default")


@pytest.fixture(scope="session")
def controller():
    return load_controller("default")


@pytest.fixture(scope="session")
def paper_results():
    """The paper's six runs (``hubev_gym.tools.paper.run_scenarios``), shared by the claim tests and the
    pins of the manual (tests/test_readme.py)."""
    from hubev_gym.tools.paper import run_scenarios

    return run_scenarios()


@pytest.fixture(scope="session")
def rear_only():
    """The manual's ``rear_only`` allocation (docs/policies.md): all of F_x on the rear axle, ΔM_z
    as a left/right difference there (exact at any δ_f: the rear columns of B_d do not depend on it)."""

    def allocate(ctx):
        r, half_c = 0.313, 0.7825
        t_fx = ctx.fx_demand_n * r / 2
        t_mz = ctx.yaw_moment_demand_nm * r / (2 * half_c)
        return np.clip([0.0, 0.0, t_fx - t_mz, t_fx + t_mz], -ctx.torque_limit_nm, ctx.torque_limit_nm)

    return allocate
