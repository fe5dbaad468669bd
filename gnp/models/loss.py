"""Training objectives: the GNP's negative ELBO (paper Eq. 1) and plain BCE for the PF model."""

from __future__ import annotations

from typing import NamedTuple

import torch
import torch.nn.functional as F
from torch import Tensor

from gnp.models.gnp import GNP, Batch, ObservationModel


class LossTerms(NamedTuple):
    """`loss` is what is minimised; `bce` is per target grasp, `kl` per object (nats)."""

    loss: Tensor
    bce: Tensor
    kl: Tensor


def kl_diag_gaussian(mu_q: Tensor, sigma_q: Tensor, mu_p: Tensor, sigma_p: Tensor) -> Tensor:
    """KL(N(mu_q, sigma_q²) ‖ N(mu_p, sigma_p²)) of diagonal Gaussians, summed over dim -1."""
    log_ratio = torch.log(sigma_q) - torch.log(sigma_p)
    ratio2 = torch.exp(2 * log_ratio)
    return 0.5 * (ratio2 + ((mu_q - mu_p) / sigma_p) ** 2 - 1 - 2 * log_ratio).sum(-1)


def gnp_loss(model: GNP, batch: Batch, partial_size: int, kl_weight: float = 1.0) -> LossTerms:
    """Negative ELBO of Eq. 1 per target grasp: mean BCE + kl_weight · KL / M.

    D_T = all context grasps ∪ all targets; D_t = the first `partial_size` context grasps (the
    caller shuffles); q(z | D_0) = N(0, I). BCE is of the target labels under one reparameterised
    z ~ q(z | D_T) per object. Dividing the per-object KL by M keeps the ELBO's balance of
    Σ_targets log p against one KL while reporting a per-grasp loss.
    """
    enc = model.encoder
    obj = model.embedder.embed_object(batch["object_cloud"])
    ctx = model.embedder.embed_grasps(obj, batch["context_grasps"], batch["context_local"])
    tgt = model.embedder.embed_grasps(obj, batch["target_grasps"], batch["target_local"])
    f_ctx = enc.point_features(ctx, batch["context_labels"])
    f_tgt = enc.point_features(tgt, batch["target_labels"])
    pooled_t = enc.pool(f_ctx[:, :partial_size])
    pooled_full = torch.maximum(pooled_t, enc.pool(torch.cat([f_ctx[:, partial_size:], f_tgt], 1)))
    mu_t, sigma_t = enc.head(pooled_t)
    mu_full, sigma_full = enc.head(pooled_full)
    z = mu_full + sigma_full * torch.randn_like(mu_full)
    logits = model.logits(tgt, z.unsqueeze(1)).squeeze(1)
    bce = F.binary_cross_entropy_with_logits(logits, batch["target_labels"].to(logits.dtype))
    kl = kl_diag_gaussian(mu_full, sigma_full, mu_t, sigma_t).mean()
    return LossTerms(bce + kl_weight * kl / logits.shape[-1], bce, kl)


def observation_loss(model: ObservationModel, batch: Batch) -> Tensor:
    """Mean BCE of every labelled grasp in the batch (context and targets) given true dynamics."""
    grasps = torch.cat([batch["context_grasps"], batch["target_grasps"]], 1)
    local = torch.cat([batch["context_local"], batch["target_local"]], 1)
    labels = torch.cat([batch["context_labels"], batch["target_labels"]], 1)
    emb = model.embed(batch["object_cloud"], grasps, local)
    logits = model.logits(emb, batch["dynamics"].unsqueeze(1)).squeeze(1)
    return F.binary_cross_entropy_with_logits(logits, labels.to(logits.dtype))
