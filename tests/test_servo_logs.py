"""The joint servo's law with fixed inputs, and the 1 ms signals derived from the logs."""

import ctypes

import numpy as np
import pytest
from fallctl.diagrams.threads import limit_blas_threads, loaded_openblas_libraries
from fallctl.diagrams.wall_fall import MakeFallDiagram
from pydrake.systems.analysis import Simulator

from fallctl.config import load_scenario
from fallctl.errors import NonFiniteInputError
from fallctl.plant.model_info import load_robot_plant
from fallctl.plant.scene import make_robot_index
from fallctl.systems.servo import JointServo, ServoCommand


@pytest.fixture(scope="module")
def servo():
    plant = load_robot_plant()
    robot = make_robot_index(plant)
    system = JointServo(robot, plant.num_positions(), plant.num_velocities())
    return system, robot, plant


def _fix(servo, q, v, command):
    system, robot, plant = servo
    context = system.CreateDefaultContext()
    x = np.zeros(plant.num_positions() + plant.num_velocities())
    x[0] = 1.0  # unit quaternion of the floating base
    x[robot.q_index] = q
    x[plant.num_positions() + robot.v_index] = v
    system.GetInputPort("robot.state").FixValue(context, x)
    system.GetInputPort("servo.command").FixValue(context, command.to_vector())
    return context


def test_servo_law_by_hand(servo):
    """Three joints typed by hand; the others at zero command."""
    system, robot, _ = servo
    n = len(robot.joint_names)
    z = np.zeros(n)
    q, v = z.copy(), z.copy()
    command = ServoCommand(z.copy(), z.copy(), z.copy(), z.copy(), z.copy())
    # Joint 0: K (q_ref - q) + B (v_ref - v) + tau_ff = 100 (0.3 - 0.1) + 2 (0 - 1.5) + 0.5.
    q[0], v[0] = 0.1, 1.5
    command.q_ref[0], command.K[0], command.B[0], command.tau_ff[0] = 0.3, 100.0, 2.0, 0.5
    # Joint 1: far beyond its limit, saturated at -tau_max; joint 2: only feed-forward.
    q[1], command.K[1] = 10.0, 1e4
    command.tau_ff[2] = -0.25
    context = _fix(servo, q, v, command)
    commanded = system.GetOutputPort("robot.tau_commanded").Eval(context)
    expected = np.zeros(n)
    expected[0], expected[1], expected[2] = 100 * 0.2 - 2 * 1.5 + 0.5, -1e5, -0.25
    np.testing.assert_allclose(commanded, expected, rtol=1e-15)
    applied = system.GetOutputPort("robot.tau_applied").Eval(context)
    assert applied[1] == -robot.tau_max[1] and applied[0] == pytest.approx(17.5)
    actuation = system.GetOutputPort("robot.actuation").Eval(context)
    np.testing.assert_array_equal(actuation[robot.actuator_order], applied)


@pytest.mark.parametrize("where", ["command", "state"])
def test_servo_names_the_joint_of_a_nan(servo, where):
    system, robot, _ = servo
    n = len(robot.joint_names)
    z = np.zeros(n)
    command = ServoCommand(z.copy(), z.copy(), np.ones(n), z.copy(), z.copy())
    q = z.copy()
    if where == "command":
        command.K[3] = np.nan
    else:
        q[3] = np.nan
    context = _fix(servo, q, z, command)
    source = "servo command" if where == "command" else "plant state"
    with pytest.raises(NonFiniteInputError, match=f"{robot.joint_names[3]}.*{source}"):
        system.GetOutputPort("robot.actuation").Eval(context)


def test_derived_logs_are_what_the_systems_output():
    """At a plant step between ticks and at a tick (where the logger still sees the previous
    command), the derived samples are bit for bit the servo's, the plant's and the push's."""
    fall = MakeFallDiagram(load_scenario(), "adaptive-qp")
    context = fall.create_context()
    simulator = Simulator(fall.diagram, context)
    servo = fall.diagram.GetSubsystemByName("servo")
    contact = fall.diagram.GetSubsystemByName("contact_monitor")
    plant = fall.scene.plant
    for t in (0.046, 0.047, 0.05):
        simulator.AdvanceTo(t)
        logs = fall.logs(context)
        sc = servo.GetMyContextFromRoot(context)
        for name in ("tau_commanded", "tau_applied"):
            port = servo.GetOutputPort(f"robot.{name}").Eval(sc)
            np.testing.assert_array_equal(logs[name][1][-1], port)
        pc = plant.GetMyContextFromRoot(context)
        np.testing.assert_array_equal(
            logs["com_position"][1][-1], plant.CalcCenterOfMassPositionInWorld(pc)
        )
        cc = contact.GetMyContextFromRoot(context)
        for name in ("limb_forces", "limb_touch", "wall_touch", "strike_forces"):
            port = contact.GetOutputPort(f"contact.{name}").Eval(cc)
            np.testing.assert_array_equal(logs[name][1][-1], port)
        np.testing.assert_array_equal(logs["push_force"][1][-1], fall.push.force_at(t))
        assert logs["tau_commanded"][0][-1] == pytest.approx(t)
    # The command changed across the ticks: the check above is not of a constant.
    commands = logs["servo_command"][1]
    assert len(np.unique(commands[:, -len(fall.scene.robot.joint_names) :], axis=0)) > 5


def test_blas_limited_to_one_thread():
    changed = limit_blas_threads(1)
    assert changed == loaded_openblas_libraries() and changed
    for path in changed:
        lib = ctypes.CDLL(path)
        getter = next(
            getattr(lib, n)
            for n in ("scipy_openblas_get_num_threads64_", "scipy_openblas_get_num_threads")
            if hasattr(lib, n)
        )
        assert getter() == 1
