"""External meshes (SPEC §1): how ShapeNet, ACRONYM or YCB users bring their own objects.

`load_mesh_dir` reads every mesh file (OBJ/STL/PLY/GLB) and single-link URDF in one directory,
repairs what cheap repairs can fix, and either returns a `Geometry` (family "meshes", id = file
stem, centred on its bounding-box centre, convex parts from `convex_parts`) or a `Rejection`
saying why the file cannot be used. Nothing is dropped silently except hidden files, OBJ/GLB
companions (materials, textures) and mesh files that a URDF in the same directory refers to.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from gnp.objects.decompose import convex_parts
from gnp.objects.geometry import MAX_DIMENSION, Geometry, GeometryError, check_geometry

FAMILY = "meshes"
MESH_EXTENSIONS = frozenset({".obj", ".stl", ".ply", ".glb"})
COMPANION_EXTENSIONS = frozenset({".mtl", ".png", ".jpg", ".jpeg", ".tga", ".bmp"})
"""Material and texture files that accompany OBJ/GLB meshes: skipped, not rejected."""


@dataclass(frozen=True)
class Rejection:
    """A file that did not become a geometry, and why."""

    path: Path
    reason: str


def _as_mesh(loaded: object, name: str) -> trimesh.Trimesh:
    """One triangle mesh from whatever trimesh loaded (scenes flattened with their transforms)."""
    if isinstance(loaded, trimesh.Scene):
        meshes = [g for g in loaded.dump() if isinstance(g, trimesh.Trimesh)]
        if not meshes:
            raise GeometryError(f"{name}: empty mesh (no triangles could be read from the file)")
        return trimesh.util.concatenate(meshes)
    if isinstance(loaded, trimesh.Trimesh):
        return loaded
    raise GeometryError(f"{name}: empty mesh (file holds {type(loaded).__name__}, not triangles)")


def _read_mesh(path: Path, name: str) -> trimesh.Trimesh:
    try:
        loaded = trimesh.load(path, process=False)
    except Exception as e:  # trimesh raises many types for malformed files; the reason is kept
        kind = path.suffix.lstrip(".").upper()
        raise GeometryError(f"{name}: cannot be read as {kind}: {e or type(e).__name__}") from e
    return _as_mesh(loaded, name)


def _floats(text: str | None, count: int, default: float) -> np.ndarray:
    """`count` numbers from a URDF attribute ("1 2 3", or one value for all); ValueError if bad."""
    if text is None:
        return np.full(count, default)
    values = np.array([float(v) for v in text.split()])
    if values.size not in (1, count):
        raise ValueError(f"expected {count} numbers, got {text!r}")
    return np.broadcast_to(values, (count,)).copy()


def _urdf_geometry(urdf: Path) -> tuple[ET.Element, ET.Element | None]:
    """The single link's (collision, else visual) geometry element and its origin element."""
    root = ET.parse(urdf).getroot()
    links = root.findall("link")
    if len(links) != 1:
        raise GeometryError(
            f"{urdf.name}: URDF has {len(links)} links; only single-link URDFs are supported"
        )
    for tag in ("collision", "visual"):
        elements = links[0].findall(tag)
        if len(elements) > 1:
            raise GeometryError(
                f"{urdf.name}: URDF link has {len(elements)} {tag} elements; expected one"
            )
        if elements and elements[0].find("geometry") is not None:
            return elements[0].find("geometry"), elements[0].find("origin")
    raise GeometryError(f"{urdf.name}: URDF link has no collision or visual geometry")


def _urdf_mesh_path(urdf: Path, filename: str) -> Path:
    """Resolve a URDF mesh filename (relative, file:// or package://pkg/...) next to the URDF."""
    for prefix in ("file://", "package://"):
        if filename.startswith(prefix):
            filename = filename[len(prefix):]
    candidates = [urdf.parent / filename]
    if "/" in filename:  # package://pkg/rest: the package root is unknown, try rest beside the URDF
        candidates.append(urdf.parent / filename.split("/", 1)[1])
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise GeometryError(f"{urdf.name}: mesh file {filename!r} referenced by the URDF not found")


