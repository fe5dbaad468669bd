"""Training the GNP (paper Eq. 1) and the particle-filter observation model, tracked in MLflow.

`train` checks the dataset against the config, fits one Lightning module (best checkpoint by
validation BCE kept, plus the last one to resume from), evaluates the best model on the held-out
grasps and logs it to MLflow in the torch.export format, registered as `gnp-{family}-{kind}`.
Each training is one MLflow run in the config's experiment, tagged `gnp.stage=train`; a resumed
training continues its run when the parameters are the same. A training on several devices
(`train.devices`, `train.strategy`) fits in one `gnp.models.launch` subprocess per rank; rank 0
logs to the same run, so there is one run however many ranks.

The evaluation reports pooled validation AP of the GNP's posterior predictive (mean over latent
samples of q(z | first k train grasps)) for k in `EVAL_CONTEXTS`, the mean σ of q (posterior
contraction), the same decoder at z = 0 (a latent-free reference) and the observation model
given the true dynamics.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import warnings
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path
from typing import Literal

import lightning as L
import mlflow
import numpy as np
import torch
from lightning.pytorch.callbacks import Callback, EarlyStopping, ModelCheckpoint
from lightning.pytorch.loggers import MLFlowLogger
from mlflow.exceptions import MlflowException
from mlflow.models import ModelSignature
from mlflow.types import Schema, TensorSpec
from sklearn.metrics import average_precision_score
from torch import Tensor, nn

from gnp import tracking
from gnp.models import registry
from gnp.config import Config, ConfigError
from gnp.data.dataset import GraspDataset
from gnp.data.store import write_json
from gnp.evaluation.probe import latent_probe
from gnp.models.components.decoder import Decoder
from gnp.models.config import RUNTIME_TRAIN_FIELDS, observation_train_config
from gnp.models.datamodule import GraspDataModule, check_compatible
from gnp.models.gnp import GNP, Batch, ObservationModel
from gnp.models.modules import GNPModule, ObservationModule

log = logging.getLogger(__name__)

Kind = Literal["gnp", "observation"]
KINDS: tuple[Kind, ...] = ("gnp", "observation")
EVAL_CONTEXTS = (0, 1, 5, 10, 25, 50)
EVAL_SAMPLES = 32
"""Latent samples per object for the posterior predictive in the evaluation."""
RESUMABLE_FIELDS = RUNTIME_TRAIN_FIELDS | {"epochs", "patience"}
"""TrainConfig fields that may differ between a checkpoint and the training that resumes it."""
DEFAULT_ROOT = Path("runs")
RUN_ID_FILE = "mlflow_run_id"
FINISHED_FILE = "finished.json"
"""Written when a training ends (max epochs or early stop): a rerun reuses it instead of fitting on."""
LAUNCH_FILE = "launch.json"
"""What the ranks of a multi-device training need (`gnp.models.launch`)."""


@dataclass(frozen=True)
class TrainResult:
    """Where a trained model is (checkpoint, MLflow run and registry) and its evaluation."""

    kind: Kind
    family: str
    tracking_uri: str
    experiment: str
    run_id: str
    model_uri: str
    registered_name: str
    version: str | None
    best_checkpoint: Path
    best_val_bce: float
    epochs: int
    """Epochs completed, counting those before a resume."""
    evaluation: dict[str, float] = field(default_factory=dict)
    probe: dict[str, float] = field(default_factory=dict)
    """The latent probe on the dataset's test objects (`gnp.evaluation.probe`); empty without any."""
    reused: bool = False
    """A finished, registered training found again: nothing was trained, evaluated or registered."""


def registered_name(family: str, kind: Kind) -> str:
    return f"gnp-{family}-{kind}"


