"""Lightning's side of a training: the module of a kind, its trainer, checkpoints and the fit.

The trainer keeps the checkpoint with the best validation BCE and the last epoch's (to resume
from, and the weights of `train.checkpoint: last`), stops early after `train.patience` epochs
without a better one, and logs one line per epoch; `fit` records where both are in
`finished.json`.
"""

from __future__ import annotations

import json
import logging
import warnings
from collections.abc import Sequence
from pathlib import Path

import lightning as L
import torch
from lightning.pytorch.callbacks import Callback, EarlyStopping, ModelCheckpoint
from lightning.pytorch.loggers import MLFlowLogger

from gnp.config import UNHASHED_DEFAULTS, Config, ConfigError
from gnp.data.generate import read_manifest
from gnp.data.store import write_json
from gnp.model_config import observation_train_config
from gnp.models.datamodule import GraspDataModule
from gnp.models.gnp import ObservationModel, init_from_observation
from gnp.models.identity import (FINISHED_FILE, LEGACY_TRAIN_VALUES, Kind, default_out,
                                 key_model_fields, key_train_fields)
from gnp.models.modules import GNPModule, ObservationModule
from gnp.models.synthetic import SyntheticObjects
from gnp.training.histories import HistoriesDataModule

log = logging.getLogger(__name__)
LAST = "last"
"""The last epoch's checkpoint file, `last.ckpt`."""


def make_datamodule(kind: Kind, cfg: Config, root: Path, family: str) -> GraspDataModule:
    """The batches a model of `kind` trains on: synthetic histories for a GNP whose
    `train.objective` is "posterior" (`gnp.training.histories`), else the dataset's objects."""
    cls = HistoriesDataModule if kind == "gnp" and cfg.train.objective == "posterior" else GraspDataModule
    return cls(root, cfg.train, family, seed=cfg.seed)


def make_module(kind: Kind, cfg: Config, data: GraspDataModule) -> L.LightningModule:
    """The Lightning module that trains a model of `kind` with `cfg`'s sizes and training on
    `data` (set up: a GNP standardising θ takes its training objects' mean and std; synthetic
    histories are embedded here, with the module's frozen embedder)."""
    if kind == "gnp":
        stats = data.dynamics_stats() if cfg.train.dynamics_standardise else None
        needs_observation = cfg.train.synthetic_fraction > 0 or cfg.train.from_observation != "no"
        observation = trained_observation(cfg, data) if needs_observation else None
        synthetic = None
        if cfg.train.synthetic_fraction > 0:
            synthetic = SyntheticObjects(observation, cfg.train.synthetic_fraction)
        module = GNPModule(cfg.model, cfg.train, stats, synthetic)
        if cfg.train.from_observation != "no":
            init_from_observation(module.model, observation, None if module.dynamics_stats is None
                                  else tuple(module.dynamics_stats))
        if cfg.train.from_observation == "frozen":
            module.model.embedder.requires_grad_(False)
            module.model.decoder.requires_grad_(False)
        if isinstance(data, HistoriesDataModule):
            data.attach(module.model, None if module.dynamics_stats is None
                        else tuple(module.dynamics_stats), observation)
        return module
    return ObservationModule(cfg.model, observation_train_config(cfg.train))


def trained_observation(cfg: Config, data: GraspDataModule) -> ObservationModel:
    """The finished observation model of `data`'s family and dataset (its default folder), which
    synthetic objects are labelled with and a warm start begins from; `ConfigError` naming the
    field that asked for it if it has not been trained."""
    manifest = read_manifest(data.root)
    out = default_out(cfg, manifest["dataset_hash"], data.family, "observation")
    finished = out / FINISHED_FILE
    if not finished.is_file():
        why = (f"train.synthetic_fraction: {cfg.train.synthetic_fraction} labels synthetic objects"
               if cfg.train.synthetic_fraction > 0
               else f"train.from_observation: {cfg.train.from_observation!r} starts the GNP")
        raise ConfigError(f"{why} with the observation model of family {data.family!r}, which is not "
                          f"trained yet ({finished} missing): train it first")
    path = json.loads(finished.read_text())["best_checkpoint"]
    return ObservationModule.load_from_checkpoint(path, map_location="cpu").model


def kept_checkpoint(cfg: Config, kind: Kind, done: dict) -> Path:
    """The checkpoint a finished training (`done`: its `finished.json`) evaluates and registers:
    the GNP's `train.checkpoint`, the observation model's best."""
    if kind != "gnp" or cfg.train.checkpoint == "best":
        return Path(done["best_checkpoint"])
    if "last_checkpoint" not in done:
        raise ConfigError("train.checkpoint: 'last' needs the last epoch's checkpoint, which this "
                          "training's finished.json (written before gnp kept it) does not name")
    return Path(done["last_checkpoint"])


