"""The HRP-4-class model against its published spec (Kaneko et al. IROS 2011, retyped)."""

import dataclasses
import math

import numpy as np
import pytest
from pydrake.multibody.tree import BodyIndex, SpatialInertia

from fallctl.errors import ModelError
from fallctl.model.hrp4_class import ROBOT
from fallctl.model.urdf import DEFAULT_MODEL_PATH, build_urdf, neighbour_pairs
from fallctl.plant.model_info import com_height, load_robot_plant, model_info
from fallctl.plant.scene import make_robot_index

# The spec's joint table (right side), typed again here so that the test is independent of
# the table in fallctl/robot.py: lower, upper [deg], vmax [rad/s], torque [N m], rotor.
SPEC = {
    "HIP_Y": (-45, 45, 5.08, 41.65, 0.0236),
    "HIP_R": (-25, 25, 2.83, 224.91, 0.0883),
    "HIP_P": (-77, 24, 5.52, 114.95, 0.0894),
    "KNEE_P": (0.7, 124.7, 2.62, 242.76, 0.1595),
    "ANKLE_P": (-56.7, 15.3, 4.71, 163.41, 0.1226),
    "ANKLE_R": (-34, 34, 5.03, 42.07, 0.0190),
    "CHEST_P": (-12, 30, 5.52, 114.95, None),
    "CHEST_Y": (-35, 35, 5.93, 107.1, None),
    "NECK_Y": (-70, 70, 4.12, 12.4, 0.127),
    "NECK_P": (-30, 25, 4.12, 12.4, 0.127),
    "SHOULDER_P": (-147, 60, 2.96, 214.2, 1.55),
    "SHOULDER_R": (-89, 10, 2.05, 60.6, 0.156),
    "SHOULDER_Y": (-92, 92, 2.94, 63.82, 0.0163),
    "ELBOW_P": (-123, 2, 2.65, 46.99, 0.225),
    "WRIST_Y": (-92, 92, 4.12, 12.4, 0.0276),
    "WRIST_P": (-41, 41, 4.12, 12.4, 0.0276),
    "WRIST_R": (-92, 92, 4.12, 12.4, 0.0276),
    "HAND_J0": (0, 90, 16.95, 1.06, None),
    "HAND_J1": (-10, 90, 11.30, 1.59, None),
}
LEG = ["HIP_Y", "HIP_R", "HIP_P", "KNEE_P", "ANKLE_P", "ANKLE_R"]
ARM = ["SHOULDER_P", "SHOULDER_R", "SHOULDER_Y", "ELBOW_P", "WRIST_Y", "WRIST_P", "WRIST_R"]


@pytest.fixture(scope="module")
def plant():
    return load_robot_plant()


def expected_joint_names():
    names = []
    for side in "RL":
        names += [f"{side}_{j}" for j in LEG + ARM + ["HAND_J0", "HAND_J1"]]
    return set(names) | {"CHEST_P", "CHEST_Y", "NECK_Y", "NECK_P"}


def test_joint_names_and_count(plant):
    robot = make_robot_index(plant)
    assert len(robot.joint_names) == 34
    assert set(robot.joint_names) == expected_joint_names()
    assert plant.num_actuators() == 34
    assert plant.num_velocities() == 34 + 6  # floating base
    assert plant.GetBodyByName(ROBOT.root).is_floating_base_body()


def test_limits_match_spec_with_left_mirrored(plant):
    for name in expected_joint_names():
        side, base = (name[0], name[2:]) if name[1] == "_" else (None, name)
        lo, hi, vmax, tau, rotor = SPEC[base]
        joint = plant.GetJointByName(name)
        axis = np.abs(joint.revolute_axis())
        mirrored = side == "L" and (axis[0] > 0.5 or axis[2] > 0.5)
        if mirrored:
            lo, hi = -hi, -lo
        assert math.degrees(joint.position_lower_limits()[0]) == pytest.approx(lo, abs=1e-6)
        assert math.degrees(joint.position_upper_limits()[0]) == pytest.approx(hi, abs=1e-6)
        assert joint.velocity_upper_limits()[0] == pytest.approx(vmax)
        actuator = plant.GetJointActuatorByName(f"{name}_motor")
        assert actuator.effort_limit() == pytest.approx(tau)
        if rotor is not None:
            reflected = actuator.default_rotor_inertia() * actuator.default_gear_ratio() ** 2
            assert reflected == pytest.approx(rotor)


def test_rotor_inertia_reaches_the_mass_matrix(plant):
    context = plant.CreateDefaultContext()
    H = plant.CalcMassMatrix(context)
    robot = make_robot_index(plant)
    for i, name in enumerate(robot.joint_names):
        rotor = plant.GetJointActuatorByName(f"{name}_motor").default_rotor_inertia()
        assert H[robot.v_index[i], robot.v_index[i]] >= rotor - 1e-12


def test_mass_and_inertias_physically_valid(plant):
    context = plant.CreateDefaultContext()
    assert plant.CalcTotalMass(context) == pytest.approx(39.0, abs=0.5)
    for i in range(plant.num_bodies()):
        body = plant.get_body(BodyIndex(i))
        if body.name() == "world":
            continue
        M = body.CalcSpatialInertiaInBodyFrame(context)
        assert isinstance(M, SpatialInertia)
        assert M.IsPhysicallyValid(), body.name()
        eig = np.linalg.eigvalsh(M.CalcRotationalInertia().CopyToFullMatrix3())
        assert eig.min() > 0, body.name()


def test_com_heights_match_spec(plant):
    assert com_height(plant, ROBOT.pose("half_sitting")) == pytest.approx(0.781, abs=0.02)
    assert com_height(plant, ROBOT.pose("zero")) == pytest.approx(0.813, abs=0.02)


