"""Load and check a robot file (``models/<name>.robot.yaml``) against its URDF.

Every check runs before a plant is built and names the item at fault: an unknown key
(dotted, as in scenarios), a joint, body or frame absent from the URDF, a limb whose joints
are not one chain to its end effector, a joint with no effort limit and no override, a
pose naming an unknown joint or outside the joint's limits, a mesh that cannot be read.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path

import numpy as np
import yaml

from fallctl.errors import ModelError
from fallctl.model.description import (
    MIN_VISUAL_MESH_FACES,
    AddedShape,
    LimbFile,
    RobotDescription,
    RobotFile,
)
from fallctl.model.schema import build, check_schema
from fallctl.model.spec import LIMB_NAMES, STRIKE_GROUPS, JointSpec, LimbSpec, patch_corners
from fallctl.model.urdf_facts import HULL_MESH_SUFFIXES, UrdfFacts, read_urdf, resolve_uri

MODELS_DIR = Path(__file__).resolve().parents[2] / "models"
DEFAULT_ROBOT = "hrp4_class"
SURFACES = ("ground", "wall")
POSE_TOLERANCE_RAD = 1e-9
_DEG = math.pi / 180.0


def robot_file_path(robot: str | Path | None) -> Path:
    """The robot file of a robot name (``models/<name>.robot.yaml``) or a path."""
    robot = DEFAULT_ROBOT if robot in (None, "") else robot
    path = Path(robot)
    if path.suffix in (".yaml", ".yml"):
        if not path.is_file():
            raise ModelError(f"robot file '{path}' does not exist")
        return path.resolve()
    path = MODELS_DIR / f"{robot}.robot.yaml"
    if not path.is_file():
        known = sorted(p.name.removesuffix(".robot.yaml") for p in MODELS_DIR.glob("*.robot.yaml"))
        raise ModelError(f"unknown robot '{robot}'; known robots: {', '.join(known)}")
    return path


def load_robot(robot: str | Path | None = None) -> RobotDescription:
    """The checked description of ``robot`` (a name of ``models/`` or a robot file path)."""
    return _load(robot_file_path(robot))


@functools.lru_cache(maxsize=16)
def _load(path: Path) -> RobotDescription:
    rf = read_robot_file(path)
    where = f"robot file '{path.name}'"
    facts = read_urdf(resolve_uri(rf.urdf, path.parent))
    try:
        return describe(rf, facts, path)
    except ModelError as exc:
        raise ModelError(f"{where}: {exc}") from None


def read_robot_file(path: Path) -> RobotFile:
    """The robot file's data, checked for unknown keys and types (dotted keys)."""
    try:
        data = yaml.safe_load(Path(path).read_text()) or {}
    except yaml.YAMLError as exc:
        raise ModelError(f"robot file '{path}': not valid YAML: {exc}") from exc
    try:
        check_schema(RobotFile, data, "", ModelError, "robot file")
    except ModelError as exc:
        raise ModelError(f"robot file '{path}': {exc}") from None
    return build(RobotFile, data)


def describe(rf: RobotFile, facts: UrdfFacts, source: Path) -> RobotDescription:
    """Check ``rf`` against the URDF's ``facts`` and assemble the description."""
    for key, body in (("floating_base", rf.floating_base), ("torso", rf.torso)):
        _need_link(facts, body, key)
    _check_meshes(facts, strip=rf.urdf_collisions == "strip")
    _check_visual_keys(rf)
    joints = _joints(rf, facts)
    names = [j.name for j in joints]
    if sorted(rf.limbs) != sorted(LIMB_NAMES):
        raise ModelError(
            f"limbs must be exactly {', '.join(LIMB_NAMES)}, got {', '.join(rf.limbs)}"
        )
    limbs, shapes = {}, []
    for name in LIMB_NAMES:
        limb, added = _limb(name, rf.limbs[name], facts, names)
        limbs[name], shapes = limb, shapes + added
    strike = _strike_groups(rf, facts, shapes)
    _check_sketch_chains(rf, facts.links | facts.frames | {lb.ee_frame for lb in limbs.values()})
    for j in rf.figure_joints:
        if j not in names:
            raise ModelError(f"figure_joints: unknown joint '{j}'")
    push = rf.scene.push_point_m
    return RobotDescription(
        name=rf.name,
        source=source,
        urdf_path=facts.path,
        root=rf.floating_base,
        torso_body=rf.torso,
        joints=tuple(joints),
        limbs=limbs,
        poses=_poses(rf, {j.name: j for j in joints}),
        strike_groups={g: tuple(v) for g, v in strike.items()},
        figure_joints=tuple(rf.figure_joints),
        sketch_chains={k: tuple(v) for k, v in rf.sketch_chains.items()},
        shapes=tuple(shapes),
        strip_urdf_collisions=rf.urdf_collisions == "strip",
        self_collisions=rf.self_collisions,
        add_actuators=not facts.transmissions,
        frames_to_add=tuple(
            limb.ee_frame for limb in limbs.values() if limb.ee_frame not in facts.frames
        ),
        wall_distance_m=rf.scene.wall_distance_m,
        push_point_m=tuple(push) if push is not None else None,
        description=rf.description,
        visual_mesh_faces=rf.visual_mesh_faces,
        shapes_rgba=tuple(float(v) for v in rf.shapes_visual_rgba),
    )


