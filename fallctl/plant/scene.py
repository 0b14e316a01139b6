"""The scene: the HRP-4-class robot on flat ground facing an inclined wall, in a MultibodyPlant.

Also the plant-side view of the robot table (:class:`RobotIndex`): where each joint of the
table sits in q, v and the actuation vector, the limbs' velocity indices and frames, the
torque limits. Everything downstream (systems, controllers, the planner) indexes the plant
through it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.geometry import (
    Box,
    HalfSpace,
    ProximityProperties,
    QueryObject,
    Role,
    RoleAssign,
    SceneGraph,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    CoulombFriction,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.systems.framework import DiagramBuilder

from fallctl.config import Scenario
from fallctl.errors import ModelError, ScenarioError
from fallctl.maths.surfaces import Surface, ground_surface
from fallctl.model.hrp4_class import ROBOT
from fallctl.model.index import RobotIndex
from fallctl.model.spec import RobotSpec
from fallctl.model.urdf import DEFAULT_MODEL_PATH, write_model


def wall_surface(scenario: Scenario) -> Surface:
    """The wall's plane from ``scenario.wall``.

    It passes through the ground-level point at
    ``distance_m`` along ``yaw_deg``, normal tilted up by ``angle_deg`` from horizontal.
    """
    w = scenario.wall
    th, psi = math.radians(w.angle_deg), math.radians(w.yaw_deg)
    heading = np.array([math.cos(psi), math.sin(psi), 0.0])
    n = -math.cos(th) * heading + np.array([0.0, 0.0, math.sin(th)])
    up = math.sin(th) * heading + np.array([0.0, 0.0, math.cos(th)])
    E = np.column_stack([up, np.cross(n, up), n])
    return Surface("wall", w.distance_m * heading, n, E)


def make_robot_index(plant: MultibodyPlant, spec: RobotSpec = ROBOT) -> RobotIndex:
    """Build the :class:`RobotIndex` of a finalized plant holding the robot."""
    q_index, v_index, order, tau_max = [], [], [], []
    for j in spec.joints:
        if not plant.HasJointNamed(j.name):
            raise ModelError(f"the model has no joint '{j.name}' of the robot table")
        joint = plant.GetJointByName(j.name)
        q_index.append(joint.position_start())
        v_index.append(joint.velocity_start())
        actuator = plant.GetJointActuatorByName(f"{j.name}_motor")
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


@dataclass
class Scene:
    """Handles to the plant and scene of one fall."""

    plant: MultibodyPlant
    scene_graph: SceneGraph
    robot: RobotIndex
    surfaces: dict[str, Surface]
    environment_geometries: dict[str, object]
    model_path: Path

    def limb_surface(self, limb: str) -> Surface:
        """The surface the limb is meant to touch (ground for feet, wall for hands)."""
        return self.surfaces[self.robot.spec.limb(limb).surface]


def resolve_model_path(model_path: str | Path | None) -> Path:
    """The URDF to load.

    ``model_path`` if given (it must exist), else the committed model
    (regenerated from the table into the package folder if it is missing).
    """
    if model_path is not None:
        path = Path(model_path)
        if not path.is_file():
            raise ModelError(f"model file '{path}' does not exist")
        return path
    if not DEFAULT_MODEL_PATH.is_file():
        write_model(DEFAULT_MODEL_PATH)
    return DEFAULT_MODEL_PATH


def _proximity(scenario: Scenario, stiffness: float) -> ProximityProperties:
    c = scenario.contact
    props = ProximityProperties()
    props.AddProperty("material", "coulomb_friction", CoulombFriction(c.mu, c.mu))
    props.AddProperty("material", "point_contact_stiffness", stiffness)
    props.AddProperty("material", "hunt_crossley_dissipation", c.dissipation_s_per_m)
    props.AddProperty("material", "relaxation_time", c.relaxation_time_s)
    return props


def add_scene(
    builder: DiagramBuilder, scenario: Scenario, model_path: str | Path | None = None
) -> Scene:
    """Add the plant, the robot, the ground and the wall to ``builder``.

    The plant is discrete (SAP by default, point contact), the robot, the ground and
    the wall to ``builder``; finalize the plant.
    """
    path = resolve_model_path(model_path)
    config = MultibodyPlantConfig(
        time_step=scenario.plant.time_step_s,
        discrete_contact_approximation=scenario.plant.discrete_contact_approximation,
        contact_model="point",
    )
    plant, scene_graph = AddMultibodyPlant(config, builder)
    try:
        Parser(plant).AddModels(str(path))
    except RuntimeError as exc:
        raise ModelError(f"could not load model '{path}': {exc}") from exc

    props = _proximity(scenario, scenario.contact.environment_stiffness_N_per_m)
    env = {}
    world = plant.world_body()
    env["ground"] = plant.RegisterCollisionGeometry(
        world, RigidTransform(), HalfSpace(), "ground", props
    )
    plant.RegisterVisualGeometry(
        world,
        RigidTransform([0, 0, -0.025]),
        Box(6, 6, 0.05),
        "ground_visual",
        np.array([0.55, 0.58, 0.55, 1.0]),
    )
    surfaces = {"ground": ground_surface()}
    if scenario.wall.enabled:
        wall = wall_surface(scenario)
        w = scenario.wall
        R = RotationMatrix(np.column_stack([-wall.n, wall.E[:, 1], wall.E[:, 0]]))
        # Box frame: x into the wall, z up along the surface; the front face is the plane.
        center = wall.p0 - wall.n * w.thickness_m / 2 + wall.E[:, 0] * w.height_m / 2
        X = RigidTransform(R, center)
        shape = Box(w.thickness_m, w.width_m, w.height_m)
        env["wall"] = plant.RegisterCollisionGeometry(world, X, shape, "wall", props)
        plant.RegisterVisualGeometry(
            world, X, shape, "wall_visual", np.array([0.72, 0.62, 0.50, 0.9])
        )
        surfaces["wall"] = wall
    plant.Finalize()

    inspector = scene_graph.model_inspector()
    source = plant.get_source_id()
    pads = {
        g
        for limb in ROBOT.limbs.values()
        if not limb.corner_geometries
        for g in limb.contact_geometries
    }
    c = scenario.contact
    for gid in inspector.GetAllGeometryIds(Role.kProximity):
        if gid in env.values():
            continue
        name = inspector.GetName(gid).split("::")[-1]
        stiffness = c.pad_stiffness_N_per_m if name in pads else c.point_stiffness_N_per_m
        scene_graph.AssignRole(source, gid, _proximity(scenario, stiffness), RoleAssign.kReplace)
    robot = make_robot_index(plant)
    return Scene(plant, scene_graph, robot, surfaces, env, path)


def set_pose(plant: MultibodyPlant, context, pose: dict[str, float]) -> None:
    """Set every joint of the table to ``pose`` (zero where not listed)."""
    for j in ROBOT.joints:
        plant.GetJointByName(j.name).set_angle(context, pose.get(j.name, 0.0))


def initial_state(scene: Scene, scenario: Scenario) -> np.ndarray:
    """Plant state [q; v] at t = 0.

    The scenario's pose, at rest, the waist above the
    origin and the lowest sole point on the ground.
    """
    plant = scene.plant
    if scenario.initial_pose not in ROBOT.poses:
        raise ScenarioError(
            f"scenario '{scenario.name}': unknown initial_pose "
            f"'{scenario.initial_pose}'; valid poses: {', '.join(ROBOT.poses)}"
        )
    context = plant.CreateDefaultContext()
    set_pose(plant, context, ROBOT.pose(scenario.initial_pose))
    base = plant.GetBodyByName(ROBOT.root)
    plant.SetFreeBodyPose(context, base, RigidTransform())
    lowest = math.inf
    for name in ("lf", "rf"):
        limb = ROBOT.limb(name)
        X_WE = plant.GetFrameByName(limb.ee_frame).CalcPoseInWorld(context)
        for corner in limb.patch_corners():
            lowest = min(lowest, (X_WE @ corner)[2])
    # Start the soles 0.2 mm into the floor, about their static point-contact
    # penetration, so that the feet are in contact from the first step.
    plant.SetFreeBodyPose(context, base, RigidTransform([0.0, 0.0, -lowest - 2e-4]))
    return plant.GetPositionsAndVelocities(context).copy()


def check_initial_clearance(scene: Scene, diagram_context) -> None:
    """Stop before simulating when the wall intersects the robot at t = 0.

    The message
    names the robot geometry at fault and its penetration depth.
    """
    if "wall" not in scene.environment_geometries:
        return
    sg_context = scene.scene_graph.GetMyContextFromRoot(diagram_context)
    query: QueryObject = scene.scene_graph.get_query_output_port().Eval(sg_context)
    inspector = query.inspector()
    wall_id = scene.environment_geometries["wall"]
    hits = []
    for pair in query.ComputePointPairPenetration():
        if wall_id in (pair.id_A, pair.id_B):
            other = pair.id_B if pair.id_A == wall_id else pair.id_A
            hits.append((pair.depth, inspector.GetName(other)))
    if hits:
        depth, name = max(hits)
        raise ScenarioError(
            f"the wall intersects the robot at t = 0: geometry '{name}' is {depth * 1000:.1f} mm "
            f"inside the wall (wall.distance_m = "
            f"{np.linalg.norm(scene.surfaces['wall'].p0[:2]):.3f} m); move the wall away"
        )
