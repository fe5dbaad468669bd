"""Object families (docs/design.md §1): generated shapes, convex parts, dynamics, the mesh loader."""

from __future__ import annotations

import itertools
import shutil
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pybullet_data
import pytest
import trimesh
from scipy.spatial import Delaunay

from gnp.config import ALL_SHAPES, DynamicsConfig, FamilyConfig
from gnp.objects import (
    SHAPE_GENERATORS,
    Dynamics,
    Geometry,
    MeshCollection,
    convex_parts,
    index_mesh_dir,
    load_mesh_dir,
    make_box,
    make_geometry,
    principal_frame,
    sample_box,
    sample_dynamics,
    sample_shape,
)
from gnp.objects.geometry import MAX_DIMENSION
from gnp.objects.loader import file_digest

SEEDS = range(4)


def _shape(kind: str, seed: int) -> Geometry:
    return sample_shape(kind, f"{kind}-{seed}", np.random.default_rng(seed))


def _in_convex(part: trimesh.Trimesh, points: np.ndarray) -> np.ndarray:
    offsets = np.einsum("ij,ij->i", part.face_normals, part.triangles[:, 0])
    return np.all(points @ part.face_normals.T <= offsets + 1e-9, axis=1)


def test_every_kind_has_a_generator() -> None:
    assert set(SHAPE_GENERATORS) == set(ALL_SHAPES)
    with pytest.raises(ValueError, match="unknown shape kind"):
        sample_shape("teapot", "x", np.random.default_rng(0))


@pytest.mark.parametrize("kind", ALL_SHAPES)
def test_generated_meshes_are_valid_and_graspable(kind: str) -> None:
    for seed in SEEDS:
        g = _shape(kind, seed)
        m = g.mesh
        assert g.family == "shapenet_style" and g.meta["kind"] == kind
        assert m.is_watertight and m.is_winding_consistent and m.volume > 0
        assert m.body_count == 1
        assert np.all(np.isfinite(m.vertices))
        assert len(m.faces) <= 2000
        assert np.allclose(m.bounds.mean(axis=0), 0.0, atol=1e-9), "centred on the bounding box"
        assert m.extents.max() <= MAX_DIMENSION
        assert 0.01 <= m.extents.min() < 0.075, "one width fits the 8 cm Panda opening"
        for part in g.parts:
            assert part.is_watertight and part.is_convex and part.volume > 0


@pytest.mark.parametrize("kind", ALL_SHAPES)
def test_native_parts_match_the_mesh(kind: str) -> None:
    for seed in range(2):
        g = _shape(kind, seed)
        ratio = sum(p.volume for p in g.parts) / g.mesh.volume
        # Partitions are exact; merged slices/segments add at most 2 %; mug stubs overlap the wall.
        assert 0.999 < ratio < 1.03, ratio
    points = np.random.default_rng(123).uniform(*g.mesh.bounds, size=(1000, 3))
    in_mesh = g.mesh.contains(points)
    in_parts = np.any([_in_convex(p, points) for p in g.parts], axis=0)
    assert in_parts[in_mesh].mean() > 0.99, "parts cover the solid"
    assert (in_parts & ~in_mesh).sum() <= 0.03 * in_parts.sum() + 2, "parts add little outside it"


@pytest.mark.parametrize("kind", ALL_SHAPES)
def test_generators_are_deterministic(kind: str) -> None:
    a, b, c = _shape(kind, 7), _shape(kind, 7), _shape(kind, 8)
    assert np.array_equal(a.mesh.vertices, b.mesh.vertices)
    assert np.array_equal(a.mesh.faces, b.mesh.faces)
    pairs = zip(a.parts, b.parts, strict=True)
    assert all(np.array_equal(p.vertices, q.vertices) for p, q in pairs)
    assert a.meta == b.meta
    assert a.meta != c.meta


