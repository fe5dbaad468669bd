"""The data module of the posterior objective (docs/design.md §5): synthetic histories of the
training geometries (`gnp.models.histories`) and, with `train.distil_weight` > 0, the distilled
filter's targets, which it runs IBIS for (`gnp.training.distil`). Running the filter puts it in
training, above the beliefs (docs/design.md §12).
"""

from __future__ import annotations

import copy
import logging
from pathlib import Path

import torch
from torch import Tensor
from torch.utils.data import DataLoader, Dataset

from gnp.model_config import TrainConfig
from gnp.models.datamodule import GraspDataModule
from gnp.models.distil import FilterTargets, cached_filter_targets, concat_targets
from gnp.models.gnp import GNP, ObservationModel
from gnp.models.histories import EmbeddedGeometries, HistoryBatch, embed_geometries
from gnp.training.distil import filter_targets, own_ig_orders

log = logging.getLogger(__name__)


class _Draws(Dataset):
    """`length` draws of a geometry index, each geometry equally often per epoch."""

    def __init__(self, n_geometries: int, length: int):
        self.n, self.length = n_geometries, length

    def __len__(self) -> int:
        return self.length

    def __getitem__(self, i: int) -> int:
        return i % self.n


TARGETS_FILE = "filter_targets.pt"
"""The distilled filter's targets, kept in the training's folder (computed once, reused on resume)."""
OWN_IG_TARGETS_FILE = "filter_targets_own_ig_{epoch}.pt"
"""The targets of the `train.distil_own_ig_epochs` round at the start of an epoch, kept beside them."""


class HistoriesDataModule(GraspDataModule):
    """Training batches of synthetic histories (`train.histories_per_epoch` an epoch,
    `train.history_batch_size` a batch, of `train.history_grasps` grasps each) on the training geometries; validation as
    `GraspDataModule`'s, on the real held-out grasps. `attach` embeds the grasps once, with the
    model that will be trained (its frozen embedder); with `train.distil_weight` > 0 the first
    training epoch runs the filter on the training objects' real histories (`gnp.training.distil`),
    its targets kept in the training's folder (`TARGETS_FILE`)."""

    def __init__(self, root, config: TrainConfig, family: str | None = None, seed: int = 0):
        super().__init__(root, config, family, seed)
        self.geometries: EmbeddedGeometries | None = None
        self.model: GNP | None = None
        self.observation: ObservationModel | None = None
        self.stats: tuple[Tensor, Tensor] | None = None
        self._targets: dict[str | int, FilterTargets | None] = {}
        """The targets read or computed so far: "base", then each round's by its epoch."""

    def attach(self, model: GNP, stats: tuple[Tensor, Tensor] | None,
               observation: ObservationModel | None = None) -> None:
        if self.config.distil_weight > 0 and observation is None:
            raise ValueError("train.distil_weight > 0 distils the filter on the observation model: "
                             "attach it")
        self.setup("fit")
        self.model, self.observation, self.stats = model, observation, stats
        self.geometries = embed_geometries(model, self.train_set, stats)

    def filter_targets(self, folder: Path | None) -> FilterTargets | None:
        """The distilled filter's targets (None when `train.distil_weight` is 0), read from
        `folder` or computed and kept there (not kept without a folder)."""
        cfg = self.config
        if cfg.distil_weight == 0:
            return None

        def compute() -> FilterTargets:
            return filter_targets(self.model, self.observation, self.train_set, self.stats,
                                  cfg.history_grasps, cfg.distil_histories, cfg.distil_particles,
                                  self.seed, ig_fraction=cfg.distil_ig_fraction)

        return compute() if folder is None else cached_filter_targets(folder / TARGETS_FILE, compute)

    def own_ig_targets(self, folder: Path | None, epoch: int) -> FilterTargets:
        """The filter's posteriors on the histories the model, as it is at the start of `epoch`,
        picks by its own information gain (a `train.distil_own_ig_epochs` round), kept in
        `folder` (`OWN_IG_TARGETS_FILE`) so that a resumed training reads the same round."""
        cfg = self.config

        def compute() -> FilterTargets:
            seed = self.seed + epoch
            snapshot = copy.deepcopy(self.model).cpu().float().eval()  # the model in training stays put
            log.info("distil: epoch %d round: the GNP picks %d histories of each of %d training "
                     "objects by its own information gain", epoch, cfg.distil_own_ig_histories,
                     len(self.train_set))
            orders = own_ig_orders(snapshot, self.train_set, self.stats, cfg.history_grasps,
                                   cfg.distil_own_ig_histories, seed)
            return filter_targets(snapshot, self.observation, self.train_set, self.stats,
                                  cfg.history_grasps, cfg.distil_own_ig_histories,
                                  cfg.distil_particles, seed, orders=orders)

        if folder is None:
            return compute()
        return cached_filter_targets(folder / OWN_IG_TARGETS_FILE.format(epoch=epoch), compute)

    def train_dataloader(self) -> DataLoader:
        """An epoch's batches; with `train.distil_own_ig_epochs` the trainer reloads them every
        epoch (`make_trainer`), with the rounds so far among the targets and a seed per epoch."""
        if self.geometries is None:
            raise RuntimeError("HistoriesDataModule: call attach(model, stats) before training")
        cfg = self.config
        folder = Path(self.trainer.default_root_dir) if self.trainer is not None else None
        epoch = self.trainer.current_epoch if self.trainer is not None else 0
        if "base" not in self._targets:
            self._targets["base"] = self.filter_targets(folder)
        for e in cfg.distil_own_ig_epochs:
            if e <= epoch and e not in self._targets:
                self._targets[e] = self.own_ig_targets(folder, e)
        targets = self._targets["base"]
        rounds = [self._targets[e] for e in cfg.distil_own_ig_epochs if e <= epoch]
        if targets is not None and rounds:
            targets = concat_targets([targets, *rounds])
        seed = self.seed + epoch if cfg.distil_own_ig_epochs else self.seed
        collate = HistoryBatch(self.geometries, cfg.history_grasps, seed, targets)
        return DataLoader(_Draws(len(self.geometries), cfg.histories_per_epoch),
                          batch_size=cfg.history_batch_size, shuffle=True,
                          generator=torch.Generator().manual_seed(seed), collate_fn=collate)
