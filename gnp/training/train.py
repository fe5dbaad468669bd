"""Training the GNP (paper Eq. 1) or the particle-filter observation model of one family.

`train` reads top to bottom as the steps of a training: check the dataset against the config,
find the training's folder and the checkpoint to resume from, continue or start its MLflow run
(`gnp.models.train_run`), fit (`trainer`; on several devices one process per rank, `launch`),
evaluate the kept checkpoint (`train.checkpoint`) on the held-out grasps (`gnp.models.metrics`, the latent probe on the
test objects and, for the posterior objective, its fit to the filter there:
`gnp.evaluation.posterior_fit`), and log and register the model (`gnp.models.export`,
`train_run`). A finished training found again is returned as it is: nothing is trained,
evaluated or registered.
"""

from __future__ import annotations

import json
import logging
import shutil
from collections.abc import Sequence
from pathlib import Path

import lightning as L
import mlflow
import torch
from lightning.pytorch.callbacks import Callback

from gnp import tracking
from gnp.config import Config, ConfigError
from gnp.data.dataset import GraspDataset
from gnp.evaluation.beliefs import belief_tags
from gnp.evaluation.posterior_fit import posterior_fit
from gnp.evaluation.probe import latent_probe
from gnp.models import registry, train_run
from gnp.models.datamodule import check_compatible
from gnp.models.gnp import GNP
from gnp.models.identity import CHECKPOINTS, FINISHED_FILE, KINDS, RUN_ID_FILE, Kind, default_out
from gnp.models.metrics import evaluate_gnp, evaluate_observation
from gnp.models.training import TrainResult
from gnp.training.distil import filter_targets, own_ig_orders
from gnp.training.histories import HistoriesDataModule
from gnp.training.launch import launch
from gnp.training.trainer import (fit, kept_checkpoint, make_datamodule, make_module, make_trainer,
                                  resume_point)

log = logging.getLogger(__name__)


FIT_HISTORIES = 2
"""Histories per test object on which a posterior-objective GNP's fit to the filter is measured."""


def held_out_posterior_fit(cfg: Config, model: GNP, data: HistoriesDataModule,
                           objects: GraspDataset) -> dict[str, float]:
    """The fit of a posterior-objective GNP to the filter (`gnp.evaluation.posterior_fit`) on
    `FIT_HISTORIES` histories of `train.history_grasps` of each test object's evaluation grasps, the
    filter as the distilled one (`train.distil_particles`): random orderings (`fit_*`), and the
    histories the GNP's own information gain picks among those grasps (`own_ig_fit_*`), which
    are the ones it meets in a sweep."""
    args = (data.observation, objects, data.stats, cfg.train.history_grasps, FIT_HISTORIES,
            cfg.train.distil_particles, cfg.seed)
    orders = own_ig_orders(model, objects, data.stats, cfg.train.history_grasps, FIT_HISTORIES,
                           cfg.seed)
    own = posterior_fit(model, filter_targets(model, *args, orders=orders))
    return posterior_fit(model, filter_targets(model, *args)) | {f"own_ig_{k}": v for k, v in own.items()}


def _family(cfg: Config, family: str | None) -> str:
    names = [f.name for f in cfg.families]
    if family is None:
        if len(names) != 1:
            raise ConfigError(f"config {cfg.name!r} has families {names}: name the one to train")
        return names[0]
    if family not in names:
        raise ConfigError(f"config {cfg.name!r} has no family {family!r} (it has {names})")
    return family


