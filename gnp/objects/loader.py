"""External meshes (docs/design.md §1): mesh collections as they come (YCB, ShapeNet, ACRONYM…).

`load_mesh_dir` walks a folder and everything below it and finds the objects in it:
- each URDF is one object: its single link's collision geometry (else its visual geometry), with
  the `<mesh scale="…">` and the geometry's `<origin>` applied; mesh files that a URDF refers to
  (collision or visual, anywhere in the collection) are not objects of their own;
- each other mesh file (OBJ, STL, PLY, GLB) is one object.
So YCB (`002_master_chef_can/google_16k/textured.obj`), ShapeNet
(`02876657/1a7b…/models/model_normalized.obj`) and pybullet's `random_urdfs/000/000.urdf` are
read as they are unpacked. An object's id is its path relative to the folder, without the
extension (`002_master_chef_can/google_16k/textured`, `000/000`; in a flat folder, the file stem):
unique within the collection and unchanged when files are added elsewhere. Objects come in the
order of those relative paths.

Cheap repairs come first; what is still unusable becomes a `Rejection` with the file and the
reason. Rejected: unreadable, empty, non-finite, degenerate, not watertight or too large meshes,
unsupported formats, broken or multi-link URDFs, a second file of the same id (the same stem in
another format in one folder) and a second file of the same shape (the same mesh saved twice,
such as YCB's `textured.obj` and `nontextured.ply`). Skipped without a word: hidden files and
folders, material and texture companions (`.mtl`, images) and the meshes URDFs refer to. Each
geometry is centred on its bounding box and gets convex collision parts from `convex_parts`.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from gnp.objects.decompose import convex_parts
from gnp.objects.files import read_mesh, read_urdf, urdf_references
from gnp.objects.geometry import MAX_DIMENSION, Geometry, GeometryError, check_geometry

FAMILY = "meshes"
MESH_EXTENSIONS = frozenset({".obj", ".stl", ".ply", ".glb"})
COMPANION_EXTENSIONS = frozenset({".mtl", ".png", ".jpg", ".jpeg", ".tga", ".bmp", ".tif", ".tiff",
                                  ".gif", ".webp"})
"""Material and texture files that accompany OBJ/GLB meshes: skipped, not rejected."""
SAME_SHAPE_DECIMALS = 5
"""Two meshes whose extents, cube root of volume and square root of area agree to this many
decimals of a metre (10 µm) are the same shape: the later file is rejected as a duplicate."""


@dataclass(frozen=True)
class Rejection:
    """A file that did not become a geometry, and why."""

    path: Path
    reason: str


def _centred(mesh: trimesh.Trimesh, name: str) -> trimesh.Trimesh:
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
    if largest > MAX_DIMENSION + 1e-9:
        raise GeometryError(
            f"{name}: too large (largest dimension {largest:.3f} m > {MAX_DIMENSION} m)"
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


def _load_mesh(path: Path, name: str) -> trimesh.Trimesh:
    """The checked, repaired and centred mesh of one file (`name`: its path in the collection)."""
    if path.stat().st_size == 0:
        raise GeometryError(f"{name}: empty file")
    mesh = read_urdf(path, name) if path.suffix.lower() == ".urdf" else read_mesh(path, name)
    mesh = _repair(_centred(mesh, name), name)
    check_geometry(mesh, name)
    mesh.apply_translation(-mesh.bounds.mean(axis=0))  # repairs may drop extreme vertices
    return mesh


def _shape_key(mesh: trimesh.Trimesh) -> tuple[float, ...]:
    """What two files of the same mesh share: extents, ∛volume and √area (metres, rounded)."""
    sizes = [*mesh.extents, abs(mesh.volume) ** (1 / 3), mesh.area ** 0.5]
    return tuple(np.round(np.asarray(sizes, dtype=float), SAME_SHAPE_DECIMALS).tolist())


def _walk(directory: Path) -> tuple[list[Path], list[Rejection]]:
    """Every non-hidden file below `directory` (symbolic links followed once), in the order of
    their relative paths, and a rejection for each folder that could not be listed."""
    files: list[Path] = []
    unreadable: list[Rejection] = []
    seen: set[str] = set()

    def failed(error: OSError) -> None:
        folder = Path(error.filename or directory)
        unreadable.append(Rejection(folder, f"{_name(folder, directory)}: folder cannot be read "
                                            f"({error.strerror or error})"))

    for top, dirs, names in os.walk(directory, onerror=failed, followlinks=True):
        real = os.path.realpath(top)
        if real in seen:  # a link back to a folder already walked
            dirs[:] = []
            continue
        seen.add(real)
        dirs[:] = sorted(d for d in dirs if not d.startswith("."))
        files.extend(Path(top) / n for n in names
                     if not n.startswith(".") and (Path(top) / n).is_file())
    files.sort(key=lambda p: p.relative_to(directory).parts)
    return files, unreadable


def _name(path: Path, directory: Path) -> str:
    """A file's path relative to the collection folder, as messages show it."""
    try:
        return path.relative_to(directory).as_posix() if path != directory else directory.name
    except ValueError:
        return str(path)


def load_mesh_dir(path: str | Path) -> tuple[list[Geometry], list[Rejection]]:
    """Load every usable object of a mesh collection (the folder and all folders below it).

    Returns the geometries in the order of their relative paths and one `Rejection` per file
    (or unreadable folder) that did not become a geometry, with the reason.
    """
    directory = Path(path)
    if not directory.exists():
        raise FileNotFoundError(f"mesh directory not found: {directory}")
    if not directory.is_dir():
        raise NotADirectoryError(f"mesh directory is not a directory: {directory}")

    files, rejections = _walk(directory)
    urdfs = [p for p in files if p.suffix.lower() == ".urdf"]
    referenced = set().union(*(urdf_references(p) for p in urdfs))
    geometries: list[Geometry] = []
    ids: dict[str, str] = {}
    shapes: dict[tuple[float, ...], str] = {}
    for file in files:
        suffix = file.suffix.lower()
        if suffix in COMPANION_EXTENSIONS or (suffix != ".urdf" and file.resolve() in referenced):
            continue
        name = _name(file, directory)
        if suffix not in MESH_EXTENSIONS | {".urdf"}:
            what = file.suffix or "(no extension)"
            rejections.append(Rejection(file, f"{name}: unsupported format {what}"))
            continue
        geometry_id = file.relative_to(directory).with_suffix("").as_posix()
        if geometry_id in ids:
            reason = f"{name}: duplicate geometry id {geometry_id!r} (also {ids[geometry_id]})"
            rejections.append(Rejection(file, reason))
            continue
        try:
            mesh = _load_mesh(file, name)
            key = _shape_key(mesh)
            if key in shapes:
                raise GeometryError(f"{name}: the same shape as {shapes[key]} (one mesh saved twice)")
            parts = convex_parts(mesh, name)
        except GeometryError as e:
            rejections.append(Rejection(file, str(e)))
            continue
        ids[geometry_id] = name
        shapes[key] = name
        geometries.append(Geometry(geometry_id, FAMILY, mesh, parts, meta={"source": str(file)}))
    return geometries, rejections