def _descriptor(g: Geometry) -> np.ndarray:
    m = g.mesh
    ext = np.sort(m.extents)
    return np.array([m.volume / np.prod(ext), m.volume / m.convex_hull.volume, ext[0] / ext[2],
                     ext[1] / ext[2], m.euler_number / 2])


def test_kinds_are_distinct_shapes() -> None:
    shapes = {kind: _shape(kind, 0) for kind in ALL_SHAPES}
    for (k1, g1), (k2, g2) in itertools.combinations(shapes.items(), 2):
        assert np.abs(_descriptor(g1) - _descriptor(g2)).max() > 0.02, (k1, k2)
    convex = {"cylinder", "cone", "capsule", "ellipsoid", "convex_hull"}
    for kind, g in shapes.items():
        convexity = g.mesh.volume / g.mesh.convex_hull.volume
        assert (convexity > 0.999) == (kind in convex), (kind, convexity)
        assert (len(g.parts) == 1) == (kind in convex), kind
    assert shapes["torus"].mesh.euler_number == 0 and shapes["mug"].mesh.euler_number == 0
    cylinder = shapes["cylinder"]
    assert np.isclose(cylinder.mesh.volume / np.prod(cylinder.extents), np.pi / 4, rtol=0.01)


@pytest.mark.parametrize("kind", ["bowl", "mug"])
def test_hollow_shapes_have_a_cavity_and_thick_walls(kind: str) -> None:
    for seed in SEEDS:
        g = _shape(kind, seed)
        p = g.meta["params"]
        assert p["wall"] >= 0.004
        axis = np.zeros(3)  # the vessel's axis: the centre, or for a mug one rim radius from -x
        if kind == "mug":
            axis[0] = g.mesh.bounds[0, 0] + p["r_rim"]
        z_low, z_high = g.mesh.bounds[:, 2]
        cavity = axis + [0, 0, z_high - 0.002]
        floor = axis + [0, 0, z_low + p["wall"] / 2]
        assert not g.mesh.contains([cavity])[0]
        assert g.mesh.contains([floor])[0]
        assert g.mesh.volume < 0.6 * g.mesh.convex_hull.volume


def test_box() -> None:
    g = make_box("b", np.array([0.01, 0.02, 0.07]))
    assert np.allclose(g.extents, [0.01, 0.02, 0.07]) and np.allclose(g.mesh.bounds.mean(axis=0), 0)
    assert len(g.parts) == 1 and np.isclose(g.parts[0].volume, g.mesh.volume)
    sides = np.array([sample_box("b", np.random.default_rng(s), (0.04, 0.07), (0.05, 0.16)).extents
                      for s in range(200)])
    ordered = np.sort(sides, axis=1)
    assert ordered[:, :2].min() >= 0.04 and ordered[:, :2].max() <= 0.07
    assert ordered[:, 2].min() >= 0.05 and ordered[:, 2].max() <= 0.16
    long_axis = np.bincount(sides.argmax(axis=1), minlength=3)
    assert long_axis.min() > 40, f"the long side should fall on every axis: {long_axis}"
    with pytest.raises(ValueError, match="positive"):
        make_box("bad", np.array([0.01, -0.02, 0.03]))


def test_make_geometry_is_deterministic_and_order_free() -> None:
    boxes = FamilyConfig(name="boxes", train_geometries=10, test_geometries=2)
    shapes = FamilyConfig(name="shapenet_style", train_geometries=10, test_geometries=2,
                          shapes=("torus", "bottle"))
    first = [make_geometry(shapes, i, seed=3) for i in range(4)]
    assert [g.geometry_id for g in first] == [
        "shapenet_style-00000-torus", "shapenet_style-00001-bottle",
        "shapenet_style-00002-torus", "shapenet_style-00003-bottle",
    ]
    alone = make_geometry(shapes, 3, seed=3)
    assert np.array_equal(alone.mesh.vertices, first[3].mesh.vertices)
    assert not np.array_equal(make_geometry(shapes, 3, seed=4).mesh.vertices, alone.mesh.vertices)
    b = make_geometry(boxes, 7, seed=0)
    assert b.geometry_id == "boxes-00007" and b.family == "boxes"
    assert np.array_equal(b.extents, make_geometry(boxes, 7, seed=0).extents)
    assert not np.array_equal(b.extents, make_geometry(boxes, 8, seed=0).extents)
    meshes = FamilyConfig(name="meshes", train_geometries=1, test_geometries=0, mesh_dir=Path("x"))
    with pytest.raises(ValueError, match="load_mesh_dir"):
        make_geometry(meshes, 0, seed=0)


