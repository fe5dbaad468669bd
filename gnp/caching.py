"""Prefect cache policies of gnp's units of work (docs/design.md §11).

A finished chunk, training, sweep point (and the other reusable units of a sweep) comes back
from Prefect as a Cached task run: its cache key is the path of a result record in a `.prefect/`
folder beside the unit's own data (the dataset, the training's or the sweep's folder), named
after the unit and a digest of the config hash and the unit's identity. Deleting the data
deletes the cache with it. Prefect only finds the record; whether the unit is still intact is
decided by the unit's own check (the chunk's checksums, the training's finished MLflow run and
registered version, the point's records), and a record whose unit fails it is removed before
Prefect looks, so that the task runs and repairs the unit.
"""

from __future__ import annotations

import hashlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from prefect.cache_policies import CachePolicy

RESULTS = "results"
"""Name of the folder that holds a unit's result records, under `.prefect/` in its own folder."""
RESULT_STORAGE = Path(Path.cwd().anchor)
"""Where the records are written (Prefect makes a local file system of a path): their keys are
absolute paths, so the storage is the filesystem's root and each record lands in its unit's
folder."""


def record_path(folder: Path, unit: str, *identity: object) -> Path:
    """The result record of `unit` (a readable name) in `folder`, keyed by a digest of
    `identity` (config or dataset hash, store, ...)."""
    digest = hashlib.sha256(":".join(map(str, identity)).encode()).hexdigest()[:16]
    return Path(folder).resolve() / ".prefect" / RESULTS / f"{unit}-{digest}.json"


@dataclass
class UnitCache(CachePolicy):
    """A cache policy whose key is a unit's result record (`locate`), trusted only while the
    unit passes its integrity check (`intact`); both take the task's parameters."""

    locate: Callable[..., Path] | None = None
    intact: Callable[..., bool] | None = None

    def compute_key(self, task_ctx: Any, inputs: dict[str, Any], flow_parameters: dict[str, Any],
                    **kwargs: Any) -> str | None:
        record = self.locate(**inputs)
        if record.is_file() and not self.intact(**inputs):
            record.unlink(missing_ok=True)  # stale: the unit is gone or damaged
        return str(record)


def cached(locate: Callable[..., Path], intact: Callable[..., bool]) -> dict[str, Any]:
    """The `@task` options that make a task's unit of work reusable through Prefect's cache."""
    return {"cache_policy": UnitCache(locate=locate, intact=intact), "persist_result": True,
            "result_storage": RESULT_STORAGE}


def was_cached(future: Any) -> bool:
    """Whether a finished task future's run was answered from the cache."""
    return future.state.name == "Cached"