def test_hip_to_sole_and_wrist_height(plant):
    # DERIVED facts of the spec: hip to sole 0.792 m; zero-pose wrist height 0.757 m.
    context = plant.CreateDefaultContext()
    sole = plant.GetFrameByName(ROBOT.limb("lf").ee_frame).CalcPoseInWorld(context).translation()
    hip = plant.GetBodyByName("L_HIP_Y_LINK").EvalPoseInWorld(context).translation()
    wrist = plant.GetBodyByName("L_WRIST_P_LINK").EvalPoseInWorld(context).translation()
    assert hip[2] - sole[2] == pytest.approx(0.792, abs=1e-3)
    assert wrist[2] - sole[2] == pytest.approx(0.757, abs=1e-3)


def test_contact_frames_and_patches(plant):
    for name in ("lh", "rh", "lf", "rf"):
        limb = ROBOT.limb(name)
        assert plant.HasFrameNamed(limb.ee_frame)
        frame = plant.GetFrameByName(limb.ee_frame)
        assert frame.body().name() == limb.ee_body
    assert ROBOT.limb("lf").patch_size == (0.22, 0.10)
    corners = ROBOT.limb("rf").patch_corners()
    assert np.ptp(corners[:, 0]) == pytest.approx(0.22) and np.ptp(corners[:, 1]) == pytest.approx(
        0.10
    )


def test_limbs_are_kinematic_chains(plant):
    # Each limb's joints run from the root to its end-effector, in order.
    parent_of = {j.child: j for j in ROBOT.joints}
    for limb in ROBOT.limbs.values():
        chain, link = [], limb.ee_body
        while link in parent_of:
            chain.append(parent_of[link].name)
            link = parent_of[link].parent
        chain.reverse()
        trunk = [n for n in chain if n not in limb.joints]
        assert [n for n in chain if n in limb.joints] == list(limb.joints)
        assert set(trunk) <= {"CHEST_P", "CHEST_Y"}


def test_neighbour_collisions_filtered():
    from pydrake.geometry import Role
    from pydrake.multibody.parsing import Parser
    from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
    from pydrake.systems.framework import DiagramBuilder

    builder = DiagramBuilder()
    plant, sg = AddMultibodyPlantSceneGraph(builder, 0.001)
    Parser(plant).AddModels(str(DEFAULT_MODEL_PATH))
    plant.Finalize()
    inspector = sg.model_inspector()

    def geometries(link):
        return [
            g
            for g in inspector.GetGeometries(
                plant.GetBodyFrameIdOrThrow(plant.GetBodyByName(link).index()), Role.kProximity
            )
        ]

    pairs = neighbour_pairs(ROBOT)
    assert ("WAIST", "R_HIP_P_LINK") in pairs and ("CHEST_Y_LINK", "L_SHOULDER_Y_LINK") in pairs
    for a, b in pairs:
        for ga in geometries(a):
            for gb in geometries(b):
                assert inspector.CollisionFiltered(ga, gb), (a, b)
    # Non-neighbours still collide: the two thighs, a hand and the torso.
    for a, b in (("R_HIP_P_LINK", "L_HIP_P_LINK"), ("R_WRIST_R_LINK", "CHEST_Y_LINK")):
        assert not inspector.CollisionFiltered(geometries(a)[0], geometries(b)[0])


def test_committed_model_is_generated_from_the_table():
    assert DEFAULT_MODEL_PATH.read_text() == build_urdf(ROBOT), (
        "models/hrp4_class.urdf is stale: run `fallctl build-model`"
    )


def test_model_info_reports_the_plant():
    info = model_info()
    assert info["n_joints"] == 34
    assert info["total_mass_kg"] == pytest.approx(39.0, abs=0.5)
    knee = next(j for j in info["joints"] if j["name"] == "R_KNEE_P")
    assert knee["torque_Nm"] == pytest.approx(242.76) and knee["axis"] == "y"


def test_unknown_joint_limb_pose_named():
    with pytest.raises(ModelError, match="unknown joint 'R_KNEE'.*R_KNEE_P"):
        ROBOT.joint("R_KNEE")
    with pytest.raises(ModelError, match="unknown limb 'lk'.*lh, rh, lf, rf"):
        ROBOT.limb("lk")
    with pytest.raises(ModelError, match="unknown pose 'sitting'"):
        ROBOT.pose("sitting")


@pytest.mark.parametrize("effort", [0.0, -5.0])
def test_non_positive_torque_limit_rejected(effort):
    joints = tuple(
        dataclasses.replace(j, effort=effort) if j.name == "L_ELBOW_P" else j for j in ROBOT.joints
    )
    bad = dataclasses.replace(ROBOT, joints=joints)
    with pytest.raises(ModelError, match="L_ELBOW_P.*torque limit"):
        bad.validate()


def test_negative_torque_limit_in_a_model_file_rejected(tmp_path):
    text = build_urdf(ROBOT).replace('effort="46.99"', 'effort="-46.99"', 1)
    path = tmp_path / "bad.urdf"
    path.write_text(text)
    with pytest.raises(ModelError, match="ELBOW_P"):
        make_robot_index(load_robot_plant(path))


def test_wrong_model_path_named(tmp_path):
    with pytest.raises(ModelError, match="does not exist"):
        load_robot_plant(tmp_path / "nope.urdf")
    broken = tmp_path / "broken.urdf"
    broken.write_text("<robot name='x'><link name='a'/><joint name='j'/></robot>")
    with pytest.raises(ModelError, match="could not load model"):
        load_robot_plant(broken)
