"""Flow: the whole experiment — generate → train (GNP + observation model) → sweep → figures.

Each stage is its own flow (a subflow here) and reuses what already exists for the same config:
the dataset by its hash, trainings by their checkpoints and registered versions, sweep points by
their records. The sweep loads the models from the MLflow registry. The tracking store is
checked first, so that an unreachable one fails before any simulation.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import mlflow
from prefect import flow

from flows.generate import generate_flow
from flows.sweep import sweep_flow
from flows.train import train_flow
from gnp.config import Config, resolve_config
from gnp.data.store import sha256
from gnp.models import registry
from gnp.models.registry import FamilyModels
from gnp.models.training import TrainResult
from gnp.runtime import task_runner
from gnp.tracking import check_reachable


def registered(results: list[TrainResult]) -> dict[str, FamilyModels]:
    """Each family's registered GNP and observation model (the versions its trainings made or
    reused), which the sweep loads from the registry."""
    out = {}
    for family in dict.fromkeys(r.family for r in results):
        by_kind = {r.kind: r for r in results if r.family == family}
        uri = by_kind["gnp"].tracking_uri
        client = mlflow.MlflowClient(uri)
        gnp, obs = (client.get_model_version(by_kind[k].registered_name, by_kind[k].version)
                    for k in ("gnp", "observation"))
        pair = registry.pair(gnp, obs, uri)
        out[family] = replace(pair, bundle_sha256=_bundle_digest(by_kind))
    return out


def _bundle_digest(by_kind: dict[str, TrainResult]) -> str | None:
    """The digest of `runs/NAME-KEY/FAMILY-models.pt`, the bundle earlier versions of gnp wrote
    after each training, if it was written from these checkpoints (newer than both)."""
    gnp, obs = by_kind["gnp"], by_kind["observation"]
    path = gnp.checkpoint.parent.parent.parent / f"{gnp.family}-models.pt"
    try:
        newest = max(gnp.checkpoint.stat().st_mtime, obs.checkpoint.stat().st_mtime)
        if path.stat().st_mtime < newest:
            return None
    except OSError:
        return None
    return sha256(path)


@flow(name="pipeline")
def pipeline_flow(config: str | dict[str, Any] = "configs/smoke.yaml",
                  overrides: dict[str, Any] | None = None, tracking_uri: str | None = None,
                  workers: int | None = None) -> dict:
    """Run every stage of a config (a YAML path, relative to the folder the flow runs in, or
    the config's mapping) with `overrides` (`gnp.config.resolve_config`); returns where the
    dataset, models and sweep results are. The `pipeline/gnp` deployment of `gnp serve`."""
    cfg = resolve_config(config, overrides)
    uri = check_reachable(tracking_uri)  # an unreachable store fails here, before any simulation
    dataset = generate_flow.with_options(task_runner=task_runner(cfg.runner, workers))(
        cfg, None, tracking_uri)
    trained = train_flow(cfg, dataset, tracking_uri)
    models = registered(trained)
    result = sweep_flow.with_options(task_runner=task_runner(cfg.runner, workers))(
        cfg, dataset, models, None, tracking_uri, workers)
    report = {"dataset": str(dataset), "models": {k: v.gnp for k, v in models.items()},
              "observation_models": {k: v.observation for k, v in models.items()},
              "sweep": result["sweep_root"], "figures": result["figures"],
              "tracking_uri": uri, "experiment": cfg.name, "sweep_run_id": result["parent_run_id"]}
    return report


def pipeline(cfg: Config, tracking_uri: str | None = None, workers: int | None = None) -> dict:
    """Run the pipeline flow on `cfg` (passed as its mapping, which the flow run shows)."""
    return pipeline_flow(cfg.model_dump(mode="json"), None, tracking_uri, workers)
