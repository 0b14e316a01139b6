"""Visual meshes Meshcat can show: STL visuals converted once into decimated OBJ files.

Drake 1.51's Meshcat draws only .obj, .gltf and .dae meshes. For an STL it warns ("Drake's
Meshcat only supports Mesh/Convex specifications which use .obj, .gltf, or .dae files")
and draws nothing, yet ``Meshcat.StaticHtml()`` still embeds the file: measured, the G1's
35 STL visuals (24 MB, 0.5 M triangles) made a 1 s replay.html of 21.9 MB that showed only
the robot file's primitives. :func:`shown_mesh` converts such a mesh once into a cache
outside the repository, as an OBJ of at most ``faces`` triangles, and returns the cached
file; the plant adapter (:mod:`fallctl.plant.robot_model`) writes that path into the URDF
text. Meshes Meshcat shows and formats other than STL are left as they are.

Decimation is VTK's ``vtkQuadricDecimation`` (Garland-Heckbert quadric edge collapse, with
volume preservation) after merging the STL's duplicated triangle corners. Measured on the
G1's 35 visual meshes at 1000 faces: every mesh within the budget (998-1000 faces), its
bounding box within 1.1 mm of the STL's except the torso's (20 separate shells: 5.3 mm),
3.6 s for all 35. fast-simplification (trimesh's ``simplify_quadric_decimation``) stopped
above the budget on 5 of them (the pelvis contour at 8912 faces: its edge-flip test blocks
the CAD meshes' slivers) with bounding boxes off by up to 30 mm; libigl's ``qslim`` returned
nothing for the 14 that are not edge-manifold.

The cache folder is ``$FALLCTL_MESH_CACHE``, else ``$XDG_CACHE_HOME/fallctl/meshes``, else
``~/.cache/fallctl/meshes``. A file is named by the source's stem, the SHA-256 of its
content, the face budget and :data:`CONVERTER_VERSION`, so that an edited mesh, another
budget or another converter never reuses a stale file. It is written to a temporary file
in the cache folder and renamed (``os.replace``, atomic on one file system): two processes
(Ray workers) converting the same mesh at once each write a whole file, the last rename
wins, and no reader ever opens half of one.
"""

from __future__ import annotations

import functools
import hashlib
import os
import tempfile
from pathlib import Path

import numpy as np
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkCommonCore import vtkObject
from vtkmodules.vtkFiltersCore import vtkCleanPolyData, vtkQuadricDecimation
from vtkmodules.vtkIOGeometry import vtkSTLReader

from fallctl.errors import ModelError
from fallctl.model.description import MIN_VISUAL_MESH_FACES as MIN_FACES

# Meshcat draws .obj, .gltf and .dae (its warning, quoted above); these are converted.
CONVERTED_SUFFIXES = (".stl",)
MESH_CACHE_ENV = "FALLCTL_MESH_CACHE"
# Part of every cached file's name: bump it when the conversion changes its output.
CONVERTER_VERSION = 1
# vtkQuadricDecimation's target reduction is a fraction; it can land a few faces above the
# budget, so the target is tightened and the decimation rerun at most this many times.
_DECIMATION_TRIES = 4


def mesh_cache_dir() -> Path:
    """The folder of converted meshes (see the module docstring for the order of choice)."""
    if os.environ.get(MESH_CACHE_ENV):
        return Path(os.environ[MESH_CACHE_ENV]).expanduser()
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base).expanduser() / "fallctl" / "meshes"


def needs_conversion(path: str | Path) -> bool:
    """Whether fallctl converts the mesh at ``path`` for Meshcat (an STL)."""
    return Path(path).suffix.lower() in CONVERTED_SUFFIXES


def shown_mesh(source: str | Path, faces: int, link: str, cache: Path | None = None) -> Path:
    """The cached OBJ of the STL ``source``, decimated to at most ``faces`` triangles.

    Parameters
    ----------
    source : str or Path
        The STL file (any unit: vertices are copied as they are, the URDF's ``scale``
        still applies).
    faces : int
        Face budget [triangles], at least :data:`MIN_FACES`; a mesh with fewer keeps all.
    link : str
        The link whose visual it is, for error messages.
    cache : Path, optional
        The cache folder (default :func:`mesh_cache_dir`).

    Returns
    -------
    Path
        The OBJ file; converted on the first call, the same file afterwards.

    Raises
    ------
    ModelError
        Naming the link and the mesh file, when the file is missing or is not a readable
        STL (no triangle, or a non-finite vertex).
    """
    source = Path(source)
    if faces < MIN_FACES:
        raise ModelError(f"visual_mesh_faces = {faces}: a mesh needs at least {MIN_FACES}")
    if not source.is_file():
        raise ModelError(f"link '{link}': visual mesh '{source}' not found")
    folder = Path(cache) if cache is not None else mesh_cache_dir()
    stat = source.stat()
    digest = _content_hash(source, stat.st_mtime_ns, stat.st_size)
    target = folder / f"{source.stem}-{digest[:16]}-{faces}f-v{CONVERTER_VERSION}.obj"
    if target.is_file():
        return target
    points, triangles = decimated_mesh(source, faces, link)
    _write_obj_atomically(target, points, triangles, f"{source.name}, at most {faces} faces")
    return target


