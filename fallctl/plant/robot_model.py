"""Put a described robot into a MultibodyPlant: URDF, primitives, actuators, frames.

:func:`add_robot_model` loads the robot file's URDF with a package map and, before the
plant is finalized:

- strips the URDF's collision geometry when the robot file asks for it (mesh collisions
  Drake cannot use: drake 1.51 refuses STL, "MakeConvexHull only applies to .obj, .vtk,
  and .gltf meshes"); mesh visuals stay;
- when the plant has a SceneGraph, points each STL visual mesh (which Drake 1.51's Meshcat
  does not draw) at its decimated OBJ in the mesh cache (:mod:`fallctl.plant.visual_meshes`,
  ``visual_mesh_faces`` of the robot file). Illustration geometry takes no part in contact
  or dynamics; a URDF with no such mesh (the HRP-4-class model's visuals are boxes,
  capsules and spheres) is parsed from its file as before;
- adds the robot file's primitive collision shapes and contact geometry (primitives
  because the contact model needs the patch corners anyway: the polytopes of eq. 5-13 are
  built at those corners);
- adds the limbs' contact frames;
- adds one JointActuator per joint when the URDF has no ``<transmission>`` (the G1's:
  Drake creates 0 actuators from it) with the effective effort limit;
- sets the reflected rotor inertia (``set_default_rotor_inertia``, gear ratio 1, so the
  reflected inertia is the rotor inertia).
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
from pydrake.geometry import Box, Capsule, Cylinder, ProximityProperties, Sphere
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import FixedOffsetFrame

from fallctl.errors import ModelError
from fallctl.model.description import AddedShape, RobotDescription
from fallctl.model.index import RobotIndex
from fallctl.model.robot_file import load_robot
from fallctl.model.urdf_facts import package_path, resolve_uri
from fallctl.plant.visual_meshes import needs_conversion, shown_mesh

_PACKAGE = re.compile(r"package://([^/\"']+)/")


def robot_urdf_path(robot: RobotDescription, model_path: str | Path | None = None) -> Path:
    """The URDF to load: ``model_path`` if given (it must exist), else the robot file's."""
    path = Path(model_path) if model_path is not None else robot.urdf_path
    if not path.is_file():
        raise ModelError(f"model file '{path}' does not exist")
    return path


def _urdf_text(robot: RobotDescription, path: Path, root: ET.Element, shown: bool) -> str:
    """The URDF text as the plant should parse it.

    Collision elements removed if ``robot.strip_urdf_collisions``, relative mesh paths
    made absolute and, if ``shown``, STL visual meshes replaced by their cached OBJ.
    """
    for link in root.iter("link"):
        if robot.strip_urdf_collisions:
            for el in list(link.findall("collision")):
                link.remove(el)
        if shown:
            for mesh in _stl_visuals(link):
                source = resolve_uri(mesh.get("filename", ""), path.parent)
                obj = shown_mesh(source, robot.visual_mesh_faces, link.get("name", ""))
                mesh.set("filename", _file_uri(obj))
    for mesh in root.iter("mesh"):
        name = mesh.get("filename", "")
        if "://" not in name:
            mesh.set("filename", _file_uri((path.parent / name).resolve()))
    return ET.tostring(root, encoding="unicode")


def _file_uri(path: Path) -> str:
    # Drake refuses a bare path in a URDF parsed from a string ("URI ... is invalid when
    # parsing a string instead of a filename"); file:// plus the path, not percent-encoded
    # (Path.as_uri) because Drake does not decode it.
    return f"file://{path}"


def _stl_visuals(link: ET.Element) -> list[ET.Element]:
    return [
        mesh
        for visual in link.findall("visual")
        for mesh in visual.iter("mesh")
        if needs_conversion(mesh.get("filename", ""))
    ]


def add_robot_model(
    plant: MultibodyPlant, robot: RobotDescription, model_path: str | Path | None = None
) -> Path:
    """Add ``robot`` to ``plant`` (not finalized); returns the URDF path loaded."""
    path = robot_urdf_path(robot, model_path)
    parser = Parser(plant)
    text = path.read_text()
    for package in sorted(set(_PACKAGE.findall(text))):
        if not parser.package_map().Contains(package):
            parser.package_map().Add(package, str(package_path(package)))
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise ModelError(f"could not load model '{path}': not valid XML: {exc}") from exc
    # Without a SceneGraph the parser registers no geometry: nothing to convert.
    shown = plant.geometry_source_is_registered() and any(
        _stl_visuals(link) for link in root.iter("link")
    )
    try:
        if robot.strip_urdf_collisions or shown:
            parser.AddModelsFromString(_urdf_text(robot, path, root, shown), "urdf")
        else:
            parser.AddModels(str(path))
    except RuntimeError as exc:
        raise ModelError(f"could not load model '{path}': {exc}") from exc
    for name in ("root", "torso_body"):
        body = getattr(robot, name)
        if not plant.HasBodyNamed(body):
            raise ModelError(f"robot '{robot.name}': the model has no body '{body}' ({name})")
    if plant.geometry_source_is_registered():
        for shape in robot.shapes:
            _register(plant, shape, robot.shapes_rgba)
    for limb in robot.limbs.values():
        if not plant.HasFrameNamed(limb.ee_frame):
            X_BE = RigidTransform(RollPitchYaw(limb.rpy_BE), np.asarray(limb.p_BE, float))
            body = plant.GetBodyByName(limb.ee_body)
            plant.AddFrame(FixedOffsetFrame(limb.ee_frame, body.body_frame(), X_BE))
    _add_actuators(plant, robot)
    return path


