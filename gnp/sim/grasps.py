"""Antipodal grasp candidates by ray casting (docs/design.md §2).

A grasp is two contact points on the surface, their outward normals, an approach direction
(the gripper's z axis, perpendicular to the closing axis) and a grasp force. Sampling here is
purely geometric; the open-gripper collision test needs the simulator (`Labeller.collides`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from gnp.config import GraspConfig
from gnp.objects.geometry import Geometry, sample_surface


@dataclass(frozen=True)
class Grasps:
    """A batch of n grasps of one object, all arrays in the object frame (metres, newtons)."""

    p1: np.ndarray
    p2: np.ndarray
    n1: np.ndarray
    n2: np.ndarray
    approach: np.ndarray
    force: np.ndarray

    def __len__(self) -> int:
        return len(self.force)

    def __getitem__(self, index: np.ndarray | slice | int) -> Grasps:
        if isinstance(index, (int, np.integer)):
            index = slice(int(index), int(index) + 1)
        return Grasps(*(getattr(self, f)[index] for f in _FIELDS))

    @property
    def center(self) -> np.ndarray:
        return 0.5 * (self.p1 + self.p2)

    @property
    def axis(self) -> np.ndarray:
        """Unit closing axis from p1 to p2 (the gripper frame's x axis)."""
        d = self.p2 - self.p1
        return d / np.linalg.norm(d, axis=1, keepdims=True)

    @property
    def width(self) -> np.ndarray:
        return np.linalg.norm(self.p2 - self.p1, axis=1)

    def rotation(self) -> np.ndarray:
        """Gripper frames [n, 3, 3] as columns (x: closing axis, y: z × x, z: approach)."""
        x, z = self.axis, self.approach
        return np.stack([x, np.cross(z, x), z], axis=2)

    @staticmethod
    def concat(parts: list[Grasps]) -> Grasps:
        return Grasps(*(np.concatenate([getattr(p, f) for p in parts]) for f in _FIELDS))


_FIELDS = ("p1", "p2", "n1", "n2", "approach", "force")


def perpendicular(axis: np.ndarray, angle: np.ndarray) -> np.ndarray:
    """Unit vectors perpendicular to each axis `[n, 3]`, at `angle` `[n]` about it from a fixed
    reference (the sampler's approach directions and the labeller's perturbation directions)."""
    ref = np.where(np.abs(axis[:, [0]]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    e1 = np.cross(axis, ref)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(axis, e1)
    return np.cos(angle)[:, None] * e1 + np.sin(angle)[:, None] * e2


def sample_antipodal(geometry: Geometry, n: int, rng: np.random.Generator, cfg: GraspConfig,
                     max_rounds: int = 8) -> Grasps:
    """Up to n antipodal grasps: a surface point, a ray along its inward normal, the exit point.

    Accepted when min_width < width < max_width and the exit normal is within
    `cfg.antipodal_deg` of the grasp axis; orientation about the axis and force are uniform.
    Returns fewer than n grasps only if the shape has too few antipodal pairs.
    """
    cos_tol = np.cos(np.deg2rad(cfg.antipodal_deg))
    found: list[Grasps] = []
    total = 0
    batch = max(64, 4 * n)
    for _ in range(max_rounds):
        if total >= n:
            break
        p1, n1 = sample_surface(geometry.mesh, batch, rng)
        origins = p1 - 1e-5 * n1
        hits, ray_idx, tri_idx = geometry.mesh.ray.intersects_location(origins, -n1, multiple_hits=False)
        if len(ray_idx) == 0:
            continue
        order = np.argsort(ray_idx, kind="stable")
        hits, ray_idx, tri_idx = hits[order], ray_idx[order], tri_idx[order]
        p1, n1 = p1[ray_idx], n1[ray_idx]
        n2 = geometry.mesh.face_normals[tri_idx]
        width = np.linalg.norm(hits - p1, axis=1)
        axis = -n1
        ok = (width > cfg.min_width) & (width < cfg.max_width) & (np.einsum("ij,ij->i", n2, axis) >= cos_tol)
        m = int(ok.sum())
        if m == 0:
            continue
        p1, p2, n1, n2, axis = p1[ok], hits[ok], n1[ok], n2[ok], axis[ok]
        approach = perpendicular(axis, rng.uniform(-np.pi, np.pi, m))
        force = rng.uniform(*cfg.force, m)
        found.append(Grasps(p1, p2, n1, n2, approach, force))
        total += m
    if not found:
        return Grasps(*(np.zeros((0, 3)) for _ in range(5)), np.zeros(0))
    return Grasps.concat(found)[:n]


def sample_grasps(geometry: Geometry, n: int, rng: np.random.Generator, cfg: GraspConfig,
                  collides: Callable[[Grasps], np.ndarray], max_rounds: int = 20) -> Grasps:
    """n antipodal grasps whose open gripper does not collide with the object.

    `collides` is the simulator's check (`Labeller.collides`). Raises `GraspError` when the
    shape does not yield n such grasps within `max_rounds` rounds of candidates.
    """
    kept: list[Grasps] = []
    total, tried, free_rate = 0, 0, 0.5
    for _ in range(max_rounds):
        if total >= n:
            break
        want = int(min(4096, max(16, 1.5 * (n - total) / max(free_rate, 0.01))))
        cand = sample_antipodal(geometry, want, rng, cfg)
        if len(cand) == 0:
            break
        free = cand[~collides(cand)]
        kept.append(free)
        total += len(free)
        tried += len(cand)
        free_rate = total / tried
    if total < n:
        raise GraspError(f"{geometry.geometry_id}: only {total} of {n} antipodal, collision-free grasps found")
    return Grasps.concat(kept)[:n]


class GraspError(ValueError):
    """A shape that does not offer enough feasible grasps."""
