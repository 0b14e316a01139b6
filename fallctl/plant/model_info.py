"""Facts of the loaded robot model.

Read back from the plant (not from the table), so that
``fallctl model-info`` shows what the simulation really uses.
"""

from __future__ import annotations

import numpy as np
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from fallctl.errors import ModelError
from fallctl.model.hrp4_class import ROBOT
from fallctl.plant.scene import make_robot_index, resolve_model_path, set_pose


def load_robot_plant(model_path=None, time_step: float = 0.0) -> MultibodyPlant:
    """A finalized plant holding only the robot (floating base, no scene)."""
    path = resolve_model_path(model_path)
    plant = MultibodyPlant(time_step)
    try:
        Parser(plant).AddModels(str(path))
    except RuntimeError as exc:
        raise ModelError(f"could not load model '{path}': {exc}") from exc
    plant.Finalize()
    return plant


def com_height(plant: MultibodyPlant, pose: dict[str, float]) -> float:
    """CoM height [m] above the soles (the lower contact frame of the feet) in ``pose``."""
    context = plant.CreateDefaultContext()
    set_pose(plant, context, pose)
    com = plant.CalcCenterOfMassPositionInWorld(context)
    sole = min(
        plant.GetFrameByName(ROBOT.limb(f).ee_frame).CalcPoseInWorld(context).translation()[2]
        for f in ("lf", "rf")
    )
    return float(com[2] - sole)


def model_info(model_path=None) -> dict:
    """Total mass, CoM heights and the joint table of the model."""
    plant = load_robot_plant(model_path)
    robot = make_robot_index(plant)
    group = {j.name: j.group for j in ROBOT.joints}
    joints = []
    for name in robot.joint_names:
        joint = plant.GetJointByName(name)
        actuator = plant.GetJointActuatorByName(f"{name}_motor")
        axis = np.asarray(joint.revolute_axis())
        joints.append(
            {
                "name": name,
                "limb": group[name],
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
    return {
        "name": ROBOT.name,
        "model_path": str(resolve_model_path(model_path)),
        "n_joints": len(joints),
        "total_mass_kg": robot.mass,
        "com_height_half_sitting_m": com_height(plant, ROBOT.pose("half_sitting")),
        "com_height_zero_pose_m": com_height(plant, ROBOT.pose("zero")),
        "joints": joints,
    }
