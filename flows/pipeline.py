"""Flow: the whole experiment — generate → train (GNP + observation model) → sweep → figures.

Each stage is its own flow (a subflow here) and reuses what already exists for the same config:
the dataset by its hash, trainings by their checkpoints, sweep points by their records.
"""

from __future__ import annotations

from pathlib import Path

from prefect import flow, get_run_logger

from flows.generate import generate_flow
from flows.sweep import sweep_flow
from flows.train import train_flow
from gnp.config import Config
from gnp.models.bundle import save_bundle
from gnp.models.modules import GNPModule, ObservationModule
from gnp.models.training import TrainResult
from gnp.runtime import task_runner
from gnp.tracking import tracking_uri as resolve_uri


def bundles(results: list[TrainResult]) -> dict[str, Path]:
    """One model bundle per family from its best GNP and observation-model checkpoints."""
    out = {}
    for family in dict.fromkeys(r.family for r in results):
        by_kind = {r.kind: r for r in results if r.family == family}
        gnp = GNPModule.load_from_checkpoint(by_kind["gnp"].best_checkpoint, map_location="cpu").model
        obs = ObservationModule.load_from_checkpoint(by_kind["observation"].best_checkpoint,
                                                     map_location="cpu").model
        path = by_kind["gnp"].best_checkpoint.parent.parent.parent / f"{family}-models.pt"
        out[family] = save_bundle(path, gnp, obs)
    return out


@flow(name="pipeline")
def pipeline_flow(cfg: Config, tracking_uri: str | None = None, workers: int | None = None) -> dict:
    """Run every stage of `cfg`; returns where the dataset, models and sweep results are."""
    logger = get_run_logger()
    dataset = generate_flow.with_options(task_runner=task_runner(cfg.runner, workers))(
        cfg, None, tracking_uri)
    trained = train_flow(cfg, dataset, tracking_uri)
    models = bundles(trained)
    result = sweep_flow.with_options(task_runner=task_runner(cfg.runner, workers))(
        cfg, dataset, models, None, tracking_uri)
    uri = resolve_uri(tracking_uri)
    report = {"dataset": str(dataset), "models": {k: str(v) for k, v in models.items()},
              "sweep": result["sweep_root"], "figures": result["figures"],
              "tracking_uri": uri, "experiment": cfg.name, "sweep_run_id": result["parent_run_id"]}
    logger.info(
        f"pipeline {cfg.name} done.\n  dataset: {dataset}\n  models:  "
        + ", ".join(f"{k}: {v}" for k, v in models.items())
        + f"\n  sweep:   {result['sweep_root']} (figures in {result['sweep_root']}/figures)"
        + f"\n  MLflow:  experiment {cfg.name!r} in {uri}; browse with"
        + f"\n           mlflow ui --backend-store-uri {uri}")
    return report


def pipeline(cfg: Config, tracking_uri: str | None = None, workers: int | None = None) -> dict:
    return pipeline_flow(cfg, tracking_uri, workers)
