"""Flow: generate a dataset — check inputs, label chunks on a process pool, consolidate, track.

Chunks run as Prefect tasks on the config's task runner (`gnp.runtime.task_runner`: a process
pool or a Dask cluster; PyBullet holds the GIL), each retried on failure. A chunk that is
already on disk and intact is reused through Prefect's cache (`gnp.caching`: a Cached task
run), so a rerun of a killed run resumes where it stopped; a finished dataset (its manifest's
checksums) is returned as a whole, without a task per chunk.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import TYPE_CHECKING

from prefect import flow, get_run_logger, task
from prefect.futures import as_completed

from gnp.caching import cached, record_path, was_cached
from gnp.config import Config
from gnp.data import generate as gen
from gnp.data import store
from gnp.runtime import task_runner

if TYPE_CHECKING:
    from gnp.data.objects import ObjectSpec


def _chunk_record(cfg: Config, root: Path, index: int, **_: object) -> Path:
    return record_path(root, f"chunk-{index:05d}", gen.dataset_hash(cfg), index)


def _chunk_intact(cfg: Config, root: Path, index: int, **_: object) -> bool:
    done = store.read_done(root, index)  # its files' checksums
    return done is not None and done.get("dataset_hash") == gen.dataset_hash(cfg)


@task(retries=2, retry_delay_seconds=1, name="label-chunk", task_run_name="chunk-{index:05d}",
      **cached(_chunk_record, _chunk_intact))
def label_chunk_task(cfg: Config, root: Path, index: int, chunk: tuple[ObjectSpec, ...]) -> dict:
    return gen.run_chunk(cfg, root, index, chunk)


def _dataset_run_record(cfg: Config, root: Path, manifest: dict, tracking_uri: str | None,
                        **_: object) -> Path:
    from gnp import tracking

    return record_path(root, "dataset-run", manifest["dataset_hash"], tracking.tracking_uri(tracking_uri))


def _dataset_run_intact(cfg: Config, root: Path, manifest: dict, tracking_uri: str | None,
                        **_: object) -> bool:
    return _finished_dataset_run(cfg, manifest, tracking_uri) is not None


def _finished_dataset_run(cfg: Config, manifest: dict, tracking_uri: str | None) -> str | None:
    """The id of this experiment's finished `dataset` run of the manifest's hash, if any."""
    import mlflow

    from gnp import tracking

    client = mlflow.MlflowClient(tracking.tracking_uri(tracking_uri))
    experiment = tracking.experiment_id(client, cfg.name)
    found = client.search_runs([experiment], "tags.`gnp.stage` = 'dataset' and "
                               f"tags.`gnp.dataset_hash` = '{manifest['dataset_hash']}' and "
                               "attributes.status = 'FINISHED'", max_results=1)
    return found[0].info.run_id if found else None


@task(name="track-dataset", task_run_name="track-{manifest[dataset_hash]}",
      **cached(_dataset_run_record, _dataset_run_intact))
def track_dataset(cfg: Config, root: Path, manifest: dict, tracking_uri: str | None) -> str:
    """Log the dataset as an MLflow run (stage `dataset`) unless this experiment has one for its
    hash already; returns the run id.

    MLflow is imported here, not with the module: every task-runner worker imports this module
    to run `label_chunk_task`, and MLflow's import (about 2 s) would delay each one's first chunk.
    """
    import mlflow

    from gnp import tracking

    uri = tracking.tracking_uri(tracking_uri)
    if (found := _finished_dataset_run(cfg, manifest, uri)) is not None:
        return found
    with tracking.start_run(cfg, "dataset", f"dataset-{manifest['dataset_hash']}", uri,
                   tags={"gnp.dataset_hash": manifest["dataset_hash"],
                         "gnp.dataset_path": str(root.resolve())}) as run:
        mlflow.log_params(tracking.flatten(manifest["config"]))
        metrics = {"objects": manifest["counts"]["objects"], "grasps": manifest["counts"]["grasps"],
                   "stable_fraction": manifest["counts"]["stable_fraction"],
                   "rejected": len(manifest["rejected"]), "wall_s": manifest["wall_s"]}
        for key, split in manifest["splits"].items():
            for name, value in split.items():
                metrics[f"{key.replace('/', '.')}.{name}"] = value
        if manifest["labels_per_s"]:
            metrics["labels_per_s"] = manifest["labels_per_s"]
        mlflow.log_metrics(metrics)
        mlflow.log_artifact(str(root / store.MANIFEST))
        tracking.log_dataset(mlflow.MlflowClient(uri), run.info.run_id, root, "objects")
        return run.info.run_id


@flow(name="generate")
def generate_flow(cfg: Config, out: Path | None = None, tracking_uri: str | None = None) -> Path:
    """Generate (or reuse) the dataset of `cfg`; returns its folder."""
    logger = get_run_logger()
    root = Path(out) if out is not None else gen.default_out(cfg)
    gen.check_inputs(cfg, root)
    manifest = gen.finished(cfg, root)
    if manifest is None:
        chunks = gen.plan(cfg)
        n_objects = sum(len(c) for c in chunks)
        logger.info(f"{cfg.name}: {n_objects} objects in {len(chunks)} chunks -> {root}")
        start = time.perf_counter()
        futures = {label_chunk_task.submit(cfg, root, i, c): i for i, c in enumerate(chunks)}
        summaries: dict[int, dict] = {}
        done_objects = 0
        for fut in as_completed(list(futures)):
            s = fut.result() | ({"reused": True} if was_cached(fut) else {})
            summaries[futures[fut]] = s
            done_objects += s["objects"] + len(s["rejected"])
            rate = "reused" if s["reused"] else f"{s['labels'] / max(s['wall_s'], 1e-9):.1f} labels/s"
            logger.info(f"chunks {len(summaries)}/{len(chunks)}, objects {done_objects}/{n_objects} ({rate})")
        manifest = gen.finish(cfg, root, [summaries[i] for i in range(len(chunks))],
                              time.perf_counter() - start)
    else:
        logger.info(f"{cfg.name}: dataset {manifest['dataset_hash']} already complete in {root}")
    run_id = track_dataset(cfg, root, manifest, tracking_uri)
    logger.info(_report(manifest, root, run_id))
    return root


def generate(cfg: Config, out: Path | None = None, workers: int | None = None,
             tracking_uri: str | None = None) -> Path:
    """Run the generate flow on the config's runner, with `workers` processes if given."""
    runner = task_runner(cfg.runner, workers)
    return generate_flow.with_options(task_runner=runner)(cfg, out, tracking_uri)


def _report(manifest: dict, root: Path, run_id: str) -> str:
    lines = [f"dataset {manifest['dataset_hash']} in {root}  (MLflow run {run_id})",
             f"  {manifest['counts']['objects']} objects, {manifest['counts']['grasps']} grasps, "
             f"stable {manifest['counts']['stable_fraction']:.1%}, wall {manifest['wall_s']:.1f} s"
             + (f", {manifest['labels_per_s']:.1f} labels/s" if manifest["labels_per_s"] else "")]
    for key, s in manifest["splits"].items():
        lines.append(f"  {key:28s} {s['objects']:6d} objects {s['grasps']:8d} grasps "
                     f"stable {s['stable_fraction']:.1%}")
    for object_id, reason in manifest["rejected"].items():
        lines.append(f"  rejected {object_id}: {reason}")
    return "\n".join(lines)