@functools.lru_cache(maxsize=256)
def _content_hash(path: Path, mtime_ns: int, size: int) -> str:
    # Keyed by mtime and size too so that an edited file is hashed again; a campaign's
    # worker builds many plants and hashes each of the G1's 24 MB of STL once.
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def decimated_mesh(source: Path, faces: int, link: str) -> tuple[np.ndarray, np.ndarray]:
    """The STL at ``source`` as vertices and at most ``faces`` triangles (quadric decimation).

    Raises a ModelError naming ``link`` and ``source`` when VTK reads no triangle (VTK
    reports a corrupt or truncated file that way, not by an exception), a vertex is not
    finite, or the decimation cannot reach the budget.
    """
    polydata = _read_polydata(source, link)
    n_source = polydata.GetNumberOfPolys()
    if n_source <= faces:
        return _arrays(polydata)
    goal = faces
    for _ in range(_DECIMATION_TRIES):
        decimate = vtkQuadricDecimation()
        decimate.SetInputData(polydata)
        decimate.SetTargetReduction(1.0 - goal / n_source)
        decimate.VolumePreservationOn()
        _run_quietly(decimate)
        points, triangles = _arrays(decimate.GetOutput())
        if 0 < len(triangles) <= faces:
            return _compact(points, triangles)
        goal = max(MIN_FACES, int(goal * faces / max(len(triangles), 1)) - 1)
    raise ModelError(
        f"link '{link}': visual mesh '{source}' could not be decimated to {faces} faces "
        f"({len(triangles)} left); raise visual_mesh_faces"
    )


def _read_polydata(source: Path, link: str):
    reader = vtkSTLReader()
    reader.SetFileName(str(source))
    clean = vtkCleanPolyData()  # merges the corners an STL stores once per triangle
    clean.SetInputConnection(reader.GetOutputPort())
    _run_quietly(clean)
    polydata = clean.GetOutput()
    if reader.GetErrorCode() or polydata.GetNumberOfPolys() == 0:
        raise ModelError(f"link '{link}': visual mesh '{source}' is not a readable STL")
    points = vtk_to_numpy(polydata.GetPoints().GetData())
    if not np.all(np.isfinite(points)):
        raise ModelError(f"link '{link}': visual mesh '{source}' has non-finite vertices")
    return polydata


def _run_quietly(algorithm) -> None:
    # VTK reports a bad file on its own output window (stderr, coloured, many lines) and
    # returns an empty mesh: the caller turns that into one ModelError instead.
    shown = vtkObject.GetGlobalWarningDisplay()
    vtkObject.GlobalWarningDisplayOff()
    try:
        algorithm.Update()
    finally:
        vtkObject.SetGlobalWarningDisplay(shown)


def _arrays(polydata) -> tuple[np.ndarray, np.ndarray]:
    if polydata.GetNumberOfPoints() == 0 or polydata.GetNumberOfPolys() == 0:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    points = vtk_to_numpy(polydata.GetPoints().GetData()).astype(float)
    polys = polydata.GetPolys()
    offsets = vtk_to_numpy(polys.GetOffsetsArray())
    connectivity = vtk_to_numpy(polys.GetConnectivityArray()).astype(np.int64)
    if not np.all(np.diff(offsets) == 3):
        raise ModelError("a mesh cell is not a triangle")  # STL and decimation give triangles
    return points, connectivity.reshape(-1, 3)


def _compact(points: np.ndarray, triangles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drop the vertices no triangle uses (decimation leaves them in place)."""
    used, inverse = np.unique(triangles.ravel(), return_inverse=True)
    return points[used], inverse.reshape(-1, 3)


def _write_obj_atomically(
    target: Path, points: np.ndarray, triangles: np.ndarray, what: str
) -> None:
    """Write an OBJ (vertices, 1-based triangles) to a temporary file, then rename it."""
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.stem}-", suffix=".tmp")
    try:
        with os.fdopen(fd, "w") as f:
            f.write(f"# fallctl: {what} (vtkQuadricDecimation)\n")
            # 7 significant digits: 0.1 um on a 1 m coordinate, far below what a replay
            # shows; VTK's OBJ writer's 17 digits made the G1's head 45 kB instead of 31.
            np.savetxt(f, points, fmt="v %.7g %.7g %.7g")
            np.savetxt(f, triangles + 1, fmt="f %d %d %d")
        os.chmod(tmp, 0o644)  # mkstemp's 0o600 would hide a shared cache from other users
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
