"""The robot table: the one place that knows the HRP-4-class humanoid's joints and limbs.

Every number comes from published sources: [P] Kaneko et al. IROS 2011, [U] the LIRMM
HRP-4 description's numbers, [C] the HRP-4C description, [pm] pymanoid. The model file
in ``models/`` is generated from this table by :mod:`fallctl.model.urdf`; controllers and
planners read joint names, limbs, contact patches and poses from here and never spell a
joint name themselves.

Frames: x forward, y left, z up; every link frame sits at its joint and is parallel to the
waist frame in the zero pose (legs straight, arms hanging). Units: m, kg, rad, rad/s, N m.

Leg and arm facts are written once for the right side and mirrored for the left: mirroring
about the sagittal plane flips y offsets and the sign of rotations about x and z (so the
spec's "the left mirrors R and Y joints" also covers the hand's x/z joints).

Recorded mismatch: the paper says the hip's torque limit is 3.5 times the elbow's; in the
spec's table HIP_P / ELBOW_P = 2.45 and ANKLE_P / ELBOW_P = 3.48. The table is kept as the
default.
"""

from __future__ import annotations

import math

import numpy as np

from fallctl.errors import ModelError
from fallctl.model.spec import (
    LIMB_NAMES,
    JointSpec,
    LimbSpec,
    LinkSpec,
    RobotSpec,
    Shape,
    patch_corners,
)

SIDES = ("R", "L")


# --- the facts ------------------------------------------------------------------------

_DEG = math.pi / 180.0

# Segment geometry [m], right side, typed once: the joint origins below and the capsules
# of the thigh, shank, upper arm and forearm (the strike geometries) both read them.
HIP_TO_KNEE = (0.0, 0.01905, -0.358)
KNEE_TO_ANKLE = 0.341151
SHOULDER_TO_ELBOW = 0.283
ELBOW_TO_WRIST = 0.234

# Rows: joint type, axis, origin from the previous joint (right side) [m], lower, upper [deg],
# max speed [rad/s], torque [N m], reflected rotor inertia [kg m^2]  ([U] and [C]).
_LEG = (
    ("HIP_Y", "z", (0.0, -0.0875, 0.0), -45.0, 45.0, 5.08, 41.65, 0.0236),
    ("HIP_R", "x", (0.0, 0.0, 0.0), -25.0, 25.0, 2.83, 224.91, 0.0883),
    ("HIP_P", "y", (0.0, 0.0, 0.0), -77.0, 24.0, 5.52, 114.95, 0.0894),
    ("KNEE_P", "y", HIP_TO_KNEE, 0.7, 124.7, 2.62, 242.76, 0.1595),
    ("ANKLE_P", "y", (0.0, 0.0, -KNEE_TO_ANKLE), -56.7, 15.3, 4.71, 163.41, 0.1226),
    ("ANKLE_R", "x", (0.0, 0.0, 0.0), -34.0, 34.0, 5.03, 42.07, 0.0190),
)
_ARM = (
    ("SHOULDER_P", "y", (-0.04, -0.17, 0.285), -147.0, 60.0, 2.96, 214.2, 1.55),
    ("SHOULDER_R", "x", (0.0, 0.0, 0.0), -89.0, 10.0, 2.05, 60.6, 0.156),
    ("SHOULDER_Y", "z", (0.0, 0.0, 0.0), -92.0, 92.0, 2.94, 63.82, 0.0163),
    ("ELBOW_P", "y", (0.0, 0.0, -SHOULDER_TO_ELBOW), -123.0, 2.0, 2.65, 46.99, 0.225),
    ("WRIST_Y", "z", (0.0, 0.0, 0.0), -92.0, 92.0, 4.12, 12.4, 0.0276),
    ("WRIST_P", "y", (0.0, 0.0, -ELBOW_TO_WRIST), -41.0, 41.0, 4.12, 12.4, 0.0276),
    ("WRIST_R", "x", (0.0, 0.0, 0.0), -92.0, 92.0, 4.12, 12.4, 0.0276),
)
# The spec gives no rotor inertia for the hand joints: 0.005 kg m^2 is assumed (small
# geared motors); without any, the light fingers destabilise the 1 ms explicit PD.
_HAND = (
    ("HAND_J0", "z", (0.0, 0.0, -0.09), 0.0, 90.0, 16.95, 1.06, 0.005),
    ("HAND_J1", "x", (0.0, 0.0, -0.09), -10.0, 90.0, 11.30, 1.59, 0.005),
)
# CHEST 0.39-0.45 in [C]: the pitch takes the upper value, the yaw the lower.
_TRUNK = (
    ("CHEST_P", "y", (0.01, 0.0, 0.197), -12.0, 30.0, 5.52, 114.95, 0.45),
    ("CHEST_Y", "z", (0.0, 0.0, 0.0), -35.0, 35.0, 5.93, 107.1, 0.39),
)
_NECK = (
    ("NECK_Y", "z", (-0.04, 0.0, 0.434), -70.0, 70.0, 4.12, 12.4, 0.127),
    ("NECK_P", "y", (0.0, 0.0, 0.0), -30.0, 25.0, 4.12, 12.4, 0.127),
)