def resume_point(module: L.LightningModule, ckpt_dir: Path) -> Path | None:
    """The newest loadable checkpoint of `ckpt_dir`, checked against the module's config on the
    fields a training's key holds (`key_train_fields`)."""
    found = sorted(ckpt_dir.glob("*.ckpt"),
                   key=lambda p: (p.name != f"{LAST}.ckpt", -p.stat().st_mtime))
    for path in found:
        try:
            saved = torch.load(path, map_location="cpu", weights_only=False)["hyper_parameters"]
        except Exception as e:  # a checkpoint cut short by a kill: try the next one
            log.warning("%s: not loadable (%s), skipped", path, e)
            continue
        kind = "observation" if isinstance(module, ObservationModule) else "gnp"
        saved["train_config"] = {**LEGACY_TRAIN_VALUES, **saved["train_config"]}
        saved["model_config"] = {**UNHASHED_DEFAULTS["model"], **saved["model_config"]}
        kept = {"model_config": key_model_fields(saved["model_config"], kind),
                "train_config": key_train_fields(saved["train_config"], kind)}
        wanted = {"model_config": key_model_fields(module.hparams["model_config"], kind),
                  "train_config": key_train_fields(module.hparams["train_config"], kind)}
        keys = {"model_config": sorted(kept["model_config"].keys() | wanted["model_config"].keys()),
                "train_config": list(wanted["train_config"])}
        diffs = [f"{group}.{key}: {saved[group].get(key)} -> {module.hparams[group].get(key)}"
                 for group in ("model_config", "train_config") for key in keys[group]
                 if kept[group].get(key) != wanted[group].get(key)]
        if diffs:
            raise ConfigError(f"{path}: trained with another config ({'; '.join(diffs)}); "
                              "train with resume=False or another out_dir")
        return path
    return None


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


Checkpoints = tuple[ModelCheckpoint, ModelCheckpoint]
"""A training's two checkpoint callbacks: the best validation BCE's, the last epoch's."""


def make_trainer(cfg: Config, logger: MLFlowLogger, ckpt_dir: Path, out: Path, label: str,
                 callbacks: Sequence[Callback] = (), kind: Kind = "gnp") -> tuple[L.Trainer, Checkpoints]:
    """The Lightning trainer of a training of `kind` (`label`: FAMILY/KIND, for its progress
    lines) and its checkpoint callbacks. `last.ckpt` is its own callback, written at every
    epoch's end: Lightning 2.6's `save_last` writes it only in an epoch that also writes a best
    checkpoint, so a resume would repeat every epoch since the best and the last epoch's weights
    be lost. A GNP with `train.distil_own_ig_epochs` reloads its batches every epoch, to take
    each round's targets in."""
    best = ModelCheckpoint(dirpath=ckpt_dir, filename="best-{epoch:03d}", monitor="val/bce",
                           mode="min", save_top_k=1)
    last = ModelCheckpoint(dirpath=ckpt_dir, filename=LAST, monitor=None, save_top_k=1,
                           enable_version_counter=False)
    stop = [] if cfg.train.patience is None else [
        EarlyStopping(monitor="val/bce", mode="min", patience=cfg.train.patience)]
    trainer = L.Trainer(
        max_epochs=cfg.train.epochs, accelerator=cfg.train.accelerator,
        devices=cfg.train.devices, strategy=cfg.train.strategy, logger=logger,
        callbacks=[best, last, *stop, EpochProgress(label), *callbacks], enable_progress_bar=False,
        enable_model_summary=False, num_sanity_val_steps=0, log_every_n_steps=1,
        default_root_dir=out,
        reload_dataloaders_every_n_epochs=int(kind == "gnp" and bool(cfg.train.distil_own_ig_epochs)),
    )
    return trainer, (best, last)


def fit(trainer: L.Trainer, checkpoints: Checkpoints, module: L.LightningModule,
        data: GraspDataModule, start: Path | None, finished: Path) -> dict:
    """Fit (from `start` if given); rank 0 writes `finished` (the best checkpoint, its BCE, the
    last epoch's checkpoint, epochs)."""
    best, last = checkpoints
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "Checkpoint directory .* exists and is not empty")
        trainer.fit(module, datamodule=data, ckpt_path=start)
    done = {"best_checkpoint": best.best_model_path or last.best_model_path,
            "best_val_bce": float("nan") if best.best_model_score is None
            else float(best.best_model_score),
            "last_checkpoint": last.best_model_path,
            "epochs": trainer.current_epoch}
    if trainer.is_global_zero:
        write_json(finished, done)
    return done
