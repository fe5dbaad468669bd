"""The MLflow runs of a sweep (docs/design.md §9): one `sweep` parent run, which gets figures 4–9,
the front and the tables as artifacts (the reference levels and the GNP's gap to its filters also
as metrics; `gnp.analysis.sweep_artifacts`), and one `evaluate` child run per point and planner.

Each function finds what an earlier, interrupted sweep already logged and adds only the rest, so a
resumed sweep logs every run once; `flows/sweep.py` runs them as Prefect tasks.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import mlflow
import pandas as pd
from filelock import FileLock
from mlflow.entities import Metric, Param
from mlflow.utils.mlflow_tags import MLFLOW_PARENT_RUN_ID, MLFLOW_RUN_NAME

from gnp import tracking
from gnp.atomic import open_atomic
from gnp.config import Config
from gnp.evaluation.beliefs import belief_params
from gnp.evaluation.names import point_params
from gnp.evaluation.sweep import PARENT_FILE, SweepStore, points, run_metrics, sweep_params

if TYPE_CHECKING:
    from gnp.models.registry import FamilyModels


def parent_run(cfg: Config, sweep_root: Path, sid: str, dataset_root: Path,
               models: dict[str, FamilyModels], tracking_uri: str | None = None) -> str:
    """The sweep's parent run: found by its `gnp.sweep_id`, else created with the config's
    params, the models it evaluates (tags `gnp.models.FAMILY` and model inputs) and the dataset
    input. Found-or-created under a lock in the sweep folder, so that two sweeps started
    together with the same ID make one parent run. The evaluated versions' descriptions name
    it (`registry.note_sweep`)."""
    from gnp.models import registry

    client = mlflow.MlflowClient(tracking.tracking_uri(tracking_uri))
    experiment_id = tracking.experiment_id(client, cfg.name)
    Path(sweep_root).mkdir(parents=True, exist_ok=True)
    with FileLock(Path(sweep_root) / ".parent.lock"):
        found = client.search_runs([experiment_id], f"tags.`gnp.sweep_id` = '{sid}' and "
                                   "tags.`gnp.stage` = 'sweep'", order_by=["attributes.start_time ASC"])
        run_id = found[0].info.run_id if found else _create_parent(
            client, experiment_id, cfg, sweep_root, sid, dataset_root, models)
    registry.note_sweep(models, experiment_id, run_id, sid, tracking_uri)
    return run_id


def _create_parent(client: mlflow.MlflowClient, experiment_id: str, cfg: Config, sweep_root: Path,
                   sid: str, dataset_root: Path, models: dict[str, FamilyModels]) -> str:
    tags = {"gnp.stage": "sweep", "gnp.sweep_id": sid, MLFLOW_RUN_NAME: f"sweep-{sid}",
            **tracking.lineage_tags(cfg)}
    tags |= {f"gnp.models.{fam}": m.label for fam, m in models.items()}
    run = client.create_run(experiment_id, tags=tags)
    run_id = run.info.run_id
    client.log_batch(run_id, params=[Param(k, v) for k, v in sweep_params(cfg).items()])
    tracking.log_dataset(client, run_id, dataset_root, "evaluation")
    tracking.log_models(client, run_id, [i for m in models.values()
                                         for i in (m.gnp_model_id, m.observation_model_id)])
    with open_atomic(Path(sweep_root) / PARENT_FILE) as f:
        f.write(run_id)
    return run_id


def log_in_batches(client: mlflow.MlflowClient, run_id: str, metrics: list[Metric],
                   params: list[Param] | None = None) -> None:
    """Log `metrics` (and `params`, with the first batch) in batches of 900, under the 1,000
    entries MLflow takes in one `log_batch`."""
    for i in range(0, max(len(metrics), 1), 900):
        client.log_batch(run_id, metrics=metrics[i:i + 900], params=(params or []) if i == 0 else [])


def _ms(seconds: float) -> int:
    return int(round(seconds * 1000))


def log_points(cfg: Config, sweep_root: Path, parent: str, dataset_root: Path,
               models: dict[str, FamilyModels], metrics: pd.DataFrame,
               tracking_uri: str | None = None) -> list[str]:
    """One `evaluate` child run of `parent` per point and planner not logged yet: params, step
    metrics, per-object records, the dataset and the evaluated model version as inputs, and the
    start and end of the point's evaluation. Returns the ids of the runs it made."""
    client = mlflow.MlflowClient(tracking.tracking_uri(tracking_uri))
    experiment_id = client.get_run(parent).info.experiment_id
    store = SweepStore(sweep_root)
    logged = {r.data.tags.get("gnp.point_run") for r in client.search_runs(
        [experiment_id], f"tags.`{MLFLOW_PARENT_RUN_ID}` = '{parent}'", max_results=10_000)}
    made = []
    for family in models:
        fm = models[family]
        for point in points(cfg):
            times = store.times(family, point)
            for planner in cfg.evaluation.planners:
                name = f"{family}-{point.key}-{planner}"
                if name in logged:
                    continue
                gnp = point.belief == "gnp"
                tags = {MLFLOW_PARENT_RUN_ID: parent, "gnp.stage": "evaluate", "gnp.point_run": name,
                        MLFLOW_RUN_NAME: name, "gnp.model": fm.gnp if gnp else fm.observation,
                        "gnp.gnp_model": fm.gnp, "gnp.observation_model": fm.observation,
                        **tracking.lineage_tags(cfg)}
                run = client.create_run(experiment_id, start_time=None if times is None else _ms(times[0]),
                                        tags=tags)
                run_id = run.info.run_id
                batch = [Metric(m, value, 0 if times is None else _ms(times[1]), step)
                         for m, value, step in run_metrics(metrics, family, point.key, planner)]
                spec = belief_params(cfg.evaluation, point.importance_samples) if gnp else {}
                params = [Param(k, v) for k, v in (point_params(family, point, planner) | spec).items()]
                log_in_batches(client, run_id, batch, params)
                tracking.log_dataset(client, run_id, dataset_root, "evaluation")
                tracking.log_models(client, run_id, [fm.gnp_model_id if gnp else fm.observation_model_id])
                client.log_artifact(run_id, str(store.path(family, point)), "per_object")
                client.set_terminated(run_id, end_time=None if times is None else _ms(times[1]))
                made.append(run_id)
    return made
