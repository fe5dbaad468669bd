"""Scaling out and holding up: Dask task runners, a remote MLflow server, training on two devices,
a worker killed mid-chunk, concurrent sweeps writing to one SQLite store.

Everything is real: Dask clusters on 127.0.0.1, `mlflow server` as a subprocess, SIGKILL to a
worker process, sweeps in separate processes. The process-runner baseline is the session's tiny
pipeline (`conftest.tiny_pipeline`), so these tests add only the cluster runs.
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.parse
import urllib.request
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

import mlflow
import pandas as pd
import psutil
import pytest
import torch
import yaml
from processes import stop_group
from prefect.task_runners import ProcessPoolTaskRunner
from prefect_dask import DaskTaskRunner

from gnp.config import Config, load_config
from gnp.data import generate as gen
from gnp.data import store
from gnp.runtime import task_runner

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def cluster_config(tiny: Config) -> Config:
    """The tiny pipeline's config on a Dask LocalCluster of 2 workers, trained on 2 CPU devices
    (no demo: it only adds simulation). Its data fields are the tiny pipeline's."""
    return tiny.model_copy(update={
        "name": "tiny-cluster",
        "runner": tiny.runner.model_copy(update={"kind": "dask", "workers": 2}),
        "train": tiny.train.model_copy(update={"devices": 2, "threads": 1}),
        "evaluation": tiny.evaluation.model_copy(update={"demo": False}),
    })


def tables(root: Path) -> tuple[pd.DataFrame, pd.DataFrame]:
    return pd.read_parquet(root / store.OBJECTS), pd.read_parquet(root / store.GRASPS)


def assert_same_dataset(a: Path, b: Path) -> None:
    """Same hash, same files (checksums) and the same tables."""
    ma, mb = gen.read_manifest(a), gen.read_manifest(b)
    assert ma["dataset_hash"] == mb["dataset_hash"]
    assert ma["checksums"] == mb["checksums"]
    for x, y in zip(tables(a), tables(b), strict=True):
        pd.testing.assert_frame_equal(x, y)


def baseline(tiny_pipeline) -> Path:
    """The tiny pipeline's dataset, made by the process runner with 2 workers."""
    return tiny_pipeline.work / tiny_pipeline.report["dataset"]


@dataclass
class Server:
    """An `mlflow server` subprocess on 127.0.0.1 with a SQLite backend and an artifact root."""

    process: subprocess.Popen
    uri: str
    artifacts: Path
    log: Path

    def wait(self, timeout: float = 180) -> str:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                raise RuntimeError(f"mlflow server exited: {self.log.read_text()[-2000:]}")
            try:
                with urllib.request.urlopen(f"{self.uri}/health", timeout=2) as r:
                    if r.status == 200:
                        return self.uri
            except OSError:
                time.sleep(0.5)
        raise TimeoutError(f"mlflow server not healthy in {timeout} s: {self.log.read_text()[-2000:]}")

    def get(self, endpoint: str, **params: object) -> dict:
        url = f"{self.uri}/api/2.0/mlflow/{endpoint}?{urllib.parse.urlencode(params)}"
        with urllib.request.urlopen(url, timeout=30) as r:
            return json.load(r)

    def post(self, endpoint: str, body: dict) -> dict:
        request = urllib.request.Request(f"{self.uri}/api/2.0/mlflow/{endpoint}",
                                         data=json.dumps(body).encode(), method="POST",
                                         headers={"Content-Type": "application/json"})
        with urllib.request.urlopen(request, timeout=30) as r:
            return json.load(r)


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def mlflow_server(tmp_path_factory):
    """Started at once and waited for when needed (it takes a while to start); always stopped."""
    root = tmp_path_factory.mktemp("mlflow-server")
    log = root / "server.log"
    port = free_port()
    with open(log, "wb") as out:
        process = subprocess.Popen(
            [sys.executable, "-m", "mlflow", "server", "--host", "127.0.0.1", "--port", str(port),
             "--backend-store-uri", f"sqlite:///{root / 'mlflow.db'}",
             "--artifacts-destination", str(root / "artifacts"), "--workers", "1"],
            stdout=out, stderr=subprocess.STDOUT, start_new_session=True)
    server = Server(process, f"http://127.0.0.1:{port}", root / "artifacts", log)
    try:
        yield server
    finally:
        stop_group(process, timeout=30)


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("scale")


@pytest.fixture(scope="module")
def cluster_pipeline(prefect_harness, tiny_pipeline, mlflow_server, work) -> dict:
    """The whole pipeline of the cluster config, tracked on the MLflow server: generation and
    sweep on LocalClusters the runner starts, training on 2 ranks."""
    from flows.pipeline import pipeline

    uri = mlflow_server.wait()
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(work)
        return pipeline(cluster_config(tiny_pipeline.config), tracking_uri=uri)


