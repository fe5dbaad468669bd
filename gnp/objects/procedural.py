"""The ShapeNet-style family (docs/design.md §1): procedurally generated household-like shapes.

ShapeNet cannot be downloaded here, so each kind in `ALL_SHAPES` has a generator with random
parameters, drawn in metres so that every shape fits the Panda gripper somewhere (one extent
under 7 cm, no graspable width under ~1 cm) and stays within `MAX_DIMENSION`. Meshes are built
directly as closed polyhedra (watertight by construction, a few hundred to ~1300 faces) and the
convex collision parts come from the construction itself: frustum slices of revolved solids,
angular sectors of hollow walls, ring segments of tori and tubes, the boxes of a union, prisms of
an extruded polygon. Neighbouring pieces are merged while their hull adds at most 2 % of volume
(`gnp.objects.shapes.build.NEAR`), so the parts stay few and (almost) exact. The generators live
in `gnp.objects.shapes`, one module per way of building a shape.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from gnp.config import ALL_SHAPES
from gnp.objects.geometry import Geometry
from gnp.objects.shapes.revolved import make_bottle, make_capsule, make_cone, make_cylinder, make_hourglass
from gnp.objects.shapes.solids import (
    make_box_union,
    make_convex_hull,
    make_ellipsoid,
    make_extrusion,
    make_torus,
)
from gnp.objects.shapes.vessels import make_bowl, make_mug

SHAPE_GENERATORS: dict[str, Callable[[str, np.random.Generator], Geometry]] = {
    "cylinder": make_cylinder,
    "cone": make_cone,
    "hourglass": make_hourglass,
    "bottle": make_bottle,
    "bowl": make_bowl,
    "capsule": make_capsule,
    "ellipsoid": make_ellipsoid,
    "torus": make_torus,
    "box_union": make_box_union,
    "extrusion": make_extrusion,
    "convex_hull": make_convex_hull,
    "mug": make_mug,
}


def sample_shape(kind: str, geometry_id: str, rng: np.random.Generator) -> Geometry:
    """One random shape of the given kind (see `SHAPE_GENERATORS`)."""
    try:
        generator = SHAPE_GENERATORS[kind]
    except KeyError:
        known = ", ".join(ALL_SHAPES)
        raise ValueError(f"unknown shape kind {kind!r}; known kinds: {known}") from None
    return generator(geometry_id, rng)