@pytest.mark.parametrize("geometry", [
    make_box("box", np.array([0.02, 0.04, 0.06])),
    _shape("torus", 1),
    _shape("mug", 2),
], ids=lambda g: g.geometry_id)
def test_sample_dynamics(geometry: Geometry) -> None:
    cfg = DynamicsConfig(mass=(0.1, 0.3), friction=(0.2, 0.25))
    rng = np.random.default_rng(0)
    samples = [sample_dynamics(geometry, rng, cfg) for _ in range(300)]
    mass = np.array([d.mass for d in samples])
    friction = np.array([d.friction for d in samples])
    com = np.array([d.com for d in samples])
    assert mass.min() >= 0.1 and mass.max() <= 0.3 and mass.std() > 0.04
    assert friction.min() >= 0.2 and friction.max() <= 0.25
    assert np.all(Delaunay(geometry.mesh.convex_hull.vertices).find_simplex(com) >= 0)
    if geometry.geometry_id == "box":  # uniform in the box: mean 0, std side / sqrt(12)
        assert np.all(np.abs(com.mean(axis=0)) < 3 * geometry.extents / np.sqrt(12 * len(com)))
        assert np.allclose(com.std(axis=0), geometry.extents / np.sqrt(12), rtol=0.15)
    again = sample_dynamics(geometry, np.random.default_rng(0), cfg)
    assert again.mass == samples[0].mass and np.array_equal(again.com, samples[0].com)
    with pytest.raises(ValueError):
        Dynamics(mass=0.1, friction=0.1, com=np.zeros(2))
    assert not samples[0].com.flags.writeable


