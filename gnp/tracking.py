"""MLflow conventions (SPEC §8): one experiment per config, runs tagged `gnp.stage`.

The store defaults to a local SQLite file (`sqlite:///mlflow.db`); `MLFLOW_TRACKING_URI` or an
explicit `tracking_uri` selects another store or a tracking server.
"""

from __future__ import annotations

import os
from collections.abc import Iterator
from contextlib import contextmanager

import mlflow

from gnp.config import Config

DEFAULT_TRACKING_URI = "sqlite:///mlflow.db"


def tracking_uri(uri: str | None = None) -> str:
    return uri or os.environ.get("MLFLOW_TRACKING_URI") or DEFAULT_TRACKING_URI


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
    mlflow.set_tracking_uri(tracking_uri(uri))
    mlflow.set_experiment(cfg.name)
    all_tags = {"gnp.stage": stage, "gnp.config_hash": cfg.hash()} | (tags or {})
    with mlflow.start_run(run_name=run_name, tags=all_tags, nested=nested) as run:
        yield run
