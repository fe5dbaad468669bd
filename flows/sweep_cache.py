"""The cache policies of the sweep's tasks (`gnp.caching`): each unit's result record lives in
the sweep folder, keyed by the config hash (or the sweep ID) and the unit, and is trusted only
while the unit's files are there (a point's records, a table) or, for the parent run, while the
tracking store still holds the run."""

from __future__ import annotations

from pathlib import Path

from gnp import tracking
from gnp.caching import cached, record_path
from gnp.config import Config
from gnp.evaluation.front import BENCH_FILE
from gnp.evaluation.names import Point
from gnp.evaluation.sweep import DEMO_FILE, PARENT_FILE, WHOLE, Shard, SweepStore, references_name
from gnp.models.registry import FamilyModels


def _point_record(cfg: Config, sweep_root: Path, family: str, point: Point, models: FamilyModels,
                  shard: Shard = WHOLE, **_: object) -> Path:
    return record_path(sweep_root, f"point-{family}--{point.key}-{shard[0]}of{shard[1]}",
                       cfg.hash(), models.digest, family, point, shard)


def _point_intact(sweep_root: Path, family: str, point: Point, shard: Shard = WHOLE, **_: object) -> bool:
    return SweepStore(sweep_root).done(family, point, shard)


def _merge_record(sweep_root: Path, family: str, point: Point, n: int, **_: object) -> Path:
    return record_path(sweep_root, f"merge-{family}--{point.key}", Path(sweep_root).resolve().name,
                       family, point, n)


def _merge_intact(sweep_root: Path, family: str, point: Point, **_: object) -> bool:
    return SweepStore(sweep_root).done(family, point)


def _references_record(cfg: Config, sweep_root: Path, family: str, models: FamilyModels,
                       **_: object) -> Path:
    return record_path(sweep_root, f"references-{family}", cfg.hash(), models.digest, family)


def _references_intact(sweep_root: Path, family: str, **_: object) -> bool:
    return (Path(sweep_root) / references_name(family)).is_file()


def _demo_record(cfg: Config, sweep_root: Path, models: FamilyModels, **_: object) -> Path:
    return record_path(sweep_root, "fig10-demo", cfg.hash(), models.digest)


def _demo_intact(sweep_root: Path, **_: object) -> bool:
    return (Path(sweep_root) / DEMO_FILE).is_file()


def _bench_record(cfg: Config, sweep_root: Path, models: dict[str, FamilyModels], **_: object) -> Path:
    return record_path(sweep_root, "bench-front", cfg.hash(), *(m.digest for _, m in sorted(models.items())))


def _bench_intact(sweep_root: Path, **_: object) -> bool:
    return (Path(sweep_root) / BENCH_FILE).is_file()


def _parent_record(sweep_root: Path, sid: str, tracking_uri: str | None = None, **_: object) -> Path:
    return record_path(sweep_root, "sweep-run", sid, tracking.tracking_uri(tracking_uri))


def _parent_intact(sweep_root: Path, tracking_uri: str | None = None, **_: object) -> bool:
    """The parent run the sweep folder names is still in the tracking store."""
    import mlflow
    from mlflow.exceptions import MlflowException

    try:
        run_id = (Path(sweep_root) / PARENT_FILE).read_text().strip()
        run = mlflow.MlflowClient(tracking.tracking_uri(tracking_uri)).get_run(run_id)
    except (OSError, MlflowException):
        return False
    return run.info.lifecycle_stage == "active"


POINT = cached(_point_record, _point_intact)
MERGE = cached(_merge_record, _merge_intact)
REFERENCES = cached(_references_record, _references_intact)
DEMO = cached(_demo_record, _demo_intact)
BENCH = cached(_bench_record, _bench_intact)
PARENT = cached(_parent_record, _parent_intact)
