"""The planner's LeafSystems with fixed inputs, outside any simulation."""

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

from fallctl.config import Scenario
from fallctl.errors import NonFiniteInputError
from fallctl.maths.planner import ReducedModelPlanner
from fallctl.maths.surfaces import ground_surface
from fallctl.model.spec import LIMB_NAMES
from fallctl.plant.model_info import load_robot_plant
from fallctl.plant.scene import make_robot_index, wall_surface
from fallctl.systems.planner_stages import FdqpSystem, PolytopeSystem
from fallctl.systems.snapshot import DynamicsSystem


@pytest.fixture(scope="module")
def chain():
    plant = load_robot_plant()
    robot = make_robot_index(plant)
    planner = ReducedModelPlanner(robot)
    surfaces = {"ground": ground_surface(), "wall": wall_surface(Scenario())}
    builder = DiagramBuilder()
    dyn = builder.AddSystem(DynamicsSystem(plant, robot))
    poly = builder.AddSystem(PolytopeSystem(planner, surfaces, 0.7))
    fdqp = builder.AddSystem(FdqpSystem(planner))
    builder.Connect(dyn.GetOutputPort("dynamics.snapshot"), poly.GetInputPort("dynamics.snapshot"))
    builder.Connect(dyn.GetOutputPort("dynamics.snapshot"), fdqp.GetInputPort("dynamics.snapshot"))
    builder.Connect(poly.GetOutputPort("planner.polytopes"), fdqp.GetInputPort("planner.polytopes"))
    builder.ExportInput(dyn.GetInputPort("robot.state"), "robot.state")
    builder.ExportInput(poly.GetInputPort("contacts.active"), "contacts.active")
    builder.ExportOutput(poly.GetOutputPort("planner.polytopes"), "planner.polytopes")
    builder.ExportOutput(fdqp.GetOutputPort("planner.distribution"), "planner.distribution")
    return builder.Build(), plant


def test_polytopes_and_distribution_from_a_fixed_state(chain, wall_impact):
    diagram, plant = chain
    _, snap, _ = wall_impact
    context = diagram.CreateDefaultContext()
    diagram.GetInputPort("robot.state").FixValue(context, np.concatenate([snap.q, snap.v]))
    diagram.GetInputPort("contacts.active").FixValue(context, np.ones(4))
    step = diagram.GetOutputPort("planner.polytopes").Eval(context)
    assert set(step.polytopes) == set(LIMB_NAMES) and not step.limb_errors
    for p in step.polytopes.values():
        assert np.all(p.G_c @ p.vertices.T <= p.h_c[:, None] + 1e-6 * np.abs(p.h_c).max())
    dist = diagram.GetOutputPort("planner.distribution").Eval(context).distribution
    assert sum(dist.g_c[c][2] for c in dist.limbs) == pytest.approx(-9.81)
    # Only the feet: the hands leave the polytopes and the distribution.
    diagram.GetInputPort("contacts.active").FixValue(context, np.array([0, 0, 1, 1.0]))
    step = diagram.GetOutputPort("planner.polytopes").Eval(context)
    assert set(step.polytopes) == {"lf", "rf"}


def test_nan_state_is_rejected_at_the_port(chain):
    diagram, plant = chain
    context = diagram.CreateDefaultContext()
    x = np.zeros(plant.num_multibody_states())
    x[0] = 1.0
    x[10] = np.nan
    diagram.GetInputPort("robot.state").FixValue(context, x)
    diagram.GetInputPort("contacts.active").FixValue(context, np.ones(4))
    with pytest.raises(NonFiniteInputError, match="non-finite plant state"):
        diagram.GetOutputPort("planner.polytopes").Eval(context)
