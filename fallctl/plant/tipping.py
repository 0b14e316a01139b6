"""The push's tipping impulse on the plant at the initial state.

:func:`fallctl.maths.tipping.tipping_impulse`, its terms read off the plant.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant

from fallctl.maths.tipping import tipping_impulse, tipping_moment
from fallctl.model.index import RobotIndex
from fallctl.model.spec import FEET
from fallctl.plant.dynamics import PlantDynamics, robot_left


def tipping_terms(plant: MultibodyPlant, robot: RobotIndex, q, push) -> dict:
    """The arguments of :func:`~fallctl.maths.tipping.tipping_moment` for ``push``.

    ``push``: a :class:`fallctl.systems.push.PushSystem`; ``q``: the plant's positions
    [rad, m] (the initial state). The sole corners are the feet's contact patches (the
    robot file's ``patch_size``) and the robot's left is its root body's y axis, levelled.
    """
    dynamics = PlantDynamics(plant, robot, limbs=FEET)
    snap = dynamics.snapshot(np.asarray(q, float), np.zeros(plant.num_velocities()))
    X_push = plant.get_body(push.body_index).EvalPoseInWorld(dynamics.context)
    return {
        "force_W": push.f_W,
        "point_W": X_push @ push.p_BQ,
        "com_W": snap.com,
        "mass": snap.mass,
        "sole_corners_W": np.vstack([snap.p_corners[f] for f in FEET]),
        "left_W": np.append(robot_left(plant, robot, dynamics.context), 0.0),
    }


def push_tipping_impulse(plant: MultibodyPlant, robot: RobotIndex, q, push) -> float:
    """Pi [N m s] of ``push`` at posture ``q`` (:func:`tipping_terms`)."""
    terms = tipping_terms(plant, robot, q, push)
    return tipping_impulse(duration_s=push.duration_s, **terms)


def push_tipping_moment(plant: MultibodyPlant, robot: RobotIndex, q, push) -> float:
    """tau_tip [N m] of ``push`` at posture ``q`` (:func:`tipping_terms`)."""
    return tipping_moment(**tipping_terms(plant, robot, q, push))


__all__ = ["push_tipping_impulse", "push_tipping_moment", "tipping_terms"]