def test_principal_frame_of_a_box_follows_its_sides() -> None:
    """The block of Fig. 10 (6 × 14 × 5.5 cm, 236 g): axes along its sides, smallest moment about
    the long side, moments m (b² + c²) / 12 about the centre, plus m d² about the two axes
    perpendicular to a CoM offset d along the long side (parallel-axis theorem)."""
    sides, mass = np.array([0.06, 0.14, 0.055]), 0.236
    block = make_box("block", sides)
    squares = sides**2
    about_centre = mass / 12 * (squares.sum() - squares)  # I_x, I_y, I_z
    for offset in (0.0, 0.034):
        axes, moments = principal_frame(block, Dynamics(mass, 0.3, np.array([0.0, offset, 0.0])))
        expected = about_centre + mass * offset**2 * np.array([1.0, 0.0, 1.0])
        assert np.allclose(axes.T @ axes, np.eye(3)) and np.isclose(np.linalg.det(axes), 1.0)
        assert np.allclose(np.abs(axes), [[0, 1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-9), \
            "columns: the long side (y), then x, then z"
        assert np.allclose(moments, expected[[1, 0, 2]], rtol=1e-9)
        assert np.allclose(axes @ np.diag(moments) @ axes.T, np.diag(expected), atol=1e-12)


@pytest.mark.parametrize("kind", ["torus", "mug", "convex_hull"])
def test_principal_frame_is_a_rotation(kind: str) -> None:
    for seed in SEEDS:
        g = _shape(kind, seed)
        dynamics = sample_dynamics(g, np.random.default_rng(seed), DynamicsConfig())
        axes, moments = principal_frame(g, dynamics)
        assert np.allclose(axes.T @ axes, np.eye(3)) and np.isclose(np.linalg.det(axes), 1.0)
        assert np.all(np.diff(moments) >= 0) and moments[0] > 0


def _l_shape() -> trimesh.Trimesh:
    shift = trimesh.transformations.translation_matrix
    a = trimesh.creation.box(extents=[0.10, 0.02, 0.03], transform=shift([0.05, 0.01, 0]))
    b = trimesh.creation.box(extents=[0.02, 0.08, 0.03], transform=shift([0.01, 0.06, 0]))
    return trimesh.boolean.union([a, b], engine="manifold")


def test_load_mesh_dir_repairs_or_rejects_with_reasons(tmp_path: Path) -> None:
    box = trimesh.creation.box(extents=[0.05, 0.03, 0.02])
    box.apply_translation([1.0, 2.0, 3.0])
    box.export(tmp_path / "good.stl")
    _l_shape().export(tmp_path / "ell.obj")
    scene = trimesh.Scene()  # a GLB node transform (rotation about x) must be applied
    turned = trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0])
    scene.add_geometry(trimesh.creation.cylinder(radius=0.02, height=0.05), transform=turned)
    scene.export(tmp_path / "scene.glb")
    holey = trimesh.creation.box(extents=[0.04, 0.04, 0.04])
    trimesh.Trimesh(holey.vertices, holey.faces[1:]).export(tmp_path / "holey.ply")
    (tmp_path / "broken.obj").write_bytes(np.random.default_rng(0).bytes(4096))
    trimesh.creation.box(extents=[1.0, 0.05, 0.05]).export(tmp_path / "huge.stl")
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.03)
    open_faces = sphere.faces[sphere.triangles_center[:, 2] < 0.01]
    trimesh.Trimesh(sphere.vertices, open_faces).export(tmp_path / "open.ply")
    (tmp_path / "notes.txt").write_text("not a mesh")
    (tmp_path / ".hidden.obj").write_text("junk")
    (tmp_path / "good.mtl").write_text("newmtl x")

    geometries, rejections = load_mesh_dir(tmp_path)

    by_id = {g.geometry_id: g for g in geometries}
    assert sorted(by_id) == ["ell", "good", "holey", "scene"]
    reasons = {r.path.name: r.reason for r in rejections}
    assert sorted(reasons) == ["broken.obj", "huge.stl", "notes.txt", "open.ply"]
    assert "empty mesh" in reasons["broken.obj"]
    assert "too large" in reasons["huge.stl"] and "1.000 m" in reasons["huge.stl"]
    assert "not watertight" in reasons["open.ply"]
    assert "unsupported format" in reasons["notes.txt"]

    good = by_id["good"]
    assert good.family == "meshes" and np.allclose(good.mesh.bounds.mean(axis=0), 0, atol=1e-9)
    assert np.allclose(good.extents, [0.05, 0.03, 0.02]) and len(good.parts) == 1
    assert by_id["holey"].mesh.is_watertight and np.isclose(by_id["holey"].mesh.volume, 0.04**3)
    assert np.allclose(by_id["scene"].extents, [0.04, 0.05, 0.04], atol=1e-3)
    ell = by_id["ell"]
    assert len(ell.parts) >= 2 and all(p.is_convex for p in ell.parts)
    assert 0.95 < sum(p.volume for p in ell.parts) / ell.mesh.volume < 1.3
    assert all(np.all(p.bounds[0] >= ell.mesh.bounds[0] - 2e-3) for p in ell.parts)