def train_key(cfg: Config, dataset_hash: str, kind: Kind = "gnp") -> str:
    """Identity of a training: the dataset, the model and the train fields a resume must keep
    (for the observation model, only those it depends on)."""
    train = cfg.train if kind == "gnp" else observation_train_config(cfg.train)
    data = {"dataset": dataset_hash, "model": cfg.model.model_dump(mode="json"),
            "train": train.model_dump(mode="json", exclude=set(RESUMABLE_FIELDS))}
    blob = json.dumps(data, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def default_out(cfg: Config, dataset_hash: str, family: str, kind: Kind) -> Path:
    """`runs/NAME-KEY/FAMILY-KIND`: a rerun of the same training finds its checkpoints. A
    finished training of the same key under another config name is reused (variants that
    change only the GNP's loss share one observation model)."""
    key = train_key(cfg, dataset_hash, kind)
    own = DEFAULT_ROOT / f"{cfg.name}-{key}" / f"{family}-{kind}"
    if not (own / FINISHED_FILE).is_file():
        for other in sorted(DEFAULT_ROOT.glob(f"*-{key}/{family}-{kind}")):
            if (other / FINISHED_FILE).is_file():
                return other
    return own


def _one_latent(decoder: Decoder, grasp_emb: Tensor, z: Tensor) -> Tensor:
    """Probabilities under one latent per object, `[B, n, Eg]`, `[B, d] -> [B, n]`.

    The same as `decoder.logits(...).sigmoid()` for S = 1, without its shape-derived chunking,
    which torch.export would freeze to the example's batch size.
    """
    hidden = decoder.grasp_features(grasp_emb) + decoder.latent_layer(z).unsqueeze(-2)
    return decoder.rest(torch.relu(hidden)).squeeze(-1).sigmoid()


class GNPPredictor(nn.Module):
    """p(stable) of an object's target grasps given its labelled context, at the posterior mean.

    `forward(object_cloud [B,P,3], context_grasps [B,n,13], context_local [B,n,L,3],
    context_labels [B,n], target_grasps [B,M,13], target_local [B,M,L,3]) -> [B,M]`.
    """

    input_names = ("object_cloud", "context_grasps", "context_local", "context_labels",
                   "target_grasps", "target_local")

    def __init__(self, model: GNP):
        super().__init__()
        self.model = model

    def forward(self, object_cloud: Tensor, context_grasps: Tensor, context_local: Tensor,
                context_labels: Tensor, target_grasps: Tensor, target_local: Tensor) -> Tensor:
        m = self.model
        obj = m.embedder.embed_object(object_cloud)
        mu, _ = m.posterior(m.embedder.embed_grasps(obj, context_grasps, context_local),
                            context_labels)
        return _one_latent(m.decoder, m.embedder.embed_grasps(obj, target_grasps, target_local), mu)


class ObservationPredictor(nn.Module):
    """p(stable) of target grasps under given normalised dynamics.

    `forward(object_cloud [B,P,3], target_grasps [B,M,13], target_local [B,M,L,3],
    dynamics [B,5]) -> [B,M]`.
    """

    input_names = ("object_cloud", "target_grasps", "target_local", "dynamics")

    def __init__(self, model: ObservationModel):
        super().__init__()
        self.model = model

    def forward(self, object_cloud: Tensor, target_grasps: Tensor, target_local: Tensor,
                dynamics: Tensor) -> Tensor:
        emb = self.model.embed(object_cloud, target_grasps, target_local)
        return _one_latent(self.model.decoder, emb, dynamics)


def _ap(labels: list[Tensor], probs: list[Tensor]) -> float:
    y = torch.cat([t.flatten() for t in labels]).numpy()
    if not y.any():
        return float("nan")
    return float(average_precision_score(y, torch.cat([p.flatten() for p in probs]).numpy()))


def _median_object_ap(labels: list[Tensor], probs: list[Tensor]) -> float:
    """Median over objects (rows) with a stable target of each object's own AP."""
    y, p = torch.cat(labels).numpy(), torch.cat(probs).numpy()
    aps = [average_precision_score(yi, pi) for yi, pi in zip(y, p, strict=True) if yi.any()]
    return float(np.median(aps)) if aps else float("nan")


@torch.no_grad()
def evaluate_gnp(model: GNP, batches: Iterable[Batch], contexts: Sequence[int] = EVAL_CONTEXTS,
                 samples: int = EVAL_SAMPLES, seed: int = 0) -> dict[str, float]:
    """`ap_ctx_k` (pooled over objects), `ap_obj_ctx_k` (median per-object AP), `sigma_ctx_k`
    for each context size k all objects have, and `ap_z0`.

    The context is the first k of an object's train grasps, the targets its val grasps. Pooled
    AP rewards a latent that only shifts each object's overall stability level; per-object AP
    only rises when the posterior reorders an object's own grasps.
    """
    model.eval()
    g = torch.Generator().manual_seed(seed)
    probs: dict[int, list[Tensor]] = {k: [] for k in contexts}
    sigmas: dict[int, list[Tensor]] = {k: [] for k in contexts}
    prior, labels = [], []
    smallest = None
    for batch in batches:
        obj = model.embedder.embed_object(batch["object_cloud"])
        ctx = model.embedder.embed_grasps(obj, batch["context_grasps"], batch["context_local"])
        tgt = model.embedder.embed_grasps(obj, batch["target_grasps"], batch["target_local"])
        h = model.decoder.grasp_features(tgt)
        n = ctx.shape[1]
        smallest = n if smallest is None else min(smallest, n)
        for k in contexts:
            if k > n:
                continue
            mu, sigma = model.posterior(ctx[:, :k], batch["context_labels"][:, :k])
            eps = torch.randn(*mu.shape[:-1], samples, mu.shape[-1], generator=g)
            z = mu.unsqueeze(-2) + sigma.unsqueeze(-2) * eps
            probs[k].append(model.decoder.logits(h, z).sigmoid().mean(-2))
            sigmas[k].append(sigma.mean(-1))
        zero = torch.zeros(h.shape[0], 1, model.decoder.latent_dim)
        prior.append(model.decoder.logits(h, zero).squeeze(-2).sigmoid())
        labels.append(batch["target_labels"])
    out = {}
    for k in contexts:
        if smallest is not None and k <= smallest:
            out[f"ap_ctx_{k}"] = _ap(labels, probs[k])
            out[f"ap_obj_ctx_{k}"] = _median_object_ap(labels, probs[k])
            out[f"sigma_ctx_{k}"] = float(torch.cat(sigmas[k]).mean())
    out["ap_z0"] = _ap(labels, prior)
    return out


@torch.no_grad()
def evaluate_observation(model: ObservationModel, batches: Iterable[Batch]) -> dict[str, float]:
    """`ap_dynamics`: validation AP of the observation model given each object's true dynamics."""
    model.eval()
    predictor = ObservationPredictor(model)
    probs, labels = [], []
    for batch in batches:
        probs.append(predictor(*(batch[k] for k in predictor.input_names)))
        labels.append(batch["target_labels"])
    return {"ap_dynamics": _ap(labels, probs)}


def _family(cfg: Config, family: str | None) -> str:
    names = [f.name for f in cfg.families]
    if family is None:
        if len(names) != 1:
            raise ConfigError(f"config {cfg.name!r} has families {names}: name the one to train")
        return names[0]
    if family not in names:
        raise ConfigError(f"config {cfg.name!r} has no family {family!r} (it has {names})")
    return family


def _module(kind: Kind, cfg: Config) -> L.LightningModule:
    if kind == "gnp":
        # The data module draws the full-context size T; the module must not draw it again.
        return GNPModule(cfg.model, cfg.train.model_copy(update={"full_context": None}))
    return ObservationModule(cfg.model, observation_train_config(cfg.train))


def _resume_point(module: L.LightningModule, ckpt_dir: Path) -> Path | None:
    """The newest loadable checkpoint of `ckpt_dir`, checked against the module's config."""
    found = sorted(ckpt_dir.glob("*.ckpt"),
                   key=lambda p: (p.name != "last.ckpt", -p.stat().st_mtime))
    for path in found:
        try:
            saved = torch.load(path, map_location="cpu", weights_only=False)["hyper_parameters"]
        except Exception as e:  # a checkpoint cut short by a kill: try the next one
            log.warning("%s: not loadable (%s), skipped", path, e)
            continue
        diffs = [f"{group}.{key}: {saved[group].get(key)} -> {value}"
                 for group in ("model_config", "train_config")
                 for key, value in module.hparams[group].items()
                 if saved[group].get(key) != value
                 and not (group == "train_config" and key in RESUMABLE_FIELDS)]
        if diffs:
            raise ConfigError(f"{path}: trained with another config ({'; '.join(diffs)}); "
                              "train with resume=False or another out_dir")
        return path
    return None


def _dataset_run(client: mlflow.MlflowClient, dataset_hash: str) -> str | None:
    """The newest MLflow run of stage `dataset` tagged with this dataset hash, if any."""
    ids = [e.experiment_id for e in client.search_experiments()]
    runs = client.search_runs(
        ids, f"tags.`gnp.stage` = 'dataset' and tags.`gnp.dataset_hash` = '{dataset_hash}'",
        max_results=1, order_by=["attributes.start_time DESC"])
    return runs[0].info.run_id if runs else None


def _close_stale_run(client: mlflow.MlflowClient, out: Path) -> None:
    """Mark the run recorded in `out` KILLED if it is still RUNNING: its process died (killed
    before its first checkpoint, or its run is not continued) and could not end it."""
    try:
        run = client.get_run((out / RUN_ID_FILE).read_text().strip())
    except (OSError, MlflowException):
        return
    if run.info.status == "RUNNING":
        log.warning("MLflow run %s of %s was left RUNNING by a killed training: marked KILLED",
                    run.info.run_id, out)
        client.set_terminated(run.info.run_id, "KILLED")


def _logger(cfg: Config, kind: Kind, family: str, manifest: dict, root: Path, out: Path,
            uri: str, resuming: bool) -> tuple[MLFlowLogger, bool]:
    """The MLflow logger of this training, and whether its run is new (no run is started yet).

    A resumed training continues the run recorded in `out` unless a parameter changed (MLflow
    params are write-once); a new run then names the old one in `gnp.resumed_from`.
    """
    client = mlflow.MlflowClient(uri)
    params = tracking.flatten(cfg.model_dump(mode="json"))
    previous = None
    if resuming:
        try:
            previous = client.get_run((out / RUN_ID_FILE).read_text().strip())
        except (OSError, MlflowException):
            previous = None
    if previous is not None and all(previous.data.params.get(k, v) == v
                                    for k, v in params.items()):
        return MLFlowLogger(tracking_uri=uri, run_id=previous.info.run_id), False
    _close_stale_run(client, out)
    tags = {"gnp.stage": "train", "gnp.kind": kind, "gnp.family": family,
            **tracking.lineage_tags(cfg), "gnp.dataset_hash": manifest["dataset_hash"],
            "gnp.dataset_path": str(root.resolve()), "gnp.out_dir": str(out.resolve())}
    if (dataset_run := _dataset_run(client, manifest["dataset_hash"])) is not None:
        tags["gnp.dataset_run_id"] = dataset_run
    if previous is not None:
        tags["gnp.resumed_from"] = previous.info.run_id
    tracking.experiment_id(client, cfg.name)
    return MLFlowLogger(experiment_name=cfg.name, run_name=f"train-{family}-{kind}",
                        tracking_uri=uri, tags=tags), True


def _example(kind: Kind, batch: Batch) -> tuple[np.ndarray, ...]:
    names = (GNPPredictor if kind == "gnp" else ObservationPredictor).input_names
    return tuple(batch[name][:2].numpy() for name in names)


def _signature(kind: Kind, example: tuple[np.ndarray, ...]) -> ModelSignature:
    """Objects, points and grasps are variable dimensions; feature sizes (xyz, 13, 5) are not."""
    names = (GNPPredictor if kind == "gnp" else ObservationPredictor).input_names
    inputs = [TensorSpec(a.dtype, (-1,) * (a.ndim - 1)
                         + ((-1,) if name.endswith("labels") else (a.shape[-1],)), name)
              for name, a in zip(names, example, strict=True)]
    return ModelSignature(Schema(inputs), Schema([TensorSpec(np.dtype(np.float32), (-1, -1))]))


def _log_model(kind: Kind, model: GNP | ObservationModel, example_batch: Batch,
               name: str) -> mlflow.models.model.ModelInfo:
    """Log the predictor of `model` (torch.export format) in the active run and register it.

    The model's own weights and config go with it (`extra_files/weights.pt`), from which
    `gnp.models.registry` rebuilds the full GNP or observation model for evaluation."""
    predictor = (GNPPredictor(model) if kind == "gnp" else ObservationPredictor(model)).eval()
    example = _example(kind, example_batch)
    requirements = [f"{p}=={metadata.version(p)}" for p in ("torch", "numpy", "mlflow")]
    with tempfile.TemporaryDirectory() as tmp:
        weights = registry.save_weights(Path(tmp) / registry.WEIGHTS_FILE, kind, model)
        return mlflow.pytorch.log_model(
            predictor, name=kind, input_example=example, signature=_signature(kind, example),
            registered_model_name=name, pip_requirements=requirements, extra_files=[str(weights)],
        )


class EpochProgress(Callback):
    """One log line per finished epoch (from rank 0): `FAMILY/KIND epoch i/N: val/bce …`."""

    def __init__(self, label: str):
        self.label = label

    def on_train_epoch_end(self, trainer: L.Trainer, pl_module: L.LightningModule) -> None:
        if not trainer.is_global_zero:
            return
        values = {k: float(v) for k, v in trainer.callback_metrics.items()
                  if k.startswith(("val/", "train/loss"))}
        log.info("%s epoch %d/%d: %s", self.label, trainer.current_epoch + 1, trainer.max_epochs,
                 ", ".join(f"{k} {v:.4f}" for k, v in sorted(values.items())))


def _trainer(cfg: Config, logger: MLFlowLogger, ckpt_dir: Path, out: Path, label: str,
             callbacks: Sequence[Callback] = ()) -> tuple[L.Trainer, ModelCheckpoint]:
    """The Lightning trainer of a training (`label`: FAMILY/KIND, for its progress lines) and
    its best-checkpoint callback."""
    best = ModelCheckpoint(dirpath=ckpt_dir, filename="best-{epoch:03d}", monitor="val/bce",
                           mode="min", save_top_k=1, save_last=True)
    stop = [] if cfg.train.patience is None else [
        EarlyStopping(monitor="val/bce", mode="min", patience=cfg.train.patience)]
    trainer = L.Trainer(
        max_epochs=cfg.train.epochs, accelerator=cfg.train.accelerator,
        devices=cfg.train.devices, strategy=cfg.train.strategy, logger=logger,
        callbacks=[best, *stop, EpochProgress(label), *callbacks], enable_progress_bar=False,
        enable_model_summary=False, num_sanity_val_steps=0, log_every_n_steps=1,
        default_root_dir=out,
    )
    return trainer, best


def fit(trainer: L.Trainer, best: ModelCheckpoint, module: L.LightningModule,
        data: GraspDataModule, start: Path | None, finished: Path) -> dict:
    """Fit (from `start` if given); rank 0 writes `finished` (best checkpoint, its BCE, epochs)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "Checkpoint directory .* exists and is not empty")
        trainer.fit(module, datamodule=data, ckpt_path=start)
    done = {"best_checkpoint": best.best_model_path or best.last_model_path,
            "best_val_bce": float("nan") if best.best_model_score is None
            else float(best.best_model_score),
            "epochs": trainer.current_epoch}
    if trainer.is_global_zero:
        write_json(finished, done)
    return done


def _rendezvous(ranks: int) -> tuple[torch.distributed.TCPStore, int]:
    """The store where the ranks meet, and its port: on 127.0.0.1 only (the store rank 0 would
    start listens on every interface)."""
    listener = socket.socket()
    listener.bind(("127.0.0.1", 0))
    listener.listen()
    port = listener.getsockname()[1]
    store = torch.distributed.TCPStore("127.0.0.1", port, ranks, is_master=True,
                                       master_listen_fd=listener.detach(), wait_for_workers=False)
    return store, port


def _launch(cfg: Config, root: Path, kind: Kind, family: str, out: Path, start: Path | None,
            run_id: str, uri: str, ranks: int) -> dict:
    """Fit on `ranks` devices of this machine: one `python -m gnp.models.launch` process per
    rank, all started here (Lightning's own launcher reruns `sys.argv`, which cannot work inside
    a Prefect task or a notebook). When a rank fails the others are stopped."""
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
    command = [sys.executable, "-m", "gnp.models.launch", str(spec)]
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
                           f"see its output above; rerun to resume from {out / 'checkpoints'}")
    return json.loads(finished.read_text())


def fit_rank(spec: Path) -> None:
    """One rank of a multi-device training described by `spec` (see `_launch`)."""
    job = json.loads(Path(spec).read_text())
    cfg = Config.model_validate(job["config"])
    out = Path(job["out"])
    if cfg.train.threads is not None:
        torch.set_num_threads(cfg.train.threads)
    data = GraspDataModule(job["dataset"], cfg.train, job["family"], seed=cfg.seed)
    L.seed_everything(cfg.seed, workers=True, verbose=False)
    module = _module(job["kind"], cfg)
    logger = MLFlowLogger(tracking_uri=job["tracking_uri"], run_id=job["run_id"])
    trainer, best = _trainer(cfg, logger, out / "checkpoints", out, f"{job['family']}/{job['kind']}")
    start = None if job["start"] is None else Path(job["start"])
    fit(trainer, best, module, data, start, out / FINISHED_FILE)


def _reused(cfg: Config, kind: Kind, family: str, out: Path, uri: str) -> TrainResult | None:
    """The result of a finished training whose run and registered version exist and whose
    params are `cfg`'s: a rerun then evaluates, logs and registers nothing."""
    finished = out / FINISHED_FILE
    if not finished.is_file():
        return None
    client = mlflow.MlflowClient(uri)
    try:
        run = client.get_run((out / RUN_ID_FILE).read_text().strip())
    except (OSError, MlflowException):
        return None
    params = tracking.flatten(cfg.model_dump(mode="json"))
    name = registered_name(family, kind)
    if run.info.status != "FINISHED" or any(run.data.params.get(k, v) != v for k, v in params.items()):
        return None
    mv = registry.find_version(client, name, run.info.run_id)
    if mv is None or "gnp.weights_sha256" not in mv.tags:  # none, or one without its weights
        return None
    done = json.loads(finished.read_text())
    metrics = run.data.metrics
    log.info("%s/%s already trained and registered (%d epochs): reusing %s", family, kind,
             done["epochs"], registry.version_uri(mv))
    return TrainResult(
        kind=kind, family=family, tracking_uri=uri, experiment=cfg.name, run_id=run.info.run_id,
        model_uri=registry.version_uri(mv), registered_name=name, version=str(mv.version),
        best_checkpoint=Path(done["best_checkpoint"]), best_val_bce=done["best_val_bce"],
        epochs=done["epochs"],
        evaluation={k.removeprefix("eval/"): v for k, v in metrics.items() if k.startswith("eval/")},
        probe={k.removeprefix("probe/"): v for k, v in metrics.items() if k.startswith("probe/")},
        reused=True)


def train(cfg: Config, dataset_root: str | Path, kind: Kind = "gnp",
          tracking_uri: str | None = None, out_dir: str | Path | None = None,
          resume: bool = True, family: str | None = None,
          callbacks: Sequence[Callback] = ()) -> TrainResult:
    """Train one model of `kind` on a dataset folder; see the module docstring.

    Fails before training (and before any MLflow run), with the file and field named, when the
    dataset's features differ from `cfg`'s, a column is missing, there are no training objects
    or the checkpoint to resume was trained with another config. `resume=False` starts over in
    `out_dir` (default `default_out`). `callbacks` are added to the Lightning trainer's.
    """
    if kind not in KINDS:
        raise ConfigError(f"kind must be one of {KINDS}, got {kind!r}")
    family = _family(cfg, family)
    root = Path(dataset_root)
    manifest = check_compatible(cfg, root)
    data = GraspDataModule(root, cfg.train, family, seed=cfg.seed)
    data.setup("fit")
    out = Path(out_dir) if out_dir is not None else default_out(
        cfg, manifest["dataset_hash"], family, kind)
    ckpt_dir = out / "checkpoints"
    if not resume:
        shutil.rmtree(ckpt_dir, ignore_errors=True)
    if cfg.train.threads is not None:
        torch.set_num_threads(cfg.train.threads)
    L.seed_everything(cfg.seed, workers=True, verbose=False)
    module = _module(kind, cfg)
    start = _resume_point(module, ckpt_dir) if resume else None

    uri = tracking.tracking_uri(tracking_uri)
    if start is not None and (reused := _reused(cfg, kind, family, out, uri)) is not None:
        return reused
    logger, new_run = _logger(cfg, kind, family, manifest, root, out, uri, start is not None)
    trainer, best = _trainer(cfg, logger, ckpt_dir, out, f"{family}/{kind}", callbacks)  # checks devices
    if new_run:
        logger.log_hyperparams(tracking.flatten(cfg.model_dump(mode="json")))
        tracking.log_dataset(mlflow.MlflowClient(uri), logger.run_id, root, "train")
    out.mkdir(parents=True, exist_ok=True)
    (out / RUN_ID_FILE).write_text(logger.run_id)
    ranks = len(trainer.device_ids) * trainer.num_nodes
    log.info("training %s/%s on %s -> %s%s (MLflow run %s, ranks: %d)", family, kind, root, out,
             f", resuming {start.name}" if start else "", logger.run_id, ranks)
    finished = out / FINISHED_FILE
    if start is not None and finished.is_file():
        done = json.loads(finished.read_text())
        log.info("%s/%s already trained (%d epochs): reusing %s", family, kind, done["epochs"],
                 done["best_checkpoint"])
    elif ranks > 1:
        if callbacks:
            raise ConfigError("callbacks: only for a training on one device (train.devices: 1)")
        done = _launch(cfg, root, kind, family, out, start, logger.run_id, uri, ranks)
    else:
        done = fit(trainer, best, module, data, start, finished)
    best_path, best_bce, epochs = Path(done["best_checkpoint"]), done["best_val_bce"], done["epochs"]
    trained = type(module).load_from_checkpoint(best_path, map_location="cpu").model.eval()
    batches = list(data.val_dataloader())
    probe: dict[str, float] = {}
    if kind == "gnp":
        evaluation = evaluate_gnp(trained, batches, seed=cfg.seed)
        test = GraspDataset(root, "test", ("eval",), (family,))
        if len(test):
            probe = latent_probe(trained, data.train_set, test)
    else:
        evaluation = evaluate_observation(trained, batches)
    name = registered_name(family, kind)
    mlflow.set_tracking_uri(uri)
    with mlflow.start_run(run_id=logger.run_id):
        mlflow.log_metrics({f"eval/{k}": v for k, v in evaluation.items()}
                           | {f"probe/{k}": v for k, v in probe.items()}
                           | {"best/val_bce": best_bce})
        mlflow.log_dict(evaluation, "evaluation.json")
        if probe:
            mlflow.log_dict(probe, "probe.json")
        info = _log_model(kind, trained, batches[0], name)
    version = None if info.registered_model_version is None else str(info.registered_model_version)
    if version is not None:
        client = mlflow.MlflowClient(uri)
        registry.tag_version(client, client.get_model_version(name, version), {
            **tracking.lineage_tags(cfg), "gnp.train_key": train_key(cfg, manifest["dataset_hash"], kind),
            "gnp.dataset_hash": manifest["dataset_hash"], "gnp.config_name": cfg.name,
            "gnp.weights_sha256": registry.weights_digest(trained)}, cfg.name)
    return TrainResult(
        kind=kind, family=family, tracking_uri=uri, experiment=cfg.name, run_id=logger.run_id,
        model_uri=f"models:/{name}/{version}" if version else info.model_uri,
        registered_name=name, version=version, best_checkpoint=best_path,
        best_val_bce=best_bce, epochs=epochs, evaluation=evaluation, probe=probe,
    )


def summary(results: Sequence[TrainResult]) -> str:
    """The validation AP table (GNP per context size, z = 0, observation model), mean σ per
    context size, and where the MLflow runs and models are."""
    lines = []
    for family in dict.fromkeys(r.family for r in results):
        by_kind = {r.kind: r for r in results if r.family == family}
        lines.append(f"validation AP, family {family} (held-out grasps of the training objects)")
        if (gnp := by_kind.get("gnp")) is not None:
            sizes = [k for k in EVAL_CONTEXTS if f"ap_ctx_{k}" in gnp.evaluation]
            lines.append("  context grasps     " + "".join(f"{k:>8d}" for k in sizes))
            lines.append("  GNP AP             "
                         + "".join(f"{gnp.evaluation[f'ap_ctx_{k}']:8.3f}" for k in sizes))
            lines.append("  GNP mean sigma     "
                         + "".join(f"{gnp.evaluation[f'sigma_ctx_{k}']:8.3f}" for k in sizes))
            lines.append("  GNP per-object AP  "
                         + "".join(f"{gnp.evaluation[f'ap_obj_ctx_{k}']:8.3f}" for k in sizes))
            lines.append(f"  z = 0 ablation AP  {gnp.evaluation['ap_z0']:8.3f}")
            if gnp.probe:
                ks = sorted(int(k.rsplit("_", 1)[1]) for k in gnp.probe if k.startswith("com_r2_"))
                lines.append("  latent probe, test objects after k grasps " + "".join(f"{k:>7d}" for k in ks))
                for what in ("com_r2", "mass_r2", "friction_r2", "ap_own", "ap_other"):
                    lines.append(f"    {what:<38s}  " + "".join(f"{gnp.probe[f'{what}_ctx_{k}']:7.3f}" for k in ks))
        if (obs := by_kind.get("observation")) is not None:
            ap = obs.evaluation["ap_dynamics"]
            lines.append(f"  observation model AP (true dynamics) {ap:.3f}")
    if results:
        lines.append(f"MLflow {results[0].tracking_uri}, experiment {results[0].experiment!r}:")
    for r in results:
        lines.append(f"  {r.family}/{r.kind}: run {r.run_id}, model {r.model_uri}, "
                     f"{r.epochs} epochs, best val BCE {r.best_val_bce:.4f} ({r.best_checkpoint})")
    return "\n".join(lines)
