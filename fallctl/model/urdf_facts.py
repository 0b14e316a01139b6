"""What a URDF says, read as XML (no Drake): joints, links, collisions, meshes, frames.

The robot file is checked against these facts before any plant is built, so that a
robot file naming a joint the URDF lacks, or a mesh that cannot be read, stops with a
message naming the item instead of a parser trace.
"""

from __future__ import annotations

import importlib.metadata
import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

from fallctl.errors import ModelError

ACTUATED_TYPES = ("revolute", "continuous", "prismatic")
# Drake's proximity engine only builds convex hulls from these mesh formats (measured with
# drake 1.51: an STL collision fails with "MakeConvexHull only applies to .obj, .vtk, and
# .gltf meshes").
HULL_MESH_SUFFIXES = (".obj", ".vtk", ".gltf")


@dataclass(frozen=True)
class UrdfJoint:
    """One ``<joint>``: type, parent and child links, axis, origin [m], limits (URDF units)."""

    name: str
    type: str
    parent: str
    child: str
    axis: tuple[float, float, float]
    origin: tuple[float, float, float]
    lower: float
    upper: float
    effort: float | None
    velocity: float | None


@dataclass(frozen=True)
class UrdfMesh:
    """A ``<mesh>`` of a link: the role (visual or collision), the filename as written."""

    link: str
    role: str
    filename: str


@dataclass
class UrdfFacts:
    """The facts of one URDF file that the robot file is checked against."""

    path: Path
    links: set[str] = field(default_factory=set)
    joints: dict[str, UrdfJoint] = field(default_factory=dict)
    collisions: dict[str, str] = field(default_factory=dict)  # collision name -> link
    meshes: list[UrdfMesh] = field(default_factory=list)
    frames: set[str] = field(default_factory=set)
    transmissions: set[str] = field(default_factory=set)  # joints with a <transmission>
    rotor_inertia: dict[str, float] = field(default_factory=dict)  # drake:rotor_inertia

    @property
    def actuated_joints(self) -> tuple[str, ...]:
        """Names of the non-fixed joints, in the file's order."""
        return tuple(n for n, j in self.joints.items() if j.type in ACTUATED_TYPES)

    def parent_joint(self, link: str) -> UrdfJoint | None:
        """The joint whose child is ``link`` (None for the root)."""
        for j in self.joints.values():
            if j.child == link:
                return j
        return None


def _floats(text: str | None, n: int, default: float = 0.0) -> tuple[float, ...]:
    if not text:
        return (default,) * n
    return tuple(float(v) for v in text.split())


def _joint(el: ET.Element) -> UrdfJoint:
    limit = el.find("limit")
    get = (lambda k: limit.get(k)) if limit is not None else (lambda k: None)
    jtype = el.get("type", "")
    lower = float(get("lower")) if get("lower") is not None else -math.inf
    upper = float(get("upper")) if get("upper") is not None else math.inf
    axis = el.find("axis")
    origin = el.find("origin")
    return UrdfJoint(
        name=el.get("name", ""),
        type=jtype,
        parent=el.find("parent").get("link"),
        child=el.find("child").get("link"),
        axis=_floats(axis.get("xyz") if axis is not None else None, 3, 0.0)
        if axis is not None
        else (1.0, 0.0, 0.0),
        origin=_floats(origin.get("xyz") if origin is not None else None, 3),
        lower=lower,
        upper=upper,
        effort=float(get("effort")) if get("effort") is not None else None,
        velocity=float(get("velocity")) if get("velocity") is not None else None,
    )


def _read_link(link: ET.Element, facts: UrdfFacts) -> None:
    name = link.get("name", "")
    facts.links.add(name)
    for role in ("visual", "collision"):
        for i, el in enumerate(link.findall(role)):
            if role == "collision":
                facts.collisions[el.get("name") or f"{name}_collision_{i}"] = name
            for mesh in el.iter("mesh"):
                facts.meshes.append(UrdfMesh(name, role, mesh.get("filename", "")))


def read_urdf(path: Path) -> UrdfFacts:
    """Read the facts of the URDF at ``path``; ModelError naming the file if unreadable."""
    path = Path(path)
    if not path.is_file():
        raise ModelError(f"URDF '{path}' does not exist")
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise ModelError(f"URDF '{path}' is not valid XML: {exc}") from exc
    facts = UrdfFacts(path)
    for link in root.iter("link"):
        _read_link(link, facts)
    for el in root.findall("joint"):
        joint = _joint(el)
        facts.joints[joint.name] = joint
    for el in root.findall("frame"):
        facts.frames.add(el.get("name", ""))
    for tr in root.findall("transmission"):
        for j in tr.findall("joint"):
            facts.transmissions.add(j.get("name", ""))
            for inertia in tr.iter("{http://drake.mit.edu}rotor_inertia"):
                facts.rotor_inertia[j.get("name", "")] = float(inertia.get("value"))
    return facts


def package_path(package: str) -> Path:
    """Root folder of a ROS-style package shipped by a pip distribution of the same name.

    ``example-robot-data`` installs its files under
    ``site-packages/cmeel.prefix/share/example-robot-data/`` (it has no Python module).
    """
    try:
        dist = importlib.metadata.distribution(package)
    except importlib.metadata.PackageNotFoundError:
        raise ModelError(f"package '{package}' is not installed: pip install {package}") from None
    root = Path(dist.locate_file(f"cmeel.prefix/share/{package}"))
    if not root.is_dir():
        raise ModelError(f"package '{package}' has no folder {root}")
    return root


def resolve_uri(uri: str, base: Path) -> Path:
    """A ``package://name/rest`` URI or a path relative to ``base`` as a file path."""
    if uri.startswith("package://"):
        package, _, rest = uri[len("package://") :].partition("/")
        return package_path(package) / rest
    if uri.startswith("file://"):
        return Path(uri[len("file://") :])
    path = Path(uri)
    return path if path.is_absolute() else base / path
