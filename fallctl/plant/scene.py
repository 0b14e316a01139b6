"""The scene: a described robot on flat ground facing an inclined wall, in a MultibodyPlant.

The robot is the scenario's (``scenario.robot``, a robot name or robot file: see
:mod:`fallctl.model.robot_file`), loaded by :mod:`fallctl.plant.robot_model`, which also
builds the plant-side view of the robot (:class:`RobotIndex`) that everything downstream
(systems, controllers, the planner) indexes the plant through.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.geometry import (
    Box,
    CollisionFilterDeclaration,
    GeometrySet,
    HalfSpace,
    ProximityProperties,
    QueryObject,
    Role,
    RoleAssign,
    SceneGraph,
)
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.plant import (
    AddMultibodyPlant,
    CoulombFriction,
    MultibodyPlant,
    MultibodyPlantConfig,
)
from pydrake.systems.framework import DiagramBuilder

from fallctl.config import Scenario
from fallctl.errors import ScenarioError
from fallctl.maths.surfaces import Surface, ground_surface
from fallctl.model.description import RobotDescription
from fallctl.model.index import RobotIndex
from fallctl.model.robot_file import load_robot
from fallctl.plant.robot_model import add_robot_model, make_robot_index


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
    description = load_robot(scenario.robot)
    config = MultibodyPlantConfig(
        time_step=scenario.plant.time_step_s,
        discrete_contact_approximation=scenario.plant.discrete_contact_approximation,
        contact_model="point",
    )
    plant, scene_graph = AddMultibodyPlant(config, builder)
    path = add_robot_model(plant, description, model_path)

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
    pads = description.pad_geometries
    c = scenario.contact
    for gid in inspector.GetAllGeometryIds(Role.kProximity):
        if gid in env.values():
            continue
        name = inspector.GetName(gid).split("::")[-1]
        stiffness = (
            c.pad_stiffness_N_per_m / pads[name] if name in pads else c.point_stiffness_N_per_m
        )
        scene_graph.AssignRole(source, gid, _proximity(scenario, stiffness), RoleAssign.kReplace)
    if not description.self_collisions:
        robot_geometries = GeometrySet(
            [g for g in inspector.GetAllGeometryIds(Role.kProximity) if g not in env.values()]
        )
        scene_graph.collision_filter_manager().Apply(
            CollisionFilterDeclaration().ExcludeWithin(robot_geometries)
        )
    robot = make_robot_index(plant, description)
    return Scene(plant, scene_graph, robot, surfaces, env, path)


def set_pose(
    plant: MultibodyPlant, context, pose: dict[str, float], robot: RobotDescription | None = None
) -> None:
    """Set every joint of ``robot`` (default: the default robot) to ``pose`` [rad].

    Joints not listed are at zero.
    """
    for j in (robot or load_robot()).joints:
        plant.GetJointByName(j.name).set_angle(context, pose.get(j.name, 0.0))


def initial_state(scene: Scene, scenario: Scenario) -> np.ndarray:
    """Plant state [q; v] at t = 0.

    The scenario's pose, at rest, the waist above the
    origin and the lowest sole point on the ground.
    """
    plant = scene.plant
    robot = scene.robot.spec
    if scenario.initial_pose not in robot.poses:
        raise ScenarioError(
            f"scenario '{scenario.name}': unknown initial_pose "
            f"'{scenario.initial_pose}'; valid poses of robot '{robot.name}': "
            f"{', '.join(robot.poses)}"
        )
    context = plant.CreateDefaultContext()
    set_pose(plant, context, robot.pose(scenario.initial_pose), robot)
    base = plant.GetBodyByName(robot.root)
    plant.SetFreeBodyPose(context, base, RigidTransform())
    lowest = math.inf
    for name in ("lf", "rf"):
        limb = robot.limb(name)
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