def _strike_groups(rf: RobotFile, facts: UrdfFacts, shapes: list) -> dict[str, list[str]]:
    """Strike geometries by group: the file's lists and its shapes' groups (appends shapes)."""
    strike = {g: [] for g in STRIKE_GROUPS}
    for group, geoms in rf.strike_groups.items():
        _need_group(group, f"strike_groups.{group}")
        strike[group] += geoms
    for s in rf.shapes:
        _need_link(facts, s.body, f"shapes '{s.name}'.body")
        shapes.append(_shape(s.name, s.body, s.kind, s.size_m, s.xyz_m, np.radians(s.rpy_deg)))
        if s.strike_group:
            _need_group(s.strike_group, f"shapes '{s.name}'.strike_group")
            strike[s.strike_group].append(s.name)
    urdf_geometries = set() if rf.urdf_collisions == "strip" else set(facts.collisions)
    known_geometries = urdf_geometries | {s.name for s in shapes}
    for group, geoms in strike.items():
        for g in geoms:
            if g not in known_geometries:
                raise ModelError(f"strike_groups.{group}: no collision geometry '{g}'")
    return strike


def _check_sketch_chains(rf: RobotFile, frames: set[str]) -> None:
    for chain, items in rf.sketch_chains.items():
        for item in items:
            for s, c, side in (("R", "r", "right"), ("L", "l", "left")):
                if item.format(s=s, c=c, side=side) not in frames:
                    raise ModelError(f"sketch_chains.{chain}: no body or frame '{item}'")


def _need_link(facts: UrdfFacts, body: str, key: str) -> None:
    if body not in facts.links:
        raise ModelError(f"{key}: the URDF has no body (link) '{body}'")


def _need_group(group: str, key: str) -> None:
    if group not in STRIKE_GROUPS:
        raise ModelError(f"{key}: '{group}' is not one of {', '.join(STRIKE_GROUPS)}")


def _check_meshes(facts: UrdfFacts, strip: bool) -> None:
    """Every mesh the plant will load must be a readable file."""
    for mesh in facts.meshes:
        if mesh.role == "collision" and strip:
            continue
        path = resolve_uri(mesh.filename, facts.path.parent)
        if not path.is_file():
            raise ModelError(f"link '{mesh.link}': {mesh.role} mesh '{mesh.filename}' not found")
        if mesh.role == "collision" and path.suffix.lower() not in HULL_MESH_SUFFIXES:
            raise ModelError(
                f"link '{mesh.link}': collision mesh '{mesh.filename}' is not one of "
                f"{', '.join(HULL_MESH_SUFFIXES)} (Drake builds no convex hull from it); "
                "set urdf_collisions: strip and give primitive shapes"
            )


def _check_visual_keys(rf: RobotFile) -> None:
    if rf.visual_mesh_faces < MIN_VISUAL_MESH_FACES:
        raise ModelError(
            f"visual_mesh_faces: {rf.visual_mesh_faces} faces is too few for a mesh "
            f"(at least {MIN_VISUAL_MESH_FACES})"
        )
    rgba = rf.shapes_visual_rgba
    if len(rgba) != 4 or not all(0.0 <= float(v) <= 1.0 for v in rgba):
        raise ModelError(f"shapes_visual_rgba: {rgba} must be 4 numbers in [0, 1]")


