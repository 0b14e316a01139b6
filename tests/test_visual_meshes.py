"""Visual meshes for the replay: the G1's STL visuals as decimated OBJ in a cache.

The OBJ is checked against the STL read by a second, independent reader (numpy on the
binary STL layout) and read back by Drake's own OBJ reader; the plant's illustration
geometry is counted through SceneGraph's inspector against the URDF's <visual> elements.
"""

import os
import threading
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import yaml
from pydrake.geometry import Mesh, ReadObjToTriangleSurfaceMesh, Role
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.systems.framework import DiagramBuilder

from fallctl.errors import ModelError
from fallctl.model.robot_file import MODELS_DIR, load_robot
from fallctl.model.urdf_facts import package_path
from fallctl.plant.robot_model import add_robot_model
from fallctl.plant.visual_meshes import MESH_CACHE_ENV, mesh_cache_dir, shown_mesh

G1 = package_path("example-robot-data") / "robots/g1_description"
KNEE = G1 / "meshes/left_knee_link.STL"  # 17096 triangles, 8 shells
BUDGET = 1000


def stl_triangles(path: Path) -> np.ndarray:
    """(m, 3, 3) corners of a binary STL: 80-byte header, uint32 count, 50-byte records."""
    data = path.read_bytes()
    (count,) = np.frombuffer(data, dtype="<u4", count=1, offset=80)
    record = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    return np.frombuffer(data, dtype=record, count=count, offset=84)["v"].astype(float)


def obj_mesh(path: Path) -> tuple[np.ndarray, np.ndarray]:
    lines = path.read_text().splitlines()
    v = np.array([[float(x) for x in ln.split()[1:]] for ln in lines if ln.startswith("v ")])
    f = np.array([[int(x) for x in ln.split()[1:]] for ln in lines if ln.startswith("f ")])
    return v, f - 1


@pytest.fixture(scope="module")
def knee_obj(tmp_path_factory):
    return shown_mesh(KNEE, BUDGET, "left_knee_link", tmp_path_factory.mktemp("cache"))


def test_converted_mesh_keeps_the_stl_bounding_box_within_the_face_budget(knee_obj):
    corners = stl_triangles(KNEE).reshape(-1, 3)
    v, f = obj_mesh(knee_obj)
    assert knee_obj.suffix == ".obj"
    assert 0.9 * BUDGET <= len(f) <= BUDGET  # decimated to the budget, not below it
    assert f.min() == 0 and f.max() == len(v) - 1  # every vertex used, every index valid
    # Measured 0.9 mm on a 355 mm link: quadric decimation keeps the silhouette.
    np.testing.assert_allclose(v.min(0), corners.min(0), atol=2e-3)
    np.testing.assert_allclose(v.max(0), corners.max(0), atol=2e-3)
    # Drake's own OBJ reader sees the same triangles.
    surface = ReadObjToTriangleSurfaceMesh(str(knee_obj))
    assert surface.num_triangles() == len(f)
    np.testing.assert_allclose(np.array(surface.vertices()).min(0), v.min(0), atol=1e-9)


def test_second_call_hits_the_cache(knee_obj):
    before = knee_obj.stat()
    again = shown_mesh(KNEE, BUDGET, "left_knee_link", knee_obj.parent)
    after = again.stat()
    assert again == knee_obj
    assert (after.st_ino, after.st_mtime_ns) == (before.st_ino, before.st_mtime_ns)
    assert [p.name for p in knee_obj.parent.iterdir()] == [knee_obj.name]  # no temp file


def test_cache_key_is_the_content_and_the_budget(tmp_path):
    cache = tmp_path / "cache"
    source = tmp_path / "part.STL"
    source.write_bytes(KNEE.read_bytes())
    first = shown_mesh(source, BUDGET, "l", cache)
    assert shown_mesh(source, 500, "l", cache) != first
    data = bytearray(KNEE.read_bytes())
    data[84 + 12] ^= 0x01  # one bit of the first vertex: another content, another file
    source.write_bytes(bytes(data))
    assert shown_mesh(source, BUDGET, "l", cache) != first


def test_two_converters_at_once_leave_one_whole_file(tmp_path):
    cache = tmp_path / "cache"
    paths, errors = [], []

    def convert():
        try:
            paths.append(shown_mesh(KNEE, 300, "left_knee_link", cache))
        except Exception as exc:  # reported by the assertion below
            errors.append(exc)

    threads = [threading.Thread(target=convert) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert not errors and paths[0] == paths[1]
    assert [p.name for p in cache.iterdir()] == [paths[0].name]
    v, f = obj_mesh(paths[0])
    assert len(f) <= 300 and f.max() == len(v) - 1


@pytest.mark.parametrize(
    "content", [b"garbage!", KNEE.read_bytes()[:3000], b""], ids=["garbage", "truncated", "empty"]
)
def test_corrupt_stl_named_with_its_link(tmp_path, content):
    bad = tmp_path / "broken.STL"
    bad.write_bytes(content)
    with pytest.raises(ModelError, match=r"link 'left_knee_link': visual mesh '.*broken\.STL'"):
        shown_mesh(bad, BUDGET, "left_knee_link", tmp_path / "cache")
    with pytest.raises(ModelError, match=r"link 'left_knee_link': visual mesh .*not found"):
        shown_mesh(tmp_path / "nowhere.STL", BUDGET, "left_knee_link", tmp_path / "cache")


def test_cache_folder_from_the_environment(monkeypatch, tmp_path):
    monkeypatch.setenv(MESH_CACHE_ENV, str(tmp_path / "meshes"))
    assert mesh_cache_dir() == tmp_path / "meshes"
    monkeypatch.delenv(MESH_CACHE_ENV)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert mesh_cache_dir() == tmp_path / "xdg" / "fallctl" / "meshes"


def _plant_with_scene_graph(robot):
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.001)
    add_robot_model(plant, robot)
    plant.Finalize()
    return plant, scene_graph.model_inspector()