def test_load_mesh_dir_finds_objects_in_nested_collections(tmp_path: Path) -> None:
    def put(relative: str, mesh: trimesh.Trimesh | None = None, text: str | bytes = "") -> None:
        path = tmp_path / relative
        path.parent.mkdir(parents=True, exist_ok=True)
        if mesh is not None:
            mesh.export(path)
        elif isinstance(text, bytes):
            path.write_bytes(text)
        else:
            path.write_text(text)

    can = trimesh.creation.cylinder(radius=0.03, height=0.1)
    put("002_can/google_16k/nontextured.ply", can)  # YCB: one object in three files
    put("002_can/google_16k/nontextured.stl", can)
    put("002_can/google_16k/textured.obj", can)
    put("002_can/google_16k/textured.mtl", text="newmtl x")
    put("002_can/google_16k/texture_map.png", text="png")
    put("003_box/google_16k/textured.obj", trimesh.creation.box(extents=[0.05, 0.04, 0.03]))
    put("02876657/1a7b/models/model_normalized.obj", trimesh.creation.icosphere(radius=0.02))
    put("02876657/1a7b/models/model_normalized.json", text="{}")
    put("pkg/meshes/body.stl", trimesh.creation.box(extents=[60.0, 40.0, 20.0]))  # millimetres
    put("pkg/urdf/body.urdf", text=URDF.format(
        name="body", extra="",
        geometry='<mesh filename="package://pkg/meshes/body.stl" scale="0.001 0.001 0.001"/>'))
    put("broken/bad.obj", text=np.random.default_rng(0).bytes(4096))
    put(".git/objects/junk.obj", text="junk")
    put("002_can/.textured.obj", text="junk")

    geometries, rejections = load_mesh_dir(tmp_path)

    assert [g.geometry_id for g in geometries] == [
        "002_can/google_16k/nontextured", "003_box/google_16k/textured",
        "02876657/1a7b/models/model_normalized", "pkg/urdf/body",
    ], "one id per object from its relative path; body.stl only through its URDF"
    by_id = {g.geometry_id: g for g in geometries}
    assert np.allclose(by_id["pkg/urdf/body"].extents, [0.02, 0.04, 0.06]), "scale, then origin"
    assert by_id["pkg/urdf/body"].meta["source"] == str(tmp_path / "pkg/urdf/body.urdf")
    assert np.allclose(by_id["003_box/google_16k/textured"].extents, [0.05, 0.04, 0.03])
    reasons = {r.path.relative_to(tmp_path).as_posix(): r.reason for r in rejections}
    assert sorted(reasons) == ["002_can/google_16k/nontextured.stl", "002_can/google_16k/textured.obj",
                               "02876657/1a7b/models/model_normalized.json", "broken/bad.obj"]
    for name, reason in reasons.items():
        assert reason.startswith(f"{name}: "), reason
    assert "duplicate geometry id '002_can/google_16k/nontextured'" in reasons[
        "002_can/google_16k/nontextured.stl"]
    assert "same shape as 002_can/google_16k/nontextured.ply" in reasons[
        "002_can/google_16k/textured.obj"]
    assert "unsupported format .json" in reasons["02876657/1a7b/models/model_normalized.json"]
    assert "empty mesh" in reasons["broken/bad.obj"]


def copy_pybullet_objects(out: Path, random_urdfs: tuple[str, ...] = ("000", "001", "002")) -> Path:
    """Objects that ship in the installed pybullet wheel: a few `random_urdfs/NNN/` folders and the
    duck (`duck_vhacd.urdf`: visual `duck.obj`, collision `duck_vhacd.obj`, material, texture)."""
    data = Path(pybullet_data.getDataPath())
    for name in random_urdfs:
        shutil.copytree(data / "random_urdfs" / name, out / "random_urdfs" / name)
    for name in ("duck_vhacd.urdf", "duck_vhacd.obj", "duck.obj", "duck.mtl", "duckCM.png"):
        shutil.copy(data / name, out / name)
    return out


def _urdf_collision_mesh(urdf: Path) -> tuple[Path, np.ndarray]:
    mesh = ET.parse(urdf).getroot().find("link/collision/geometry/mesh")
    return urdf.parent / mesh.get("filename"), np.array([float(v) for v in mesh.get("scale").split()])


