"""Faults leave no stale state: each test really kills, disconnects or races (no mocks).

- a training killed before its first checkpoint: SIGTERM leaves its MLflow run FAILED at once;
  SIGKILL (nothing can run in the process) leaves it RUNNING until the next training in the same
  folder, which marks it KILLED before it starts its own run (before: RUNNING for ever);
- an unreachable tracking server fails `gnp pipeline` in seconds, before any simulation (before:
  every chunk was simulated, then MLflow retried for minutes and the flow failed);
- two sweeps started together with the same ID make one parent run (before: both searched, found
  none and each created one);
- a killed process-pool worker is retried in place: the pool restarts, the lost tasks are
  resubmitted, the flow finishes and no chunk is labelled twice (before: BrokenProcessPool failed
  every pending task and the flow).
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import mlflow
import pytest
import yaml

from gnp.config import Config
from gnp.data import generate as gen

ROOT = Path(__file__).resolve().parents[1]
TINY = {
    "name": "tiny-faults", "seed": 5, "objects_per_chunk": 2,
    "families": [{"name": "boxes", "train_geometries": 2, "test_geometries": 1,
                  "dynamics_per_geometry": 1}],
    "grasps": {"train_per_object": 6, "val_per_object": 3, "eval_per_object": 4, "pool_per_object": 2},
    "features": {"global_points": 16, "local_points": 8},
    "model": {"global_widths": [16], "local_widths": [16], "encoder_widths": [16],
              "decoder_widths": [16, 16]},
    "train": {"epochs": 1, "batch_size": 2, "targets": 2},
    "evaluation": {"n_steps": 2, "steps": [0, 2], "pool_size": 2, "particle_counts": [5],
                   "pf_sources": ["replay"], "demo": False},
}


@pytest.fixture(scope="module")
def cfg() -> Config:
    return Config.model_validate(TINY)


@pytest.fixture(scope="module")
def dataset(cfg: Config, tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("faults-data") / "tiny"
    summaries = [gen.run_chunk(cfg, root, i, c) for i, c in enumerate(gen.plan(cfg))]
    gen.finish(cfg, root, summaries, wall_s=1.0)
    return root


STALLED_TRAINING = """
import signal, sys, time
from pathlib import Path

import lightning as L

from gnp.runtime import configure_environment

configure_environment()
from gnp.cli import _exit_on_sigterm
from gnp.config import Config
from gnp.training.train import train

signal.signal(signal.SIGTERM, _exit_on_sigterm)  # as the gnp command does


class Stall(L.Callback):
    def on_train_epoch_start(self, trainer, module):  # before the first checkpoint
        Path(sys.argv[3]).write_text("started")
        time.sleep(600)


config, dataset, marker, uri, out = sys.argv[1:6]
train(Config.model_validate_json(Path(config).read_text()), dataset, "gnp", tracking_uri=uri,
      out_dir=out, callbacks=[Stall()])
