"""One object file read into a raw triangle mesh (docs/design.md §1), before any check or repair.

Mesh formats go through trimesh; a single-link URDF gives its collision geometry (else its visual
geometry): a mesh file (`package://`, `file://` or relative) with its `<mesh scale>`, or a box,
cylinder or sphere, with the geometry's `<origin>` applied. `gnp.objects.loader` decides which
files of a collection are objects and turns their meshes into geometries.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import trimesh

from gnp.objects.geometry import GeometryError


def read_mesh(path: Path, name: str) -> trimesh.Trimesh:
    """The triangles of one mesh file, as one mesh: the meshes of a scene (GLB) are moved by their
    node transforms and joined, anything that is not triangles (points, lines) is dropped."""
    try:
        mesh = trimesh.load_mesh(path, process=False)
    except Exception as e:  # trimesh raises many types for malformed files; the reason is kept
        kind = path.suffix.lstrip(".").upper()
        raise GeometryError(f"{name}: cannot be read as {kind}: {e or type(e).__name__}") from e
    if len(mesh.faces) == 0:
        raise GeometryError(f"{name}: empty mesh (no triangles could be read from the file)")
    return mesh


def _floats(text: str | None, count: int, default: float) -> np.ndarray:
    """`count` numbers from a URDF attribute ("1 2 3", or one value for all); ValueError if bad."""
    if text is None:
        return np.full(count, default)
    values = np.array([float(v) for v in text.split()])
    if values.size not in (1, count):
        raise ValueError(f"expected {count} numbers, got {text!r}")
    return np.broadcast_to(values, (count,)).copy()


def _urdf_geometry(urdf: Path, name: str) -> tuple[ET.Element, ET.Element | None]:
    """The single link's (collision, else visual) geometry element and its origin element."""
    root = ET.parse(urdf).getroot()
    links = root.findall("link")
    if len(links) != 1:
        raise GeometryError(
            f"{name}: URDF has {len(links)} links; only single-link URDFs are supported"
        )
    for tag in ("collision", "visual"):
        elements = links[0].findall(tag)
        if len(elements) > 1:
            raise GeometryError(
                f"{name}: URDF link has {len(elements)} {tag} elements; expected one"
            )
        if elements and elements[0].find("geometry") is not None:
            return elements[0].find("geometry"), elements[0].find("origin")
    raise GeometryError(f"{name}: URDF link has no collision or visual geometry")


def _urdf_mesh_path(urdf: Path, filename: str, name: str) -> Path:
    """Resolve a URDF mesh filename: relative to the URDF, `file://`, or `package://PKG/rest`
    (under the nearest folder above the URDF named PKG, else beside the URDF)."""
    if filename.startswith("package://"):
        package, _, rest = filename[len("package://"):].partition("/")
        candidates = [folder / rest for folder in urdf.parents if folder.name == package]
        candidates += [urdf.parent / rest, urdf.parent / package / rest]
    else:
        candidates = [urdf.parent / filename.removeprefix("file://")]
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise GeometryError(f"{name}: mesh file {filename!r} referenced by the URDF not found")


def _urdf_shape(urdf: Path, shape: ET.Element, name: str) -> trimesh.Trimesh:
    """The mesh of one URDF geometry: a scaled mesh file, or a box / cylinder / sphere."""
    if shape.tag == "mesh":
        mesh = read_mesh(_urdf_mesh_path(urdf, shape.get("filename", ""), name), name)
        mesh.apply_scale(_floats(shape.get("scale"), 3, 1.0))
        return mesh
    if shape.tag == "box":
        return trimesh.creation.box(extents=_floats(shape.get("size"), 3, 0.0))
    if shape.tag == "cylinder":
        radius, length = float(shape.get("radius", 0)), float(shape.get("length", 0))
        return trimesh.creation.cylinder(radius=radius, height=length)
    if shape.tag == "sphere":
        return trimesh.creation.icosphere(subdivisions=3, radius=float(shape.get("radius", 0)))
    raise GeometryError(f"{name}: unsupported URDF geometry <{shape.tag}>")


def read_urdf(urdf: Path, name: str) -> trimesh.Trimesh:
    """The link's collision (or visual) shape, with its scale and origin applied."""
    try:
        geometry, origin = _urdf_geometry(urdf, name)
    except ET.ParseError as e:
        raise GeometryError(f"{name}: not valid URDF XML: {e}") from e
    shape = next(iter(geometry), None)
    if shape is None:
        raise GeometryError(f"{name}: URDF geometry element is empty")
    try:
        mesh = _urdf_shape(urdf, shape, name)
        if origin is not None:
            rpy = _floats(origin.get("rpy"), 3, 0.0)  # URDF: fixed-axis roll, pitch, yaw
            transform = trimesh.transformations.euler_matrix(*rpy, axes="sxyz")
            transform[:3, 3] = _floats(origin.get("xyz"), 3, 0.0)
            mesh.apply_transform(transform)
    except GeometryError:
        raise
    except ValueError as e:  # malformed numbers in attributes
        raise GeometryError(f"{name}: malformed URDF <{shape.tag}> or <origin>: {e}") from e
    return mesh


def urdf_references(urdf: Path) -> set[Path]:
    """Mesh files a URDF points to (best effort: a broken URDF is reported when it is loaded)."""
    try:
        root = ET.parse(urdf).getroot()
    except (ET.ParseError, OSError):
        return set()
    refs = set()
    for mesh in root.iter("mesh"):
        try:
            refs.add(_urdf_mesh_path(urdf, mesh.get("filename", ""), urdf.name).resolve())
        except GeometryError:
            continue
    return refs
