"""Synthetic histories: the encoder trained as a neural posterior estimator of the particle
filter's own model (docs/design.md §5, "posterior objective").

With the decoder frozen as the observation model read through the standardised latent
(`train.from_observation: frozen`), the particle filter and the GNP share one prior (each
object's box, `gnp.inference.particle_filter.prior_box`) and one likelihood. A history is then as
cheap as a decoder pass: a training geometry, θ drawn from its box, a random subset of its
grasps and labels drawn from p(y | grasp, θ). The grasp embeddings do not depend on θ or the
labels, so they are computed once for every training grasp; a batch costs the encoder alone.

`posterior_loss` scores −log q(z_θ | D_t) for every prefix t = 1..n of a history in one pass
(the pooled state of a prefix is a running max, sum and count), so one history teaches the
posterior after each number of grasps the evaluation meets. Minimising it over histories drawn
from prior × likelihood fits q to the posterior's moments (forward KL), the Gaussian that the
filter's particles moment-match to.

With `train.distil_weight` > 0 every batch also holds real histories of the training objects
with the particle filter's posterior after each prefix (`gnp.models.distil`), and `distil_loss`
scores q against it: the posterior estimator is then also taught on the labels it meets.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import torch
from torch import Tensor
from torch.distributions import Normal
from torch.utils.data import DataLoader, Dataset

from gnp.data.dataset import GraspDataset
from gnp.inference.particle_filter import prior_box
from gnp.models.components.encoder import Encoder
from gnp.models.config import DYNAMICS_DIM, TrainConfig
from gnp.models.datamodule import GraspDataModule
from gnp.models.distil import FilterTargets, cached_filter_targets, filter_targets
from gnp.models.gnp import GNP, ObservationModel


@dataclass(frozen=True)
class EmbeddedGeometries:
    """Every training grasp's embedding `[G_i, Eg]` grouped by geometry (the objects of one
    geometry share its shape, so their grasps are one pool), with each geometry's prior box in
    the latent's standardised coordinates `low`, `high` `[n_geometries, DYNAMICS_DIM]`."""

    grasps: tuple[Tensor, ...]
    low: Tensor
    high: Tensor

    def __len__(self) -> int:
        return len(self.grasps)


@torch.no_grad()
def embed_geometries(model: GNP, objects: GraspDataset,
                     stats: tuple[Tensor, Tensor] | None) -> EmbeddedGeometries:
    """Embed each training object's grasps with `model`'s (frozen) embedder, pooled by
    geometry; `stats` = (mean, std) of θ by which the latent reads as the dynamics."""
    mean, std = stats if stats is not None else (torch.zeros(DYNAMICS_DIM), torch.ones(DYNAMICS_DIM))
    by_geometry: dict[str, list[Tensor]] = {}
    boxes: dict[str, tuple[Tensor, Tensor]] = {}
    key = "geometry_id" if "geometry_id" in objects.objects.columns else "object_id"
    for i in range(len(objects)):
        item = objects[i]
        geometry = str(objects.objects[key].iloc[i])
        cloud = item["object_cloud"]
        emb = model.embed(cloud[None], item["grasps"][None], item["local"][None])[0]
        by_geometry.setdefault(geometry, []).append(emb)
        if geometry not in boxes:
            low, high = prior_box(cloud)
            boxes[geometry] = ((low - mean) / std, (high - mean) / std)
    names = list(by_geometry)
    return EmbeddedGeometries(tuple(torch.cat(by_geometry[g]) for g in names),
                              torch.stack([boxes[g][0] for g in names]),
                              torch.stack([boxes[g][1] for g in names]))


class _Draws(Dataset):
    """`length` draws of a geometry index, each geometry equally often per epoch."""

    def __init__(self, n_geometries: int, length: int):
        self.n, self.length = n_geometries, length

    def __len__(self) -> int:
        return self.length

    def __getitem__(self, i: int) -> int:
        return i % self.n


class HistoryBatch:
    """Collate of geometry indices into histories: `n` of the geometry's grasps in random order
    and θ uniform in its box (standardised), from its own seeded stream; with `targets`, as many
    real histories drawn from them (keys `real_*`)."""

    def __init__(self, geometries: EmbeddedGeometries, n: int, seed: int,
                 targets: FilterTargets | None = None):
        self.geometries = geometries
        self.n = min(n, min(len(g) for g in geometries.grasps))
        self.targets = targets
        self.generator = torch.Generator().manual_seed(seed)

    def __call__(self, indices: Sequence[int]) -> dict[str, Tensor]:
        g = self.geometries
        grasps = torch.stack([g.grasps[i][torch.randperm(len(g.grasps[i]), generator=self.generator)[:self.n]]
                              for i in indices])
        idx = torch.as_tensor(list(indices))
        low, high = g.low[idx], g.high[idx]
        u = torch.rand(low.shape, generator=self.generator)
        batch = {"grasps": grasps, "theta": low + (high - low) * u}
        if self.targets is not None:
            t = self.targets
            real = torch.randint(len(t), (len(indices),), generator=self.generator)
            batch |= {"real_grasps": t.grasps[real], "real_labels": t.labels[real],
                      "real_mean": t.mean[real], "real_var": t.var[real]}
        return batch


