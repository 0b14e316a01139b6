"""Robot files: the HRP-4-class file against its table, the G1 from example-robot-data, and
one clear error per bad input, raised before any plant is built."""

import math
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import yaml

from fallctl.errors import ModelError
from fallctl.model.hrp4_class import ROBOT
from fallctl.model.hrp4_robot_file import robot_file_text
from fallctl.model.robot_file import MODELS_DIR, load_robot
from fallctl.model.spec import LIMB_NAMES
from fallctl.model.urdf_facts import package_path, resolve_uri
from fallctl.plant.robot_model import load_robot_plant, make_robot_index
from fallctl.plant.scene import set_pose

G1_URDF = "robots/g1_description/urdf/g1_29dof_rev_1_0.urdf"


def test_committed_hrp4_robot_file_is_up_to_date():
    committed = (MODELS_DIR / "hrp4_class.robot.yaml").read_text()
    assert committed == robot_file_text(), "run `fallctl build-model`"


def test_hrp4_robot_file_and_urdf_agree_with_the_table():
    """Two sources (the robot file + the URDF's XML, and the Python table) say the same."""
    r = load_robot("hrp4_class")
    assert r.joint_names == ROBOT.joint_names
    for j in ROBOT.joints:
        d = r.joint(j.name)
        assert (d.group, d.parent, d.child, d.axis) == (j.group, j.parent, j.child, j.axis)
        assert d.effort == pytest.approx(j.effort, rel=1e-5)
        assert d.rotor_inertia == pytest.approx(j.rotor_inertia, rel=1e-5)
        assert (d.lower, d.upper) == pytest.approx((j.lower, j.upper), abs=1e-9)
    for name in ROBOT.poses:
        assert r.pose(name) == ROBOT.pose(name)  # rad written at full precision
    for name, limb in ROBOT.limbs.items():
        d = r.limb(name)
        assert (d.joints, d.ee_body, d.ee_frame, d.p_BE, d.patch_size) == (
            limb.joints,
            limb.ee_body,
            limb.ee_frame,
            limb.p_BE,
            limb.patch_size,
        )
        assert (d.contact_geometries, d.corner_geometries) == (
            limb.contact_geometries,
            limb.corner_geometries,
        )
    assert r.pad_geometries == {f"{s}_PALM_{i}": 4 for s in "RL" for i in range(4)}
    assert not r.add_actuators and not r.frames_to_add


@pytest.fixture(scope="module")
def g1():
    robot = load_robot("g1")
    plant = load_robot_plant(robot=robot)
    return robot, plant, make_robot_index(plant, robot)


def test_g1_from_example_robot_data(g1):
    """The G1 file (not written for the tests): 29 actuators added, the URDF's limits,
    the file's rotor inertias, the mass the URDF's links sum to."""
    robot, plant, index = g1
    urdf = package_path("example-robot-data") / G1_URDF
    assert robot.urdf_path == urdf and robot.add_actuators
    root = ET.parse(urdf).getroot()
    revolute = [j for j in root.findall("joint") if j.get("type") == "revolute"]
    assert plant.num_actuators() == len(revolute) == len(robot.joints) == 29
    efforts = {j.get("name"): float(j.find("limit").get("effort")) for j in revolute}
    np.testing.assert_array_equal(index.tau_max, [efforts[n] for n in index.joint_names])
    masses = sum(float(m.get("value")) for m in root.iter("mass"))
    assert index.mass == pytest.approx(masses, rel=1e-12)
    assert index.mass == pytest.approx(33.34, abs=0.01)
    for i in plant.GetJointActuatorIndices():
        actuator = plant.get_joint_actuator(i)
        expected = robot.joint(actuator.joint().name()).rotor_inertia
        assert 0.003 < expected < 0.03
        reflected = actuator.default_rotor_inertia() * actuator.default_gear_ratio() ** 2
        assert reflected == pytest.approx(expected, rel=1e-12)
    for limb in LIMB_NAMES:
        assert plant.HasFrameNamed(robot.limb(limb).ee_frame)
    # Meshes for the replay: every visual mesh the URDF names is a file of the package.
    for mesh in root.iter("mesh"):
        assert resolve_uri(mesh.get("filename"), urdf.parent).is_file()