ANKLE_TO_SOLE = 0.093
FOOT_LENGTH, FOOT_WIDTH = 0.24, 0.12  # outline 0.24 x 0.138; 0.12 keeps the feet apart
ANKLE_TO_HEEL = 0.105
SOLE_PATCH = (0.22, 0.10)  # [pm]
PALM_PATCH = (0.06, 0.08)  # [pm]
WRIST_TO_PALM = 0.044 + 0.09
PAD_THICKNESS = 0.02
SOLE_SPHERE_RADIUS = 0.005
PAD_SPHERE_RADIUS = 0.005
BATTERY_MASS = 0.95  # [P] 39 kg with batteries, [U] links sum to 38.05 kg; in the torso

_STEEL = (0.62, 0.64, 0.70, 1.0)
_WHITE = (0.90, 0.90, 0.92, 1.0)
_DARK = (0.25, 0.27, 0.32, 1.0)
_ORANGE = (0.95, 0.55, 0.15, 1.0)


def _box_inertia(m: float, sx: float, sy: float, sz: float) -> tuple[float, float, float]:
    return (m * (sy**2 + sz**2) / 12, m * (sx**2 + sz**2) / 12, m * (sx**2 + sy**2) / 12)


def _scaled(m: float, m_ref: float, ref: tuple[float, float, float]):
    # [C] tensors for the same chain, scaled to the [U] masses.
    return tuple(m / m_ref * i for i in ref)


def _mirror(side: str, xyz):
    return (xyz[0], -xyz[1], xyz[2]) if side == "L" else tuple(xyz)


def _mirror_limits(side: str, axis: str, lo: float, hi: float):
    if side == "L" and axis in ("x", "z"):
        return -hi, -lo
    return lo, hi