def synthetic_labels(model: GNP, grasps: Tensor, theta: Tensor, generator: torch.Generator | None = None
                     ) -> Tensor:
    """Labels `[B, n]` drawn from the decoder p(y | grasp, z = θ) (the observation model, with
    a frozen decoder) for embeddings `[B, n, Eg]` and standardised θ `[B, DYNAMICS_DIM]`."""
    z = torch.zeros(*theta.shape[:-1], model.decoder.latent_dim, dtype=theta.dtype, device=theta.device)
    z[..., :theta.shape[-1]] = theta
    p = model.logits(grasps, z.unsqueeze(-2)).squeeze(-2).sigmoid()
    return torch.bernoulli(p, generator=generator)


def prefix_states(encoder: Encoder, features: Tensor) -> Tensor:
    """Pooled states `[B, n, S]` of every prefix 1..n of per-grasp features `[B, n, F]`: a
    running max, and a running sum and count (the layout of `Encoder.pool`)."""
    parts = []
    if encoder.pools_max:
        parts.append(features.cummax(dim=-2).values)
    if encoder.pools_sum:
        count = torch.arange(1, features.shape[-2] + 1, dtype=features.dtype, device=features.device)
        parts += [features.cumsum(dim=-2), count.expand(*features.shape[:-1]).unsqueeze(-1)]
    return parts[0] if len(parts) == 1 else torch.cat(parts, dim=-1)


def prefix_posteriors(encoder: Encoder, grasps: Tensor, labels: Tensor) -> tuple[Tensor, Tensor]:
    """q(z | D_t) `(mu, sigma)` `[B, n, d]` after every prefix t = 1..n of histories of grasp
    embeddings `[B, n, Eg]` and labels `[B, n]`, in one encoder pass (`prefix_states`)."""
    return encoder.head(prefix_states(encoder, encoder.point_features(grasps, labels)))


def posterior_loss(model: GNP, grasps: Tensor, labels: Tensor, theta: Tensor) -> Tensor:
    """Mean over histories and prefixes t = 1..n of −log q(θ | D_t) (nats per history and t),
    θ standardised `[B, DYNAMICS_DIM]` under the first dims of q."""
    mu, sigma = prefix_posteriors(model.encoder, grasps, labels)
    d = theta.shape[-1]
    return -Normal(mu[..., :d], sigma[..., :d]).log_prob(theta.unsqueeze(-2)).sum(-1).mean()


def distil_loss(model: GNP, grasps: Tensor, labels: Tensor, mean: Tensor, var: Tensor) -> Tensor:
    """Mean over histories and prefixes of E_N(mean, var)[−log q(θ | D_t)] (nats), the
    filter's posterior mean and marginal variances `[B, n, d]` after each prefix: q's Gaussian
    cross-entropy from the filter's moment-matched one, in closed form per dimension."""
    mu, sigma = prefix_posteriors(model.encoder, grasps, labels)
    d = mean.shape[-1]
    mu, sigma = mu[..., :d], sigma[..., :d]
    nll = sigma.log() + 0.5 * math.log(2 * math.pi) + (var + (mean - mu) ** 2) / (2 * sigma**2)
    return nll.sum(-1).mean()


TARGETS_FILE = "filter_targets.pt"
"""The distilled filter's targets, kept in the training's folder (computed once, reused on resume)."""


class HistoriesDataModule(GraspDataModule):
    """Training batches of synthetic histories (`train.histories_per_epoch` an epoch,
    `train.history_batch_size` a batch, of `train.history_grasps` grasps each) on the training geometries; validation as
    `GraspDataModule`'s, on the real held-out grasps. `attach` embeds the grasps once, with the
    model that will be trained (its frozen embedder); with `train.distil_weight` > 0 the first
    training epoch runs the filter on the training objects' real histories (`gnp.models.distil`),
    its targets kept in the training's folder (`TARGETS_FILE`)."""

    def __init__(self, root, config: TrainConfig, family: str | None = None, seed: int = 0):
        super().__init__(root, config, family, seed)
        self.geometries: EmbeddedGeometries | None = None
        self.model: GNP | None = None
        self.observation: ObservationModel | None = None
        self.stats: tuple[Tensor, Tensor] | None = None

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
                                  self.seed)

        return compute() if folder is None else cached_filter_targets(folder / TARGETS_FILE, compute)

    def train_dataloader(self) -> DataLoader:
        if self.geometries is None:
            raise RuntimeError("HistoriesDataModule: call attach(model, stats) before training")
        cfg = self.config
        folder = Path(self.trainer.default_root_dir) if self.trainer is not None else None
        collate = HistoryBatch(self.geometries, cfg.history_grasps, self.seed,
                               self.filter_targets(folder))
        return DataLoader(_Draws(len(self.geometries), cfg.histories_per_epoch),
                          batch_size=cfg.history_batch_size, shuffle=True,
                          generator=torch.Generator().manual_seed(self.seed), collate_fn=collate)