def test_g1_half_sitting_soles_flat_and_pads_face_forward(g1):
    robot, plant, index = g1
    context = plant.CreateDefaultContext()
    set_pose(plant, context, robot.pose("half_sitting"), robot)
    for foot in ("lf", "rf"):
        R = plant.GetFrameByName(robot.limb(foot).ee_frame).CalcPoseInWorld(context).rotation()
        np.testing.assert_allclose(R.matrix()[:, 2], [0, 0, 1], atol=2e-3)
    set_pose(plant, context, robot.pose("pre_impact"), robot)
    for hand in ("lh", "rh"):
        X = plant.GetFrameByName(robot.limb(hand).ee_frame).CalcPoseInWorld(context)
        # The wall pushes the fist back: the contact normal points backward.
        assert X.rotation().matrix()[0, 2] < -0.9


def test_g1_corner_spheres_touch_the_patch_plane_at_the_corners():
    robot = load_robot("g1")
    for foot in ("lf", "rf"):
        limb = robot.limb(foot)
        spheres = {s.name: s for s in robot.shapes if s.name in limb.corner_geometries}
        for name, corner in zip(limb.corner_geometries, limb.patch_corners(), strict=True):
            s = spheres[name]
            lowest = np.asarray(s.xyz) - [0.0, 0.0, s.size[0]]
            np.testing.assert_allclose(lowest, np.asarray(limb.p_BE) + corner, atol=1e-12)


def test_pads_touch_through_their_corners_and_share_the_pad_stiffness():
    """Both robots' hands: a sphere touching the patch plane at each patch corner (in the
    contact frame, however it is turned), one contact for the controller (no corner
    geometries), and the scene gives each sphere a quarter of the pad's stiffness."""
    from pydrake.geometry import Role
    from pydrake.systems.framework import DiagramBuilder

    from fallctl.config import load_scenario
    from fallctl.plant.scene import add_scene

    for name in ("hrp4_class", "g1"):
        robot = load_robot(name)
        scenario = load_scenario(
            text="contact: {pad_stiffness_N_per_m: 24000.0}",
            robot=None if name == "hrp4_class" else name,
        )
        scene = add_scene(DiagramBuilder(), scenario)
        inspector = scene.scene_graph.model_inspector()
        stiffness = {}
        for gid in inspector.GetAllGeometryIds(Role.kProximity):
            props = inspector.GetProximityProperties(gid)
            key = inspector.GetName(gid).split("::")[-1]
            stiffness[key] = props.GetProperty("material", "point_contact_stiffness")
        for hand in ("lh", "rh"):
            limb = robot.limb(hand)
            assert len(limb.contact_geometries) == 4 and limb.corner_geometries == ()
            assert sum(stiffness[g] for g in limb.contact_geometries) == pytest.approx(24000.0)
            frame = scene.plant.GetFrameByName(limb.ee_frame)
            body = frame.body()
            X_BE = frame.GetFixedPoseInBodyFrame()
            ids = {
                inspector.GetName(g).split("::")[-1]: g
                for g in scene.plant.GetCollisionGeometriesForBody(body)
            }
            corners = [X_BE.multiply(np.asarray(c)) for c in limb.patch_corners()]
            for g in limb.contact_geometries:
                centre = inspector.GetPoseInFrame(ids[g]).translation()
                radius = inspector.GetShape(ids[g]).radius()
                nearest = centre - radius * X_BE.rotation().matrix()[:, 2]
                assert min(np.linalg.norm(nearest - c) for c in corners) < 1e-9


# --- one error per bad input ----------------------------------------------------------
def _g1_data():
    return yaml.safe_load((MODELS_DIR / "g1.robot.yaml").read_text())


def _hrp4_data():
    data = yaml.safe_load((MODELS_DIR / "hrp4_class.robot.yaml").read_text())
    data["urdf"] = str(MODELS_DIR / "hrp4_class.urdf")
    return data


def _write(tmp_path, data, name="bad.robot.yaml"):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data))
    return path


