"""PRE's trunk aim on the plant: which joint it turns, that it turns the hands toward the
robot's left at the rate it claims, and that a sideways push turns the trunk toward the
slide before the impact (fallctl.maths.controller.aimed_posture)."""

import math

import numpy as np
import pytest

from fallctl.app.variants import apply_variant
from fallctl.config import load_scenario
from fallctl.diagrams.stepping import simulate_fall
from fallctl.diagrams.wall_fall import MakeFallDiagram
from fallctl.maths.controller import AIM_TIME_S
from fallctl.model.spec import HANDS
from fallctl.plant.trunk_aim import MAX_AXIS_TILT_DEG, TRUNK_GROUP, trunk_aim

AIM = AIM_TIME_S  # [s] controller.aim_time_s, the default


def _hands_midpoint(plant, robot, context):
    frames = [plant.GetFrameByName(robot.spec.limb(h).ee_frame) for h in HANDS]
    return np.mean([f.CalcPoseInWorld(context).translation() for f in frames], axis=0)


@pytest.mark.parametrize("robot_name", [None, "g1"], ids=["hrp4_class", "g1"])
def test_the_aim_joint_turns_the_hands_toward_the_left_by_its_radius(robot_name):
    """The joint is the trunk group's closest to vertical; turning it by sign * delta moves
    the hands' midpoint along the robot's left by radius * delta (finite difference on the
    plant, first order in delta)."""
    fall = MakeFallDiagram(load_scenario(robot=robot_name), "adaptive-mpc")
    plant, robot = fall.scene.plant, fall.scene.robot
    q0 = fall.x0[: plant.num_positions()]
    aim = trunk_aim(plant, robot, q0)
    assert aim is not None and robot.spec.joints[aim.joint].group == TRUNK_GROUP
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q0)
    joint = plant.GetJointByName(robot.joint_names[aim.joint])
    axis = (
        joint.frame_on_child().CalcPoseInWorld(context).rotation().multiply(joint.revolute_axis())
    )
    assert abs(axis[2]) >= math.cos(math.radians(MAX_AXIS_TILT_DEG))
    p0 = _hands_midpoint(plant, robot, context)
    delta = 1e-4
    q = q0.copy()
    q[robot.q_index[aim.joint]] += aim.sign * delta
    plant.SetPositions(context, q)
    moved = (_hands_midpoint(plant, robot, context) - p0)[:2]
    assert aim.lateral @ moved == pytest.approx(aim.radius_m * delta, rel=0.02)


@pytest.mark.parametrize("sideways", [0.25, -0.25])
def test_a_sideways_push_turns_the_trunk_toward_the_slide_before_the_impact(sideways):
    """The push's sideways part sets the CoM moving along the robot's left (or right);
    by the launch the trunk has turned the same way, and not with the aim off."""
    base = load_scenario()
    turned = {}
    for aim_time in (AIM, 0.0):
        scenario = apply_variant(
            base, {"push.direction": [1.0, sideways, 0.0], "controller.aim_time_s": aim_time}
        )
        fall = MakeFallDiagram(scenario, "adaptive-mpc")
        run = simulate_fall(fall, 1.0, 0.005, until_impact=True)
        assert run.impact_found
        plant, robot = fall.scene.plant, fall.scene.robot
        aim = trunk_aim(plant, robot, fall.x0[: plant.num_positions()])
        i = robot.q_index[aim.joint]
        q = plant.GetPositions(plant.GetMyContextFromRoot(run.context))
        v_lat = (
            aim.lateral
            @ plant.CalcCenterOfMassTranslationalVelocityInWorld(
                plant.GetMyContextFromRoot(run.context)
            )[:2]
        )
        assert np.sign(v_lat) == np.sign(sideways)
        turned[aim_time] = aim.sign * (q[i] - fall.x0[i])
    assert np.sign(turned[AIM]) == np.sign(sideways)
    assert abs(turned[AIM]) > 0.1
    assert abs(turned[0.0]) < 0.25 * abs(turned[AIM])


@pytest.mark.parametrize("robot_name", [None, "g1"], ids=["hrp4_class", "g1"])
def test_the_wall_s_yaw_is_read_from_its_normal_and_a_level_floor_has_none(robot_name):
    """A wall set 12 deg to the robot's left (and inclined 15 deg) squares the chest at
    +12 deg; with no wall the hands' surface is missing and the aim has no wall yaw."""
    for yaw, expected in ((12.0, math.radians(12.0)), (-7.0, math.radians(-7.0))):
        scenario = apply_variant(
            load_scenario(robot=robot_name), {"wall.yaw_deg": yaw, "wall.angle_deg": 15.0}
        )
        fall = MakeFallDiagram(scenario, "adaptive-mpc")
        plant = fall.scene.plant
        q0 = fall.x0[: plant.num_positions()]
        aim = trunk_aim(plant, fall.scene.robot, q0, fall.scene.surfaces)
        assert aim.wall_yaw == pytest.approx(expected, abs=1e-9)
    scenario = apply_variant(load_scenario(robot=robot_name), {"wall.enabled": False})
    fall = MakeFallDiagram(scenario, "adaptive-mpc")
    plant = fall.scene.plant
    q0 = fall.x0[: plant.num_positions()]
    assert trunk_aim(plant, fall.scene.robot, q0, fall.scene.surfaces).wall_yaw is None
