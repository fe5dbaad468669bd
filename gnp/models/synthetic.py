"""Synthetic objects for the GNP's training: the particle filter's own model as a simulator
(docs/design.md §5, "synthetic objects").

A synthetic object keeps a training object's geometry and grasps, takes new dynamics θ drawn
from the particle filter's prior (`gnp.data.prior.prior_box`) and labels drawn from the trained
observation model p(y | grasp, θ). Trained on such objects, the dynamics term −log q(θ | D)
amortizes the posterior that the particle filter computes with the same prior and likelihood,
with a fresh θ per geometry in every batch instead of the dataset's few.
"""

from __future__ import annotations

import torch
from torch import Tensor

from gnp.data.prior import prior_box
from gnp.models.gnp import Batch, ObservationModel


class SyntheticObjects:
    """Relabels each object of a training batch, with probability `fraction`, as a synthetic
    object (torch's global RNG, seeded by `lightning.seed_everything`)."""

    def __init__(self, observation: ObservationModel, fraction: float):
        if not 0 < fraction <= 1:
            raise ValueError(f"fraction must be in (0, 1], got {fraction}")
        self.observation = observation.eval().requires_grad_(False)
        self.fraction = fraction

    def to(self, device: torch.device | str) -> SyntheticObjects:
        self.observation.to(device)
        return self

    @torch.no_grad()
    def __call__(self, batch: Batch) -> dict[str, Tensor]:
        """`batch` with the chosen objects' `dynamics` and context and target labels replaced."""
        cloud = batch["object_cloud"]
        chosen = torch.rand(cloud.shape[0], device=cloud.device) < self.fraction
        out = dict(batch)
        if not chosen.any():
            return out
        low, high = prior_box(cloud[chosen])
        theta = low + (high - low) * torch.rand_like(low)
        n_context = batch["context_labels"].shape[1]
        grasps = torch.cat([batch["context_grasps"], batch["target_grasps"]], 1)[chosen]
        local = torch.cat([batch["context_local"], batch["target_local"]], 1)[chosen]
        emb = self.observation.embed(cloud[chosen], grasps, local)
        p = self.observation.logits(emb, theta.unsqueeze(1)).squeeze(1).sigmoid()
        labels = torch.bernoulli(p).to(batch["context_labels"].dtype)
        for key, value in (("dynamics", theta), ("context_labels", labels[:, :n_context]),
                           ("target_labels", labels[:, n_context:])):
            out[key] = batch[key].clone()
            out[key][chosen] = value.to(batch[key].dtype)
        return out
