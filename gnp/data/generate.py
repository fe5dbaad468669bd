"""Dataset generation as steps a flow can chain: check, plan, run chunks, finish.

`flows/generate.py` maps `run_chunk` over the plan on a process pool; each step here is plain
Python, testable without Prefect. A dataset's identity is the hash of (config without runtime
fields, generator version): the default output folder is named after it, so a rerun with the
same config finds finished chunks and reuses them. The objects and the simulator are imported by
the steps that use them, so that finding a finished dataset (`finished`) loads neither.

Rerunning on a folder compares each chunk's content digest (`store.content_digest`) with the
one recorded for it, the manifest's, else the chunk's own earlier done.json: a chunk whose
content changed (relabelled on another machine, or mixed in from another folder) is logged as a
warning naming it and whether its labels or geometry differ, and listed in the new manifest's
`chunks_changed` (docs/design.md §9).
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import platform
import tempfile
import time
from importlib import metadata
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from gnp.config import Config, ConfigError
from gnp.data import store

if TYPE_CHECKING:
    from gnp.data.objects import ObjectSpec

log = logging.getLogger(__name__)

GENERATOR_VERSION = "3"
"""Bump when a change to objects, simulation or features changes what a config produces."""

DEFAULT_ROOT = Path("data")
MESH_CACHE_ENV = "GNP_MESH_CACHE"
"""The environment variable naming the folder of processed mesh files (default
`data/.mesh-cache`): what each file of a mesh collection became, by its content digest."""


def mesh_cache_dir() -> Path:
    return Path(os.environ.get(MESH_CACHE_ENV) or DEFAULT_ROOT / ".mesh-cache")


def dataset_hash(cfg: Config) -> str:
    blob = f"{cfg.data_hash()}:{GENERATOR_VERSION}".encode()
    return hashlib.sha256(blob).hexdigest()[:16]


def default_out(cfg: Config) -> Path:
    """`data/NAME-HASH`, or a finished dataset of the same hash made under another config name
    (model and evaluation variants of one experiment share its data)."""
    digest = dataset_hash(cfg)
    own = DEFAULT_ROOT / f"{cfg.name}-{digest}"
    if not (own / store.MANIFEST).is_file():
        for other in sorted(DEFAULT_ROOT.glob(f"*-{digest}")):
            if (other / store.MANIFEST).is_file():
                return other
    return own


def check_inputs(cfg: Config, out: Path) -> None:
    """Fail before any simulation: unwritable output, mesh folders without enough usable meshes.

    A mesh folder's files are loaded (or read from the mesh cache) only until the config's
    geometries are found; what was loaded is cached for the workers that label them.

    Raises `ConfigError` naming the folder and what is wrong.
    """
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=out, prefix=".write-test.")
        os.close(fd)
        os.remove(probe)
    except OSError as e:
        raise ConfigError(f"output folder {out}: not writable ({e.strerror or e})") from None
    for fam in cfg.families:
        if fam.name != "meshes":
            continue
        from gnp.objects import MeshCollection

        needed = fam.train_geometries + fam.test_geometries
        try:
            collection = MeshCollection(fam.mesh_dir, mesh_cache_dir())
            usable = collection.usable(needed)  # loads and caches these (and the rejected between)
        except OSError as e:
            raise ConfigError(f"families.meshes.mesh_dir {fam.mesh_dir}: {e}") from None
        if usable < needed:
            reasons = "; ".join(r.reason for r in collection.rejections()[:10]) or "no mesh files"
            raise ConfigError(
                f"families.meshes.mesh_dir {fam.mesh_dir}: {usable} usable meshes, "
                f"{needed} needed (train_geometries + test_geometries). Rejected: {reasons}")


def plan(cfg: Config) -> list[tuple[ObjectSpec, ...]]:
    """The chunks of a config, in a fixed order (their index names their folder)."""
    from gnp.data.chunks import make_chunks
    from gnp.data.objects import object_specs

    return make_chunks(object_specs(cfg), cfg.objects_per_chunk)


def _manifest_digests(cfg: Config, root: Path) -> list[dict[str, str]]:
    """The chunk digests the folder's manifest recorded for this dataset; [] if none."""
    try:
        manifest = read_manifest(root)
    except (store.DatasetError, OSError, ValueError):
        return []
    return manifest.get("chunk_digests", []) if manifest.get("dataset_hash") == dataset_hash(cfg) else []


def _recorded_digest(cfg: Config, root: Path, index: int) -> tuple[str, dict[str, str]] | None:
    """Where a digest of chunk `index` of this dataset was recorded, and the digest: the
    manifest's, else the chunk's own done.json (whose files may be damaged); None if neither."""
    previous = _manifest_digests(cfg, root)
    if index < len(previous):
        return str(root / store.MANIFEST), previous[index]
    done = store.done_record(root, index)
    if done is not None and "digest" in done and done.get("dataset_hash") == dataset_hash(cfg):
        return str(store.chunk_dir(root, index) / store.DONE), done["digest"]
    return None


def _warn_changed(root: Path, index: int, what: str, source: str) -> None:
    log.warning(f"{root}: chunk {index:05d} differs from what {source} recorded for it, in its "
                f"{what} (same dataset hash, other content; its files now hold the new content)")