def _joints(rf: RobotFile, facts: UrdfFacts) -> list[JointSpec]:
    """The URDF's actuated joints with effective limits and reflected rotor inertia."""
    names = facts.actuated_joints
    rotor = dict(facts.rotor_inertia)
    if rf.rotor_inertia is not None:
        for name, value in rf.rotor_inertia.values_kgm2.items():
            if name not in names:
                raise ModelError(f"rotor_inertia.values_kgm2: unknown joint '{name}'")
            rotor[name] = value
    for name in rf.overrides:
        if name not in names:
            raise ModelError(f"overrides: unknown joint '{name}'")
    group = {j: limb for limb, lf in rf.limbs.items() for j in lf.joints}
    for g, members in rf.joint_groups.items():
        for j in members:
            if j not in names:
                raise ModelError(f"joint_groups.{g}: unknown joint '{j}'")
            group.setdefault(j, g)
    joints = []
    for name in names:
        u = facts.joints[name]
        o = rf.overrides.get(name)
        effort = o.effort_Nm if o is not None and o.effort_Nm is not None else u.effort
        velocity = (
            o.velocity_rad_s if o is not None and o.velocity_rad_s is not None else u.velocity
        )
        if effort is None or not (math.isfinite(effort) and effort > 0):
            raise ModelError(
                f"joint '{name}': no effort limit in the URDF ({u.effort}) and no override; "
                "add overrides.{name}.effort_Nm with its source"
            )
        axis = "xyz"[int(np.argmax(np.abs(u.axis)))]
        joints.append(
            JointSpec(
                name,
                group.get(name, "body"),
                u.parent,
                u.child,
                axis,
                u.origin,
                u.lower,
                u.upper,
                velocity if velocity else math.inf,
                effort,
                rotor.get(name, 0.0),
            )
        )
    return joints


def _limb(name: str, lf: LimbFile, facts: UrdfFacts, joints: list[str]):
    """The limb's LimbSpec and the contact shapes the plant adapter adds."""
    key = f"limbs.{name}"
    for j in lf.joints:
        if j not in joints:
            raise ModelError(f"{key}.joints: '{j}' is not an actuated joint of the URDF")
    _need_link(facts, lf.end_effector, f"{key}.end_effector")
    _check_chain(name, lf, facts)
    if lf.surface not in SURFACES:
        raise ModelError(f"{key}.surface: '{lf.surface}' is not one of {', '.join(SURFACES)}")
    c = lf.contact
    if len(c.frame_xyz_m) != 3 or len(c.frame_rpy_deg) != 3 or len(c.patch_m) != 2:
        raise ModelError(f"{key}.contact: frame_xyz_m, frame_rpy_deg need 3 numbers, patch_m 2")
    if c.stiffness not in ("point", "pad"):
        raise ModelError(f"{key}.contact.stiffness: '{c.stiffness}' is not point or pad")
    rpy = tuple(float(v) for v in np.radians(c.frame_rpy_deg))
    geometries, corners, shapes = list(c.geometries), list(c.corner_geometries), []
    for g in geometries + corners:
        if g not in facts.collisions:
            raise ModelError(f"{key}.contact: the URDF has no collision geometry '{g}'")
    if c.add:
        shapes = _contact_shapes(name, lf, rpy)
        geometries += [s.name for s in shapes]
        corners = corners or ([s.name for s in shapes] if c.add == "corner_spheres" else [])
    if not geometries:
        raise ModelError(f"{key}.contact: no contact geometry (give geometries or add)")
    if corners and len(corners) != 4:
        raise ModelError(f"{key}.contact.corner_geometries: 4 names needed, got {len(corners)}")
    limb = LimbSpec(
        name,
        tuple(lf.joints),
        lf.end_effector,
        f"{name}_contact",
        tuple(c.frame_xyz_m),
        tuple(c.patch_m),
        tuple(geometries),
        tuple(corners),
        lf.surface,
        lf.mu,
        rpy,
        c.stiffness,
    )
    return limb, shapes