def test_load_mesh_dir_reads_pybullet_objects_at_their_urdf_scale(tmp_path: Path) -> None:
    folder = copy_pybullet_objects(tmp_path / "pybullet")

    geometries, rejections = load_mesh_dir(folder)

    assert rejections == []
    assert [g.geometry_id for g in geometries] == [
        "duck_vhacd", "random_urdfs/000/000", "random_urdfs/001/001", "random_urdfs/002/002"]
    for g in geometries:
        urdf = Path(g.meta["source"])
        assert urdf.suffix == ".urdf" and urdf.with_suffix("").relative_to(folder).as_posix() == g.geometry_id
        mesh_file, scale = _urdf_collision_mesh(urdf)
        raw = trimesh.load(mesh_file, force="mesh", process=False)
        assert np.allclose(g.extents, raw.extents * scale, rtol=1e-3, atol=1e-5), g.geometry_id
        assert 0.02 < g.extents.max() < 0.2 and g.mesh.is_watertight and g.parts


URDF = """<?xml version="1.0"?>
<robot name="{name}">
  <link name="base">
    <visual><geometry><box size="0.1 0.1 0.1"/></geometry></visual>
    <collision>
      <origin xyz="0.1 0 0" rpy="0 1.5707963 0"/>
      <geometry>{geometry}</geometry>
    </collision>
  </link>
  {extra}
</robot>
"""


def test_load_mesh_dir_reads_single_link_urdfs(tmp_path: Path) -> None:
    (tmp_path / "meshes").mkdir()
    trimesh.creation.box(extents=[60.0, 40.0, 20.0]).export(tmp_path / "meshes" / "body.stl")
    trimesh.creation.box(extents=[0.02, 0.02, 0.02]).export(tmp_path / "cube.obj")
    urdfs = {
        "mesh_obj": '<mesh filename="package://pkg/meshes/body.stl" scale="0.001 0.001 0.001"/>',
        "cube_obj": '<mesh filename="cube.obj"/>',
        "prim": '<cylinder radius="0.02" length="0.1"/>',
        "two_links": '<sphere radius="0.02"/>',
        "missing": '<mesh filename="nowhere.obj"/>',
    }
    for name, geometry in urdfs.items():
        extra = '<link name="x"/>' if name == "two_links" else ""
        text = URDF.format(name=name, geometry=geometry, extra=extra)
        (tmp_path / f"{name}.urdf").write_text(text)

    geometries, rejections = load_mesh_dir(tmp_path)

    by_id = {g.geometry_id: g for g in geometries}
    assert sorted(by_id) == ["cube_obj", "mesh_obj", "prim"], "cube.obj is loaded via its URDF only"
    # scaled from millimetres, then turned 90° about y by the collision origin
    assert np.allclose(by_id["mesh_obj"].extents, [0.02, 0.04, 0.06])
    assert np.allclose(by_id["prim"].extents, [0.1, 0.04, 0.04], atol=1e-3)
    reasons = {r.path.name: r.reason for r in rejections}
    assert "2 links" in reasons["two_links.urdf"]
    assert "nowhere.obj" in reasons["missing.urdf"] and "not found" in reasons["missing.urdf"]


def test_load_mesh_dir_missing_or_not_a_directory(tmp_path: Path) -> None:
    with pytest.raises(FileNotFoundError, match="nope"):
        load_mesh_dir(tmp_path / "nope")
    (tmp_path / "file.obj").write_text("")
    with pytest.raises(NotADirectoryError, match="file.obj"):
        load_mesh_dir(tmp_path / "file.obj")


def test_convex_parts_keeps_convex_meshes_whole() -> None:
    capsule = trimesh.creation.capsule(height=0.05, radius=0.02)
    parts = convex_parts(capsule, "capsule")
    assert len(parts) == 1 and np.isclose(parts[0].volume, capsule.volume, rtol=1e-6)


