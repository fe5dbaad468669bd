"""The dataset directory (docs/design.md §9) and its chunks, written atomically.

    <root>/manifest.json      config, content hash, counts, package versions (written last)
    <root>/objects.parquet    one row per object
    <root>/grasps.parquet     one row per grasp, rows grouped by object in objects' order
    <root>/object_clouds.npy  [n_objects, global_points, 3] float32, row i ↔ objects row i
    <root>/local_clouds.npy   [n_grasps, local_points, 3] float32, row j ↔ grasps row j
    <root>/chunks/NNNNN/      the same files per chunk, plus done.json (checksums, content digest)

Every file is written to a temporary name and renamed into place; a chunk counts as finished
only when its done.json exists and its checksums match, so a killed run leaves nothing that a
rerun could mistake for finished work. Checksums are of the files' bytes; `content_digest` is of
what they hold (the tables' values, the clouds' arrays), so that two machines whose parquet
writers differ can still tell whether they made the same dataset, and if not, whether its labels
or its geometry differ.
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
DIGEST_PARTS = ("labels", "geometry")

OBJECT_COLUMNS = ["object_id", "geometry_id", "family", "kind", "mass", "friction",
                  "com_x", "com_y", "com_z", "split", "n_grasps"]
GRASP_COLUMNS = ["object_id", "grasp_id", "force", "label", "role",
                 "p1_x", "p1_y", "p1_z", "p2_x", "p2_y", "p2_z",
                 "n1_x", "n1_y", "n1_z", "n2_x", "n2_y", "n2_z",
                 "approach_x", "approach_y", "approach_z", "translation", "rotation_deg"]
LABEL_COLUMNS = ("label", "translation", "rotation_deg")
"""The grasp columns the simulator computes: a content digest's `labels` part. Everything else
(the objects table, the other grasp columns, both clouds) is sampled before simulation: its
`geometry` part."""


class DatasetError(ValueError):
    """A dataset directory that is missing, incomplete or does not match what was asked for."""


def sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _hash_column(h: hashlib._Hash, name: str, values: pd.Series) -> None:
    """Name, row count and values of one column: numbers as little-endian float64 or int64 (as
    the column's kind, whatever width a parquet writer chose), anything else as UTF-8 text."""
    if pd.api.types.is_float_dtype(values):
        data = np.ascontiguousarray(values.to_numpy(), dtype="<f8").tobytes()
    elif pd.api.types.is_integer_dtype(values) or pd.api.types.is_bool_dtype(values):
        data = np.ascontiguousarray(values.to_numpy(), dtype="<i8").tobytes()
    else:
        data = "\0".join(values.astype(str).tolist()).encode()
    h.update(f"{name}\0{len(values)}\0{len(data)}\0".encode())
    h.update(data)


def _hash_array(h: hashlib._Hash, name: str, array: np.ndarray) -> None:
    """Name, dtype, shape and C-order little-endian bytes of one array."""
    array = np.ascontiguousarray(array, dtype=array.dtype.newbyteorder("<"))
    h.update(f"{name}\0{array.dtype.str}\0{array.shape}\0".encode())
    h.update(array.tobytes())


def content_digest(objects_df: pd.DataFrame, grasps_df: pd.DataFrame,
                   clouds: np.ndarray, local: np.ndarray) -> dict[str, str]:
    """The sha256 of a chunk's (or dataset's) content, in a canonical form independent of its
    files' format metadata: `labels` (the grasps' `LABEL_COLUMNS`), `geometry` (everything else)
    and `content` (both)."""
    labels, geometry = hashlib.sha256(), hashlib.sha256()
    for name in objects_df.columns:
        _hash_column(geometry, f"objects.{name}", objects_df[name])
    for name in grasps_df.columns:
        _hash_column(labels if name in LABEL_COLUMNS else geometry, f"grasps.{name}", grasps_df[name])
    _hash_array(geometry, OBJECT_CLOUDS, clouds)
    _hash_array(geometry, LOCAL_CLOUDS, local)
    parts = {"labels": labels.hexdigest(), "geometry": geometry.hexdigest()}
    both = f"{parts['labels']}:{parts['geometry']}".encode()
    return parts | {"content": hashlib.sha256(both).hexdigest()}


def combined_digest(digests: list[dict[str, str]]) -> dict[str, str]:
    """The digest of a dataset from its chunks' digests, in chunk order, part by part."""
    return {part: hashlib.sha256(":".join(d[part] for d in digests).encode()).hexdigest()
            for part in ("content", *DIGEST_PARTS)}


def digest_difference(recorded: dict[str, str], found: dict[str, str]) -> str | None:
    """What differs between two content digests ("labels", "geometry", "labels and geometry"),
    or None when they agree."""
    differ = [part for part in DIGEST_PARTS if recorded.get(part) != found.get(part)]
    return " and ".join(differ) or None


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


def write_chunk(root: Path, index: int, objects: list[LabelledObject], extra: dict) -> dict[str, str]:
    """Write one chunk into a temporary folder and rename it into place with its done.json
    (checksums and content digest); returns the digest."""
    final = chunk_dir(root, index)
    final.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_dir(final)
    data = tables(objects)
    checksums = _write_files(tmp, *data)
    digest = content_digest(*data)
    write_json(tmp / DONE, {"index": index, "checksums": checksums, "digest": digest, **extra})
    if final.exists():
        shutil.rmtree(final)
    publish(tmp, final)
    return digest


def done_record(root: Path, index: int) -> dict | None:
    """The chunk's done.json as written, whether or not its files are still intact; None if it
    is missing or unreadable."""
    try:
        return json.loads((chunk_dir(root, index) / DONE).read_text())
    except (OSError, ValueError):
        return None


def read_done(root: Path, index: int) -> dict | None:
    """The chunk's done.json if the chunk is complete and intact, else None (rebuild it)."""
    folder = chunk_dir(root, index)
    done = done_record(root, index)
    if done is None:
        return None
    for name, digest in done.get("checksums", {}).items():
        path = folder / name
        if not path.is_file() or sha256(path) != digest:
            return None
    return done


def read_files(folder: Path) -> tuple[pd.DataFrame, pd.DataFrame, np.ndarray, np.ndarray]:
    """The tables and clouds of a chunk or dataset folder."""
    return (pd.read_parquet(folder / OBJECTS), pd.read_parquet(folder / GRASPS),
            np.load(folder / OBJECT_CLOUDS), np.load(folder / LOCAL_CLOUDS))


def consolidate(root: Path, n_chunks: int) -> tuple[dict[str, str], list[dict[str, str]]]:
    """Concatenate finished chunks into the top-level files (atomic); returns their checksums
    and each chunk's content digest, computed from what was read."""
    parts = [read_files(chunk_dir(root, i)) for i in range(n_chunks)]
    digests = [content_digest(*part) for part in parts]
    objects_df = pd.concat([p[0] for p in parts], ignore_index=True)
    grasps_df = pd.concat([p[1] for p in parts], ignore_index=True)
    clouds = np.concatenate([p[2] for p in parts if len(p[2])])
    local = np.concatenate([p[3] for p in parts if len(p[3])])
    tmp = Path(tempfile.mkdtemp(dir=root, prefix=".consolidate."))
    checksums = _write_files(tmp, objects_df, grasps_df, clouds, local)
    for name in DATA_FILES:
        os.replace(tmp / name, root / name)
    tmp.rmdir()
    return checksums, digests
