"""Batches of training objects for the GNP and observation-model modules (paper Eq. 1).

Training batches split each object's `train` grasps at random into a context and targets, with
one full-context size T per batch (drawn from `TrainConfig.full_context`, capped so that every
object in the batch has T context grasps and its targets); validation batches use all of an
object's `train` grasps as context and its held-out `val` grasps as targets, in stored order so
that validation is the same every epoch.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import lightning as L
import torch
from pydantic import ValidationError
from torch import Tensor
from torch.utils.data import DataLoader, Dataset

from gnp.config import Config
from gnp.data import store
from gnp.data.dataset import GraspDataset
from gnp.data.generate import read_manifest
from gnp.model_config import DYNAMICS_DIM, GRASP_DIM, TrainConfig

Item = dict[str, Tensor]
_GRASP_KEYS = ("grasps", "local", "labels")
COMPATIBLE_FIELDS = ("features", "grasps.force", "dynamics")
"""Config fields that decide how a dataset's inputs are normalised: they must match the
training config's, else the models would see other inputs when used on new objects."""


def check_compatible(cfg: Config, root: Path) -> dict:
    """The dataset's manifest, after checking that `COMPATIBLE_FIELDS` match `cfg`'s.

    Raises `DatasetError` naming the manifest and every field that differs.
    """
    manifest = read_manifest(root)
    path = root / store.MANIFEST
    try:
        made_with = Config.model_validate(manifest["config"])
    except (KeyError, ValidationError) as e:
        raise store.DatasetError(f"{path}: no valid config ({e})") from None
    diffs = []
    for name in COMPATIBLE_FIELDS:
        group, _, field = name.partition(".")
        have = getattr(made_with, group).model_dump(mode="json")
        want = getattr(cfg, group).model_dump(mode="json")
        for key in [field] if field else sorted(want):
            if have.get(key) != want[key]:
                diffs.append(f"{group}.{key} = {have.get(key)} in the dataset, {want[key]} in "
                             f"config {cfg.name!r}")
    if diffs:
        raise store.DatasetError(f"{path}: dataset made with another feature config: "
                                 + "; ".join(diffs))
    return manifest


def _take(item: Item, index: Tensor | slice) -> Item:
    return {k: item[k][index] for k in _GRASP_KEYS}


def _stack(objects: Sequence[Item], context: Sequence[Item], targets: Sequence[Item]) -> Item:
    """The batch dict of `gnp.models.modules`."""
    batch = {
        "object_cloud": torch.stack([o["object_cloud"] for o in objects]),
        "dynamics": torch.stack([o["dynamics"] for o in objects]),
    }
    for prefix, parts in (("context", context), ("target", targets)):
        for key in _GRASP_KEYS:
            batch[f"{prefix}_{key}"] = torch.stack([p[key] for p in parts])
    return batch


def random_batch(objects: int, context: int, targets: int, points: int, local_points: int,
                 generator: torch.Generator) -> Item:
    """A batch of the `_stack` layout with random inputs (dynamics uniform in [-1, 1]), for
    benchmarks and tests."""

    def normal(*shape: int) -> Tensor:
        return torch.randn(*shape, generator=generator)

    def labels(n: int) -> Tensor:
        return torch.randint(0, 2, (objects, n), generator=generator).float()

    return {
        "object_cloud": normal(objects, points, 3),
        "context_grasps": normal(objects, context, GRASP_DIM),
        "context_local": normal(objects, context, local_points, 3),
        "context_labels": labels(context),
        "target_grasps": normal(objects, targets, GRASP_DIM),
        "target_local": normal(objects, targets, local_points, 3),
        "target_labels": labels(targets),
        "dynamics": torch.rand(objects, DYNAMICS_DIM, generator=generator) * 2 - 1,
    }


class ContextSplit:
    """Collate of training batches: one T and target count per batch (the only place T is
    drawn), a random split per object."""

    def __init__(self, config: TrainConfig, seed: int):
        self.config = config
        self.generator = torch.Generator().manual_seed(seed)

    def reseed(self, worker_id: int) -> None:
        """`worker_init_fn`: each worker (and epoch) gets its own stream, seeded by the loader."""
        self.generator.manual_seed(torch.initial_seed())

    def sizes(self, available: int) -> tuple[int, int]:
        """(T, number of targets) for a batch whose smallest object has `available` grasps."""
        cfg = self.config
        cap = max(0, available - (cfg.targets or 1))
        low, high = cfg.full_context or (cap, cap)
        size = int(torch.randint(min(low, cap), min(high, cap) + 1, (), generator=self.generator))
        rest = available - size
        return size, rest if cfg.targets is None else min(cfg.targets, rest)

    def __call__(self, items: list[Item]) -> Item:
        size, n_targets = self.sizes(min(len(item["labels"]) for item in items))
        context, targets = [], []
        for item in items:
            order = torch.randperm(len(item["labels"]), generator=self.generator)
            context.append(_take(item, order[:size]))
            targets.append(_take(item, order[size : size + n_targets]))
        return _stack(items, context, targets)


