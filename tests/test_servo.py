"""JointServo with fixed inputs: its PD law and saturation against a hand computation.

The expected torques are computed joint by joint from the plant's own joint and actuator
objects (position/velocity start, actuator input start, effort limit), not from the
robot index the servo uses.
"""

import numpy as np
import pytest

from fallctl.errors import NonFiniteInputError
from fallctl.plant.model_info import load_robot_plant
from fallctl.plant.scene import make_robot_index
from fallctl.systems.servo import JointServo, ServoCommand


@pytest.fixture(scope="module")
def servo_setup():
    plant = load_robot_plant()
    robot = make_robot_index(plant)
    servo = JointServo(robot, plant.num_positions(), plant.num_velocities())
    return plant, robot, servo


def random_state_and_command(plant, robot, seed=0):
    rng = np.random.default_rng(seed)
    n = len(robot.joint_names)
    q = plant.GetPositions(plant.CreateDefaultContext())
    q[7:] += rng.uniform(-0.3, 0.3, plant.num_positions() - 7)  # joints after the free base
    v = rng.uniform(-2.0, 2.0, plant.num_velocities())
    x = np.concatenate([q, v])
    command = ServoCommand(
        q_ref=rng.uniform(-0.5, 0.5, n),
        v_ref=rng.uniform(-1.0, 1.0, n),
        K=rng.uniform(0.0, 200.0, n),
        B=rng.uniform(0.0, 20.0, n),
        tau_ff=rng.uniform(-5.0, 5.0, n),
    )
    # Drive the first three joints past their limit upward, the next three downward.
    command.tau_ff[:3] = 3.0 * robot.tau_max[:3] + 1000.0
    command.tau_ff[3:6] = -3.0 * robot.tau_max[3:6] - 1000.0
    return x, command


def hand_computed(plant, robot, x, command):
    """Per joint: commanded and saturated torque, by joint name, and the actuation vector."""
    nq = plant.num_positions()
    commanded, applied = {}, {}
    u = np.full(plant.num_actuators(), np.nan)
    for i, name in enumerate(robot.joint_names):
        joint = plant.GetJointByName(name)
        q, v = x[joint.position_start()], x[nq + joint.velocity_start()]
        tau = (
            command.K[i] * (command.q_ref[i] - q)
            + command.B[i] * (command.v_ref[i] - v)
            + command.tau_ff[i]
        )
        commanded[name] = tau
    for index in plant.GetJointActuatorIndices():
        actuator = plant.get_joint_actuator(index)
        name, limit = actuator.joint().name(), actuator.effort_limit()
        applied[name] = min(max(commanded[name], -limit), limit)
        u[actuator.input_start()] = applied[name]
    return commanded, applied, u


def test_pd_law_and_saturation_per_joint(servo_setup):
    plant, robot, servo = servo_setup
    x, command = random_state_and_command(plant, robot)
    context = servo.CreateDefaultContext()
    servo.GetInputPort("robot.state").FixValue(context, x)
    servo.GetInputPort("servo.command").FixValue(context, command.to_vector())
    commanded, applied, u = hand_computed(plant, robot, x, command)
    got_commanded = servo.GetOutputPort("robot.tau_commanded").Eval(context)
    got_applied = servo.GetOutputPort("robot.tau_applied").Eval(context)
    for i, name in enumerate(robot.joint_names):
        assert got_commanded[i] == pytest.approx(commanded[name], rel=1e-12, abs=1e-9), name
        assert got_applied[i] == pytest.approx(applied[name], rel=1e-12, abs=1e-9), name
    np.testing.assert_allclose(servo.GetOutputPort("robot.actuation").Eval(context), u, rtol=1e-12)
    # Both sides of the saturation are exercised, and the report keeps the pre-saturation
    # command where it was clipped.
    limit = robot.tau_max
    assert np.all(got_applied[:3] == limit[:3]) and np.all(got_commanded[:3] > limit[:3])
    assert np.all(got_applied[3:6] == -limit[3:6]) and np.all(got_commanded[3:6] < -limit[3:6])
    inside = np.abs(got_commanded) < limit
    assert inside.sum() > 10
    np.testing.assert_array_equal(got_applied[inside], got_commanded[inside])


def test_zero_error_gives_the_feed_forward(servo_setup):
    """At q = q_ref and v = v_ref the torque is tau_ff, whatever K and B."""
    plant, robot, servo = servo_setup
    x, command = random_state_and_command(plant, robot, seed=1)
    command.q_ref = robot.joint_positions(x[: plant.num_positions()]).copy()
    command.v_ref = robot.joint_velocities(x[plant.num_positions() :]).copy()
    command.tau_ff = 0.5 * robot.tau_max * np.sign(np.arange(len(command.tau_ff)) % 2 - 0.5)
    context = servo.CreateDefaultContext()
    servo.GetInputPort("robot.state").FixValue(context, x)
    servo.GetInputPort("servo.command").FixValue(context, command.to_vector())
    np.testing.assert_allclose(
        servo.GetOutputPort("robot.tau_applied").Eval(context), command.tau_ff, atol=1e-9
    )


def test_non_finite_command_names_the_joint(servo_setup):
    plant, robot, servo = servo_setup
    x, command = random_state_and_command(plant, robot)
    command.K[robot.joint_names.index("L_ELBOW_P")] = np.nan
    context = servo.CreateDefaultContext()
    servo.GetInputPort("robot.state").FixValue(context, x)
    servo.GetInputPort("servo.command").FixValue(context, command.to_vector())
    with pytest.raises(NonFiniteInputError, match="L_ELBOW_P.*servo command"):
        servo.GetOutputPort("robot.actuation").Eval(context)
