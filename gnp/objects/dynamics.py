"""Unobserved object dynamics (docs/design.md §1): mass, lateral friction and centre of mass, and
the inertia they give an object (the simulator's body frame, docs/design.md §3)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gnp.config import DynamicsConfig
from gnp.objects.geometry import Geometry

_BATCH = 256
_MAX_BATCHES = 1000


@dataclass(frozen=True)
class Dynamics:
    """One dynamics sample of a geometry; `com` is in the object (mesh) frame, metres."""

    mass: float
    friction: float
    com: np.ndarray  # (3,) in the object frame

    def __post_init__(self) -> None:
        com = np.array(self.com, dtype=float).reshape(-1)
        if com.shape != (3,) or not np.all(np.isfinite(com)):
            raise ValueError(f"com must be three finite coordinates, got {self.com!r}")
        com.setflags(write=False)
        object.__setattr__(self, "com", com)
        object.__setattr__(self, "mass", float(self.mass))
        object.__setattr__(self, "friction", float(self.friction))


def sample_com(geometry: Geometry, rng: np.random.Generator) -> np.ndarray:
    """A point uniform inside the convex hull: batches of bounding-box samples, outside rejected."""
    low, high = geometry.mesh.bounds
    for _ in range(_MAX_BATCHES):
        points = rng.uniform(low, high, size=(_BATCH, 3))
        inside = np.flatnonzero(geometry.contains(points))
        if inside.size:
            return points[inside[0]]
    raise ValueError(f"{geometry.geometry_id}: no CoM sample fell inside the convex hull")


def sample_dynamics(geometry: Geometry, rng: np.random.Generator, cfg: DynamicsConfig) -> Dynamics:
    """Mass and friction uniform in the configured ranges, CoM uniform inside the convex hull."""
    mass = rng.uniform(*cfg.mass)
    friction = rng.uniform(*cfg.friction)
    return Dynamics(mass=mass, friction=friction, com=sample_com(geometry, rng))


def principal_frame(geometry: Geometry, dynamics: Dynamics) -> tuple[np.ndarray, np.ndarray]:
    """The principal frame of the object's inertia about its CoM: a rotation [3, 3] whose columns
    are the principal axes (right-handed), and the principal moments [3], ascending.

    Uniform density scaled to the object's mass, shifted from the centroid to the sampled
    CoM (parallel-axis theorem): the CoM offset is the property the model must infer.

    The same on every CPU: the eigendecomposition's last bits depend on the BLAS kernels the CPU
    gets, and the simulation amplifies them (docs/design.md §12, *One dataset per hash*), so each
    axis is signed by its largest component, the third is the cross product of the first two,
    and axes and moments are rounded (to 1e-9 and 10 significant digits: far below anything
    physical, far above the kernels' differences).
    """
    mesh = geometry.mesh
    inertia = mesh.moment_inertia * (dynamics.mass / mesh.mass)
    d = np.asarray(mesh.center_mass) - dynamics.com
    inertia = inertia + dynamics.mass * (np.dot(d, d) * np.eye(3) - np.outer(d, d))
    moments, axes = np.linalg.eigh(inertia)
    lead = np.abs(np.round(axes, 6)).argmax(0)
    axes = axes * np.sign(axes[lead, np.arange(3)])
    axes[:, 2] = np.cross(axes[:, 0], axes[:, 1])
    moments = np.array([float(f"{m:.10g}") for m in moments])
    return np.round(axes, 9), np.maximum(moments, 1e-9)