def _urdf_shape(urdf: Path, shape: ET.Element) -> trimesh.Trimesh:
    """The mesh of one URDF geometry: a scaled mesh file, or a box / cylinder / sphere."""
    if shape.tag == "mesh":
        mesh = _read_mesh(_urdf_mesh_path(urdf, shape.get("filename", "")), urdf.name)
        mesh.apply_scale(_floats(shape.get("scale"), 3, 1.0))
        return mesh
    if shape.tag == "box":
        return trimesh.creation.box(extents=_floats(shape.get("size"), 3, 0.0))
    if shape.tag == "cylinder":
        radius, length = float(shape.get("radius", 0)), float(shape.get("length", 0))
        return trimesh.creation.cylinder(radius=radius, height=length)
    if shape.tag == "sphere":
        return trimesh.creation.icosphere(subdivisions=3, radius=float(shape.get("radius", 0)))
    raise GeometryError(f"{urdf.name}: unsupported URDF geometry <{shape.tag}>")


def _read_urdf(urdf: Path) -> trimesh.Trimesh:
    """The link's collision (or visual) shape, with its scale and origin applied."""
    try:
        geometry, origin = _urdf_geometry(urdf)
    except ET.ParseError as e:
        raise GeometryError(f"{urdf.name}: not valid URDF XML: {e}") from e
    shape = next(iter(geometry), None)
    if shape is None:
        raise GeometryError(f"{urdf.name}: URDF geometry element is empty")
    try:
        mesh = _urdf_shape(urdf, shape)
        if origin is not None:
            rpy = _floats(origin.get("rpy"), 3, 0.0)  # URDF: fixed-axis roll, pitch, yaw
            transform = trimesh.transformations.euler_matrix(*rpy, axes="sxyz")
            transform[:3, 3] = _floats(origin.get("xyz"), 3, 0.0)
            mesh.apply_transform(transform)
    except GeometryError:
        raise
    except ValueError as e:  # malformed numbers in attributes
        raise GeometryError(f"{urdf.name}: malformed URDF <{shape.tag}> or <origin>: {e}") from e
    return mesh


def _urdf_references(urdf: Path) -> set[Path]:
    """Mesh files a URDF points to (best effort: a broken URDF is reported when it is loaded)."""
    try:
        root = ET.parse(urdf).getroot()
    except ET.ParseError:
        return set()
    refs = set()
    for mesh in root.iter("mesh"):
        try:
            refs.add(_urdf_mesh_path(urdf, mesh.get("filename", "")).resolve())
        except GeometryError:
            continue
    return refs


def _centred(mesh: trimesh.Trimesh, name: str, max_dimension: float) -> trimesh.Trimesh:
    """The mesh moved to the centre of its faces' bounding box, once its coordinates are checked.

    Done before `_repair`: vertex merging rounds coordinates to integers, which silently breaks
    on non-finite, huge (1e30) or far-off-origin coordinates.
    """
    if len(mesh.faces) == 0:
        raise GeometryError(f"{name}: empty mesh (no triangles)")
    if not np.all(np.isfinite(mesh.vertices)):
        raise GeometryError(f"{name}: non-finite vertex coordinates")
    points = mesh.vertices[mesh.faces.ravel()]
    low, high = points.min(axis=0), points.max(axis=0)
    largest = float(np.max(high - low))
    if largest > max_dimension + 1e-9:
        raise GeometryError(
            f"{name}: too large (largest dimension {largest:.3f} m > {max_dimension} m)"
        )
    mesh.apply_translation(-(low + high) / 2)
    return mesh


