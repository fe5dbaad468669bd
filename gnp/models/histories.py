"""Synthetic histories: the encoder trained as a neural posterior estimator of the particle
filter's own model (docs/design.md §5, "posterior objective").

With the decoder frozen as the observation model read through the standardised latent
(`train.from_observation: frozen`), the particle filter and the GNP share one prior (each
object's box, `gnp.data.prior.prior_box`) and one likelihood. A history is then as cheap as a
decoder pass: a training geometry, θ drawn from its box, a random subset of its grasps and
labels drawn from p(y | grasp, θ). The grasp embeddings do not depend on θ or the labels, so
they are computed once for every training grasp; a batch costs the encoder alone.

`posterior_loss` scores −log q(z_θ | D_t) for every prefix t = 1..n of a history in one pass
(the pooled state of a prefix is a running max, sum and count), so one history teaches the
posterior after each number of grasps the evaluation meets. Minimising it over histories drawn
from prior × likelihood fits q to the posterior's moments (forward KL), the Gaussian that the
filter's particles moment-match to.

With `train.distil_weight` > 0 every batch also holds real histories of the training objects
with the particle filter's posterior after each prefix (`gnp.models.distil`), and `distil_loss`
scores q against it: the posterior estimator is then also taught on the labels it meets.

The data module that serves these batches, and runs the filter for those targets, is
`gnp.training.histories.HistoriesDataModule`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch
from torch import Tensor

from gnp.data.dataset import GraspDataset
from gnp.data.prior import prior_box
from gnp.model_config import DYNAMICS_DIM
from gnp.models.components import gaussian
from gnp.models.components.encoder import Encoder
from gnp.models.components.support import BoxLogit
from gnp.models.distil import FilterTargets
from gnp.models.gnp import GNP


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


class HistoryBatch:
    """Collate of geometry indices into histories: `n` of the geometry's grasps in random order
    and θ uniform in its box (standardised; the box as `low`, `high`), from its own seeded
    stream; with `targets`, as many real histories drawn from them (keys `real_*`)."""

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
        batch = {"grasps": grasps, "theta": low + (high - low) * u, "low": low, "high": high}
        if self.targets is not None:
            t = self.targets
            real = torch.randint(len(t), (len(indices),), generator=self.generator)
            batch |= {"real_grasps": t.grasps[real], "real_labels": t.labels[real],
                      "real_mean": t.mean[real], "real_var": t.var[real]}
            for name in ("cov", "logit_mean", "logit_cov"):
                if getattr(t, name) is not None:
                    batch[f"real_{name}"] = getattr(t, name)[real]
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
    """q(z | D_t) `(mu, scale)` `[B, n, d]` (L `[B, n, d, d]`) after every prefix t = 1..n of histories of grasp
    embeddings `[B, n, Eg]` and labels `[B, n]`, in one encoder pass (`prefix_states`)."""
    return encoder.head(prefix_states(encoder, encoder.point_features(grasps, labels)))


def posterior_loss(model: GNP, grasps: Tensor, labels: Tensor, theta: Tensor,
                   support: BoxLogit | None = None) -> Tensor:
    """Mean over histories and prefixes t = 1..n of −log q(θ | D_t) (nats per history and t),
    θ standardised `[B, DYNAMICS_DIM]` under the first dims of q; for a q on the prior box
    (`support`: the histories' boxes), of its logit coordinates u(θ) (the Jacobian of the map
    does not depend on q, so this fits the same q)."""
    mu, scale = gaussian.leading(*prefix_posteriors(model.encoder, grasps, labels), theta.shape[-1])
    target = theta if support is None else support.logit(theta)
    return -gaussian.log_prob(mu, scale, target.unsqueeze(-2)).mean()


def distil_loss(model: GNP, grasps: Tensor, labels: Tensor, mean: Tensor, spread: Tensor) -> Tensor:
    """Mean over histories and prefixes of E_N(mean, C)[−log q(θ | D_t)] (nats), the filter's
    posterior mean `[B, n, d]` and covariance C `[B, n, d, d]` (or, for a diagonal q, its marginal
    variances `[B, n, d]`) after each prefix: q's Gaussian cross-entropy from the filter's
    moment-matched one, in closed form (`gaussian.cross_entropy`). For a q on the prior box, the
    moments are those of the filter's particles' logit coordinates (`FilterTargets.logit_mean`)."""
    mu, scale = gaussian.leading(*prefix_posteriors(model.encoder, grasps, labels), mean.shape[-1])
    return gaussian.cross_entropy(mu, scale, mean, spread).mean()
