"""Deployments on a real Prefect server: `prefect server start` on 127.0.0.1, `gnp serve`, two
triggers of `pipeline/gnp` through the API on the smoke config (sized down to the session's
tiny pipeline by overrides). The first leaves the same MLflow runs and models as the tiny
pipeline run in-process; the second comes back with every task Cached, adds no MLflow run or
model version and takes at most a third of the first's wall time. A served flow run is a fresh
process, so what importing the flows costs is in every run's wall time: it stays free of torch."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
import urllib.error
import urllib.request
from collections import Counter
from pathlib import Path

import mlflow
import pytest
from processes import stop_group

from gnp.config import resolve_config

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait(url: str, process: subprocess.Popen, timeout: float = 240) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            with urllib.request.urlopen(url, timeout=5) as r:
                r.read()
            return
        except (urllib.error.URLError, OSError):
            assert process.poll() is None, f"exited with {process.returncode}"
            time.sleep(0.5)
    raise TimeoutError(url)


@pytest.fixture
def served(tmp_path):
    """`prefect server start` and `gnp serve` (in `work/`, with the smoke config), both on
    127.0.0.1; yields the API URL, the work folder and its MLflow store."""
    work = tmp_path / "work"
    (work / "configs").mkdir(parents=True)
    shutil.copy(ROOT / "configs" / "smoke.yaml", work / "configs")
    port = _free_port()
    api = f"http://127.0.0.1:{port}/api"
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PREFECT_", "MLFLOW_TRACKING"))}
    env |= {"PREFECT_HOME": str(tmp_path / "prefect-home"), "PREFECT_SERVER_ANALYTICS_ENABLED": "false"}
    logs = tmp_path / "logs"
    logs.mkdir()
    server = subprocess.Popen([str(BIN / "prefect"), "server", "start", "--host", "127.0.0.1", "--port", str(port)],
                              env=env, stdout=open(logs / "server.log", "wb"), stderr=subprocess.STDOUT,
                              start_new_session=True)
    serve = None
    try:
        _wait(f"{api}/health", server)
        uri = f"sqlite:///{work / 'mlflow.db'}"
        serve = subprocess.Popen([str(BIN / "gnp"), "serve", "--tracking-uri", uri], cwd=work,
                                 env=env | {"PREFECT_API_URL": api, "PREFECT_RUNNER_POLL_FREQUENCY": "2"},
                                 stdout=open(logs / "serve.log", "wb"), stderr=subprocess.STDOUT,
                                 start_new_session=True)
        yield api, work, uri
    finally:
        for process in (serve, server):
            if process is not None:
                stop_group(process, timeout=20)


def _trigger(api: str, parameters: dict) -> tuple[object, float, list]:
    """Run `pipeline/gnp` through the API and wait for it: its flow run, wall time and the
    task runs it and its subflows made (not the subflows' own)."""
    from prefect.client.orchestration import get_client
    from prefect.client.schemas.filters import (
        FlowRunFilter,
        FlowRunFilterParentFlowRunId,
        TaskRunFilter,
        TaskRunFilterFlowRunId,
    )
    from prefect.deployments import run_deployment
    from prefect.settings import PREFECT_API_URL, temporary_settings

    with temporary_settings(updates={PREFECT_API_URL: api}):
        deadline = time.monotonic() + 120
        while True:  # `gnp serve` registers the deployments once it has imported the flows
            try:
                start = time.perf_counter()
                run = run_deployment("pipeline/gnp", parameters=parameters, timeout=1200)
                break
            except Exception:  # noqa: BLE001 - not registered yet
                if time.monotonic() > deadline:
                    raise
                time.sleep(1)
        wall = time.perf_counter() - start
        with get_client(sync_client=True) as client:
            subflows = client.read_flow_runs(flow_run_filter=FlowRunFilter(
                parent_flow_run_id=FlowRunFilterParentFlowRunId(any_=[run.id])))
            ids = {run.id} | {f.id for f in subflows}
            wrappers = {f.parent_task_run_id for f in subflows}  # a subflow's task run in its parent
            tasks = [t for t in client.read_task_runs(task_run_filter=TaskRunFilter(
                flow_run_id=TaskRunFilterFlowRunId(any_=list(ids)))) if t.id not in wrappers]
    return run, wall, tasks


def _store(uri: str) -> tuple[Counter, dict, dict]:
    """Runs by (stage, name), registered versions by model (with their training keys) and the
    experiment's kind."""
    client = mlflow.MlflowClient(uri)
    experiment = client.get_experiment_by_name("tiny-pipeline")
    runs = Counter((r.data.tags["gnp.stage"], r.info.run_name)
                   for r in client.search_runs([experiment.experiment_id], max_results=10_000))
    versions = {m.name: sorted((v.version, v.tags["gnp.train_key"], v.tags["gnp.config_hash"])
                               for v in client.search_model_versions(f"name = '{m.name}'"))
                for m in client.search_registered_models()}
    return runs, versions, experiment.tags


def test_a_served_flow_run_imports_no_torch():
    """The process of a served flow run imports `gnp.cli` (the script `gnp serve` runs) and
    `flows.pipeline`; neither loads torch, Lightning, PyBullet or trimesh, which a rerun that
    finds every unit Cached never uses (the tasks that do import them)."""
    heavy = ("torch", "lightning", "pybullet", "trimesh")
    code = f"import sys, gnp.cli, flows.pipeline; print(sorted(set({heavy!r}) & set(sys.modules)))"
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout


@pytest.mark.slow  # 15 min on 2 loaded cores: run with -m slow
def test_served_pipeline_matches_the_cli_and_reruns_cached(tiny_pipeline, served):
    api, work, uri = served
    tiny = tiny_pipeline.config.model_dump(mode="json")
    overrides = {key: value for key, value in tiny.items()
                 if key in {"name", "seed", "objects_per_chunk", "runner", "families", "grasps", "features",
                            "model", "train", "evaluation"}}
    assert resolve_config(str(ROOT / "configs" / "smoke.yaml"), overrides) == tiny_pipeline.config
    parameters = {"config": "configs/smoke.yaml", "overrides": overrides}

    first, wall_first, _ = _trigger(api, parameters)
    assert first.state.is_completed(), first.state
    assert _store(uri) == _store(tiny_pipeline.tracking_uri)  # the same runs, models, tags

    second, wall_second, tasks = _trigger(api, parameters)
    assert second.state.is_completed(), second.state
    assert tasks and Counter(t.state.name for t in tasks) == Counter({"Cached": len(tasks)})
    assert {t.name.split("-")[0] for t in tasks} >= {"train", "track", "sweep"}
    assert _store(uri) == _store(tiny_pipeline.tracking_uri)  # no run, no version added
    print(f"wall time: first {wall_first:.1f} s, second {wall_second:.1f} s ({wall_second / wall_first:.2f})")
    assert wall_second <= wall_first / 3, (wall_first, wall_second)
