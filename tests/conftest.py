import numpy as np
import pytest

from fallctl.config import Scenario, load_scenario


@pytest.fixture(scope="session")
def default_scenario() -> Scenario:
    return Scenario()


@pytest.fixture(scope="session")
def pd_fall():
    """The paper's wall fall under the stiff PD baseline, 1.2 s (impact at ~0.4 s)."""
    from fallctl.app.simulate import run_fall

    return run_fall(load_scenario(), "pd", duration=1.2, replay=False, plots=False)


def pytest_configure(config):
    np.set_printoptions(precision=4, suppress=True)


@pytest.fixture(scope="session")
def wall_impact():
    """(robot index, dynamics snapshot, surfaces) at the instant the impact is predicted
    in the paper's wall fall (adaptive-mpc diagram, stopped at launch)."""
    return _impact_state(load_scenario())


@pytest.fixture(scope="session")
def wall_impact_g1():
    """The same on the Unitree G1 (its robot file's wall distance)."""
    return _impact_state(load_scenario(robot="g1"))


def _impact_state(scenario):
    from fallctl.diagrams.stepping import plant_snapshot, simulate_fall
    from fallctl.diagrams.wall_fall import MakeFallDiagram

    fall = MakeFallDiagram(scenario, "adaptive-mpc")
    run = simulate_fall(fall, 1.0, 0.005, until_impact=True)
    assert run.impact_found
    return fall.scene.robot, plant_snapshot(fall, run.context), fall.scene.surfaces


@pytest.fixture(scope="session")
def ray_cluster():
    """One embedded Ray cluster (2 CPUs) for the whole session; yields its GCS address.

    compare and campaign reuse a Ray already initialised in the process, and a subprocess
    joins it with --address, so the ~4-8 s start is paid once.
    """
    import ray

    from fallctl.app import engine

    engine.connect(num_cpus=2)
    yield ray.get_runtime_context().gcs_address
    ray.shutdown()
