"""How the ShapeNet-style shapes are built (docs/design.md §1): closed polyhedra from rings of
points, and convex collision parts merged from the pieces of the construction.

Every generator of `gnp.objects.shapes` ends with `finish`, which centres the shape, checks it and
wraps it as a `Geometry` of the `shapenet_style` family.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import trimesh

from gnp.objects.geometry import Geometry, GeometryError, check_geometry

FAMILY = "shapenet_style"

SOLID_SECTIONS = 32
"""Angular resolution of solids of revolution."""
WALL_SECTIONS = 20
"""Angular resolution of hollow walls: each section is its own convex part, so kept lower."""
EXACT = 1e-6
"""Relative hull-volume excess treated as zero (merging only where the union is convex)."""
NEAR = 0.02
"""Relative hull-volume excess accepted when merging neighbouring convex pieces."""


def hull(points: np.ndarray) -> trimesh.Trimesh:
    """The convex hull of points `[n, 3]`."""
    return trimesh.convex.convex_hull(np.asarray(points, dtype=float))


def closed_mesh(vertices: np.ndarray, faces: np.ndarray) -> trimesh.Trimesh:
    """A mesh from consistently wound faces, flipped if needed so that normals point outwards."""
    mesh = trimesh.Trimesh(vertices=vertices, faces=faces, process=True)
    if mesh.volume < 0:
        mesh.invert()
    return mesh


def merge_pieces(pieces: Sequence[np.ndarray], tol: float) -> list[trimesh.Trimesh]:
    """Greedily merge consecutive convex pieces (given by their points) into hulls.

    A run of pieces becomes one hull while that hull exceeds the pieces' summed volume by at
    most `tol` (relative): exact unions for tol ≈ 0, slightly inflated ones otherwise.
    """
    volumes = [hull(p).volume for p in pieces]
    parts: list[trimesh.Trimesh] = []
    start = 0
    while start < len(pieces):
        end = start + 1
        best = hull(pieces[start])
        while end < len(pieces):
            candidate = hull(np.concatenate(pieces[start : end + 1]))
            if candidate.volume > (1 + tol) * sum(volumes[start : end + 1]):
                break
            best, end = candidate, end + 1
        parts.append(best)
        start = end
    return parts


def ring(r: float, z: float, sections: int) -> np.ndarray:
    """The points of one profile point (r, z) revolved about the z axis (one point on the axis)."""
    if r <= 0:
        return np.array([[0.0, 0.0, z]])
    theta = 2 * np.pi * np.arange(sections) / sections
    return np.column_stack([r * np.cos(theta), r * np.sin(theta), np.full(sections, z)])


def loft(rings: Sequence[np.ndarray], closed: bool = False) -> trimesh.Trimesh:
    """Closed surface through consecutive rings (equal point counts, or single points at the ends).

    With `closed`, the last ring connects back to the first (a torus); otherwise single-point
    rings close the ends as fans, and full end rings get a fan to their centroid.
    """
    rings = list(rings)
    if not closed:
        if len(rings[0]) > 1:
            rings.insert(0, rings[0].mean(axis=0, keepdims=True))
        if len(rings[-1]) > 1:
            rings.append(rings[-1].mean(axis=0, keepdims=True))
    offsets = np.cumsum([0] + [len(r) for r in rings])
    faces = []
    pairs = list(zip(range(len(rings) - 1), range(1, len(rings)), strict=True))
    if closed:
        pairs.append((len(rings) - 1, 0))
    for a, b in pairs:
        ia = offsets[a] + np.arange(len(rings[a]))
        ib = offsets[b] + np.arange(len(rings[b]))
        if len(ia) == 1:
            faces += [[ia[0], ib[(j + 1) % len(ib)], ib[j]] for j in range(len(ib))]
        elif len(ib) == 1:
            faces += [[ia[j], ia[(j + 1) % len(ia)], ib[0]] for j in range(len(ia))]
        else:
            n = len(ia)
            for j in range(n):
                k = (j + 1) % n
                faces += [[ia[j], ia[k], ib[k]], [ia[j], ib[k], ib[j]]]
    return closed_mesh(np.concatenate(rings), np.asarray(faces))


def revolved_solid(
    radii: np.ndarray, zs: np.ndarray
) -> tuple[trimesh.Trimesh, list[trimesh.Trimesh]]:
    """Solid of revolution of r(z) (z strictly increasing, r ≥ 0) with flat end caps.

    Parts are the frustum slices between consecutive levels, merged where nearly convex.
    """
    rings = [ring(r, z, SOLID_SECTIONS) for r, z in zip(radii, zs, strict=True)]
    slices = [np.concatenate([rings[k], rings[k + 1]]) for k in range(len(rings) - 1)]
    return loft(rings), merge_pieces(slices, NEAR)


def finish(
    kind: str,
    geometry_id: str,
    mesh: trimesh.Trimesh,
    parts: Sequence[trimesh.Trimesh],
    params: dict[str, float | str],
) -> Geometry:
    """Centre mesh and parts on the bounding-box centre, validate and wrap as a `Geometry`.

    A shape that came out convex (e.g. an extruded polygon that happens to be) gets one part.
    """
    shift = -mesh.bounds.mean(axis=0)
    mesh.apply_translation(shift)
    if len(parts) > 1 and mesh.volume >= (1 - EXACT) * mesh.convex_hull.volume:
        parts = [hull(mesh.vertices)]
    else:
        for part in parts:
            part.apply_translation(shift)
    check_geometry(mesh, geometry_id)
    if mesh.body_count != 1:
        raise GeometryError(f"{geometry_id}: {kind} came out in {mesh.body_count} pieces")
    return Geometry(
        geometry_id=geometry_id,
        family=FAMILY,
        mesh=mesh,
        parts=tuple(parts),
        meta={"kind": kind, "params": {k: v if isinstance(v, str) else float(v)
                                       for k, v in params.items()}},
    )


def tube_rings(
    path: np.ndarray,
    normals: np.ndarray,
    binormals: np.ndarray,
    radii: tuple[float, float],
    count: int,
) -> list[np.ndarray]:
    """Elliptic cross-sections (semi-axes along normal and binormal) at each point of a path."""
    phi = 2 * np.pi * np.arange(count) / count
    ca, sb = radii[0] * np.cos(phi), radii[1] * np.sin(phi)
    return [p + np.outer(ca, n) + np.outer(sb, b)
            for p, n, b in zip(path, normals, binormals, strict=True)]


def box(lo: Sequence[float], hi: Sequence[float]) -> trimesh.Trimesh:
    """The axis-aligned box between corners `lo` and `hi`."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    centre = trimesh.transformations.translation_matrix((lo + hi) / 2)
    return trimesh.creation.box(extents=hi - lo, transform=centre)