def _reused(cfg: Config, kind: Kind, family: str, out: Path, uri: str) -> TrainResult | None:
    """The result of a finished training that `train_run.finished_run` finds, from its run's
    metrics and `finished.json` (an observation model may come from another config's run, and
    takes this config's `@NAME-latest` alias, which `registry.resolve` pairs a GNP by)."""
    if (found := train_run.finished_run(cfg, kind, family, out, uri)) is None:
        return None
    run, mv = found
    done = json.loads((out / FINISHED_FILE).read_text())
    metrics = run.data.metrics
    client = mlflow.MlflowClient(uri)
    experiment = client.get_experiment(run.info.experiment_id).name
    client.set_registered_model_alias(mv.name, registry.latest_alias(cfg.name), mv.version)
    log.info("%s/%s already trained and registered (%d epochs, experiment %r): reusing %s",
             family, kind, done["epochs"], experiment, registry.version_uri(mv))
    return TrainResult(
        kind=kind, family=family, tracking_uri=uri, experiment=experiment, run_id=run.info.run_id,
        model_uri=registry.version_uri(mv), registered_name=registry.registered_name(family, kind),
        version=str(mv.version),
        checkpoint=kept_checkpoint(cfg, kind, done), best_val_bce=done["best_val_bce"],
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
    `out_dir` (default `gnp.models.identity.default_out`). `callbacks` are added to the
    Lightning trainer's.
    """
    if kind not in KINDS:
        raise ConfigError(f"kind must be one of {KINDS}, got {kind!r}")
    family = _family(cfg, family)
    root = Path(dataset_root)
    manifest = check_compatible(cfg, root)
    data = make_datamodule(kind, cfg, root, family)
    data.setup("fit")

    # The training's folder and the checkpoint to resume from.
    out = Path(out_dir) if out_dir is not None else default_out(
        cfg, manifest["dataset_hash"], family, kind)
    ckpt_dir = out / CHECKPOINTS
    if not resume:
        shutil.rmtree(ckpt_dir, ignore_errors=True)
    if cfg.train.threads is not None:
        torch.set_num_threads(cfg.train.threads)
    L.seed_everything(cfg.seed, workers=True, verbose=False)
    module = make_module(kind, cfg, data)
    start = resume_point(module, ckpt_dir) if resume else None

    # Its MLflow run: a finished, registered training is returned as it is.
    uri = tracking.tracking_uri(tracking_uri)
    if start is not None and (reused := _reused(cfg, kind, family, out, uri)) is not None:
        return reused
    logger, new_run = train_run.run_logger(cfg, kind, family, manifest, root, out, uri,
                                           start is not None)
    trainer, checkpoints = make_trainer(cfg, logger, ckpt_dir, out, f"{family}/{kind}", callbacks,
                                        kind)  # checks devices
    if new_run:
        logger.log_hyperparams(tracking.flatten(cfg.model_dump(mode="json")))
        tracking.log_dataset(mlflow.MlflowClient(uri), logger.run_id, root, "train")
    out.mkdir(parents=True, exist_ok=True)
    (out / RUN_ID_FILE).write_text(logger.run_id)
    ranks = len(trainer.device_ids) * trainer.num_nodes
    log.info("training %s/%s on %s -> %s%s (MLflow run %s, ranks: %d)", family, kind, root, out,
             f", resuming {start.name}" if start else "", logger.run_id, ranks)

    # Fit, unless the fit had finished before (and evaluation or registration did not).
    finished = out / FINISHED_FILE
    if start is not None and finished.is_file():
        done = json.loads(finished.read_text())
        log.info("%s/%s already trained (%d epochs): reusing %s", family, kind, done["epochs"],
                 done["best_checkpoint"])
    elif ranks > 1:
        if callbacks:
            raise ConfigError("callbacks: only for a training on one device (train.devices: 1)")
        done = launch(cfg, root, kind, family, out, start, logger.run_id, uri, ranks)
    else:
        done = fit(trainer, checkpoints, module, data, start, finished)
    kept, best_bce, epochs = kept_checkpoint(cfg, kind, done), done["best_val_bce"], done["epochs"]

    # Evaluate the kept checkpoint: validation grasps, and the latent probe on the test objects.
    trained = type(module).load_from_checkpoint(kept, map_location="cpu").model.eval()
    batches = list(data.val_dataloader())
    probe: dict[str, float] = {}
    if kind == "gnp":
        evaluation = evaluate_gnp(trained, batches, seed=cfg.seed)
        test = GraspDataset(root, "test", ("eval",), (family,))
        if len(test):
            probe = latent_probe(trained, data.train_set, test)
            if isinstance(data, HistoriesDataModule) and data.observation is not None:
                probe |= held_out_posterior_fit(cfg, trained, data, test)
    else:
        evaluation = evaluate_observation(trained, batches)

    # Log the evaluation and the model in the run, and register it.
    version, model_uri = train_run.record(cfg, kind, family, manifest["dataset_hash"],
                                          logger.run_id, uri, trained, batches[0], evaluation,
                                          probe, best_bce,
                                          belief_tags(cfg.evaluation) if kind == "gnp" else None)
    return TrainResult(
        kind=kind, family=family, tracking_uri=uri, experiment=cfg.name, run_id=logger.run_id,
        model_uri=model_uri, registered_name=registry.registered_name(family, kind),
        version=version, checkpoint=kept, best_val_bce=best_bce, epochs=epochs,
        evaluation=evaluation, probe=probe,
    )