def test_task_runner_follows_the_config_and_never_the_hash():
    smoke = load_config(CONFIGS / "smoke.yaml")
    example = load_config(CONFIGS / "cluster_example.yaml")
    assert example.runner.kind == "dask" and example.data_hash() == smoke.data_hash()
    assert task_runner(smoke.runner) == ProcessPoolTaskRunner(max_workers=2)
    local = task_runner(example.runner, workers=3)
    assert isinstance(local, DaskTaskRunner) and local.address is None
    assert local.cluster_kwargs == {"n_workers": 3, "threads_per_worker": 1, "processes": True,
                                    "host": "127.0.0.1", "dashboard_address": None}
    remote = example.runner.model_copy(update={"address": "tcp://127.0.0.1:8786"})
    assert task_runner(remote).address == "tcp://127.0.0.1:8786"
    moved = smoke.model_copy(update={"runner": remote, "objects_per_chunk": 1,
                                     "train": smoke.train.model_copy(update={"devices": 4})})
    assert moved.hash() == smoke.hash()


def test_configs_and_manifests_from_before_the_runner_section_still_load():
    old = load_config(CONFIGS / "smoke.yaml").model_dump(mode="json", exclude={"runner"}) | {"workers": 3}
    cfg = Config.model_validate(old)
    assert cfg.runner.workers == 3 and cfg.data_hash() == load_config(CONFIGS / "smoke.yaml").data_hash()
    with pytest.raises(ValueError, match="runner.workers"):
        Config.model_validate(old | {"runner": {"workers": 2}})


def _mid_chunk(client) -> str | None:
    """The address of a worker that is inside `label_chunk` right now."""
    for address, tasks in client.call_stack().items():
        if any("label_chunk" in line for frames in tasks.values() for line in frames):
            return address
    return None


def test_worker_killed_mid_chunk_is_retried_without_duplicates(prefect_harness, tiny_pipeline, work,
                                                               mlflow_server):
    """(`mlflow_server` is asked for only so that the server starts while this test runs.)"""
    from distributed import Client, LocalCluster

    from flows.generate import generate

    killed: dict[str, int] = {}

    def kill_one(client) -> None:
        deadline = time.monotonic() + 240
        while time.monotonic() < deadline and (address := _mid_chunk(client)) is None:
            time.sleep(0.05)
        if address is not None:
            pid = client.run(os.getpid, workers=[address])[address]
            os.kill(pid, signal.SIGKILL)
            killed[address] = pid

    with (LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                       dashboard_address=None) as cluster, Client(cluster) as client):
        cfg = tiny_pipeline.config.model_copy(update={
            "objects_per_chunk": 1,
            "runner": tiny_pipeline.config.runner.model_copy(
                update={"kind": "dask", "address": cluster.scheduler_address})})
        killer = threading.Thread(target=kill_one, args=(client,))
        killer.start()
        root = generate(cfg, out=work / "killed", tracking_uri=f"sqlite:///{work / 'local.db'}")
        killer.join()
        assert killed, "no worker was seen inside a chunk"
        pid = next(iter(killed.values()))
        assert not psutil.pid_exists(pid) or psutil.Process(pid).status() == psutil.STATUS_ZOMBIE
        client.wait_for_workers(2, timeout=60)  # the nanny restarted it
        assert pid not in client.run(os.getpid).values()
    manifest = gen.read_manifest(root)
    assert manifest["chunks"] == 6 and manifest["chunks_reused"] == 0
    objects, grasps = tables(root)
    assert not objects["object_id"].duplicated().any()
    assert not grasps[["object_id", "grasp_id"]].duplicated().any()
    assert_same_dataset(root, baseline(tiny_pipeline))


def test_concurrent_sweeps_on_one_sqlite_store_lose_no_runs(prefect_harness, tiny_pipeline, work):
    t = tiny_pipeline
    store_uri = f"sqlite:///{work / 'shared' / 'mlflow.db'}"  # not there yet: both create it
    models = list(t.report["models"].values())  # registered in the tiny pipeline's store
    procs = []
    for seed in (11, 12):
        doc = t.config.model_dump(mode="json")
        doc.update(name="tiny-concurrent", seed=seed, runner={"kind": "process", "workers": 1})
        doc["evaluation"].update(demo=False, particle_counts=[])  # GNP points: 2, 2 planners
        path = work / f"concurrent-{seed}.yaml"
        path.write_text(yaml.safe_dump(doc))
        with open(path.with_suffix(".log"), "wb") as log:
            procs.append(subprocess.Popen(
                [sys.executable, "-m", "gnp.cli", "sweep", str(path), "--dataset", str(baseline(t)),
                 *(a for m in models for a in ("--model", m)), "--tracking-uri", store_uri],
                cwd=work, stdout=log, stderr=subprocess.STDOUT,
                env=os.environ | {"MLFLOW_REGISTRY_URI": t.tracking_uri}))
    codes = [p.wait(timeout=400) for p in procs]
    assert codes == [0, 0], "\n".join(work.joinpath(f"concurrent-{seed}.log").read_text()[-3000:]
                                      for seed in (11, 12))
    client = mlflow.MlflowClient(store_uri)
    experiment = client.get_experiment_by_name("tiny-concurrent").experiment_id
    runs = client.search_runs([experiment], max_results=1000)
    parents = {r.info.run_id for r in runs if r.data.tags["gnp.stage"] == "sweep"}
    children = Counter(r.data.tags["mlflow.parentRunId"] for r in runs
                       if r.data.tags["gnp.stage"] == "evaluate")
    assert len(parents) == 2 and children == {p: 4 for p in parents}
    assert not client.search_runs(["0"])  # nothing fell into the Default experiment