def run_chunk(cfg: Config, root: Path, index: int, chunk: tuple[ObjectSpec, ...]) -> dict:
    """Label and write one chunk, unless it is already finished and intact; returns its summary,
    with `changed` ("labels", "geometry", "labels and geometry") if a rebuilt chunk's content
    differs from what was recorded for it (`_recorded_digest`, a warning)."""
    from gnp.data.chunks import label_chunk

    done = store.read_done(root, index)
    if done is not None:
        return done["summary"] | {"reused": True}
    recorded = _recorded_digest(cfg, root, index)
    start_wall, start_cpu = time.perf_counter(), time.process_time()
    objects, rejected = label_chunk(cfg, chunk)
    labels = int(sum(len(o.labels) for o in objects))
    summary = {
        "objects": len(objects), "labels": labels,
        "stable": int(sum(int(o.labels.sum()) for o in objects)),
        "rejected": rejected,
        "wall_s": time.perf_counter() - start_wall, "cpu_s": time.process_time() - start_cpu,
    }
    digest = store.write_chunk(root, index, objects,
                               {"summary": summary, "dataset_hash": dataset_hash(cfg)})
    if recorded is not None and (what := store.digest_difference(recorded[1], digest)):
        _warn_changed(root, index, what, recorded[0])
        summary["changed"] = what
    return summary | {"reused": False}


def _versions() -> dict[str, str]:
    names = ["gnp", "numpy", "pandas", "pybullet", "trimesh", "torch", "prefect", "mlflow"]
    out = {"python": platform.python_version()}
    for name in names:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            continue
    return out


def summarise(objects: pd.DataFrame, grasps: pd.DataFrame) -> dict:
    """Objects, grasps and stable fraction per split and family."""
    merged = grasps.merge(objects[["object_id", "split", "family"]], on="object_id")
    out = {}
    for (split, family), g in merged.groupby(["split", "family"]):
        out[f"{split}/{family}"] = {
            "objects": int(g["object_id"].nunique()), "grasps": len(g),
            "stable_fraction": float(g["label"].mean()),
        }
    return out


def _changed_chunks(cfg: Config, root: Path, summaries: list[dict],
                    digests: list[dict[str, str]]) -> dict[str, str]:
    """The chunks whose content differs from what the folder's manifest recorded for them (or,
    without one, from what `run_chunk` found), by index: what differs. Warns of each difference
    that `run_chunk` did not report."""
    previous = _manifest_digests(cfg, root)
    changed = {}
    for index, (summary, digest) in enumerate(zip(summaries, digests, strict=True)):
        what = (store.digest_difference(previous[index], digest) if index < len(previous)
                else summary.get("changed"))
        if what:
            changed[f"{index:05d}"] = what
            if what != summary.get("changed"):
                _warn_changed(root, index, what, str(root / store.MANIFEST))
    return changed


def finish(cfg: Config, root: Path, summaries: list[dict], wall_s: float) -> dict:
    """Consolidate the chunks, compare their content with the digests recorded for them
    (`_changed_chunks`), write the manifest last; returns it."""
    checksums, digests = store.consolidate(root, len(summaries))
    changed = _changed_chunks(cfg, root, summaries, digests)
    objects = pd.read_parquet(root / store.OBJECTS)
    grasps = pd.read_parquet(root / store.GRASPS)
    computed = [s for s in summaries if not s["reused"]]
    labels_computed = sum(s["labels"] for s in computed)
    cpu = sum(s["cpu_s"] for s in computed)
    manifest = {
        "dataset_hash": dataset_hash(cfg),
        "config_hash": cfg.hash(),
        "generator_version": GENERATOR_VERSION,
        "config": cfg.model_dump(mode="json"),
        "counts": {"objects": len(objects), "grasps": len(grasps),
                   "stable_fraction": float(grasps["label"].mean()) if len(grasps) else 0.0},
        "splits": summarise(objects, grasps),
        "rejected": {k: v for s in summaries for k, v in s["rejected"].items()},
        "chunks": len(summaries),
        "chunks_reused": len(summaries) - len(computed),
        "wall_s": wall_s,
        "labels_per_s": labels_computed / wall_s if computed and wall_s > 0 else None,
        "labels_per_cpu_s": labels_computed / cpu if cpu > 0 else None,
        "checksums": checksums,
        "digest": store.combined_digest(digests),
        "chunk_digests": digests,
        "chunks_changed": changed,
        "versions": _versions(),
        "arrays": {"object_clouds": list(np.load(root / store.OBJECT_CLOUDS, mmap_mode="r").shape),
                   "local_clouds": list(np.load(root / store.LOCAL_CLOUDS, mmap_mode="r").shape)},
    }
    store.write_json(root / store.MANIFEST, manifest)
    return manifest


def finished(cfg: Config, root: Path) -> dict | None:
    """The manifest of `root` if it holds this config's finished, intact dataset, else None: a
    file that no longer matches its manifest's checksum is a warning, and the dataset is rebuilt
    from its chunks, each compared with its recorded digest (`finish`)."""
    try:
        manifest = read_manifest(root)
    except store.DatasetError:
        return None
    if manifest.get("dataset_hash") != dataset_hash(cfg):
        return None
    for name, digest in manifest.get("checksums", {}).items():
        if not (root / name).is_file() or store.sha256(root / name) != digest:
            log.warning(f"{root / name}: missing or not the file its {store.MANIFEST} recorded "
                        "(checksum); the dataset is rebuilt from its chunks")
            return None
    return manifest


def read_manifest(root: Path) -> dict:
    """The manifest of a finished dataset; `DatasetError` if there is none."""
    try:
        return json.loads((root / store.MANIFEST).read_text())
    except FileNotFoundError:
        raise store.DatasetError(f"{root}: no {store.MANIFEST} (not a finished dataset)") from None
