"""The robot description's types: links, joints, limbs, the whole table.

Plain frozen dataclasses, checked by :meth:`RobotSpec.validate`; a robot's data (for example
:mod:`fallctl.model.hrp4_class`) fills them. Units: m, kg, rad, rad/s, N m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fallctl.errors import ModelError

LIMB_NAMES = ("lh", "rh", "lf", "rf")
HANDS = ("lh", "rh")
FEET = ("lf", "rf")
STRIKE_GROUPS = ("arm", "leg", "trunk", "head")  # non-limb bodies, in logged order


@dataclass(frozen=True)
class Shape:
    """A primitive attached to a link.

    ``kind`` is box (size = x, y, z), sphere (radius,),
    capsule or cylinder (radius, length along the shape's z).
    """

    kind: str
    size: tuple[float, ...]
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    collision: bool = True
    visual: bool = True
    rgba: tuple[float, float, float, float] = (0.75, 0.75, 0.8, 1.0)
    name: str = ""


@dataclass(frozen=True)
class LinkSpec:
    """A rigid body.

    Mass [kg], CoM in the link frame [m], principal central inertia
    (Ixx, Iyy, Izz) [kg m^2] about axes parallel to the link frame, and its shapes.
    """

    name: str
    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float]
    shapes: tuple[Shape, ...] = ()


@dataclass(frozen=True)
class JointSpec:
    """A revolute joint.

    Origin [m] in the parent link frame, axis 'x' | 'y' | 'z',
    position limits [rad], velocity limit [rad/s], torque limit [N m] and reflected rotor
    inertia [kg m^2]. ``group`` is the limb or body part it belongs to.
    """

    name: str
    group: str
    parent: str
    child: str
    axis: str
    origin: tuple[float, float, float]
    lower: float
    upper: float
    velocity: float
    effort: float
    rotor_inertia: float


def patch_corners(size: tuple[float, float]) -> np.ndarray:
    """Corners (4, 3) [m] of a rectangular patch of ``size`` (x, y) centred at the origin."""
    a, b = size[0] / 2, size[1] / 2
    return np.array([[a, b, 0.0], [a, -b, 0.0], [-a, -b, 0.0], [-a, b, 0.0]])


@dataclass(frozen=True)
class LimbSpec:
    """A contacting limb c of the paper (eq. 6).

    Its joints from the root to the
    end-effector, the body carrying the contact patch, the contact frame (origin at the
    patch centre, axes parallel to the body, z along the patch's inward normal: the
    direction in which the environment pushes), the patch size [m], the names of the
    collision geometries that count as the limb touching, the names of those at the patch
    corners (in :meth:`patch_corners` order; empty when the patch is one geometry), the
    surface it is meant to touch and the nominal friction coefficient. ``rpy_BE`` [rad]
    turns the contact frame in the body (zero: axes parallel to the body); ``stiffness``
    is the patch's contact stiffness class, ``point`` or ``pad``.
    """

    name: str
    joints: tuple[str, ...]
    ee_body: str
    ee_frame: str
    p_BE: tuple[float, float, float]
    patch_size: tuple[float, float]
    contact_geometries: tuple[str, ...]
    corner_geometries: tuple[str, ...]
    surface: str
    mu: float = 0.7
    rpy_BE: tuple[float, float, float] = (0.0, 0.0, 0.0)
    stiffness: str = "point"

    def patch_corners(self) -> np.ndarray:
        """Corners of the contact patch in the contact frame, (4, 3) [m]."""
        return patch_corners(self.patch_size)


class RobotLookups:
    """Name lookups shared by :class:`RobotSpec` and the robot file's description.

    Needs ``name``, ``joints``, ``limbs`` and ``poses``; every miss is a ModelError that
    names the robot and lists the valid names.
    """

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Actuated joint names in table order."""
        return tuple(j.name for j in self.joints)

    def joint(self, name: str) -> JointSpec:
        """The joint called ``name``."""
        for j in self.joints:
            if j.name == name:
                return j
        raise ModelError(
            f"robot '{self.name}': unknown joint '{name}'; valid joints: "
            f"{', '.join(self.joint_names)}"
        )

    def limb(self, name: str) -> LimbSpec:
        """The limb called ``name`` (lh, rh, lf, rf)."""
        if name not in self.limbs:
            raise ModelError(
                f"robot '{self.name}': unknown limb '{name}'; valid limbs: {', '.join(self.limbs)}"
            )
        return self.limbs[name]

    def pose(self, name: str) -> dict[str, float]:
        """Joint angles [rad] of a named pose; joints not listed are at zero."""
        if name not in self.poses:
            raise ModelError(
                f"robot '{self.name}': unknown pose '{name}'; valid poses: {', '.join(self.poses)}"
            )
        return dict(self.poses[name])


@dataclass(frozen=True)
class RobotSpec(RobotLookups):
    """The whole table: links, joints (in tree order), limbs and named poses [rad].

    Also the few facts other modules need about bodies: ``torso_body`` (pushed on its
    back), ``strike_groups`` (non-limb collision geometries by group, whose contacts with
    the environment are strikes), ``figure_joints`` (the right-side joints of the paper's
    Fig. 4-5) and ``sketch_chains`` (bodies or frames joined in side-view drawings; ``{s}``
    is the side R/L, ``{c}`` its limb prefix r/l and ``{side}`` the word right/left).
    """

    name: str
    root: str
    links: tuple[LinkSpec, ...]
    joints: tuple[JointSpec, ...]
    limbs: dict[str, LimbSpec]
    poses: dict[str, dict[str, float]] = field(default_factory=dict)
    torso_body: str = ""
    strike_groups: dict[str, tuple[str, ...]] = field(default_factory=dict)
    figure_joints: tuple[str, ...] = ()
    sketch_chains: dict[str, tuple[str, ...]] = field(default_factory=dict)

    @property
    def total_mass(self) -> float:
        """Sum of link masses [kg]."""
        return sum(link.mass for link in self.links)

    def validate(self) -> None:
        """Check the table's physics.

        Positive torque and velocity limits, ordered
        position limits, positive masses, inertias obeying the triangle inequality,
        limbs naming existing joints and bodies.
        """
        link_names = {link.name for link in self.links}
        for j in self.joints:
            _check_joint(j, link_names)
        for link in self.links:
            _check_link(link)
        for limb in self.limbs.values():
            for name in limb.joints:
                self.joint(name)
            if limb.ee_body not in link_names:
                raise ModelError(f"limb '{limb.name}': unknown end-effector body '{limb.ee_body}'")


def _check_joint(j: JointSpec, link_names: set[str]) -> None:
    """Raise ModelError naming joint ``j`` if a limit, its axis or one of its links is wrong."""
    if not (j.effort > 0 and math.isfinite(j.effort)):
        raise ModelError(f"joint '{j.name}': torque limit {j.effort} N m must be > 0")
    if not (j.velocity > 0 and math.isfinite(j.velocity)):
        raise ModelError(f"joint '{j.name}': velocity limit {j.velocity} rad/s must be > 0")
    if not j.lower < j.upper:
        raise ModelError(f"joint '{j.name}': position limits {j.lower} >= {j.upper} rad")
    if j.rotor_inertia < 0:
        raise ModelError(f"joint '{j.name}': rotor inertia {j.rotor_inertia} < 0")
    if j.axis not in ("x", "y", "z"):
        raise ModelError(f"joint '{j.name}': axis '{j.axis}' is not x, y or z")
    for end in (j.parent, j.child):
        if end not in link_names:
            raise ModelError(f"joint '{j.name}': unknown link '{end}'")


def _check_link(link: LinkSpec) -> None:
    """Raise ModelError naming ``link`` if its mass or inertia is not physical."""
    ixx, iyy, izz = link.inertia
    if link.mass <= 0 or min(link.inertia) <= 0:
        raise ModelError(f"link '{link.name}': mass and inertias must be > 0")
    if ixx > iyy + izz or iyy > ixx + izz or izz > ixx + iyy:
        raise ModelError(
            f"link '{link.name}': inertia {link.inertia} breaks the triangle inequality"
        )
