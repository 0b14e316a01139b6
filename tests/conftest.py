import numpy as np
import pytest

from fallctl.config import Scenario, load_scenario


@pytest.fixture(scope="session")
def default_scenario() -> Scenario:
    return Scenario()


@pytest.fixture(scope="session")
def pd_fall():
    """The paper's wall fall under the stiff PD baseline, 1.2 s (impact at ~0.4 s)."""
    from fallctl.simulate import run_fall

    return run_fall(load_scenario(), "pd", duration=1.2, replay=False, plots=False)


def pytest_configure(config):
    np.set_printoptions(precision=4, suppress=True)
