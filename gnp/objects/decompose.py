"""Convex decomposition of arbitrary meshes for PyBullet collision (docs/design.md §1).

PyBullet collides each part as its convex hull, so a concave mesh needs several parts. A mesh
that is already (nearly) convex keeps one hull; anything else goes through PyBullet's VHACD,
with fixed parameters so the result is deterministic.
"""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import QhullError

from gnp.objects.geometry import GeometryError
from gnp.runtime import import_pybullet

pybullet = import_pybullet()

CONVEX_TOLERANCE = 0.02
"""A mesh whose volume is within this fraction of its hull's volume counts as convex."""

VHACD_PARAMS = {"resolution": 100_000, "concavity": 0.0025, "depth": 20, "maxNumVerticesPerCH": 64}
"""Fixed VHACD settings (its defaults, spelled out so results do not drift with PyBullet)."""


@contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence C-level stdout (VHACD prints its progress there, not through Python)."""
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


def _read_obj_objects(path: Path) -> list[np.ndarray]:
    """The vertices used by each `o` object of a VHACD output OBJ (indices are file-global)."""
    vertices: list[list[float]] = []
    objects: list[list[int]] = []
    for line in path.read_text().splitlines():
        if line.startswith("o "):
            objects.append([])
        elif line.startswith("v "):
            vertices.append([float(x) for x in line.split()[1:4]])
        elif line.startswith("f ") and objects:
            objects[-1].extend(int(tok.split("/")[0]) - 1 for tok in line.split()[1:])
    points = np.asarray(vertices, dtype=float)
    return [points[np.unique(idx)] for idx in objects if idx]


def _vhacd(mesh: trimesh.Trimesh, name: str) -> tuple[trimesh.Trimesh, ...]:
    with tempfile.TemporaryDirectory(prefix="gnp-vhacd-") as tmp:
        tmp_dir = Path(tmp)
        mesh.export(tmp_dir / "in.obj")
        with _quiet_stdout():
            pybullet.vhacd(str(tmp_dir / "in.obj"), str(tmp_dir / "out.obj"),
                           str(tmp_dir / "log.txt"), **VHACD_PARAMS)
        out = tmp_dir / "out.obj"
        if not out.is_file():
            raise GeometryError(f"{name}: VHACD convex decomposition produced no output")
        hulls = []
        for points in _read_obj_objects(out):
            if len(points) < 4:
                continue
            try:
                hull = trimesh.convex.convex_hull(points)
            except QhullError:  # flat point sets: such slivers carry no volume
                continue
            if hull.volume > 0:
                hulls.append(hull)
    if not hulls:
        raise GeometryError(f"{name}: VHACD convex decomposition produced no convex parts")
    return tuple(hulls)


def convex_parts(mesh: trimesh.Trimesh, name: str) -> tuple[trimesh.Trimesh, ...]:
    """Convex parts covering `mesh`: its hull if nearly convex, else the VHACD hulls.

    Raises `GeometryError` naming `name` if the decomposition yields nothing usable.
    """
    hull = mesh.convex_hull
    if mesh.volume >= (1 - CONVEX_TOLERANCE) * hull.volume:
        return (hull.copy(),)
    return _vhacd(mesh, name)