def _register(plant: MultibodyPlant, shape: AddedShape, rgba) -> None:
    s = shape.size
    geometry = {
        "box": lambda: Box(*s),
        "sphere": lambda: Sphere(s[0]),
        "capsule": lambda: Capsule(s[0], s[1]),
        "cylinder": lambda: Cylinder(s[0], s[1]),
    }[shape.kind]()
    X = RigidTransform(RollPitchYaw(shape.rpy), np.asarray(shape.xyz, float))
    body = plant.GetBodyByName(shape.body)
    # The scene replaces these proximity properties with the scenario's contact model.
    plant.RegisterCollisionGeometry(body, X, geometry, shape.name, ProximityProperties())
    plant.RegisterVisualGeometry(body, X, geometry, shape.name + "_visual", list(rgba))


def _actuators_by_joint(plant: MultibodyPlant) -> dict[str, object]:
    out = {}
    for index in plant.GetJointActuatorIndices():
        actuator = plant.get_joint_actuator(index)
        out[actuator.joint().name()] = actuator
    return out


def _add_actuators(plant: MultibodyPlant, robot: RobotDescription) -> None:
    existing = _actuators_by_joint(plant)
    for j in robot.joints:
        if not plant.HasJointNamed(j.name):
            raise ModelError(f"robot '{robot.name}': the model has no joint '{j.name}'")
        actuator = existing.get(j.name)
        if actuator is None:
            actuator = plant.AddJointActuator(
                f"{j.name}_motor", plant.GetJointByName(j.name), j.effort
            )
            actuator.set_default_gear_ratio(1.0)
        elif actuator.effort_limit() != j.effort:
            actuator.set_effort_limit(j.effort)
        reflected = actuator.default_rotor_inertia() * actuator.default_gear_ratio() ** 2
        if reflected != j.rotor_inertia:
            actuator.set_default_gear_ratio(1.0)
            actuator.set_default_rotor_inertia(j.rotor_inertia)


def load_robot_plant(
    model_path=None, time_step: float = 0.0, robot: RobotDescription | str | None = None
) -> MultibodyPlant:
    """A finalized plant holding only the robot (floating base, no scene, no geometry)."""
    description = robot if isinstance(robot, RobotDescription) else load_robot(robot)
    plant = MultibodyPlant(time_step)
    add_robot_model(plant, description, model_path)
    plant.Finalize()
    return plant


def make_robot_index(
    plant: MultibodyPlant, spec: RobotDescription | str | None = None
) -> RobotIndex:
    """Build the :class:`RobotIndex` of a finalized plant holding the robot ``spec``."""
    spec = spec if isinstance(spec, RobotDescription) else load_robot(spec)
    actuators = _actuators_by_joint(plant)
    q_index, v_index, order, tau_max = [], [], [], []
    for j in spec.joints:
        if not plant.HasJointNamed(j.name) or j.name not in actuators:
            raise ModelError(f"the model has no actuated joint '{j.name}' of robot '{spec.name}'")
        joint = plant.GetJointByName(j.name)
        actuator = actuators[j.name]
        q_index.append(joint.position_start())
        v_index.append(joint.velocity_start())
        order.append(int(actuator.index()))
        tau_max.append(actuator.effort_limit())
        if not actuator.effort_limit() > 0:
            raise ModelError(
                f"joint '{j.name}': torque limit {actuator.effort_limit()} N m must be > 0"
            )
    names = spec.joint_names
    limb_joints = {
        name: np.array([names.index(jn) for jn in limb.joints]) for name, limb in spec.limbs.items()
    }
    v_index = np.array(v_index)
    return RobotIndex(
        spec=spec,
        joint_names=names,
        q_index=np.array(q_index),
        v_index=v_index,
        actuator_order=np.array(order),
        tau_max=np.array(tau_max),
        limb_joints=limb_joints,
        limb_v_index={name: v_index[idx] for name, idx in limb_joints.items()},
        mass=plant.CalcTotalMass(plant.CreateDefaultContext()),
    )