def _capsule_along(a, b, radius: float, end_clearance: float, **kw) -> Shape:
    """A capsule of ``radius`` on the segment a-b, shortened by ``end_clearance`` at each end."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = b - a
    length = float(np.linalg.norm(d))
    u = d / length
    roll = math.atan2(u[1], -u[2]) if abs(u[0]) < 1e-9 else 0.0
    pitch = math.asin(-u[0]) if abs(u[0]) > 1e-9 else 0.0
    return Shape(
        "capsule",
        (radius, max(length - 2 * radius - 2 * end_clearance, 0.01)),
        tuple((a + b) / 2),
        (roll, pitch, 0.0),
        **kw,
    )


def _joint(side: str, row, group: str, parent: str, child: str, mirror_origin=True) -> JointSpec:
    """The JointSpec of one table row on ``side`` ("R", "L", or "" for the trunk and head).

    Limits in degrees become radians, mirrored for the left side (x and z axes); the
    origin is mirrored too unless ``mirror_origin`` is False (the hand joints sit on the
    wrist's axis, y = 0, and are written unmirrored).
    """
    jtype, axis, origin, lo, hi, vmax, effort, rotor = row
    lo, hi = _mirror_limits(side, axis, lo, hi)
    name = f"{side}_{jtype}" if side else jtype
    origin = _mirror(side, origin) if mirror_origin else tuple(origin)
    return JointSpec(
        name, group, parent, child, axis, origin, lo * _DEG, hi * _DEG, vmax, effort, rotor
    )


def _chain(side: str, rows, parent: str, group: str, links: dict, joints: list) -> None:
    """Append a serial chain of joints from ``parent``; each joint's child is ``<name>_LINK``.

    A child link not in ``links`` yet is reserved there (None) in chain order, for its
    LinkSpec to fill in later.
    """
    for row in rows:
        child = f"{side}_{row[0]}_LINK" if side else f"{row[0]}_LINK"
        joints.append(_joint(side, row, group, parent, child))
        links.setdefault(child, None)
        parent = child


def _leg_links(side: str) -> list[LinkSpec]:
    knee = _mirror(side, HIP_TO_KNEE)
    m_thigh, m_shank, m_foot = 2.065, 2.081, 0.723 + 0.578
    sole_z = -ANKLE_TO_SOLE
    cx = -ANKLE_TO_HEEL + FOOT_LENGTH / 2
    # Same order as LimbSpec.patch_corners(): sphere i sits at corner i.
    corners = [(cx + x, y, sole_z + SOLE_SPHERE_RADIUS) for x, y, _ in patch_corners(SOLE_PATCH)]
    foot_shapes = [
        Shape(
            "box",
            (FOOT_LENGTH, FOOT_WIDTH, 0.04),
            (cx, 0.0, sole_z + 0.01 + 0.02),
            name=f"{side}_FOOT_BOX",
            rgba=_DARK,
            visual=False,
        ),
        Shape(
            "box", (FOOT_LENGTH, 0.13, 0.05), (cx, 0.0, sole_z + 0.025), collision=False, rgba=_DARK
        ),
        Shape("box", (0.07, 0.08, 0.07), (0.0, 0.0, -0.035), collision=False, rgba=_STEEL),
    ] + [
        Shape("sphere", (SOLE_SPHERE_RADIUS,), c, name=f"{side}_SOLE_{i}", visual=False)
        for i, c in enumerate(corners)
    ]
    return [
        LinkSpec(
            f"{side}_HIP_Y_LINK",
            1.136,
            (0.0, 0.0, 0.03),
            _box_inertia(1.136, 0.08, 0.08, 0.1),
            (Shape("cylinder", (0.045, 0.09), (0, 0, 0.035), collision=False, rgba=_STEEL),),
        ),
        LinkSpec(
            f"{side}_HIP_R_LINK", 0.585, (0.0, 0.0, 0.0), _box_inertia(0.585, 0.08, 0.08, 0.08)
        ),
        LinkSpec(
            f"{side}_HIP_P_LINK",
            m_thigh,
            (0.0, knee[1] / 2, -0.17),
            _scaled(m_thigh, 2.341, (0.0327, 0.0318, 0.00249)),
            (_capsule_along((0, 0, 0), knee, 0.055, 0.02, rgba=_WHITE, name=f"{side}_THIGH"),),
        ),
        LinkSpec(
            f"{side}_KNEE_P_LINK",
            m_shank,
            (0.0, 0.0, -0.15),
            _scaled(m_shank, 2.211, (0.0197, 0.0200, 0.00143)),
            (
                _capsule_along(
                    (0, 0, 0), (0, 0, -KNEE_TO_ANKLE), 0.05, 0.02, rgba=_WHITE, name=f"{side}_SHANK"
                ),
            ),
        ),
        LinkSpec(
            f"{side}_ANKLE_P_LINK", 0.268, (0.0, 0.0, 0.0), _box_inertia(0.268, 0.06, 0.06, 0.06)
        ),
        LinkSpec(
            f"{side}_ANKLE_R_LINK",
            m_foot,
            (0.01, 0.0, -0.06),
            _scaled(m_foot, 1.475, (0.00097, 0.00120, 0.00093)),
            tuple(foot_shapes),
        ),
    ]


def _arm_links(side: str) -> list[LinkSpec]:
    pad_z = -WRIST_TO_PALM
    pad = Shape(
        "box",
        (PALM_PATCH[0], PALM_PATCH[1], PAD_THICKNESS),
        (0.0, 0.0, pad_z + PAD_THICKNESS / 2),
        rgba=_ORANGE,
        collision=False,
    )
    # The pad touches through a sphere at each corner of its face (the order of
    # LimbSpec.patch_corners()), like the soles: a box's single point contact sits at its
    # deepest corner, which on a pad pressed flat jumped between two corners 56 mm apart
    # from one 1 ms step to the next and kept the rest vibrating. The scene gives each
    # sphere a quarter of the pad's stiffness (fallctl.plant.scene).
    pad_corners = [
        Shape(
            "sphere",
            (PAD_SPHERE_RADIUS,),
            (x, y, pad_z + PAD_SPHERE_RADIUS),
            name=f"{side}_PALM_{i}",
            visual=False,
        )
        for i, (x, y, _) in enumerate(patch_corners(PALM_PATCH))
    ]
    return [
        LinkSpec(
            f"{side}_SHOULDER_P_LINK",
            0.420,
            (0.0, 0.0, 0.0),
            _box_inertia(0.42, 0.07, 0.07, 0.07),
            (Shape("sphere", (0.045,), collision=False, rgba=_STEEL),),
        ),
        LinkSpec(
            f"{side}_SHOULDER_R_LINK",
            0.521,
            (0.0, 0.0, -0.03),
            _box_inertia(0.521, 0.07, 0.07, 0.08),
        ),
        LinkSpec(
            f"{side}_SHOULDER_Y_LINK",
            1.087,
            (0.0, 0.0, -0.14),
            _scaled(1.087, 1.201, (0.00625, 0.00626, 0.000625)),
            (
                _capsule_along(
                    (0, 0, 0),
                    (0, 0, -SHOULDER_TO_ELBOW),
                    0.04,
                    0.005,
                    rgba=_WHITE,
                    name=f"{side}_UPPER_ARM",
                ),
            ),
        ),
        LinkSpec(
            f"{side}_ELBOW_P_LINK",
            0.659,
            (0.0, 0.0, -0.06),
            _scaled(0.659, 0.348, (0.00105, 0.00104, 0.000126)),
            (
                _capsule_along(
                    (0, 0, 0),
                    (0, 0, -ELBOW_TO_WRIST),
                    0.035,
                    0.005,
                    rgba=_WHITE,
                    name=f"{side}_FOREARM",
                ),
            ),
        ),
        LinkSpec(
            f"{side}_WRIST_Y_LINK", 0.384, (0.0, 0.0, -0.15), _box_inertia(0.384, 0.05, 0.05, 0.15)
        ),
        LinkSpec(
            f"{side}_WRIST_P_LINK", 0.254, (0.0, 0.0, 0.0), _box_inertia(0.254, 0.05, 0.05, 0.05)
        ),
        LinkSpec(
            f"{side}_WRIST_R_LINK",
            0.388,
            (0.0, 0.0, -0.07),
            _box_inertia(0.388, 0.05, 0.07, 0.12),
            (
                Shape("box", (0.05, 0.07, 0.10), (0, 0, -0.06), collision=False, rgba=_DARK),
                pad,
                *pad_corners,
            ),
        ),
        LinkSpec(
            f"{side}_HAND_J0_LINK",
            0.06,
            (0.03, 0.0, -0.02),
            _box_inertia(0.06, 0.02, 0.02, 0.05),
            (Shape("box", (0.02, 0.02, 0.05), (0.035, 0.0, 0.0), collision=False, rgba=_DARK),),
        ),
        LinkSpec(
            f"{side}_HAND_J1_LINK",
            0.10,
            (0.0, 0.0, 0.0),
            _box_inertia(0.10, 0.02, 0.06, 0.04),
            (Shape("box", (0.015, 0.06, 0.04), (-0.03, 0.0, 0.0), collision=False, rgba=_DARK),),
        ),
    ]


def _trunk_links() -> list[LinkSpec]:
    return [
        LinkSpec(
            "WAIST",
            6.935,
            (-0.01, 0.0, 0.08),
            _scaled(6.935, 7.649, (0.0627, 0.0309, 0.0595)),
            (Shape("box", (0.20, 0.26, 0.16), (-0.01, 0.0, 0.10), rgba=_WHITE, name="WAIST_BOX"),),
        ),
        LinkSpec("CHEST_P_LINK", 1.241, (0.0, 0.0, 0.02), _box_inertia(1.241, 0.1, 0.1, 0.08)),
        LinkSpec(
            "CHEST_Y_LINK",
            6.673 + BATTERY_MASS,
            (-0.02, 0.0, 0.19),
            _scaled(6.673 + BATTERY_MASS, 7.067, (0.0668, 0.0542, 0.0385)),
            (
                Shape(
                    "box", (0.273, 0.264, 0.36), (-0.02, 0.0, 0.21), rgba=_WHITE, name="TORSO_BOX"
                ),
            ),
        ),
        LinkSpec("NECK_Y_LINK", 0.412, (0.0, 0.0, 0.03), _box_inertia(0.412, 0.05, 0.05, 0.06)),
        LinkSpec(
            "NECK_P_LINK",
            0.223,
            (0.01, 0.0, 0.03),
            _box_inertia(0.223, 0.12, 0.12, 0.12),
            (Shape("sphere", (0.075,), (0.01, 0.0, 0.02), rgba=_DARK, name="HEAD"),),
        ),
    ]


def _half_sitting() -> dict[str, float]:
    """The half-sitting pose, ankles flattened.

    [pm]'s half-sitting, with the ankles set so that each sole is parallel to the waist:
    the spec's ankle angles leave the right sole rolled 1.2 deg and both pitched 0.55 deg,
    which a real robot's ankle bushes absorb but a rigid model stands on one edge of.
    """
    d = _DEG
    q = {}
    for side, hip_r, shoulder_r in (("R", -0.76, -10.0), ("L", 1.15, 10.0)):
        hip_p, knee = -22.0, 41.3
        q.update(
            {
                f"{side}_HIP_R": hip_r * d,
                f"{side}_HIP_P": hip_p * d,
                f"{side}_KNEE_P": knee * d,
                f"{side}_ANKLE_P": -(hip_p + knee) * d,
                f"{side}_ANKLE_R": -hip_r * d,
                f"{side}_SHOULDER_P": -3.0 * d,
                f"{side}_SHOULDER_R": shoulder_r * d,
                f"{side}_ELBOW_P": -30.0 * d,
            }
        )
    q["CHEST_P"] = 8.0 * d
    return q


def _pre_impact() -> dict[str, float]:
    """The pre-impact pose: arms raised toward the wall.

    Half-sitting legs and trunk, arms raised forward toward the wall, elbows bent so
    that the arm stays far from its stretched singularity, palms pads facing forward.
    """
    d = _DEG
    q = _half_sitting()
    for side, roll in (("R", -8.0), ("L", 8.0)):
        q.update(
            {
                f"{side}_SHOULDER_P": -75.0 * d,
                f"{side}_SHOULDER_R": roll * d,
                f"{side}_ELBOW_P": -45.0 * d,
                f"{side}_WRIST_P": 25.0 * d,
            }
        )
    return q


def _pre_impact_ground() -> dict[str, float]:
    """Arms forward and down, for a forward fall onto the floor (palm pads lead)."""
    d = _DEG
    q = _half_sitting()
    for side, roll in (("R", -8.0), ("L", 8.0)):
        q.update(
            {
                f"{side}_SHOULDER_P": -50.0 * d,
                f"{side}_SHOULDER_R": roll * d,
                f"{side}_ELBOW_P": -20.0 * d,
                f"{side}_WRIST_P": 0.0,
            }
        )
    return q


def _pre_impact_left() -> dict[str, float]:
    """Left arm raised sideways, elbow bent, for a fall onto a wall on the robot's left."""
    d = _DEG
    q = _half_sitting()
    q.update({"L_SHOULDER_R": 75.0 * d, "L_ELBOW_P": -30.0 * d, "L_SHOULDER_P": -10.0 * d})
    return q


def _joints_and_links() -> tuple[tuple[JointSpec, ...], tuple[LinkSpec, ...]]:
    """Every joint (legs, trunk, head, arms, hands) and every link, in the model's order."""
    links: dict[str, LinkSpec | None] = {}
    joints: list[JointSpec] = []
    for link in _trunk_links():
        links[link.name] = link
    for side in SIDES:
        limb = ("r" if side == "R" else "l") + "f"
        _chain(side, _LEG, "WAIST", limb, links, joints)
    _chain("", _TRUNK, "WAIST", "trunk", links, joints)
    _chain("", _NECK, "CHEST_Y_LINK", "head", links, joints)
    for side in SIDES:
        limb = ("r" if side == "R" else "l") + "h"
        _chain(side, _ARM, "CHEST_Y_LINK", limb, links, joints)
        wrist = f"{side}_WRIST_R_LINK"
        for row in _HAND:
            child = f"{side}_{row[0]}_LINK"
            joints.append(_joint(side, row, limb + "_fingers", wrist, child, mirror_origin=False))
    for side in SIDES:
        for link in _leg_links(side) + _arm_links(side):
            links[link.name] = link
    missing = [n for n, link in links.items() if link is None]
    if missing:
        raise ModelError(f"links without a LinkSpec: {missing}")
    return tuple(joints), tuple(links[n] for n in links)


def _limb_specs() -> dict[str, LimbSpec]:
    """The four contact limbs: hands (palm pads, on the wall) and feet (soles, on the ground)."""
    limbs = {}
    for side in SIDES:
        s = side.lower()
        arm = tuple(f"{side}_{row[0]}" for row in _ARM)
        leg = tuple(f"{side}_{row[0]}" for row in _LEG)
        limbs[f"{s}h"] = LimbSpec(
            f"{s}h",
            arm,
            f"{side}_WRIST_R_LINK",
            f"{s}h_contact",
            (0.0, 0.0, -WRIST_TO_PALM),
            PALM_PATCH,
            tuple(f"{side}_PALM_{i}" for i in range(4)),
            (),
            "wall",
        )
        limbs[f"{s}f"] = LimbSpec(
            f"{s}f",
            leg,
            f"{side}_ANKLE_R_LINK",
            f"{s}f_contact",
            (-ANKLE_TO_HEEL + FOOT_LENGTH / 2, 0.0, -ANKLE_TO_SOLE),
            SOLE_PATCH,
            tuple(f"{side}_SOLE_{i}" for i in range(4)) + (f"{side}_FOOT_BOX",),
            tuple(f"{side}_SOLE_{i}" for i in range(4)),
            "ground",
        )
    return {name: limbs[name] for name in LIMB_NAMES}


def build_spec() -> RobotSpec:
    """Assemble the HRP-4-class table from the facts above."""
    joints, links = _joints_and_links()
    spec = RobotSpec(
        name="hrp4_class",
        root="WAIST",
        links=links,
        joints=joints,
        limbs=_limb_specs(),
        poses={
            "zero": {},
            "half_sitting": _half_sitting(),
            "pre_impact": _pre_impact(),
            "pre_impact_ground": _pre_impact_ground(),
            "pre_impact_left": _pre_impact_left(),
        },
        torso_body="CHEST_Y_LINK",
        strike_groups={
            "arm": tuple(f"{s}_{part}" for s in SIDES for part in ("UPPER_ARM", "FOREARM")),
            "leg": tuple(f"{s}_{part}" for s in SIDES for part in ("THIGH", "SHANK")),
            "trunk": ("WAIST_BOX", "TORSO_BOX"),
            "head": ("HEAD",),
        },
        figure_joints=(
            "R_HIP_P",
            "R_KNEE_P",
            "R_ANKLE_P",
            "R_SHOULDER_P",
            "R_ELBOW_P",
            "R_WRIST_P",
        ),
        sketch_chains={
            "trunk": ("WAIST", "CHEST_Y_LINK", "NECK_P_LINK"),
            "leg": (
                "WAIST",
                "{s}_HIP_P_LINK",
                "{s}_KNEE_P_LINK",
                "{s}_ANKLE_R_LINK",
                "{c}f_contact",
            ),
            "arm": (
                "CHEST_Y_LINK",
                "{s}_SHOULDER_Y_LINK",
                "{s}_ELBOW_P_LINK",
                "{s}_WRIST_R_LINK",
                "{c}h_contact",
            ),
        },
    )
    spec.validate()
    return spec


ROBOT = build_spec()