@pytest.mark.slow
def test_convex_parts_vhacd_is_deterministic() -> None:
    a, b = convex_parts(_l_shape(), "ell"), convex_parts(_l_shape(), "ell")
    assert len(a) == len(b) >= 2
    assert all(np.array_equal(p.vertices, q.vertices) for p, q in zip(a, b, strict=True))


def _collection_files(folder: Path) -> None:
    """Five usable meshes, one broken file between them, and a duplicate shape, in name order."""
    folder.mkdir(parents=True, exist_ok=True)
    for i, name in enumerate(["a.obj", "b.stl", "d.obj", "e.ply", "f.obj"]):
        trimesh.creation.box(extents=[0.03 + 0.01 * i, 0.03, 0.02]).export(folder / name)
    (folder / "c_broken.obj").write_bytes(np.random.default_rng(0).bytes(2048))
    shutil.copy(folder / "a.obj", folder / "g_same_as_a.obj")


@pytest.fixture
def loads(monkeypatch: pytest.MonkeyPatch) -> list[str]:
    """The files the mesh loader reads (relative names), in order."""
    from gnp.objects import loader

    seen: list[str] = []
    real = loader._load_mesh

    def counting(path: Path, name: str) -> trimesh.Trimesh:
        seen.append(name)
        return real(path, name)

    monkeypatch.setattr(loader, "_load_mesh", counting)
    return seen


def test_mesh_index_lists_files_without_loading_a_mesh(tmp_path: Path, loads: list[str]) -> None:
    _collection_files(tmp_path)
    (tmp_path / "notes.txt").write_text("not a mesh")
    copy_pybullet_objects(tmp_path / "pb", ("000",))

    index = index_mesh_dir(tmp_path)

    assert loads == []
    assert [f.name for f in index.files] == [
        "a.obj", "b.stl", "c_broken.obj", "d.obj", "e.ply", "f.obj", "g_same_as_a.obj",
        "notes.txt", "pb/duck_vhacd.urdf", "pb/random_urdfs/000/000.urdf"]
    by_name = {f.name: f for f in index.files}
    assert by_name["notes.txt"].rejection == "notes.txt: unsupported format .txt"
    assert by_name["a.obj"].rejection is None and by_name["a.obj"].size == (tmp_path / "a.obj").stat().st_size
    assert by_name["pb/random_urdfs/000/000.urdf"].geometry_id == "pb/random_urdfs/000/000"
    assert by_name["pb/random_urdfs/000/000.urdf"].references == (
        (tmp_path / "pb/random_urdfs/000/000.obj").resolve(),)
    assert file_digest(by_name["a.obj"]) == file_digest(by_name["g_same_as_a.obj"]), "by content"
    assert file_digest(by_name["a.obj"]) != file_digest(by_name["d.obj"])


def test_mesh_collection_loads_only_the_files_asked_for(tmp_path: Path, loads: list[str]) -> None:
    _collection_files(tmp_path)
    everything, all_rejections = load_mesh_dir(tmp_path)
    loads.clear()

    collection = MeshCollection(tmp_path)
    assert collection.usable(2) == 2 and loads == ["a.obj", "b.stl"], "c_broken.obj is not read"
    assert collection.rejections() == []
    third = collection.geometry(2)
    assert loads == ["a.obj", "b.stl", "c_broken.obj", "d.obj"], "the broken file is skipped"
    assert third.geometry_id == "d" and [r.path.name for r in collection.rejections()] == ["c_broken.obj"]
    assert [g.geometry_id for g in collection.geometries(3)] == ["a", "b", "d"]
    assert len(loads) == 4, "geometries already made are not loaded again"
    # the first n geometries are those of the whole collection, whatever n
    assert [g.geometry_id for g in everything] == ["a", "b", "d", "e", "f"]
    assert np.array_equal(third.mesh.vertices, everything[2].mesh.vertices)
    assert collection.usable(10) == 5 and collection.complete
    assert collection.rejections() == all_rejections
    assert "same shape as a.obj" in all_rejections[-1].reason
    with pytest.raises(IndexError, match="geometry 5 asked for, 5 usable"):
        collection.geometry(5)


