"""The Boxes family (docs/design.md §1): axis-aligned box primitives centred at the origin."""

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
    geometry_id: str, rng: np.random.Generator, width: tuple[float, float],
    length: tuple[float, float],
) -> Geometry:
    """A box with two sides from U(width) and one from U(length), the long one on a random axis.

    Sized like the paper's robot blocks (6.0×14.0×5.5 and 5.5×9.0×5.5 cm): a cross-section the
    gripper closes across, and a long side along which the centre of mass can sit several cm from
    a grasp, so that the unseen dynamics decide which grasps hold.
    """
    sides = rng.uniform([width[0], width[0], length[0]], [width[1], width[1], length[1]])
    return make_box(geometry_id, sides[rng.permutation(3)])
