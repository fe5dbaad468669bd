"""The MLflow run of a training and the registered version it makes (docs/design.md §9).

Each training is one run `train-FAMILY-KIND` in the config's experiment, tagged `gnp.stage=train`.
A resumed training continues its run while the parameters are the same (MLflow params are
write-once); a run left RUNNING by a killed process is closed; a finished training whose run and
registered version exist is found again, so that a rerun logs and registers nothing (an
observation model also by another config of the same training key). Lightning and
the models are imported where a run is logged, so that finding a finished training loads neither.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import TYPE_CHECKING

import mlflow
from mlflow.entities import Run
from mlflow.entities.model_registry import ModelVersion
from mlflow.exceptions import MlflowException

from gnp import tracking
from gnp.config import Config
from gnp.models import registry
from gnp.models.identity import FINISHED_FILE, RUN_ID_FILE, Kind, train_key

if TYPE_CHECKING:
    from lightning.pytorch.loggers import MLFlowLogger

    from gnp.models.gnp import GNP, Batch, ObservationModel

log = logging.getLogger(__name__)


def _params(cfg: Config) -> dict[str, str]:
    return tracking.flatten(cfg.model_dump(mode="json"))


def _recorded_run(client: mlflow.MlflowClient, out: Path) -> Run | None:
    """The run whose id `out` records, if it exists."""
    try:
        return client.get_run((out / RUN_ID_FILE).read_text().strip())
    except (OSError, MlflowException):
        return None


def _dataset_run(client: mlflow.MlflowClient, dataset_hash: str) -> str | None:
    """The newest MLflow run of stage `dataset` tagged with this dataset hash, if any."""
    ids = [e.experiment_id for e in client.search_experiments()]
    runs = client.search_runs(
        ids, f"tags.`gnp.stage` = 'dataset' and tags.`gnp.dataset_hash` = '{dataset_hash}'",
        max_results=1, order_by=["attributes.start_time DESC"])
    return runs[0].info.run_id if runs else None


def _close_stale_run(client: mlflow.MlflowClient, out: Path) -> None:
    """Mark the run recorded in `out` KILLED if it is still RUNNING: its process died (killed
    before its first checkpoint, or its run is not continued) and could not end it."""
    run = _recorded_run(client, out)
    if run is not None and run.info.status == "RUNNING":
        log.warning("MLflow run %s of %s was left RUNNING by a killed training: marked KILLED",
                    run.info.run_id, out)
        client.set_terminated(run.info.run_id, "KILLED")


def run_logger(cfg: Config, kind: Kind, family: str, manifest: dict, root: Path, out: Path,
               uri: str, resuming: bool) -> tuple[MLFlowLogger, bool]:
    """The MLflow logger of this training, and whether its run is new (no run is started yet).

    A resumed training continues the run recorded in `out` unless a parameter changed; a new
    run then names the old one in `gnp.resumed_from`.
    """
    from lightning.pytorch.loggers import MLFlowLogger

    client = mlflow.MlflowClient(uri)
    params = _params(cfg)
    previous = _recorded_run(client, out) if resuming else None
    if previous is not None and all(previous.data.params.get(k, v) == v
                                    for k, v in params.items()):
        return MLFlowLogger(tracking_uri=uri, run_id=previous.info.run_id), False
    _close_stale_run(client, out)
    tags = {"gnp.stage": "train", "gnp.kind": kind, "gnp.family": family,
            **tracking.lineage_tags(cfg), "gnp.dataset_hash": manifest["dataset_hash"],
            "gnp.dataset_path": str(root.resolve()), "gnp.out_dir": str(out.resolve())}
    if (dataset_run := _dataset_run(client, manifest["dataset_hash"])) is not None:
        tags["gnp.dataset_run_id"] = dataset_run
    if previous is not None:
        tags["gnp.resumed_from"] = previous.info.run_id
    tracking.experiment_id(client, cfg.name)
    return MLFlowLogger(experiment_name=cfg.name, run_name=f"train-{family}-{kind}",
                        tracking_uri=uri, tags=tags), True


def finished_run(cfg: Config, kind: Kind, family: str, out: Path,
                 uri: str) -> tuple[Run, ModelVersion] | None:
    """The run and registered version of a finished training in `out`, if both exist, the
    version carries its weights and the run's params are `cfg`'s — or, for the observation
    model, which GNP configs of one dataset share, if the version's training key is `cfg`'s
    (the GNP's version also carries its config's belief, so another config trains its own)."""
    if not (out / FINISHED_FILE).is_file():
        return None
    client = mlflow.MlflowClient(uri)
    run = _recorded_run(client, out)
    if run is None or run.info.status != "FINISHED":
        return None
    mv = registry.find_version(client, registry.registered_name(family, kind), run.info.run_id)
    if mv is None or "gnp.weights_sha256" not in mv.tags:  # none, or one without its weights
        return None
    same_params = all(run.data.params.get(k, v) == v for k, v in _params(cfg).items())
    same_key = kind == "observation" and mv.tags.get("gnp.train_key") == train_key(
        cfg, mv.tags.get("gnp.dataset_hash", ""), kind)
    return (run, mv) if same_params or same_key else None


def record(cfg: Config, kind: Kind, family: str, dataset_hash: str, run_id: str, uri: str,
           model: GNP | ObservationModel, example_batch: Batch, evaluation: dict[str, float],
           probe: dict[str, float], best_val_bce: float, tags: dict[str, str] | None = None
           ) -> tuple[str | None, str]:
    """Log the evaluation (`eval/*`, `probe/*`, `best/val_bce`) and the model in the training's
    run, and tag its new registered version with the training's identity and `tags`; returns
    the version and the model's URI."""
    from gnp.models.export import log_model

    name = registry.registered_name(family, kind)
    mlflow.set_tracking_uri(uri)
    with mlflow.start_run(run_id=run_id):
        mlflow.log_metrics({f"eval/{k}": v for k, v in evaluation.items()}
                           | {f"probe/{k}": v for k, v in probe.items()}
                           | {"best/val_bce": best_val_bce})
        mlflow.log_dict(evaluation, "evaluation.json")
        if probe:
            mlflow.log_dict(probe, "probe.json")
        info = log_model(kind, model, example_batch, name)
    if info.registered_model_version is None:
        return None, info.model_uri
    version = str(info.registered_model_version)
    client = mlflow.MlflowClient(uri)
    registry.tag_version(client, client.get_model_version(name, version), {
        **tracking.lineage_tags(cfg), "gnp.train_key": train_key(cfg, dataset_hash, kind),
        "gnp.dataset_hash": dataset_hash, "gnp.config_name": cfg.name,
        "gnp.weights_sha256": registry.weights_digest(model), **(tags or {})}, cfg.name)
    return version, f"models:/{name}/{version}"
