"""A robot as data: the robot file's schema and the description the runtime reads.

A robot is a URDF plus a robot file ``models/<name>.robot.yaml`` naming what the method
needs and the URDF does not say: the four limbs lh, rh, lf, rf (joint chain, end-effector
body, contact frame, contact patch and its geometry, the surface it is meant to touch), the
floating base and torso bodies, the strike groups, the named poses, reflected rotor
inertia where the URDF has none and overrides of URDF limits, each with its source.
:func:`fallctl.model.robot_file.load_robot` checks a file and returns a
:class:`RobotDescription`. Units: m, rad (poses may be written in deg: each pose says
which), N m, kg m^2.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from fallctl.model.spec import JointSpec, LimbSpec, RobotLookups

# Visual defaults (robot file keys visual_mesh_faces, shapes_visual_rgba).
DEFAULT_VISUAL_MESH_FACES = 1000
MIN_VISUAL_MESH_FACES = 4  # a tetrahedron: the fewest triangles that close a volume
DEFAULT_SHAPES_RGBA = (0.9, 0.5, 0.15, 0.6)


# --- the file's schema (field names are the YAML keys) ---------------------------------
@dataclass
class ContactFile:
    """A limb's contact patch, in its end-effector body.

    ``frame_xyz_m`` [m] and ``frame_rpy_deg`` [deg]: the contact frame (origin at the patch
    centre, z along the patch's inward normal: the direction the environment pushes);
    ``patch_m`` [m]: the patch size along the frame's x and y. ``stiffness``: ``point``
    (the robot's point stiffness) or ``pad`` (the softer rubber-pad class). Either
    ``geometries`` (collision names the URDF already has, ``corner_geometries`` those at
    the patch corners) or ``add``: ``corner_spheres`` (one sphere of ``sphere_radius_m`` at
    each corner, touching the patch plane, and the limb's corner geometries: the controller
    and the planner see each corner's touch, as for soles), ``pad_corners`` (the same
    spheres, of the limb's stiffness class and one contact for the controller: a pad that
    touches through its corners) or ``pad_box`` (a box of the patch's size,
    ``pad_thickness_m`` thick, its outer face on the patch plane; a box's point contact
    sits at its deepest corner, which on a pad pressed flat jumps between corners from one
    step to the next).
    """

    frame_xyz_m: list[float]
    patch_m: list[float]
    frame_rpy_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    stiffness: str = "point"
    geometries: list[str] = field(default_factory=list)
    corner_geometries: list[str] = field(default_factory=list)
    add: str = ""
    sphere_radius_m: float = 0.005
    pad_thickness_m: float = 0.02


@dataclass
class LimbFile:
    """A limb: joints root to tip, end-effector body, the surface it touches, friction."""

    joints: list[str]
    end_effector: str
    surface: str
    contact: ContactFile
    mu: float = 0.7


@dataclass
class PoseFile:
    """A named pose: joint angles in ``unit`` (rad or deg), on top of pose ``base``."""

    unit: str
    joints: dict[str, float] = field(default_factory=dict)
    base: str = ""


@dataclass
class ShapeFile:
    """A primitive collision shape added to ``body``.

    ``kind`` box (size x, y, z), sphere (radius), capsule or cylinder (radius, length
    along z) [m], pose ``xyz_m`` [m], ``rpy_deg`` [deg]; ``strike_group`` (arm, leg,
    trunk, head) makes its contacts with the environment strikes.
    """

    name: str
    body: str
    kind: str
    size_m: list[float]
    xyz_m: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    rpy_deg: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    strike_group: str = ""


@dataclass
class ActuatorOverride:
    """Overrides of a joint's URDF limits, with their ``source``."""

    source: str
    effort_Nm: float | None = None
    velocity_rad_s: float | None = None


@dataclass
class RotorInertiaFile:
    """Reflected rotor inertia [kg m^2] per joint (gear ratio 1), with its ``source``."""

    source: str
    values_kgm2: dict[str, float] = field(default_factory=dict)


@dataclass
class SceneFile:
    """Per-robot scene defaults: wall distance [m], push point in the torso frame [m]."""

    wall_distance_m: float | None = None
    push_point_m: list[float] | None = None


@dataclass
class RobotFile:
    """The robot file (see the module docstring).

    ``urdf`` is a path relative to the robot file or a ``package://`` URI.
    ``urdf_collisions``: ``keep`` or ``strip`` (drop every URDF collision element and use
    only the file's primitives: shapes and contact geometry). ``self_collisions``: false
    filters every robot-robot pair (primitives that only approximate the links would
    touch at rest). ``visual_mesh_faces`` [triangles]: the face budget of each visual mesh
    converted for the replay (STL, which Drake's Meshcat does not draw, becomes a decimated
    OBJ; at least 4). ``shapes_visual_rgba``: colour and opacity (each in [0, 1]) of the
    primitives' illustration, e.g. a lower opacity so that mesh visuals show through.
    """

    name: str
    urdf: str
    floating_base: str
    torso: str
    limbs: dict[str, LimbFile]
    poses: dict[str, PoseFile]
    description: str = ""
    urdf_collisions: str = "keep"
    self_collisions: bool = True
    shapes: list[ShapeFile] = field(default_factory=list)
    strike_groups: dict[str, list[str]] = field(default_factory=dict)
    joint_groups: dict[str, list[str]] = field(default_factory=dict)
    rotor_inertia: RotorInertiaFile | None = None
    overrides: dict[str, ActuatorOverride] = field(default_factory=dict)
    figure_joints: list[str] = field(default_factory=list)
    sketch_chains: dict[str, list[str]] = field(default_factory=dict)
    scene: SceneFile = field(default_factory=SceneFile)
    visual_mesh_faces: int = DEFAULT_VISUAL_MESH_FACES
    shapes_visual_rgba: list[float] = field(default_factory=lambda: list(DEFAULT_SHAPES_RGBA))


# --- the runtime description ------------------------------------------------------------
@dataclass(frozen=True)
class AddedShape:
    """A primitive collision shape the plant adapter registers on ``body``.

    Its contact stiffness is its limb's class (``LimbSpec.stiffness``, through
    :attr:`RobotDescription.pad_geometries`), point stiffness for a strike shape.
    """

    name: str
    body: str
    kind: str
    size: tuple[float, ...]
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]  # [rad]


@dataclass(frozen=True)
class RobotDescription(RobotLookups):
    """A checked robot: what every layer above the model reads about the robot.

    The runtime counterpart of :class:`fallctl.model.spec.RobotSpec` without the link
    table (the URDF holds it): ``joints`` are the URDF's actuated joints in file order
    with effective limits (override or URDF) and reflected rotor inertia; ``limbs`` the
    four :class:`LimbSpec`; ``poses`` [rad]; ``shapes`` the primitives the plant adapter
    adds (strike shapes and contact geometry); ``add_actuators`` true when the URDF has no
    ``<transmission>`` (Drake then creates no actuator: measured 0 for the G1);
    ``visual_mesh_faces`` and ``shapes_rgba`` the robot file's visual keys.
    """

    name: str
    source: Path
    urdf_path: Path
    root: str
    torso_body: str
    joints: tuple[JointSpec, ...]
    limbs: dict[str, LimbSpec]
    poses: dict[str, dict[str, float]]
    strike_groups: dict[str, tuple[str, ...]]
    figure_joints: tuple[str, ...]
    sketch_chains: dict[str, tuple[str, ...]]
    shapes: tuple[AddedShape, ...] = ()
    strip_urdf_collisions: bool = False
    self_collisions: bool = True
    add_actuators: bool = False
    frames_to_add: tuple[str, ...] = ()
    wall_distance_m: float | None = None
    push_point_m: tuple[float, float, float] | None = None
    description: str = ""
    visual_mesh_faces: int = DEFAULT_VISUAL_MESH_FACES
    shapes_rgba: tuple[float, float, float, float] = DEFAULT_SHAPES_RGBA

    @property
    def pad_geometries(self) -> dict[str, int]:
        """Contact geometries of the pad stiffness class, each with its pad's geometry count.

        A pad modelled by n geometries (a box: 1; spheres at its corners: 4) shares the
        pad's stiffness among them, so that the pad pressed flat has the scenario's.
        """
        return {
            g: len(limb.contact_geometries)
            for limb in self.limbs.values()
            if limb.stiffness == "pad"
            for g in limb.contact_geometries
        }

    @property
    def total_rotor_inertia(self) -> float:
        """Sum of reflected rotor inertias [kg m^2] (a quick fact for model-info)."""
        return math.fsum(j.rotor_inertia for j in self.joints)