class _Validation(Dataset):
    """Pairs (object with its train grasps, the same object with its val grasps)."""

    def __init__(self, train: GraspDataset, val: GraspDataset):
        index = {oid: j for j, oid in enumerate(val.objects["object_id"])}
        self.pairs = [(i, index[oid]) for i, oid in enumerate(train.objects["object_id"])
                      if oid in index]
        self.train, self.val = train, val

    def __len__(self) -> int:
        return len(self.pairs)

    def __getitem__(self, i: int) -> tuple[Item, Item]:
        a, b = self.pairs[i]
        return self.train[a], self.val[b]


def validation_batch(pairs: list[tuple[Item, Item]]) -> Item:
    """Context = the first train grasps, targets = the first val grasps (as many as all have)."""
    objects, held_out = zip(*pairs, strict=True)
    n_context = min(len(o["labels"]) for o in objects)
    n_targets = min(len(v["labels"]) for v in held_out)
    return _stack(objects, [_take(o, slice(n_context)) for o in objects],
                  [_take(v, slice(n_targets)) for v in held_out])


def training_dynamics_stats(root: str | Path, family: str | None = None) -> tuple[list[float], list[float]]:
    """`GraspDataModule.dynamics_stats` without setting one up: the (family's) training objects'
    θ mean and std, which a GNP trained with `train.dynamics_standardise` reads its latent by."""
    families = None if family is None else (family,)
    return _moments(GraspDataset(root, "train", ("train",), families).dynamics)


def _moments(dynamics: Tensor) -> tuple[list[float], list[float]]:
    return dynamics.mean(0).tolist(), dynamics.std(0).tolist()


class GraspDataModule(L.LightningDataModule):
    """Training objects of a dataset folder (optionally one family), batched for Eq. 1."""

    def __init__(self, root: str | Path, config: TrainConfig, family: str | None = None,
                 seed: int = 0):
        super().__init__()
        self.root = Path(root)
        self.config = config
        self.family = family
        self.seed = seed
        self.split = ContextSplit(config, seed)
        self.train_set: GraspDataset | None = None
        self.val_set: _Validation | None = None

    def dynamics_stats(self) -> tuple[list[float], list[float]]:
        """Mean and standard deviation of the training objects' normalised dynamics θ."""
        if self.train_set is None:
            raise RuntimeError("dynamics_stats: call setup() first")
        return _moments(self.train_set.dynamics)

    def setup(self, stage: str | None = None) -> None:
        """Read the dataset (once); `DatasetError` if it lacks columns, objects or val grasps."""
        if self.train_set is not None:
            return
        families = None if self.family is None else (self.family,)
        which = "split 'train'" + ("" if self.family is None else f", family {self.family!r}")
        train = GraspDataset(self.root, "train", ("train",), families)
        if len(train) == 0:
            raise store.DatasetError(f"{self.root}: no training objects ({which}, role 'train')")
        val = _Validation(train, GraspDataset(self.root, "train", ("val",), families))
        if len(val) == 0:
            raise store.DatasetError(f"{self.root}: no validation grasps ({which}, role 'val')")
        self.train_set, self.val_set = train, val

    def _loader(self, dataset: Dataset, **kwargs) -> DataLoader:
        workers = self.config.num_workers
        return DataLoader(dataset, batch_size=self.config.batch_size, num_workers=workers,
                          persistent_workers=workers > 0, **kwargs)

    def train_dataloader(self) -> DataLoader:
        return self._loader(
            self.train_set, shuffle=True, collate_fn=self.split,
            generator=torch.Generator().manual_seed(self.seed),
            worker_init_fn=self.split.reseed if self.config.num_workers else None,
        )

    def val_dataloader(self) -> DataLoader:
        return self._loader(self.val_set, collate_fn=validation_batch)
