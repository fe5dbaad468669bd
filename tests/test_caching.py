"""Reuse through Prefect's cache (`gnp.caching`): a finished unit comes back as a Cached task run
whose record sits beside the unit's data, and the unit's own check, not the record, decides
whether it is still intact. No private Prefect API is imported anywhere in gnp."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest
from prefect import flow, task

from gnp.caching import cached, record_path

ROOT = Path(__file__).resolve().parents[1]


def _unit_record(folder: Path, **_: object) -> Path:
    return record_path(folder, "toy", "config-hash", "unit-1")


def _unit_intact(folder: Path, **_: object) -> bool:
    return (Path(folder) / "unit.txt").read_text() == "done" if (Path(folder) / "unit.txt").is_file() else False


@task(name="toy-unit", **cached(_unit_record, _unit_intact))
def toy_unit(folder: Path) -> str:
    (Path(folder) / "unit.txt").write_text("done")
    return "made"


@flow
def toy_flow(folder: Path) -> str:
    return toy_unit(folder, return_state=True).name


def test_a_finished_unit_is_cached_until_its_check_fails(prefect_harness, tmp_path):
    assert toy_flow(tmp_path) == "Completed"
    record = _unit_record(tmp_path)
    assert record.is_file() and record.parent == tmp_path.resolve() / ".prefect" / "results"
    assert toy_flow(tmp_path) == "Cached"
    (tmp_path / "unit.txt").write_text("damaged")  # the record stays, the unit fails its check
    assert toy_flow(tmp_path) == "Completed"  # run again, and repaired
    assert (tmp_path / "unit.txt").read_text() == "done"
    assert toy_flow(tmp_path) == "Cached"
    shutil.rmtree(tmp_path / ".prefect")  # no record: the task runs (and writes one)
    assert toy_flow(tmp_path) == "Completed"


def test_resumed_dataset_reuses_its_chunks_as_cached_runs(prefect_harness, tiny_pipeline, tmp_path):
    """The tiny pipeline's dataset without its manifest (a run killed before consolidation):
    every chunk comes back Cached and counts as reused; a chunk whose file no longer matches
    its checksum is labelled again, the same as before."""
    import pandas as pd

    from flows.generate import generate
    from gnp.data import generate as gen
    from gnp.data import store

    source = tiny_pipeline.work / tiny_pipeline.report["dataset"]
    root = tmp_path / source.name
    shutil.copytree(source, root)
    before = pd.read_parquet(root / store.GRASPS)
    (root / store.MANIFEST).unlink()
    uri = f"sqlite:///{tmp_path / 'mlflow.db'}"
    manifest = gen.read_manifest(generate(tiny_pipeline.config, out=root, tracking_uri=uri))
    assert manifest["chunks_reused"] == manifest["chunks"] == 2
    damaged = store.chunk_dir(root, 1) / store.GRASPS
    damaged.write_bytes(damaged.read_bytes()[:-8])
    (root / store.MANIFEST).unlink()
    manifest = gen.read_manifest(generate(tiny_pipeline.config, out=root, tracking_uri=uri))
    assert manifest["chunks_reused"] == 1
    pd.testing.assert_frame_equal(pd.read_parquet(root / store.GRASPS), before)


PRIVATE = re.compile(r"^\s*(?:from\s+prefect[\w.]*\s+import\s+.*\b_\w+|from\s+prefect(?:\.\w+)*\._\w+"
                     r"|import\s+prefect(?:\.\w+)*\._\w+)|SubprocessASGIServer", re.MULTILINE)


@pytest.mark.parametrize("folder", ["gnp", "flows"])
def test_no_private_prefect_api_is_used(folder):
    """The temporary server is `prefect server start`, the pool Prefect's public
    ProcessPoolTaskRunner: nothing of Prefect's private modules or names, which may change in
    any release."""
    found = [f"{path.relative_to(ROOT)}: {m.group(0).strip()}" for path in sorted((ROOT / folder).rglob("*.py"))
             for m in PRIVATE.finditer(path.read_text(encoding="utf-8"))]
    assert not found
