"""MLflow conventions (SPEC §8): one experiment per config, runs tagged `gnp.stage`.

The store defaults to a local SQLite file (`sqlite:///mlflow.db`); `MLFLOW_TRACKING_URI` or an
explicit `tracking_uri` selects another store or a tracking server (`mlflow server`).

Several processes may write to one store at once (concurrent sweeps): a new SQLite file gets its
tables under a file lock (MLflow's schema migrations race otherwise and a process fails), and
experiments are created race-free (`experiment_id`).
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import mlflow
from filelock import FileLock
from mlflow.exceptions import MlflowException

from gnp.config import Config

DEFAULT_TRACKING_URI = "sqlite:///mlflow.db"
_READY: set[str] = set()
"""SQLite files whose tables this process has checked."""


def tracking_uri(uri: str | None = None) -> str:
    """The store to use (argument, `MLFLOW_TRACKING_URI`, or the default), ready for writing."""
    uri = uri or os.environ.get("MLFLOW_TRACKING_URI") or DEFAULT_TRACKING_URI
    _prepare_sqlite(uri)
    return uri


def _prepare_sqlite(uri: str) -> None:
    """Create a SQLite store's tables while holding `<file>.lock`, once per process and file."""
    if not uri.startswith("sqlite:///"):
        return
    path = Path(uri.removeprefix("sqlite:///").split("?", 1)[0]).resolve()
    if str(path) in _READY:
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    with FileLock(f"{path}.lock"):
        mlflow.MlflowClient(uri).search_experiments(max_results=1)
    _READY.add(str(path))


def experiment_id(client: mlflow.MlflowClient, name: str) -> str:
    """The id of experiment `name`, created if missing, also when another process creates it
    at the same moment (MLflow's `set_experiment` then leaves the previous one active)."""
    found = client.get_experiment_by_name(name)
    if found is not None:
        return found.experiment_id
    try:
        return client.create_experiment(name)
    except MlflowException as e:
        if e.error_code != "RESOURCE_ALREADY_EXISTS":
            raise
    return client.get_experiment_by_name(name).experiment_id


def flatten(data: dict, prefix: str = "") -> dict[str, str]:
    """Nested config → flat `a.b.c` params (MLflow params are strings of ≤ 6000 chars)."""
    out: dict[str, str] = {}
    for key, value in data.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out |= flatten(value, f"{name}.")
        elif isinstance(value, (list, tuple)) and value and all(isinstance(v, dict) for v in value):
            for i, item in enumerate(value):
                out |= flatten(item, f"{name}.{item.get('name', i)}.")
        else:
            out[name] = str(value)[:6000]
    return out


@contextmanager
def start_run(cfg: Config, stage: str, run_name: str, uri: str | None = None,
              tags: dict[str, str] | None = None, nested: bool = False) -> Iterator[mlflow.ActiveRun]:
    """An MLflow run in the config's experiment, tagged with its stage and config hash."""
    uri = tracking_uri(uri)
    mlflow.set_tracking_uri(uri)
    experiment = experiment_id(mlflow.MlflowClient(uri), cfg.name)
    all_tags = {"gnp.stage": stage, "gnp.config_hash": cfg.hash()} | (tags or {})
    with mlflow.start_run(experiment_id=experiment, run_name=run_name, tags=all_tags,
                          nested=nested) as run:
        yield run
