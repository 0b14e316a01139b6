"""Facts of the loaded robot model.

Read back from the plant (not from the robot file), so that ``fallctl model-info`` shows
what the simulation really uses: actuators, effort limits, reflected rotor inertia, mass.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.plant import MultibodyPlant

from fallctl.model.description import RobotDescription
from fallctl.model.robot_file import load_robot
from fallctl.plant.robot_model import (
    load_robot_plant,
    make_robot_index,
    robot_urdf_path,
)
from fallctl.plant.scene import set_pose

__all__ = ["com_height", "load_robot_plant", "model_info"]


def com_height(
    plant: MultibodyPlant, pose: dict[str, float], robot: RobotDescription | None = None
) -> float:
    """CoM height [m] above the soles (the lower contact frame of the feet) in ``pose``."""
    robot = robot or load_robot()
    context = plant.CreateDefaultContext()
    set_pose(plant, context, pose, robot)
    com = plant.CalcCenterOfMassPositionInWorld(context)
    sole = min(
        plant.GetFrameByName(robot.limb(f).ee_frame).CalcPoseInWorld(context).translation()[2]
        for f in ("lf", "rf")
    )
    return float(com[2] - sole)


def model_info(model_path=None, robot: str | None = None) -> dict:
    """Total mass, CoM heights, the limbs and the joint table of the model."""
    description = load_robot(robot)
    plant = load_robot_plant(model_path, robot=description)
    index = make_robot_index(plant, description)
    actuators = {
        plant.get_joint_actuator(i).joint().name(): plant.get_joint_actuator(i)
        for i in plant.GetJointActuatorIndices()
    }
    joints = []
    for j in description.joints:
        joint = plant.GetJointByName(j.name)
        actuator = actuators[j.name]
        axis = np.asarray(joint.revolute_axis())
        joints.append(
            {
                "name": j.name,
                "limb": j.group,
                "axis": "xyz"[int(np.argmax(np.abs(axis)))],
                "lower_rad": float(joint.position_lower_limits()[0]),
                "upper_rad": float(joint.position_upper_limits()[0]),
                "velocity_rad_s": float(joint.velocity_upper_limits()[0]),
                "torque_Nm": float(actuator.effort_limit()),
                "rotor_inertia_kgm2": float(
                    actuator.default_rotor_inertia() * actuator.default_gear_ratio() ** 2
                ),
            }
        )
    limbs = {
        name: {
            "joints": list(limb.joints),
            "end_effector": limb.ee_body,
            "surface": limb.surface,
            "patch_m": list(limb.patch_size),
            "contact_geometries": list(limb.contact_geometries),
            "tau_max_Nm": index.tau_max[index.limb_joints[name]].tolist(),
        }
        for name, limb in description.limbs.items()
    }
    return {
        "name": description.name,
        "robot_file": str(description.source),
        "model_path": str(robot_urdf_path(description, model_path)),
        "n_joints": len(joints),
        "n_actuators": plant.num_actuators(),
        "total_mass_kg": index.mass,
        "com_height_half_sitting_m": com_height(
            plant, description.pose("half_sitting"), description
        ),
        "com_height_zero_pose_m": com_height(plant, description.pose("zero"), description),
        "limbs": limbs,
        "joints": joints,
    }