def _urdf_visuals(path: Path) -> int:
    return sum(len(link.findall("visual")) for link in ET.parse(path).getroot().iter("link"))


def test_g1_plant_registers_one_illustration_per_urdf_visual():
    # The user's cache, as every G1 simulation uses it: converted once (a few seconds),
    # hit afterwards; the conversion itself is tested on a private cache above.
    robot = load_robot("g1")
    _, inspector = _plant_with_scene_graph(robot)
    ids = inspector.GetAllGeometryIds(Role.kIllustration)
    meshes = [inspector.GetShape(g) for g in ids if isinstance(inspector.GetShape(g), Mesh)]
    assert len(meshes) == _urdf_visuals(robot.urdf_path) == 35
    assert len(ids) == len(meshes) + len(robot.shapes)
    cached = {Path(m.source().path()) for m in meshes}
    assert {p.parent for p in cached} == {mesh_cache_dir()}
    assert all(p.suffix == ".obj" and p.is_file() for p in cached)
    # The primitives keep the robot file's colour (shapes_visual_rgba).
    shape_ids = [g for g in ids if not isinstance(inspector.GetShape(g), Mesh)]
    for g in shape_ids:
        rgba = inspector.GetIllustrationProperties(g).GetProperty("phong", "diffuse")
        np.testing.assert_allclose([rgba.r(), rgba.g(), rgba.b(), rgba.a()], robot.shapes_rgba)


def test_hrp4_class_plant_loads_as_before_without_the_cache(monkeypatch, tmp_path):
    # Its visuals are primitives: nothing to convert, the URDF is parsed from its file.
    monkeypatch.setenv(MESH_CACHE_ENV, str(tmp_path / "cache"))
    robot = load_robot("hrp4_class")
    _, inspector = _plant_with_scene_graph(robot)
    ids = inspector.GetAllGeometryIds(Role.kIllustration)
    assert len(ids) == _urdf_visuals(robot.urdf_path) + len(robot.shapes)
    assert not any(isinstance(inspector.GetShape(g), Mesh) for g in ids)
    assert not (tmp_path / "cache").exists()


def test_corrupt_stl_visual_in_a_robot_named_when_the_plant_is_built(monkeypatch, tmp_path):
    monkeypatch.setenv(MESH_CACHE_ENV, str(tmp_path / "cache"))
    (tmp_path / "broken.STL").write_bytes(b"\x00\x01 not an STL")
    text = (MODELS_DIR / "hrp4_class.urdf").read_text()
    text = text.replace('<box size="0.2 0.26 0.16" />', '<mesh filename="broken.STL" />', 1)
    (tmp_path / "broken_mesh.urdf").write_text(text)
    data = yaml.safe_load((MODELS_DIR / "hrp4_class.robot.yaml").read_text())
    data["urdf"] = "broken_mesh.urdf"
    path = tmp_path / "broken.robot.yaml"
    path.write_text(yaml.safe_dump(data))
    robot = load_robot(path)  # the file exists: the robot file's checks pass
    with pytest.raises(ModelError, match=r"link 'WAIST': visual mesh '.*broken\.STL' is not a"):
        _plant_with_scene_graph(robot)
    assert not os.path.exists(tmp_path / "cache") or not any((tmp_path / "cache").iterdir())


def test_relative_stl_and_obj_visuals_of_a_urdf_beside_its_meshes(monkeypatch, tmp_path):
    # A URDF that keeps its collisions is parsed from a string once a visual is converted:
    # its relative mesh paths must still resolve (Drake wants file:// URIs there).
    monkeypatch.setenv(MESH_CACHE_ENV, str(tmp_path / "cache"))
    stl = G1 / "meshes/waist_roll_link_rev_1_0.STL"
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes/part.STL").write_bytes(stl.read_bytes())
    obj = shown_mesh(stl, BUDGET, "x", tmp_path / "elsewhere")
    (tmp_path / "meshes/part.obj").write_text(obj.read_text())
    root = ET.parse(MODELS_DIR / "hrp4_class.urdf").getroot()
    visuals = [v for link in root.iter("link") for v in link.findall("visual")]
    for visual, mesh in zip(visuals, ("meshes/part.STL", "meshes/part.obj"), strict=False):
        geometry = visual.find("geometry")
        geometry.remove(geometry[0])
        ET.SubElement(geometry, "mesh", filename=mesh)
    (tmp_path / "robot.urdf").write_text(ET.tostring(root, encoding="unicode"))
    data = yaml.safe_load((MODELS_DIR / "hrp4_class.robot.yaml").read_text())
    data["urdf"] = "robot.urdf"
    (tmp_path / "robot.robot.yaml").write_text(yaml.safe_dump(data))
    robot = load_robot(tmp_path / "robot.robot.yaml")
    _, inspector = _plant_with_scene_graph(robot)
    ids = inspector.GetAllGeometryIds(Role.kIllustration)
    files = sorted(
        Path(inspector.GetShape(g).source().path())
        for g in ids
        if isinstance(inspector.GetShape(g), Mesh)
    )
    assert len(ids) == _urdf_visuals(tmp_path / "robot.urdf")
    assert files[0].parent == tmp_path / "cache" and files[0].name.startswith("part-")
    assert files[1] == tmp_path / "meshes/part.obj"
    # Collisions kept (urdf_collisions: keep): all of the URDF's, none added.
    collisions = sum(len(link.findall("collision")) for link in root.iter("link"))
    assert len(inspector.GetAllGeometryIds(Role.kProximity)) == collisions + len(robot.shapes)
