"""The Boxes family (SPEC §1): axis-aligned box primitives centred at the origin."""

from __future__ import annotations

import numpy as np
import trimesh

from gnp.objects.geometry import Geometry, check_geometry

FAMILY = "boxes"


def make_box(geometry_id: str, sides: np.ndarray) -> Geometry:
    """A box with the given side lengths (m); the box is its own single convex part."""
    sides = np.asarray(sides, dtype=float)
    if sides.shape != (3,) or not np.all(np.isfinite(sides)) or np.any(sides <= 0):
        raise ValueError(f"{geometry_id}: box sides must be three positive lengths, got {sides}")
    mesh = trimesh.creation.box(extents=sides)
    check_geometry(mesh, geometry_id)
    return Geometry(
        geometry_id=geometry_id,
        family=FAMILY,
        mesh=mesh,
        parts=(mesh.copy(),),
        meta={"kind": "box", "params": {"sides": sides.tolist()}},
    )


def sample_box(
    geometry_id: str, rng: np.random.Generator, side_range: tuple[float, float]
) -> Geometry:
    """A box whose three sides are each drawn from U(side_range)."""
    low, high = side_range
    return make_box(geometry_id, rng.uniform(low, high, size=3))
