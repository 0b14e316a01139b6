"""The joint that PRE's trunk aim turns (:class:`fallctl.maths.controller.TrunkAim`).

The robot file names no such joint: the aim takes the joint of the ``trunk`` joint group
whose axis is closest to vertical at the pre-impact posture (within 30 deg; the
HRP-4-class robot's chest yaw, 8 deg off vertical with the chest pitched; the G1's waist
yaw), so that any humanoid with a trunk yaw gets it and one without gets none.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import RevoluteJoint

from fallctl.maths.controller import TrunkAim
from fallctl.maths.surfaces import Surface, slide_axis
from fallctl.model.index import RobotIndex
from fallctl.model.spec import HANDS
from fallctl.plant.dynamics import robot_left

TRUNK_GROUP = "trunk"
MAX_AXIS_TILT_DEG = 30.0
MIN_LEVER_M = 0.05


def trunk_aim(
    plant: MultibodyPlant, robot: RobotIndex, q, surfaces: dict[str, Surface] | None = None
) -> TrunkAim | None:
    """The trunk's yaw joint, its reach to the hands and the robot's left, at posture ``q``.

    ``q``: the plant's positions [rad, m] (the pre-impact state); ``surfaces``: the
    scene's by name, of which the hands' (the robot file's ``surface`` of the first hand:
    the wall) gives ``TrunkAim.wall_yaw`` by its normal (None if level or absent).
    None when no revolute joint of the ``trunk`` group has its axis within
    ``MAX_AXIS_TILT_DEG`` of vertical, or when the hands move less than ``MIN_LEVER_M``
    sideways per radian of it.
    """
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, np.asarray(q, float))
    best = None
    for i, j in enumerate(robot.spec.joints):
        joint = plant.GetJointByName(j.name)
        if j.group != TRUNK_GROUP or not isinstance(joint, RevoluteJoint):
            continue
        X = joint.frame_on_child().CalcPoseInWorld(context)
        axis = X.rotation().multiply(joint.revolute_axis())
        if abs(axis[2]) >= math.cos(math.radians(MAX_AXIS_TILT_DEG)):
            if best is None or abs(axis[2]) > abs(best[1][2]):
                best = (i, axis, X.translation(), joint)
    if best is None:
        return None
    i, axis, origin, joint = best
    hands = np.mean(
        [
            plant.GetFrameByName(robot.spec.limb(h).ee_frame).CalcPoseInWorld(context).translation()
            for h in HANDS
        ],
        axis=0,
    )
    left = robot_left(plant, robot, context)
    # The hands' velocity along the robot's left per unit joint rate: its lever arm.
    lever = float(np.cross(axis, hands - origin)[:2] @ left)
    if abs(lever) < MIN_LEVER_M:  # the hands on the axis: turning it cannot aim them
        return None
    wall_yaw = None
    surface = (surfaces or {}).get(robot.spec.limb(HANDS[0]).surface)
    if slide_axis(surface) is not None:  # a wall, not level
        facing = -np.asarray(surface.n[:2], float)  # from the robot into the wall
        forward = np.array([left[1], -left[0]])
        wall_yaw = float(math.atan2(facing @ left, facing @ forward))
    return TrunkAim(
        joint=i,
        sign=float(np.sign(lever)),
        radius_m=abs(lever),
        lower=float(joint.position_lower_limits()[0]),
        upper=float(joint.position_upper_limits()[0]),
        lateral=left,
        wall_yaw=wall_yaw,
    )