def _load(tmp_path, data):
    return load_robot(_write(tmp_path, data))


def test_unknown_key_named_with_its_dotted_path(tmp_path):
    data = _g1_data()
    data["limbs"]["lh"]["contact"]["patch_mm"] = [0.1, 0.1]
    with pytest.raises(ModelError, match=r"unknown robot file key 'limbs\.lh\.contact\.patch_mm'"):
        _load(tmp_path, data)


def test_wrong_type_named(tmp_path):
    data = _g1_data()
    data["limbs"]["rf"]["contact"]["patch_m"] = [0.19, "wide"]
    with pytest.raises(ModelError, match=r"limbs\.rf\.contact\.patch_m\[1\]': expected a number"):
        _load(tmp_path, data)


def test_limb_joint_absent_from_urdf(tmp_path):
    data = _g1_data()
    data["limbs"]["lf"]["joints"][3] = "left_knee_jiont"
    with pytest.raises(ModelError, match=r"limbs\.lf\.joints: 'left_knee_jiont'"):
        _load(tmp_path, data)


def test_end_effector_body_absent_from_urdf(tmp_path):
    data = _g1_data()
    data["limbs"]["rh"]["end_effector"] = "right_hand_palm_link"
    with pytest.raises(ModelError, match=r"limbs\.rh\.end_effector.*'right_hand_palm_link'"):
        _load(tmp_path, data)


def test_sketch_frame_absent_from_urdf(tmp_path):
    data = _g1_data()
    data["sketch_chains"]["trunk"][-1] = "head_top"
    with pytest.raises(ModelError, match=r"sketch_chains\.trunk: no body or frame 'head_top'"):
        _load(tmp_path, data)


def test_limb_joints_not_one_chain(tmp_path):
    data = _g1_data()
    joints = data["limbs"]["lh"]["joints"]
    joints[1], joints[2] = joints[2], joints[1]
    with pytest.raises(ModelError, match=r"limbs\.lh\.joints: .*not one chain"):
        _load(tmp_path, data)


def test_limb_chain_not_ending_at_its_end_effector(tmp_path):
    data = _g1_data()
    data["limbs"]["lf"]["end_effector"] = "right_ankle_roll_link"
    with pytest.raises(ModelError, match=r"limbs\.lf: end effector 'right_ankle_roll_link'"):
        _load(tmp_path, data)


def test_joint_without_effort_limit_nor_override(tmp_path):
    text = (MODELS_DIR / "hrp4_class.urdf").read_text()
    root = ET.fromstring(text)
    joint = next(j for j in root.findall("joint") if j.get("name") == "R_ELBOW_P")
    del joint.find("limit").attrib["effort"]
    urdf = tmp_path / "no_effort.urdf"
    urdf.write_text(ET.tostring(root, encoding="unicode"))
    data = _hrp4_data()
    data["urdf"] = str(urdf)
    with pytest.raises(ModelError, match=r"joint 'R_ELBOW_P': no effort limit .* no override"):
        _load(tmp_path, data)
    data["overrides"] = {"R_ELBOW_P": {"effort_Nm": 46.99, "source": "the spec sheet"}}
    assert _load(tmp_path, data).joint("R_ELBOW_P").effort == 46.99


def test_pose_naming_an_unknown_joint(tmp_path):
    data = _g1_data()
    data["poses"]["pre_impact"]["joints"]["left_thumb_joint"] = 10.0
    with pytest.raises(ModelError, match=r"poses\.pre_impact: unknown joint 'left_thumb_joint'"):
        _load(tmp_path, data)


def test_pose_outside_joint_limits(tmp_path):
    data = _g1_data()
    data["poses"]["half_sitting"]["joints"]["left_knee_joint"] = -20.0  # knee >= -5 deg
    with pytest.raises(ModelError, match=r"poses\.half_sitting: joint 'left_knee_joint' = "):
        _load(tmp_path, data)
    # The poses built on it inherit it: they are not reached, the first error stops.


