"""The push's tipping impulse on the plant at the initial state.

:func:`fallctl.maths.tipping.tipping_impulse`, its terms read off the plant.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant

from fallctl.maths.tipping import tipping_impulse, tipping_moment
from fallctl.model.index import RobotIndex
from fallctl.model.spec import FEET


def tipping_terms(plant: MultibodyPlant, robot: RobotIndex, q, push) -> dict:
    """The arguments of :func:`~fallctl.maths.tipping.tipping_moment` for ``push``.

    ``push``: a :class:`fallctl.systems.push.PushSystem`; ``q``: the plant's positions
    [rad, m] (the initial state). The sole corners are the feet's contact patches (the
    robot file's ``patch_size``) and the robot's left is its root body's y axis, levelled.
    """
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, np.asarray(q, float))
    corners = []
    for f in FEET:
        limb = robot.spec.limb(f)
        X = plant.GetFrameByName(limb.ee_frame).CalcPoseInWorld(context)
        corners.append((X.rotation().matrix() @ limb.patch_corners().T).T + X.translation())
    R_root = plant.GetBodyByName(robot.spec.root).EvalPoseInWorld(context).rotation().matrix()
    left = np.array([R_root[0, 1], R_root[1, 1], 0.0])
    X_push = plant.get_body(push.body_index).EvalPoseInWorld(context)
    return {
        "force_W": push.f_W,
        "point_W": X_push @ push.p_BQ,
        "com_W": plant.CalcCenterOfMassPositionInWorld(context),
        "mass": plant.CalcTotalMass(context),
        "sole_corners_W": np.vstack(corners),
        "left_W": left / np.linalg.norm(left),
    }


def push_tipping_impulse(plant: MultibodyPlant, robot: RobotIndex, q, push) -> float:
    """Pi [N m s] of ``push`` at posture ``q`` (:func:`tipping_terms`)."""
    terms = tipping_terms(plant, robot, q, push)
    return tipping_impulse(duration_s=push.duration_s, **terms)


def push_tipping_moment(plant: MultibodyPlant, robot: RobotIndex, q, push) -> float:
    """tau_tip [N m] of ``push`` at posture ``q`` (:func:`tipping_terms`)."""
    return tipping_moment(**tipping_terms(plant, robot, q, push))


__all__ = ["push_tipping_impulse", "push_tipping_moment", "tipping_terms"]
