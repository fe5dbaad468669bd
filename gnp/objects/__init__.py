"""Object families (docs/design.md §1): Boxes, ShapeNet-style procedural shapes and external meshes.

`make_geometry` is the one entry point for generated families. Each geometry draws from its own
random stream `default_rng([seed, FAMILY_CODE[family], index])`, so a geometry never depends on
which others were made before it or on how work is split across workers.
"""

from __future__ import annotations

import numpy as np

from gnp.config import FamilyConfig
from gnp.objects.boxes import make_box, sample_box
from gnp.objects.decompose import convex_parts
from gnp.objects.dynamics import Dynamics, principal_frame, sample_com, sample_dynamics
from gnp.objects.geometry import MAX_DIMENSION, Geometry, GeometryError, check_geometry
from gnp.objects.loader import MeshCollection, Rejection, index_mesh_dir, load_mesh_dir
from gnp.objects.procedural import SHAPE_GENERATORS, sample_shape

FAMILY_CODE: dict[str, int] = {"boxes": 1, "shapenet_style": 2, "meshes": 3}
"""Stable per-family component of each geometry's random seed."""


def make_geometry(family: FamilyConfig, index: int, seed: int) -> Geometry:
    """Geometry number `index` of a generated family, deterministic in (family, index, seed).

    The "meshes" family is not generated: read it with `MeshCollection(family.mesh_dir)`.
    """
    if index < 0:
        raise ValueError(f"geometry index must be non-negative, got {index}")
    rng = np.random.default_rng([seed, FAMILY_CODE[family.name], index])
    if family.name == "boxes":
        return sample_box(f"boxes-{index:05d}", rng, family.box_width, family.box_length)
    if family.name == "shapenet_style":
        kind = family.shapes[index % len(family.shapes)]
        return sample_shape(kind, f"shapenet_style-{index:05d}-{kind}", rng)
    raise ValueError(
        f"family {family.name!r} is loaded from files, not generated: use load_mesh_dir or MeshCollection"
    )


__all__ = [
    "FAMILY_CODE",
    "MAX_DIMENSION",
    "SHAPE_GENERATORS",
    "Dynamics",
    "Geometry",
    "GeometryError",
    "MeshCollection",
    "Rejection",
    "check_geometry",
    "convex_parts",
    "index_mesh_dir",
    "load_mesh_dir",
    "make_box",
    "make_geometry",
    "principal_frame",
    "sample_box",
    "sample_com",
    "sample_dynamics",
    "sample_shape",
]
