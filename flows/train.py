"""Flow: train the GNP and the particle-filter observation model of each family on a dataset.

One task per (family, kind), run one after the other (each training already uses every core),
the observation model first: a GNP trained on synthetic objects is labelled by it.
A rerun resumes each training from its last checkpoint (`gnp.training.train.train`); a
finished, registered training comes back from Prefect's cache (`gnp.caching`). The training is
imported in its task, so that a flow run (a served one is a fresh process) starts without torch.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from prefect import flow, get_run_logger, task

from gnp import tracking
from gnp.caching import cached, record_path
from gnp.config import Config
from gnp.data.generate import read_manifest
from gnp.models import train_run
from gnp.models.identity import KINDS, Kind, default_out
from gnp.models.training import TrainResult, summary


def _out(cfg: Config, dataset_root: Path, family: str, kind: Kind) -> Path:
    return default_out(cfg, read_manifest(Path(dataset_root))["dataset_hash"], family, kind)


def _train_record(cfg: Config, dataset_root: Path, family: str, kind: Kind,
                  tracking_uri: str | None, **_: object) -> Path:
    out = _out(cfg, dataset_root, family, kind)
    return record_path(out, "training", cfg.hash(), out.name, tracking.tracking_uri(tracking_uri))


def _train_intact(cfg: Config, dataset_root: Path, family: str, kind: Kind,
                  tracking_uri: str | None, **_: object) -> bool:
    """Finished, with its MLflow run and a registered version that carries its weights."""
    return train_run.finished_run(cfg, kind, family, _out(cfg, dataset_root, family, kind),
                                  tracking.tracking_uri(tracking_uri)) is not None


@task(name="train-model", task_run_name="train-{family}-{kind}", **cached(_train_record, _train_intact))
def train_task(cfg: Config, dataset_root: Path, family: str, kind: Kind,
               tracking_uri: str | None) -> TrainResult:
    from gnp.training import train as training

    return training.train(cfg, dataset_root, kind, tracking_uri=tracking_uri, family=family)


@flow(name="train")
def train_flow(cfg: Config, dataset_root: Path,
               tracking_uri: str | None = None) -> list[TrainResult]:
    """Train both models for every family of `cfg` on the dataset in `dataset_root`."""
    results = []
    for fam in cfg.families:
        for kind in KINDS:
            state = train_task(cfg, Path(dataset_root), fam.name, kind, tracking_uri, return_state=True)
            result = state.result()
            results.append(replace(result, reused=True) if state.name == "Cached" else result)
    get_run_logger().info(summary(results))
    return results


def train(cfg: Config, dataset_root: Path, tracking_uri: str | None = None) -> list[TrainResult]:
    """Run the train flow (a Prefect server must be reachable, see `gnp.runtime.prefect_server`)."""
    return train_flow(cfg, dataset_root, tracking_uri)