"""


def _stall_and_kill(cfg: Config, dataset: Path, tmp_path: Path, uri: str, sig: int) -> tuple[Path, str]:
    """Start a training that stalls before its first checkpoint, send it `sig`; returns its
    folder and MLflow run id."""
    config, marker, out = tmp_path / "config.json", tmp_path / "started", tmp_path / "out"
    config.write_text(cfg.model_dump_json())
    proc = subprocess.Popen([sys.executable, "-c", STALLED_TRAINING, str(config), str(dataset),
                             str(marker), uri, str(out)], cwd=tmp_path)
    try:
        deadline = time.monotonic() + 900  # slow on a loaded machine: imports, data, trainer
        while not marker.exists():
            assert proc.poll() is None, "the training ended before it stalled"
            assert time.monotonic() < deadline, "the training never started"
            time.sleep(0.2)
        assert not list((out / "checkpoints").glob("*.ckpt"))
        proc.send_signal(sig)
        proc.wait(timeout=600)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return out, (out / "mlflow_run_id").read_text().strip()


def test_sigterm_before_the_first_checkpoint_leaves_the_run_failed(cfg, dataset, tmp_path, tracking_uri):
    _, run_id = _stall_and_kill(cfg, dataset, tmp_path, tracking_uri, signal.SIGTERM)
    assert mlflow.MlflowClient(tracking_uri).get_run(run_id).info.status == "FAILED"


def test_sigkill_before_the_first_checkpoint_is_closed_by_the_next_training(cfg, dataset, tmp_path,
                                                                           tracking_uri):
    from gnp.training.train import train

    out, run_id = _stall_and_kill(cfg, dataset, tmp_path, tracking_uri, signal.SIGKILL)
    client = mlflow.MlflowClient(tracking_uri)
    assert client.get_run(run_id).info.status == "RUNNING"  # the killed process could not end it
    result = train(cfg, dataset, "gnp", tracking_uri=tracking_uri, out_dir=out)
    assert client.get_run(run_id).info.status == "KILLED"
    assert result.run_id != run_id and client.get_run(result.run_id).info.status == "FINISHED"
    experiment = client.get_experiment_by_name(cfg.name).experiment_id
    assert not client.search_runs([experiment], "attributes.status = 'RUNNING'")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_an_unreachable_tracking_server_fails_before_any_simulation(tmp_path, monkeypatch, capsys):
    from gnp.cli import main

    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(TINY))
    monkeypatch.chdir(tmp_path)
    uri = f"http://127.0.0.1:{_free_port()}"  # nothing listens there
    start = time.perf_counter()
    assert main(["pipeline", str(path), "--tracking-uri", uri]) == 2
    assert time.perf_counter() - start < 30
    assert "is not reachable" in capsys.readouterr().err
    assert not (tmp_path / "data").exists() and not (tmp_path / "runs").exists()
    assert main(["generate", str(path), "--tracking-uri", uri]) == 2
    assert not (tmp_path / "data").exists()


RACING_SWEEP = """
import sys, time
from pathlib import Path

from gnp.runtime import configure_environment

configure_environment()
from flows.sweep import parent_run
from gnp.config import Config
from gnp.models.registry import FamilyModels

config, sweep_root, dataset, uri, at = sys.argv[1:6]
models = {"boxes": FamilyModels("boxes", "models:/gnp-boxes-gnp/1", "models:/gnp-boxes-observation/1", "d")}
cfg = Config.model_validate_json(Path(config).read_text())
time.sleep(max(0.0, float(at) - time.time()))  # both start at the same moment
print(parent_run.fn(cfg, Path(sweep_root), "race", Path(dataset), models, uri))
"""


def test_two_sweeps_with_the_same_id_make_one_parent_run(cfg, dataset, tmp_path, tracking_uri):
    from gnp.tracking import tracking_uri as prepare

    prepare(tracking_uri)  # the store's tables exist; the race is the parent run's
    config = tmp_path / "config.json"
    config.write_text(cfg.model_dump_json())
    at = time.time() + 60  # after both interpreters have imported gnp
    procs = [subprocess.Popen([sys.executable, "-c", RACING_SWEEP, str(config), str(tmp_path / "sweep"),
                               str(dataset), tracking_uri, str(at)], cwd=tmp_path,
                              stdout=subprocess.PIPE, text=True) for _ in range(2)]
    ids = [p.communicate(timeout=900)[0].strip().splitlines()[-1] for p in procs]
    assert [p.returncode for p in procs] == [0, 0]
    assert ids[0] == ids[1]
    client = mlflow.MlflowClient(tracking_uri)
    experiment = client.get_experiment_by_name(cfg.name).experiment_id
    assert len(client.search_runs([experiment], "tags.`gnp.sweep_id` = 'race'")) == 1


STALLED_FLOW = """
import os, signal, sys, time
from pathlib import Path
from prefect import flow, task
from gnp.cli import _exit_on_sigterm
from gnp.config import RunnerConfig
from gnp.runtime import task_runner

