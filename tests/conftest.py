"""Shared fixtures: one Prefect test server per session, a fresh MLflow SQLite store per test."""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest

from gnp.runtime import configure_environment

configure_environment(Path(tempfile.mkdtemp(prefix="gnp-prefect-home-")))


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