def _contact_shapes(name: str, lf: LimbFile, rpy) -> list[AddedShape]:
    """The contact geometry ``lf.contact.add`` asks for, in the end-effector body."""
    c = lf.contact
    R = _rotation(rpy)
    p = np.asarray(c.frame_xyz_m, float)
    if c.add in ("corner_spheres", "pad_corners"):
        r = c.sphere_radius_m
        stem = "sole" if c.add == "corner_spheres" else "pad"
        centres = [p + R @ (k + [0, 0, r]) for k in patch_corners(tuple(c.patch_m))]
        return [
            _shape(f"{name}_{stem}_{i}", lf.end_effector, "sphere", [r], centre, rpy)
            for i, centre in enumerate(centres)
        ]
    if c.add == "pad_box":
        t = c.pad_thickness_m
        size = [c.patch_m[0], c.patch_m[1], t]
        centre = p + R @ np.array([0.0, 0.0, t / 2])
        return [_shape(f"{name}_pad", lf.end_effector, "box", size, centre, rpy)]
    raise ModelError(
        f"limbs.{name}.contact.add: '{c.add}' is not corner_spheres, pad_corners or pad_box"
    )


def _check_chain(name: str, lf: LimbFile, facts: UrdfFacts) -> None:
    """The limb's joints, root to tip, must form one chain ending at its end effector."""

    def through_fixed(link: str, target: str) -> bool:
        # Walk from target up through fixed joints: is link reached?
        while target != link:
            j = facts.parent_joint(target)
            if j is None or j.type not in ("fixed",):
                return False
            target = j.parent
        return True

    chain = [facts.joints[j] for j in lf.joints]
    for a, b in zip(chain, chain[1:], strict=False):
        if not through_fixed(a.child, b.parent):
            raise ModelError(
                f"limbs.{name}.joints: '{b.name}' does not follow '{a.name}' (its parent "
                f"link '{b.parent}' is not '{a.child}'): the joints are not one chain"
            )
    if not through_fixed(chain[-1].child, lf.end_effector):
        raise ModelError(
            f"limbs.{name}: end effector '{lf.end_effector}' is not the link moved by the "
            f"last joint '{chain[-1].name}' ('{chain[-1].child}')"
        )


def _poses(rf: RobotFile, joints: dict[str, JointSpec]) -> dict[str, dict[str, float]]:
    """Named poses [rad], each on top of its base pose, checked against the joint limits."""
    out: dict[str, dict[str, float]] = {"zero": {}}
    pending = dict(rf.poses)
    while pending:
        ready = [n for n, p in pending.items() if not p.base or p.base in out]
        if not ready:
            raise ModelError(f"poses: unknown or circular base in {', '.join(pending)}")
        for n in ready:
            p = pending.pop(n)
            if p.unit not in ("rad", "deg"):
                raise ModelError(f"poses.{n}.unit: '{p.unit}' is not rad or deg")
            scale = _DEG if p.unit == "deg" else 1.0
            q = dict(out[p.base]) if p.base else {}
            for j, value in p.joints.items():
                q[j] = value * scale
            for j, value in q.items():
                _check_pose_joint(n, j, value, joints)
            out[n] = q
    return out


def _check_pose_joint(pose: str, name: str, value: float, joints: dict[str, JointSpec]) -> None:
    if name not in joints:
        raise ModelError(f"poses.{pose}: unknown joint '{name}'")
    j = joints[name]
    if not (j.lower - POSE_TOLERANCE_RAD <= value <= j.upper + POSE_TOLERANCE_RAD):
        raise ModelError(
            f"poses.{pose}: joint '{name}' = {value:.4f} rad outside its limits "
            f"[{j.lower:.4f}, {j.upper:.4f}] rad"
        )


def _rotation(rpy) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll), the URDF convention."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = (
        math.cos(r),
        math.sin(r),
        math.cos(p),
        math.sin(p),
        math.cos(y),
        math.sin(y),
    )
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _shape(name, body, kind, size, xyz, rpy) -> AddedShape:
    sizes = {"box": 3, "sphere": 1, "capsule": 2, "cylinder": 2}
    if kind not in sizes:
        raise ModelError(f"shape '{name}': kind '{kind}' is not one of {', '.join(sizes)}")
    if len(size) != sizes[kind] or min(size) <= 0:
        raise ModelError(f"shape '{name}': a {kind} needs {sizes[kind]} positive sizes [m]")
    return AddedShape(
        name,
        body,
        kind,
        tuple(float(s) for s in size),
        tuple(float(v) for v in xyz),
        tuple(float(v) for v in rpy),
    )
