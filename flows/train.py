"""Flow: train the GNP and the particle-filter observation model of each family on a dataset.

One task per (family, kind), run one after the other (each training already uses every core),
the observation model first: a GNP trained on synthetic objects is labelled by it.
A rerun resumes each training from its last checkpoint (`gnp.models.training.train`).
"""

from __future__ import annotations

from pathlib import Path

from prefect import flow, get_run_logger, task

from gnp.config import Config
from gnp.models import training
from gnp.models.identity import KINDS, Kind
from gnp.models.training import TrainResult


@task(name="train-model", task_run_name="train-{family}-{kind}")
def train_task(cfg: Config, dataset_root: Path, family: str, kind: Kind,
               tracking_uri: str | None) -> TrainResult:
    return training.train(cfg, dataset_root, kind, tracking_uri=tracking_uri, family=family)


@flow(name="train")
def train_flow(cfg: Config, dataset_root: Path,
               tracking_uri: str | None = None) -> list[TrainResult]:
    """Train both models for every family of `cfg` on the dataset in `dataset_root`."""
    results = [train_task(cfg, Path(dataset_root), fam.name, kind, tracking_uri)
               for fam in cfg.families for kind in KINDS]
    get_run_logger().info(training.summary(results))
    return results


def train(cfg: Config, dataset_root: Path, tracking_uri: str | None = None) -> list[TrainResult]:
    """Run the train flow (a Prefect server must be reachable, see `gnp.runtime.prefect_server`)."""
    return train_flow(cfg, dataset_root, tracking_uri)
