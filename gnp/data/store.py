"""The dataset directory (docs/design.md §9) and its chunks, written atomically.

    <root>/manifest.json      config, content hash, counts, package versions (written last)
    <root>/objects.parquet    one row per object
    <root>/grasps.parquet     one row per grasp, rows grouped by object in objects' order
    <root>/object_clouds.npy  [n_objects, global_points, 3] float32, row i ↔ objects row i
    <root>/local_clouds.npy   [n_grasps, local_points, 3] float32, row j ↔ grasps row j
    <root>/chunks/NNNNN/      the same files per chunk, plus done.json with their checksums

Every file is written to a temporary name and renamed into place; a chunk counts as finished
only when its done.json exists and its checksums match, so a killed run leaves nothing that a
rerun could mistake for finished work.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from gnp.atomic import open_atomic, publish, temporary_dir

if TYPE_CHECKING:
    from gnp.data.objects import LabelledObject

OBJECTS, GRASPS = "objects.parquet", "grasps.parquet"
OBJECT_CLOUDS, LOCAL_CLOUDS = "object_clouds.npy", "local_clouds.npy"
MANIFEST, DONE = "manifest.json", "done.json"
DATA_FILES = (OBJECTS, GRASPS, OBJECT_CLOUDS, LOCAL_CLOUDS)

OBJECT_COLUMNS = ["object_id", "geometry_id", "family", "kind", "mass", "friction",
                  "com_x", "com_y", "com_z", "split", "n_grasps"]
GRASP_COLUMNS = ["object_id", "grasp_id", "force", "label", "role",
                 "p1_x", "p1_y", "p1_z", "p2_x", "p2_y", "p2_z",
                 "n1_x", "n1_y", "n1_z", "n2_x", "n2_y", "n2_z",
                 "approach_x", "approach_y", "approach_z", "translation", "rotation_deg"]


class DatasetError(ValueError):
    """A dataset directory that is missing, incomplete or does not match what was asked for."""


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def write_json(path: Path, data: dict) -> None:
    """Write JSON atomically (temporary file in the same folder, then rename)."""
    with open_atomic(path) as f:
        json.dump(data, f, indent=2, sort_keys=True, default=str)


def tables(objects: list[LabelledObject]) -> tuple[pd.DataFrame, pd.DataFrame, np.ndarray, np.ndarray]:
    """Rows and arrays of labelled objects, in the docs/design.md §9 layout."""
    obj_rows, grasp_frames = [], []
    for o in objects:
        d, g = o.dynamics, o.grasps
        obj_rows.append({
            "object_id": o.spec.object_id, "geometry_id": o.geometry.geometry_id,
            "family": o.spec.family, "kind": o.geometry.meta.get("kind", o.spec.family),
            "mass": d.mass, "friction": d.friction,
            "com_x": d.com[0], "com_y": d.com[1], "com_z": d.com[2],
            "split": o.spec.split, "n_grasps": len(g),
        })
        cols = {"object_id": o.spec.object_id, "grasp_id": np.arange(len(g)), "force": g.force,
                "label": o.labels.astype(np.int8), "role": o.roles.astype(str)}
        for name, arr in (("p1", g.p1), ("p2", g.p2), ("n1", g.n1), ("n2", g.n2), ("approach", g.approach)):
            for k, axis in enumerate("xyz"):
                cols[f"{name}_{axis}"] = arr[:, k]
        cols["translation"] = [x.translation for x in o.outcomes]
        cols["rotation_deg"] = [x.rotation_deg for x in o.outcomes]
        grasp_frames.append(pd.DataFrame(cols))
    objects_df = pd.DataFrame(obj_rows, columns=OBJECT_COLUMNS)
    grasps_df = pd.concat(grasp_frames, ignore_index=True)[GRASP_COLUMNS] if grasp_frames else \
        pd.DataFrame(columns=GRASP_COLUMNS)
    clouds = np.stack([o.cloud for o in objects]) if objects else np.zeros((0, 0, 3), np.float32)
    local = np.concatenate([o.local for o in objects]) if objects else np.zeros((0, 0, 3), np.float32)
    return objects_df, grasps_df, clouds, local


def _write_files(folder: Path, objects_df: pd.DataFrame, grasps_df: pd.DataFrame,
                 clouds: np.ndarray, local: np.ndarray) -> dict[str, str]:
    objects_df.to_parquet(folder / OBJECTS, index=False)
    grasps_df.to_parquet(folder / GRASPS, index=False)
    np.save(folder / OBJECT_CLOUDS, clouds)
    np.save(folder / LOCAL_CLOUDS, local)
    return {name: sha256(folder / name) for name in DATA_FILES}


def chunk_dir(root: Path, index: int) -> Path:
    return root / "chunks" / f"{index:05d}"


def write_chunk(root: Path, index: int, objects: list[LabelledObject], extra: dict) -> None:
    """Write one chunk into a temporary folder and rename it into place with its done.json."""
    final = chunk_dir(root, index)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_dir(final)
    checksums = _write_files(tmp, *tables(objects))
    write_json(tmp / DONE, {"index": index, "checksums": checksums, **extra})
    if final.exists():
        shutil.rmtree(final)
    publish(tmp, final)


def read_done(root: Path, index: int) -> dict | None:
    """The chunk's done.json if the chunk is complete and intact, else None (rebuild it)."""
    folder = chunk_dir(root, index)
    try:
        done = json.loads((folder / DONE).read_text())
    except (OSError, ValueError):
        return None
    for name, digest in done.get("checksums", {}).items():
        path = folder / name
        if not path.is_file() or sha256(path) != digest:
            return None
    return done


def consolidate(root: Path, n_chunks: int) -> dict[str, str]:
    """Concatenate finished chunks into the top-level files (atomic); returns their checksums."""
    parts = [chunk_dir(root, i) for i in range(n_chunks)]
    objects_df = pd.concat([pd.read_parquet(p / OBJECTS) for p in parts], ignore_index=True)
    grasps_df = pd.concat([pd.read_parquet(p / GRASPS) for p in parts], ignore_index=True)
    clouds = [np.load(p / OBJECT_CLOUDS) for p in parts]
    local = [np.load(p / LOCAL_CLOUDS) for p in parts]
    clouds = np.concatenate([c for c in clouds if len(c)])
    local = np.concatenate([x for x in local if len(x)])
    tmp = Path(tempfile.mkdtemp(dir=root, prefix=".consolidate."))
    checksums = _write_files(tmp, objects_df, grasps_df, clouds, local)
    for name in DATA_FILES:
        os.replace(tmp / name, root / name)
    tmp.rmdir()
    return checksums
