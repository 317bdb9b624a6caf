import pytest

from hubev_gym.params import load_controller, load_vehicle


@pytest.fixture(scope="session")
def vehicle():
    return load_vehicle("default")


@pytest.fixture(scope="session")
def controller():
    return load_controller("default")


@pytest.fixture(scope="session")
def paper_results():
    """The paper's six runs (``hubev_gym.paper.run_scenarios``), shared by the claim tests and the
    README pins."""
    from hubev_gym.paper import run_scenarios

    return run_scenarios()
