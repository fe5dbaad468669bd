"""Object geometry: a watertight surface mesh plus the convex parts used for collision.

Every family (boxes, procedural ShapeNet-style shapes, external meshes) produces `Geometry`
values, so the simulator and the feature extractor never care where a shape came from.
The object frame is the mesh frame; lengths are metres.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import trimesh

MAX_DIMENSION = 0.30
"""Largest allowed extent of an object (m), docs/design.md §1."""


class GeometryError(ValueError):
    """A mesh that cannot be used as an object; the message says why."""


@dataclass(frozen=True)
class Geometry:
    """One object shape.

    `mesh` is the watertight surface (features, grasp sampling, inertia); `parts` are convex
    pieces whose union approximates it (PyBullet collision: one convex hull each).
    """

    geometry_id: str
    family: str
    mesh: trimesh.Trimesh
    parts: tuple[trimesh.Trimesh, ...]
    meta: dict = field(default_factory=dict)

    @property
    def extents(self) -> np.ndarray:
        return np.asarray(self.mesh.extents, dtype=float)

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Which points lie inside the convex hull of the mesh (CoM sampling, docs/design.md §1)."""
        hull = self.mesh.convex_hull
        normals = hull.face_normals
        offsets = np.einsum("ij,ij->i", normals, hull.triangles[:, 0])
        return np.all(points @ normals.T <= offsets[None, :] + 1e-9, axis=1)


def sample_surface(mesh: trimesh.Trimesh, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """n area-weighted uniform surface points [n, 3] and their face normals [n, 3].

    Not `trimesh.sample.sample_surface(mesh, n, seed=rng)`: it draws other numbers from the same
    generator, so every dataset's clouds and grasps would change while the config hash that names
    the dataset stayed the same, and old and regenerated datasets would silently differ.
    """
    area = mesh.area_faces
    faces = rng.choice(len(area), size=n, p=area / area.sum())
    u, v = rng.random((2, n))
    flip = u + v > 1
    u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
    tri = mesh.triangles[faces]
    points = tri[:, 0] + u[:, None] * (tri[:, 1] - tri[:, 0]) + v[:, None] * (tri[:, 2] - tri[:, 0])
    return points, mesh.face_normals[faces]


def check_geometry(mesh: trimesh.Trimesh, name: str) -> None:
    """Raise `GeometryError` naming `name` unless the mesh is usable as an object."""
    if len(mesh.faces) == 0 or len(mesh.vertices) < 4:
        raise GeometryError(f"{name}: empty mesh")
    if not np.all(np.isfinite(mesh.vertices)):
        raise GeometryError(f"{name}: non-finite vertex coordinates")
    if not mesh.is_watertight:
        raise GeometryError(f"{name}: not watertight")
    if mesh.volume <= 1e-9:
        raise GeometryError(f"{name}: degenerate (volume {mesh.volume:.3g} m^3)")
    if float(np.max(mesh.extents)) > MAX_DIMENSION + 1e-9:
        raise GeometryError(
            f"{name}: too large (largest dimension {np.max(mesh.extents):.3f} m > {MAX_DIMENSION} m)"
        )
