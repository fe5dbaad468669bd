"""Process-wide defaults for Prefect and MLflow, set before either is imported, the temporary
Prefect server of one command and the task runner a config asks for.

Prefect needs a writable home; MLflow's telemetry is off. Values already in the environment
win. The task runner stays in this module: its class is pickled with every flow run under
this module's name (`gnp.runtime.RestartingProcessPoolTaskRunner`), which workers started by
older runs import.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from types import ModuleType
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
    "MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR": "false",
    "PREFECT_LOGGING_LOGGERS_PREFECT_TASK_RUNS_LEVEL": "WARNING",
    "PREFECT_LOGGING_TO_API_WHEN_MISSING_FLOW": "ignore",  # tasks called as functions (`task.fn`)
    "GIT_PYTHON_REFRESH": "quiet",
}


QUIET_LOGGERS = ("lightning.pytorch.utilities.rank_zero", "pytorch_lightning.utilities.rank_zero",
                 "mlflow.store.db.utils")
"""Loggers whose INFO lines are not progress: Lightning's GPU/TPU lines and tips (once per
model) and MLflow's schema-migration notes; their warnings still show."""
QUIET_WARNINGS = (
    (FutureWarning, r"`isinstance\(treespec, LeafSpec\)` is deprecated"),  # lightning on torch 2.13
    (UserWarning, r"Hint: Inferred schema contains integer column"),  # mlflow.data.from_pandas
)


def configure_environment(home: Path | None = None) -> None:
    """Set the defaults above, a writable PREFECT_HOME (default `./.prefect`) and INFO for the
    `gnp` loggers, which Prefect then shows (PREFECT_LOGGING_EXTRA_LOGGERS); silence the
    libraries' lines that are not progress (`QUIET_LOGGERS`, `QUIET_WARNINGS`; PyBullet's build
    banner is silenced where gnp imports it, `import_pybullet`). Task-run state lines are left
    out (the flows log one line per unit of work)."""
    import warnings

    for key, value in DEFAULTS.items():
        os.environ.setdefault(key, value)
    os.environ.setdefault("PREFECT_HOME", str((home or Path.cwd() / ".prefect").resolve()))
    gnp_logger = logging.getLogger("gnp")
    if gnp_logger.level == logging.NOTSET:
        gnp_logger.setLevel(logging.INFO)
    for name in QUIET_LOGGERS:
        if logging.getLogger(name).level == logging.NOTSET:
            logging.getLogger(name).setLevel(logging.WARNING)
    for category, message in QUIET_WARNINGS:
        warnings.filterwarnings("ignore", message=message, category=category)


def import_pybullet() -> ModuleType:
    """PyBullet, imported with its C-level "pybullet build time" banner (stderr) sent to /dev/null:
    every process that imports gnp's simulator (each task-runner worker) would print it otherwise.
    The modules that use PyBullet import it through this (`pb = import_pybullet()`)."""
    import sys

    if "pybullet" in sys.modules:
        return sys.modules["pybullet"]
    try:
        sys.stderr.flush()
        saved = os.dup(2)
    except (OSError, ValueError):  # no real stderr (a notebook kernel, a closed descriptor)
        import pybullet

        return pybullet
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 2)
            import pybullet

            _flush_c_stdio()  # in case the banner sits in a C stdio buffer
    finally:
        os.dup2(saved, 2)
        os.close(saved)
    return pybullet


