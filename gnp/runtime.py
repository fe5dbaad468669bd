"""Process-wide defaults for Prefect and MLflow, set before either is imported, and the task
runner a config asks for.

Prefect starts a temporary local server on first use and needs a writable home; MLflow's
telemetry is off. Values already in the environment win.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from prefect.task_runners import TaskRunner

    from gnp.config import RunnerConfig

DEFAULTS = {
    "PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS": "120",
    "PREFECT_SERVER_ANALYTICS_ENABLED": "false",
    "PREFECT_LOGGING_LOG_PRINTS": "true",
    "PREFECT_LOGGING_EXTRA_LOGGERS": "gnp",
    "MLFLOW_DISABLE_TELEMETRY": "true",
    "GIT_PYTHON_REFRESH": "quiet",
}


def configure_environment(home: Path | None = None) -> None:
    """Set the defaults above, a writable PREFECT_HOME (default `./.prefect`) and INFO for the
    `gnp` loggers, which Prefect then shows (PREFECT_LOGGING_EXTRA_LOGGERS)."""
    for key, value in DEFAULTS.items():
        os.environ.setdefault(key, value)
    os.environ.setdefault("PREFECT_HOME", str((home or Path.cwd() / ".prefect").resolve()))
    gnp_logger = logging.getLogger("gnp")
    if gnp_logger.level == logging.NOTSET:
        gnp_logger.setLevel(logging.INFO)


@contextmanager
def prefect_server() -> Iterator[str | None]:
    """Prefect's temporary local server, shared with worker processes.

    Without `PREFECT_API_URL`, every process would start a temporary server of its own (one
    per task-runner worker); starting one here and exporting its URL lets workers report to it.
    Yields the API URL, or None when `PREFECT_API_URL` already names a server.
    """
    if os.environ.get("PREFECT_API_URL"):
        yield None
        return
    from prefect.server.api.server import SubprocessASGIServer
    from prefect.settings import PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS

    server = SubprocessASGIServer()
    server.start(timeout=PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS.value())
    os.environ["PREFECT_API_URL"] = server.api_url
    try:
        yield server.api_url
    finally:
        from prefect.events.worker import EventsWorker
        from prefect.logging.handlers import APILogWorker

        APILogWorker.drain_all(timeout=5)
        EventsWorker.drain_all(timeout=5)
        del os.environ["PREFECT_API_URL"]
        server.stop()


def task_runner(runner: RunnerConfig, workers: int | None = None) -> TaskRunner:
    """The Prefect task runner of a config's `runner` section; `workers` overrides its count.

    `process`: a pool of `workers` processes. `dask`: the cluster at `address`, or a
    `LocalCluster` of `workers` single-threaded processes on 127.0.0.1 (PyBullet holds the GIL),
    started and closed with the flow that uses it.
    """
    n = workers or runner.workers
    if runner.kind == "process":
        from prefect.task_runners import ProcessPoolTaskRunner

        return ProcessPoolTaskRunner(max_workers=n)
    try:
        from prefect_dask import DaskTaskRunner
    except ImportError:
        from gnp.config import ConfigError

        raise ConfigError("runner.kind 'dask' needs prefect-dask and distributed: "
                          "pip install 'gnp[cluster]'") from None
    if runner.address is not None:
        return DaskTaskRunner(address=runner.address)
    return DaskTaskRunner(cluster_class="distributed.LocalCluster", cluster_kwargs={
        "n_workers": n, "threads_per_worker": 1, "processes": True, "host": "127.0.0.1",
        "dashboard_address": None})