def _repair(mesh: trimesh.Trimesh, name: str) -> trimesh.Trimesh:
    """Cheap repairs: merge vertices, drop degenerate and duplicate faces, fill small holes,
    make winding consistent and normals point outwards."""
    mesh = trimesh.Trimesh(vertices=mesh.vertices, faces=mesh.faces, process=True)
    mesh.update_faces(mesh.nondegenerate_faces())
    if len(mesh.faces) == 0:
        raise GeometryError(f"{name}: degenerate (every triangle has zero area)")
    mesh.update_faces(mesh.unique_faces())
    mesh.remove_unreferenced_vertices()
    if not mesh.is_watertight:
        trimesh.repair.fill_holes(mesh)
    trimesh.repair.fix_normals(mesh)
    return mesh


def _load_one(
    path: Path,
    max_dimension: float,
    unit_scale: float | None,
    grasp_check: Callable[[Geometry], str | None] | None,
) -> Geometry:
    name = path.name
    if path.stat().st_size == 0:
        raise GeometryError(f"{name}: empty file")
    mesh = _read_urdf(path) if path.suffix.lower() == ".urdf" else _read_mesh(path, name)
    if unit_scale is not None:
        mesh.apply_scale(unit_scale)
    mesh = _repair(_centred(mesh, name, max_dimension), name)
    check_geometry(mesh, name)
    mesh.apply_translation(-mesh.bounds.mean(axis=0))  # repairs may drop extreme vertices
    geometry = Geometry(
        geometry_id=path.stem,
        family=FAMILY,
        mesh=mesh,
        parts=convex_parts(mesh, name),
        meta={"source": str(path)},
    )
    if grasp_check is not None and (reason := grasp_check(geometry)) is not None:
        raise GeometryError(f"{name}: {reason}")
    return geometry


def load_mesh_dir(
    path: str | Path,
    *,
    max_dimension: float = MAX_DIMENSION,
    unit_scale: float | None = None,
    grasp_check: Callable[[Geometry], str | None] | None = None,
) -> tuple[list[Geometry], list[Rejection]]:
    """Load every usable object in a directory (not recursive), in file-name order.

    `unit_scale` multiplies coordinates (e.g. 0.001 for millimetre files; None: already metres).
    `grasp_check`, if given, is called on each otherwise-good geometry; a returned string rejects
    it with that reason. Returns the geometries and one `Rejection` per unusable file.
    """
    directory = Path(path)
    if not directory.exists():
        raise FileNotFoundError(f"mesh directory not found: {directory}")
    if not directory.is_dir():
        raise NotADirectoryError(f"mesh directory is not a directory: {directory}")
    if not 0 < max_dimension <= MAX_DIMENSION:
        raise ValueError(f"max_dimension must be in (0, {MAX_DIMENSION}] m, got {max_dimension}")
    if unit_scale is not None and not (np.isfinite(unit_scale) and unit_scale > 0):
        raise ValueError(f"unit_scale must be a positive number, got {unit_scale}")

    files = sorted(p for p in directory.iterdir() if p.is_file() and not p.name.startswith("."))
    referenced = set().union(*(_urdf_references(p) for p in files if p.suffix.lower() == ".urdf"))
    geometries: list[Geometry] = []
    rejections: list[Rejection] = []
    ids: dict[str, Path] = {}
    for file in files:
        suffix = file.suffix.lower()
        if suffix in COMPANION_EXTENSIONS or file.resolve() in referenced:
            continue
        if suffix not in MESH_EXTENSIONS | {".urdf"}:
            what = file.suffix or "(no extension)"
            rejections.append(Rejection(file, f"{file.name}: unsupported format {what}"))
            continue
        if file.stem in ids:
            other = ids[file.stem].name
            reason = f"{file.name}: duplicate geometry id {file.stem!r} (also {other})"
            rejections.append(Rejection(file, reason))
            continue
        try:
            geometry = _load_one(file, max_dimension, unit_scale, grasp_check)
        except GeometryError as e:
            rejections.append(Rejection(file, str(e)))
            continue
        ids[file.stem] = file
        geometries.append(geometry)
    return geometries, rejections
