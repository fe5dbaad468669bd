"""Model inputs from geometry and grasps (docs/design.md §4).

- global cloud: `global_points` surface points in the object frame;
- local cloud per grasp: surface points within `local_radius` of either contact, in the
  gripper frame (x: closing axis, z: approach), resampled to `local_points`;
- grasp vector (`gnp.model_config.GRASP_DIM` = 13): p1, p2, n1, n2 in the object frame and
  the normalised force;
- known dynamics (`gnp.model_config.DYNAMICS_DIM` = 5, particle-filter model): CoM, mass,
  friction.
Lengths are divided by `scale`; force, mass and friction map their configured range to [−1, 1].
"""

from __future__ import annotations

import numpy as np

from gnp.config import DynamicsConfig, FeatureConfig
from gnp.objects.dynamics import Dynamics
from gnp.objects.geometry import Geometry, sample_surface
from gnp.sim.grasps import Grasps

DENSE_POINTS = 4096
"""Surface samples from which local clouds are cut."""


def to_unit(x: np.ndarray | float, bounds: tuple[float, float]) -> np.ndarray:
    low, high = bounds
    half = 0.5 * (high - low)
    return (np.asarray(x, dtype=float) - 0.5 * (low + high)) / (half if half > 0 else 1.0)


def global_cloud(geometry: Geometry, cfg: FeatureConfig, rng: np.random.Generator) -> np.ndarray:
    """Object-frame surface cloud [global_points, 3], scaled."""
    points, _ = sample_surface(geometry.mesh, cfg.global_points, rng)
    return (points / cfg.scale).astype(np.float32)


def dense_cloud(geometry: Geometry, rng: np.random.Generator) -> np.ndarray:
    """A dense surface sample [DENSE_POINTS, 3] (metres) to cut local clouds from."""
    return sample_surface(geometry.mesh, DENSE_POINTS, rng)[0]


def local_clouds(dense: np.ndarray, grasps: Grasps, cfg: FeatureConfig,
                 rng: np.random.Generator) -> np.ndarray:
    """Gripper-frame clouds [n, local_points, 3] of the surface near each grasp's contacts."""
    n, k = len(grasps), cfg.local_points
    out = np.zeros((n, k, 3), dtype=np.float32)
    rot = grasps.rotation()
    for i in range(n):
        near = (np.linalg.norm(dense - grasps.p1[i], axis=1) < cfg.local_radius) | (
            np.linalg.norm(dense - grasps.p2[i], axis=1) < cfg.local_radius)
        pts = dense[near]
        if len(pts) == 0:
            pts = np.stack([grasps.p1[i], grasps.p2[i]])
        pick = rng.choice(len(pts), size=k, replace=len(pts) < k)
        out[i] = ((pts[pick] - grasps.center[i]) @ rot[i]) / cfg.scale
    return out


def grasp_vectors(grasps: Grasps, cfg: FeatureConfig, force_range: tuple[float, float]) -> np.ndarray:
    """Per-grasp vectors [n, GRASP_DIM]: scaled contacts, normals, force in [−1, 1]."""
    force = to_unit(grasps.force, force_range)[:, None]
    return np.concatenate(
        [grasps.p1 / cfg.scale, grasps.p2 / cfg.scale, grasps.n1, grasps.n2, force], axis=1
    ).astype(np.float32)


def dynamics_vector(dynamics: Dynamics, cfg: FeatureConfig, ranges: DynamicsConfig) -> np.ndarray:
    """Normalised known dynamics [DYNAMICS_DIM]: CoM / scale, mass and friction in [−1, 1]."""
    return np.concatenate([
        np.asarray(dynamics.com, dtype=float) / cfg.scale,
        [to_unit(dynamics.mass, ranges.mass), to_unit(dynamics.friction, ranges.friction)],
    ]).astype(np.float32)
