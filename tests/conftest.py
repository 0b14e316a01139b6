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
    from fallctl.diagrams.wall_fall import MakeFallDiagram
    from pydrake.systems.analysis import Simulator

    from fallctl.plant.dynamics import PlantDynamics

    fall = MakeFallDiagram(load_scenario(), "adaptive-mpc")
    context = fall.create_context()
    simulator = Simulator(fall.diagram, context)
    impact = fall.extras["impact"]
    t = 0.0
    while t < 1.0:
        t += 0.005
        simulator.AdvanceTo(t)
        if (
            impact.GetOutputPort("impact.launched").Eval(impact.GetMyContextFromRoot(context))[0]
            > 0.5
        ):
            break
    plant = fall.scene.plant
    pc = plant.GetMyContextFromRoot(context)
    snap = PlantDynamics(plant, fall.scene.robot).snapshot(
        plant.GetPositions(pc), plant.GetVelocities(pc), context.get_time()
    )
    return fall.scene.robot, snap, fall.scene.surfaces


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
