"""Coarse chunks of objects: the unit of parallel work (PyBullet holds the GIL: one process each).

A chunk holds whole geometries (all their dynamics samples), so each geometry is built once.
"""

from __future__ import annotations

from collections.abc import Iterable
from itertools import groupby

from gnp.config import Config
from gnp.data.objects import LabelledObject, ObjectSpec, geometry_for, label_object
from gnp.sim.grasps import GraspError
from gnp.sim.labeller import Labeller


def make_chunks(specs: Iterable[ObjectSpec], objects_per_chunk: int) -> list[tuple[ObjectSpec, ...]]:
    """Split specs into chunks of about `objects_per_chunk` objects, never splitting a geometry."""
    chunks: list[tuple[ObjectSpec, ...]] = []
    current: list[ObjectSpec] = []
    key = lambda s: (s.family, s.geometry_index)  # noqa: E731
    for _, group in groupby(sorted(specs, key=key), key=key):
        group = list(group)
        if current and len(current) + len(group) > objects_per_chunk:
            chunks.append(tuple(current))
            current = []
        current.extend(group)
    if current:
        chunks.append(tuple(current))
    return chunks


def label_chunk(cfg: Config, chunk: tuple[ObjectSpec, ...]) -> tuple[list[LabelledObject], dict[str, str]]:
    """Label every object of a chunk with one physics client.

    Returns the labelled objects and, for objects that could not be made (a shape without
    enough feasible grasps), their ids with the reason.
    """
    out, rejected = [], {}
    with Labeller(cfg.label) as labeller:
        for (family, index), group in groupby(chunk, key=lambda s: (s.family, s.geometry_index)):
            geometry = geometry_for(cfg.family(family), index, cfg.seed)
            for spec in group:
                try:
                    out.append(label_object(spec, geometry, cfg, labeller))
                except GraspError as e:
                    rejected[spec.object_id] = str(e)
    return out, rejected