def test_dask_generation_matches_the_process_runner(cluster_pipeline, tiny_pipeline, work):
    dataset = work / cluster_pipeline["dataset"]
    manifest = gen.read_manifest(dataset)
    assert manifest["chunks_reused"] == 0 and manifest["counts"]["objects"] == 6
    assert manifest["config"]["runner"]["kind"] == "dask"
    assert_same_dataset(dataset, baseline(tiny_pipeline))


def _search(server: Server, experiment: str) -> list[dict]:
    eid = server.get("experiments/get-by-name", experiment_name=experiment)["experiment"]["experiment_id"]
    return server.post("runs/search", {"experiment_ids": [eid], "max_results": 1000})["runs"]


def _tags(run: dict) -> dict[str, str]:
    return {t["key"]: t["value"] for t in run["data"].get("tags", [])}


def test_remote_tracking_server_holds_every_stage(cluster_pipeline, mlflow_server):
    runs = _search(mlflow_server, "tiny-cluster")
    stages = Counter(_tags(r)["gnp.stage"] for r in runs)
    assert stages == {"dataset": 1, "train": 2, "sweep": 1, "evaluate": 8}
    parent = next(r for r in runs if _tags(r)["gnp.stage"] == "sweep")["info"]["run_id"]
    assert cluster_pipeline["sweep_run_id"] == parent
    figures = mlflow_server.get("artifacts/list", run_id=parent, path="figures")["files"]
    assert len(figures) == 7 and all(f["path"].endswith(".png") for f in figures)  # 4-9 and the front
    # artifacts went through the server into its artifact root, not into a local folder
    on_server = {p.name for p in mlflow_server.artifacts.rglob("*.png")}
    assert {Path(f["path"]).name for f in figures} <= on_server
    models = mlflow_server.get("registered-models/search")["registered_models"]
    assert {"gnp-boxes-gnp", "gnp-boxes-observation"} <= {m["name"] for m in models}


def test_two_device_training_logs_one_run_per_model(cluster_pipeline, mlflow_server):
    from gnp.models.registry import load_pair

    client = mlflow.MlflowClient(mlflow_server.uri)
    train = [r for r in _search(mlflow_server, "tiny-cluster") if _tags(r)["gnp.stage"] == "train"]
    assert sorted(_tags(r)["gnp.kind"] for r in train) == ["gnp", "observation"]
    for run in train:
        run_id, out = run["info"]["run_id"], Path(_tags(run)["gnp.out_dir"])
        assert [m.step for m in client.get_metric_history(run_id, "val/bce")] == [0, 1]
        metrics = {m["key"] for m in run["data"]["metrics"]}
        assert {"train/loss", "best/val_bce"} <= metrics and any(m.startswith("eval/") for m in metrics)
        assert json.loads((out / "launch.json").read_text())["run_id"] == run_id
        # 4 training objects in batches of 2: one step per epoch on each of 2 ranks (2 on one)
        last = torch.load(out / "checkpoints" / "last.ckpt", map_location="cpu", weights_only=False)
        assert last["global_step"] == 2
    gnp, observation = load_pair(cluster_pipeline["models"]["boxes"], mlflow_server.uri)
    assert sum(p.numel() for p in gnp.parameters()) and sum(p.numel() for p in observation.parameters())




def test_outputs_are_shared_with_the_umask_permissions(tiny_pipeline):
    """Atomic writes start from private temporaries; what lands is readable as a plain write
    would be, so colleagues and cluster workers running as other users can read it."""
    mask = os.umask(0o022)
    os.umask(mask)
    t = tiny_pipeline
    root = t.work / t.report["dataset"]
    sweep = t.work / t.report["sweep"]
    for path in (root / "chunks" / "00000", root / "manifest.json",
                 sweep / "step_metrics.csv", next((sweep / "points").glob("*.parquet"))):
        path = path if path.is_absolute() else t.work / path
        expected = (0o777 if path.is_dir() else 0o666) & ~mask
        assert path.stat().st_mode & 0o777 == expected, path