def test_unreadable_mesh(tmp_path):
    text = (MODELS_DIR / "hrp4_class.urdf").read_text()
    text = text.replace(
        '<box size="0.2 0.26 0.16" />', '<mesh filename="meshes/waist_missing.obj" />', 1
    )
    assert "waist_missing" in text
    urdf = tmp_path / "missing_mesh.urdf"
    urdf.write_text(text)
    data = _hrp4_data()
    data["urdf"] = str(urdf)
    with pytest.raises(ModelError, match=r"link 'WAIST': .* mesh 'meshes/waist_missing\.obj'"):
        _load(tmp_path, data)


@pytest.mark.parametrize(
    "key, value, message",
    [
        ("visual_mesh_faces", 2, r"visual_mesh_faces: 2 faces is too few .*at least 4"),
        ("visual_mesh_faces", 1000.5, r"'visual_mesh_faces': expected an integer"),
        ("shapes_visual_rgba", [0.9, 0.5, 0.15], r"shapes_visual_rgba: .* 4 numbers in \[0, 1\]"),
        ("shapes_visual_rgba", [0.9, 0.5, 0.15, 1.5], r"shapes_visual_rgba: .* in \[0, 1\]"),
    ],
)
def test_visual_keys_named(tmp_path, key, value, message):
    data = _g1_data()
    data[key] = value
    with pytest.raises(ModelError, match=message):
        _load(tmp_path, data)


def test_visual_keys_default_and_reach_the_description(tmp_path):
    assert load_robot("hrp4_class").visual_mesh_faces == 1000
    data = _g1_data()
    data.update(visual_mesh_faces=400, shapes_visual_rgba=[0.1, 0.2, 0.3, 0.4])
    robot = _load(tmp_path, data)
    assert robot.visual_mesh_faces == 400 and robot.shapes_rgba == (0.1, 0.2, 0.3, 0.4)


def test_unreadable_urdf_and_unknown_robot(tmp_path):
    data = _hrp4_data()
    data["urdf"] = "nowhere.urdf"
    with pytest.raises(ModelError, match=r"URDF '.*nowhere\.urdf' does not exist"):
        _load(tmp_path, data)
    broken = tmp_path / "broken.urdf"
    broken.write_text("<robot><link name='a'>")
    data["urdf"] = str(broken)
    with pytest.raises(ModelError, match=r"is not valid XML"):
        _load(tmp_path, data)
    with pytest.raises(ModelError, match=r"unknown robot 'atlas'; known robots: g1, hrp4_class"):
        load_robot("atlas")


def test_stl_collision_mesh_kept_is_refused_before_drake(tmp_path):
    data = _g1_data()
    data["urdf_collisions"] = "keep"
    with pytest.raises(ModelError, match=r"collision mesh .*\.STL' is not one of \.obj"):
        _load(tmp_path, data)


def test_scenario_names_its_robot_and_takes_its_scene(tmp_path):
    from fallctl.config import load_scenario

    s = load_scenario(text="robot: g1")
    assert s.robot == "g1" and s.wall.distance_m == load_robot("g1").wall_distance_m
    assert s.push.point_m == list(load_robot("g1").push_point_m)
    s = load_scenario(text="{robot: g1, wall: {distance_m: 1.1}}")
    assert s.wall.distance_m == 1.1  # the scenario's own value wins
    assert math.isclose(load_scenario().wall.distance_m, 0.9)


def test_g1_stands_under_the_stiff_pd():
    """No push, no wall, half-sitting: the capped stiff PD holds the G1 up for 1 s."""
    from fallctl.app.simulate import run_fall
    from fallctl.config import load_scenario

    scenario = load_scenario(
        text="{initial_pose: half_sitting, push: {force_N: 0.0}, wall: {enabled: false}}",
        robot="g1",
    )
    result = run_fall(scenario, "pd", duration=1.0, replay=False, plots=False)
    t, com = result.logs["com_position"]
    _, vel = result.logs["com_velocity"]
    assert t[-1] == pytest.approx(1.0, abs=2e-3)
    assert np.abs(com[:, 2] - com[0, 2]).max() < 0.01  # no sinking, no collapse
    assert np.linalg.norm(vel, axis=1).max() < 0.06
    assert result.summary["peak_torque_ratio"] < 1.0
    assert not result.summary["nan_detected"]