def test_mesh_cache_is_reused_and_a_changed_file_is_loaded_again(tmp_path: Path,
                                                                 loads: list[str]) -> None:
    folder, cache = tmp_path / "meshes", tmp_path / "cache"
    _collection_files(folder)
    first = MeshCollection(folder, cache)
    made = first.geometries()
    assert "g_same_as_a.obj" not in loads, "a's bytes: found in the cache a.obj filled"
    assert len(loads) == 6 and first.loads == 6 and len(list(cache.rglob("*.npz"))) == 6

    loads.clear()
    second = MeshCollection(folder, cache)
    again = second.geometries()
    assert loads == [] and second.loads == 0, "everything comes from the cache"
    assert second.rejections() == first.rejections()
    assert [r.reason.split(":")[0] for r in second.rejections()] == ["c_broken.obj", "g_same_as_a.obj"]
    for a, b in zip(made, again, strict=True):
        assert a.geometry_id == b.geometry_id and a.meta == b.meta
        assert np.array_equal(a.mesh.vertices, b.mesh.vertices) and np.array_equal(a.mesh.faces, b.mesh.faces)
        assert len(a.parts) == len(b.parts) and all(
            np.array_equal(p.vertices, q.vertices) and np.array_equal(p.faces, q.faces)
            for p, q in zip(a.parts, b.parts))
    assert second.geometry(1).mesh.is_watertight and second.geometry(1).mesh.volume > 0

    trimesh.creation.box(extents=[0.09, 0.05, 0.02]).export(folder / "b.stl")  # b changes
    third = MeshCollection(folder, cache)
    assert np.allclose(third.geometry(1).extents, [0.09, 0.05, 0.02])
    assert loads == ["b.stl"], "only the changed file is loaded again"
    (folder / "c_broken.obj").unlink()  # its rejection is gone, the others stay cached
    assert [g.geometry_id for g in MeshCollection(folder, cache).geometries()] == ["a", "b", "d", "e", "f"]
    assert loads == ["b.stl"]


def test_a_corrupt_cache_entry_is_made_again(tmp_path: Path, loads: list[str]) -> None:
    folder, cache = tmp_path / "meshes", tmp_path / "cache"
    folder.mkdir()
    trimesh.creation.box(extents=[0.03, 0.04, 0.05]).export(folder / "box.obj")
    MeshCollection(folder, cache).geometries()
    (entry,) = cache.rglob("*.npz")
    entry.write_bytes(b"not a zip")
    assert np.allclose(MeshCollection(folder, cache).geometry(0).extents, [0.03, 0.04, 0.05])
    assert loads == ["box.obj", "box.obj"]
    assert MeshCollection(folder, cache).geometries() and len(loads) == 2, "and written again"


def test_cached_rejections_name_their_own_file(tmp_path: Path) -> None:
    folder, cache = tmp_path / "meshes", tmp_path / "cache"
    folder.mkdir()
    junk = np.random.default_rng(1).bytes(1024)
    for name in ("x.obj", "y.obj", "z.stl"):
        (folder / name).write_bytes(junk)
    (folder / "empty.ply").write_bytes(b"")
    _, uncached = load_mesh_dir(folder)
    for _ in range(2):  # filling the cache, then reading it
        collection = MeshCollection(folder, cache)
        assert collection.usable() == 0 and collection.rejections() == uncached
    assert [r.reason.split(":")[0] for r in uncached] == ["empty.ply", "x.obj", "y.obj", "z.stl"]
