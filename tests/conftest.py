"""Shared fixtures: one Prefect test server per session, a fresh MLflow SQLite store per test, and
one run of the tiny pipeline per session for the tests that read its results."""

from __future__ import annotations

import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import pytest

from gnp.config import Config
from gnp.runtime import configure_environment

configure_environment(Path(tempfile.mkdtemp(prefix="gnp-prefect-home-")))
os.environ.setdefault("GNP_MESH_CACHE", tempfile.mkdtemp(prefix="gnp-mesh-cache-"))  # not ./data


@pytest.fixture(scope="session")
def prefect_harness():
    """A temporary Prefect server; its URL is exported so task-runner workers report to it."""
    from prefect.settings import PREFECT_API_URL
    from prefect.testing.utilities import prefect_test_harness

    with prefect_test_harness(server_startup_timeout=120):
        os.environ["PREFECT_API_URL"] = PREFECT_API_URL.value()
        try:
            yield
        finally:
            del os.environ["PREFECT_API_URL"]


@pytest.fixture
def one_thread():
    """Torch on one thread: small ops on this 2-core machine run faster, and timings are per core."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture
def tracking_uri(tmp_path: Path) -> str:
    return f"sqlite:///{tmp_path / 'mlflow.db'}"


@dataclass(frozen=True)
class TinyPipeline:
    """What one run of the pipeline on the tiny config left: its folder, MLflow store and report."""

    work: Path
    tracking_uri: str
    config: Config
    report: dict


@pytest.fixture(scope="session")
def tiny_pipeline(prefect_harness, tmp_path_factory) -> TinyPipeline:
    """The whole pipeline once per session on `test_pipeline.TINY`, in a folder of its own (cwd
    during the run, so data/, runs/ and mlruns/ land there) with its own SQLite store."""
    from test_pipeline import TINY

    from flows.pipeline import pipeline

    work = tmp_path_factory.mktemp("tiny-pipeline")
    uri = f"sqlite:///{work / 'mlflow.db'}"
    cfg = Config.model_validate(TINY)
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(work)
        report = pipeline(cfg, tracking_uri=uri)
    return TinyPipeline(work, uri, cfg, report)