@contextmanager
def prefect_server() -> Iterator[str | None]:
    """A temporary Prefect server for one command, shared with worker processes.

    Without `PREFECT_API_URL`, every process would start a temporary server of its own (one
    per task-runner worker). This starts Prefect's public `prefect server start` (its UI and
    services; the task-run recorder among them records the tasks) on a free port of
    127.0.0.1, waits for its health check and exports its URL before Prefect is imported
    (Prefect reads its settings once, at import), so that this process and its workers report
    to it; the flows log each run's page there. Its runs stay in `PREFECT_HOME`'s database,
    where a later `prefect server start` shows them. Yields the API URL, or None when
    `PREFECT_API_URL` already names a server.
    """
    import subprocess
    import sys

    if os.environ.get("PREFECT_API_URL"):
        yield None
        return
    if "prefect" in sys.modules:  # its settings, read at import, would miss the server
        raise RuntimeError("prefect_server() must start before Prefect is imported (or set "
                           "PREFECT_API_URL to a running server's API)")

    home = Path(os.environ.get("PREFECT_HOME", Path.home() / ".prefect"))
    home.mkdir(parents=True, exist_ok=True)
    timeout = float(os.environ.get("PREFECT_SERVER_EPHEMERAL_STARTUP_TIMEOUT_SECONDS", "120"))
    port = _free_port()
    with open(home / "temporary-server.log", "ab") as log:
        server = subprocess.Popen(
            [sys.executable, "-m", "prefect", "server", "start", "--host", "127.0.0.1", "--port",
             str(port), "--analytics-off", "--log-level", "error"],
            stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    api_url = f"http://127.0.0.1:{port}/api"
    try:
        _wait_healthy(api_url, server, timeout, home / "temporary-server.log")
        os.environ["PREFECT_API_URL"] = api_url
        try:
            yield api_url
        finally:
            from prefect.events.worker import EventsWorker
            from prefect.logging.handlers import APILogWorker

            APILogWorker.drain_all(timeout=5)
            EventsWorker.drain_all(timeout=5)
            del os.environ["PREFECT_API_URL"]
    finally:
        server.terminate()
        try:
            server.wait(timeout=10)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait()


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_healthy(api_url: str, server, timeout: float, log: Path) -> None:
    """Poll `/health` until it answers; raise if the server exits or `timeout` s pass."""
    import time
    import urllib.error
    import urllib.request

    deadline = time.monotonic() + timeout
    while True:
        try:
            with urllib.request.urlopen(f"{api_url}/health", timeout=5) as r:
                r.read()
            return
        except (urllib.error.URLError, OSError):
            pass
        if server.poll() is not None or time.monotonic() > deadline:
            raise RuntimeError(f"the temporary Prefect server on {api_url} did not start "
                               f"(exit code {server.poll()}); see {log}")
        time.sleep(0.25)


def _flush_c_stdio() -> None:
    try:
        import ctypes

        ctypes.CDLL(None).fflush(None)
    except (OSError, AttributeError):
        pass


def task_runner(runner: RunnerConfig, workers: int | None = None) -> TaskRunner:
    """The Prefect task runner of a config's `runner` section; `workers` overrides its count.

    `process`: a pool of `workers` processes, restarted when a worker dies
    (`RestartingProcessPoolTaskRunner`). `dask`: the cluster at `address`, or a
    `LocalCluster` of `workers` single-threaded processes on 127.0.0.1 (PyBullet holds the GIL),
    started and closed with the flow that uses it.
    """
    n = workers or runner.workers
    if runner.kind == "process":
        return _runner_class()(max_workers=n)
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


def _restarting_runner_class():
    import concurrent.futures
    import multiprocessing
    import threading
    from concurrent.futures.process import BrokenProcessPool

    from prefect.futures import PrefectConcurrentFuture
    from prefect.task_runners import ProcessPoolTaskRunner, TaskRunner

    log = logging.getLogger("gnp.runtime")

    class ResubmittedFuture(PrefectConcurrentFuture):
        """The future of a task that may be submitted again: its task run is the latest try's."""

        def __init__(self, task_run_id, wrapped_future: concurrent.futures.Future):
            super().__init__(task_run_id=task_run_id, wrapped_future=wrapped_future)
            self.latest_task_run_id = task_run_id

        @property
        def task_run_id(self):
            return self.latest_task_run_id

    class RestartingProcessPoolTaskRunner(TaskRunner):
        """Prefect's process pool, with a killed worker retried in place (as Dask's nanny does).

        A worker process that dies (OOM killer, `kill -9`) breaks a `ProcessPoolExecutor`: every
        task on it fails with BrokenProcessPool, which fails the flow. This runner holds a
        `ProcessPoolTaskRunner` (public API only) and, when it breaks, starts a fresh one and
        submits those tasks again (as new task runs; the lost ones are marked Crashed in
        Prefect), up to `restarts` times per task. Tasks keep their own `retries` for errors
        they raise. Broken pools are closed with the runner; on an exception through the runner
        (Ctrl-C, SIGTERM) its workers are terminated rather than waited for.
        """

        restarts = 2
        _restart_lock = threading.Lock()  # on the class: instances are pickled with the flow context

        def __init__(self, max_workers: int | None = None):
            super().__init__()
            self.max_workers = max_workers
            self._pools: list[ProcessPoolTaskRunner] = []

        def duplicate(self):
            return type(self)(max_workers=self.max_workers)

        def __eq__(self, other: object) -> bool:
            """Equal to a runner of the same size, this class's or Prefect's process pool."""
            if isinstance(other, type(self)):
                return other.max_workers == self.max_workers
            return isinstance(other, ProcessPoolTaskRunner) and other == ProcessPoolTaskRunner(
                max_workers=self.max_workers)

        def __getstate__(self) -> dict:
            return {"max_workers": self.max_workers}

        def __setstate__(self, state: dict) -> None:
            self.__init__(state["max_workers"])

        def __enter__(self):
            super().__enter__()
            self._pools = [ProcessPoolTaskRunner(max_workers=self.max_workers).__enter__()]
            return self

        def __exit__(self, *exc) -> None:
            if exc[0] is not None:
                # Unwinding (Ctrl-C, SIGTERM through gnp.cli, an error): the pools' shutdown
                # would wait for every running task, a sweep shard for many minutes. Stop this
                # process's worker processes first (all of its multiprocessing children).
                for child in multiprocessing.active_children():
                    child.terminate()
            for pool in reversed(self._pools):
                pool.__exit__(*exc)
            self._pools = []
            super().__exit__(*exc)

        def submit(self, task, parameters, wait_for=None, dependencies=None):
            outer: concurrent.futures.Future = concurrent.futures.Future()
            first = self._submit_once(task, parameters, wait_for, dependencies)
            future = ResubmittedFuture(first[1].task_run_id, outer)
            self._follow(future, outer, first, task, parameters, wait_for, dependencies, self.restarts)
            return future

        def _submit_once(self, task, parameters, wait_for, dependencies):
            pool = self._pools[-1]
            return pool, pool.submit(task, parameters, wait_for, dependencies)

        def _follow(self, future, outer, attempt, task, parameters, wait_for, dependencies, left):
            pool, inner = attempt

            def done(_: concurrent.futures.Future) -> None:
                try:
                    value = inner.wrapped_future.result()
                except BrokenProcessPool as e:
                    if left <= 0:
                        outer.set_exception(e)
                        return
                    # not on this thread: it may be the broken pool's own
                    threading.Thread(target=again, args=(inner.task_run_id,), daemon=True).start()
                    return
                except BaseException as e:  # noqa: BLE001 - handed to the flow as Prefect would
                    outer.set_exception(e)
                    return
                outer.set_result(value)

            def again(lost) -> None:
                try:
                    self._restart(pool)
                    _mark_crashed(lost, task.name)
                    retry = self._submit_once(task, parameters, wait_for, dependencies)
                    future.latest_task_run_id = retry[1].task_run_id
                    self._follow(future, outer, retry, task, parameters, wait_for, dependencies, left - 1)
                except BaseException as e:  # noqa: BLE001
                    outer.set_exception(e)

            inner.wrapped_future.add_done_callback(done)

        def _restart(self, broken) -> None:
            """A fresh pool in place of `broken` (once, however many tasks it failed)."""
            with self._restart_lock:
                if self._pools[-1] is not broken:
                    return
                log.warning("a task-runner worker process died: restarting the pool of %d and "
                            "resubmitting its tasks", self.max_workers)
                self._pools.append(broken.duplicate().__enter__())

    return RestartingProcessPoolTaskRunner


def _mark_crashed(task_run_id, name: str) -> None:
    """Leave the lost task run Crashed in Prefect rather than Running for ever."""
    try:
        from prefect.client.orchestration import get_client
        from prefect.states import Crashed

        with get_client(sync_client=True) as client:
            client.set_task_run_state(task_run_id, Crashed(
                message=f"{name}: its worker process died; resubmitted"), force=True)
    except Exception:  # noqa: BLE001 - never started on the server, or the server is gone
        pass


_RUNNER: list[type] = []


def _runner_class() -> type:
    if not _RUNNER:
        cls = _restarting_runner_class()
        cls.__module__, cls.__qualname__ = __name__, cls.__name__  # picklable by name
        _RUNNER.append(cls)
    return _RUNNER[0]


def __getattr__(name: str):
    """`RestartingProcessPoolTaskRunner`, built on first use (Prefect is imported lazily here)."""
    if name == "RestartingProcessPoolTaskRunner":
        return _runner_class()
    raise AttributeError(name)