@task
def stall(marker: str) -> None:
    Path(marker).write_text(str(os.getpid()))
    time.sleep(600)

@flow(task_runner=task_runner(RunnerConfig(kind="process", workers=1)))
def stalled(marker: str) -> None:
    stall.submit(marker).result()

if __name__ == "__main__":
    signal.signal(signal.SIGTERM, _exit_on_sigterm)
    stalled(sys.argv[1])
"""


def test_sigterm_stops_a_flow_without_waiting_for_its_running_tasks(prefect_harness, tmp_path):
    """SIGTERM to a command whose flow runs a 10-minute task on the process pool ends the
    command and the task's worker (not after the task: the pool's shutdown would wait for it)."""
    import psutil

    script, marker = tmp_path / "stalled.py", tmp_path / "worker.pid"
    script.write_text(STALLED_FLOW)
    proc = subprocess.Popen([sys.executable, str(script), str(marker)], cwd=ROOT)
    try:
        deadline = time.monotonic() + 180
        while not marker.is_file() and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.2)
        assert marker.is_file(), "the task never started"
        worker = int(marker.read_text())
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=120) == 128 + signal.SIGTERM
        psutil.wait_procs([psutil.Process(worker)] if psutil.pid_exists(worker) else [], timeout=30)
        assert not psutil.pid_exists(worker) or psutil.Process(worker).status() == psutil.STATUS_ZOMBIE
    finally:
        if proc.poll() is None:
            proc.kill()


def test_a_killed_process_pool_worker_is_retried_in_place(prefect_harness, cfg, tmp_path):
    import threading

    import pandas as pd
    import psutil

    from flows.generate import generate

    family = cfg.families[0].model_copy(update={"train_geometries": 4, "test_geometries": 2})
    many = cfg.model_copy(update={"objects_per_chunk": 1, "families": [family],
                                  "runner": cfg.runner.model_copy(update={"kind": "process", "workers": 2})})
    n_chunks = len(gen.plan(many))
    root = tmp_path / "killed"
    killed: list[int] = []

    def command(p: psutil.Process) -> str:
        try:
            return " ".join(p.cmdline())
        except psutil.Error:  # gone, or a zombie not yet reaped
            return ""

    def kill_a_worker() -> None:
        deadline = time.monotonic() + 900
        while time.monotonic() < deadline:
            done = len(list((root / "chunks").glob("[0-9]*"))) if (root / "chunks").exists() else 0
            workers = [p for p in psutil.Process().children(recursive=True)
                       if "spawn_main" in command(p) and "resource_tracker" not in command(p)]
            if done >= 1 and workers and done < n_chunks - 1:
                os.kill(workers[0].pid, signal.SIGKILL)
                killed.append(workers[0].pid)
                return
            time.sleep(0.05)

    killer = threading.Thread(target=kill_a_worker)
    killer.start()
    out = generate(many, out=root, tracking_uri=f"sqlite:///{tmp_path / 'mlflow.db'}")
    killer.join()
    assert killed, "no worker was killed while chunks were left"
    assert not psutil.pid_exists(killed[0]) or psutil.Process(killed[0]).status() == psutil.STATUS_ZOMBIE
    manifest = gen.read_manifest(out)
    assert manifest["chunks"] == n_chunks == 6 and manifest["counts"]["objects"] == 6
    objects = pd.read_parquet(out / "objects.parquet")
    grasps = pd.read_parquet(out / "grasps.parquet")
    assert not objects["object_id"].duplicated().any()
    assert not grasps[["object_id", "grasp_id"]].duplicated().any()
    # the chunks that were in flight when the pool broke (one a worker, and the one more that a
    # process pool queues) are resubmitted, and those a surviving worker had finished are found
    # intact on disk: reused, not labelled twice (on loaded cores 2 were seen, not only 1)
    assert manifest["chunks_reused"] <= many.runner.workers + 1
