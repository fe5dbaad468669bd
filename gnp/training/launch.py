"""A training on several devices of this machine: one process per rank, all started here.

`launch` (from `gnp.training.train.train`) writes `OUT/launch.json` and starts
`python -m gnp.training.launch OUT/launch.json` once per device, with the rank in `LOCAL_RANK` and
the rendezvous in `MASTER_ADDR`/`MASTER_PORT`, so Lightning starts no processes itself (its own
launcher reruns `sys.argv`, which cannot work inside a Prefect task or a notebook). Each rank
runs `fit_rank`; only rank 0 logs to the MLflow run and writes `finished.json`. The libraries
are imported inside the functions, so that a rank configures its environment
(`gnp.runtime.configure_environment`) before MLflow is imported.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING

from gnp.config import Config, ConfigError
from gnp.data.store import write_json
from gnp.models.identity import CHECKPOINTS, FINISHED_FILE, Kind
from gnp.runtime import configure_environment

if TYPE_CHECKING:
    from torch.distributed import TCPStore

LAUNCH_FILE = "launch.json"
"""What the ranks of a multi-device training need: config, dataset, output folder, MLflow run."""


def _rendezvous(ranks: int) -> tuple[TCPStore, int]:
    """The TCPStore where the ranks meet, and its port: on 127.0.0.1 only (the store rank 0
    would start listens on every interface)."""
    import torch.distributed

    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen()
    port = listener.getsockname()[1]
    store = torch.distributed.TCPStore("127.0.0.1", port, ranks, is_master=True,
                                       master_listen_fd=listener.detach(), wait_for_workers=False)
    return store, port


def launch(cfg: Config, root: Path, kind: Kind, family: str, out: Path, start: Path | None,
           run_id: str, uri: str, ranks: int) -> dict:
    """Fit on `ranks` devices, from checkpoint `start` if given; returns `finished.json`.
    When a rank fails the others are stopped and the MLflow run is marked FAILED."""
    import mlflow

    if any(word in cfg.train.strategy for word in ("spawn", "fork", "notebook")):
        raise ConfigError(f"train.strategy: {cfg.train.strategy!r} starts its own processes; "
                          "gnp starts one per device: use 'auto', 'ddp', 'fsdp' or 'deepspeed'")
    spec = out / LAUNCH_FILE
    write_json(spec, {"config": cfg.model_dump(mode="json"), "dataset": str(root.resolve()),
                      "kind": kind, "family": family, "out": str(out.resolve()),
                      "start": None if start is None else str(start.resolve()),
                      "run_id": run_id, "tracking_uri": uri})
    store, port = _rendezvous(ranks)
    env = dict(os.environ, MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port),
               TORCHELASTIC_USE_AGENT_STORE="True")  # every rank a client of `store`
    loopback = [name for _, name in socket.if_nameindex() if name.startswith("lo")]
    if loopback:  # gloo (CPU ranks) listens on the host's address unless told otherwise
        env.setdefault("GLOO_SOCKET_IFNAME", loopback[0])
    finished = out / FINISHED_FILE
    finished.unlink(missing_ok=True)
    command = [sys.executable, "-m", "gnp.training.launch", str(spec)]
    procs = [subprocess.Popen(command, env=env | {"LOCAL_RANK": str(rank)}) for rank in range(ranks)]
    try:
        while any(p.poll() is None for p in procs) and not any(p.poll() for p in procs):
            time.sleep(0.2)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
            p.wait()
        del store
    codes = [p.returncode for p in procs]
    if any(codes) or not finished.is_file():
        mlflow.MlflowClient(uri).set_terminated(run_id, "FAILED")  # as Lightning does in-process
        raise RuntimeError(f"{ranks}-device training {family}/{kind} failed (exit codes {codes}), "
                           f"see its output above; rerun to resume from {out / CHECKPOINTS}")
    return json.loads(finished.read_text())


def fit_rank(spec: Path) -> None:
    """One rank of the multi-device training described by `spec` (see `launch`)."""
    import lightning as L
    import torch
    from lightning.pytorch.loggers import MLFlowLogger

    from gnp.training.trainer import fit, make_datamodule, make_module, make_trainer

    job = json.loads(Path(spec).read_text())
    cfg = Config.model_validate(job["config"])
    out = Path(job["out"])
    if cfg.train.threads is not None:
        torch.set_num_threads(cfg.train.threads)
    data = make_datamodule(job["kind"], cfg, Path(job["dataset"]), job["family"])
    data.setup("fit")
    L.seed_everything(cfg.seed, workers=True, verbose=False)
    module = make_module(job["kind"], cfg, data)
    logger = MLFlowLogger(tracking_uri=job["tracking_uri"], run_id=job["run_id"])
    trainer, checkpoints = make_trainer(cfg, logger, out / CHECKPOINTS, out,
                                        f"{job['family']}/{job['kind']}", kind=job["kind"])
    start = None if job["start"] is None else Path(job["start"])
    fit(trainer, checkpoints, module, data, start, out / FINISHED_FILE)


def main(argv: list[str] | None = None) -> int:
    """`python -m gnp.training.launch OUT/launch.json`: run one rank."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m gnp.training.launch OUT/launch.json", file=sys.stderr)
        return 2
    configure_environment()
    fit_rank(Path(args[0]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
