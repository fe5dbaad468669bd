"""Training objectives: the GNP's negative ELBO (paper Eq. 1), optionally with dynamics
supervision, and plain BCE for the PF model (docs/design.md §5)."""

from __future__ import annotations

from typing import NamedTuple

import torch
import torch.nn.functional as F
from torch import Tensor

from gnp.models.components import gaussian
from gnp.models.gnp import GNP, Batch, ObservationModel


class LossTerms(NamedTuple):
    """`loss` is what is minimised; `bce` is per target grasp, `kl` and `dynamics_nll` per
    object (nats)."""

    loss: Tensor
    bce: Tensor
    kl: Tensor
    dynamics_nll: Tensor


def dynamics_nll(mu: Tensor, scale: Tensor, dynamics: Tensor) -> Tensor:
    """−log q(θ | D) of the true normalised dynamics θ `[B, DYNAMICS_DIM]` under the marginal of
    as many first dims of q: `[B]`."""
    return -gaussian.log_prob(*gaussian.leading(mu, scale, dynamics.shape[-1]), dynamics)


def gnp_loss(model: GNP, batch: Batch, partial_size: int, kl_weight: float = 1.0,
             dynamics_weight: float = 0.0,
             dynamics_stats: tuple[Tensor, Tensor] | None = None) -> LossTerms:
    """Negative ELBO of Eq. 1 per target grasp: mean BCE + kl_weight · KL / M, plus
    dynamics_weight · −log q(θ | D) per object when asked.

    D_T = all context grasps ∪ all targets; D_t = the first `partial_size` context grasps (the
    caller shuffles); q(z | D_0) = N(0, I). BCE is of the target labels under one reparameterised
    z ~ q(z | D_T) per object. Dividing the per-object KL by M keeps the ELBO's balance of
    Σ_targets log p against one KL while reporting a per-grasp loss.

    The auxiliary term (docs/design.md §5, "dynamics supervision") is the mean over objects of the
    Gaussian NLL of each training object's true dynamics under q(z | D_T) and, for t > 0,
    q(z | D_t): it ties the first five latent dimensions to CoM, mass and friction, which the
    ELBO alone lets the latent ignore. `dynamics_stats` = (mean, std) `[DYNAMICS_DIM]` standardises
    θ first.
    """
    enc = model.encoder
    ctx, tgt = model.embed_batch(batch)
    f_ctx = enc.point_features(ctx, batch["context_labels"])
    f_tgt = enc.point_features(tgt, batch["target_labels"])
    pooled_t = enc.pool(f_ctx[:, :partial_size])
    pooled_full = enc.merge(pooled_t, enc.pool(torch.cat([f_ctx[:, partial_size:], f_tgt], 1)))
    mu_t, scale_t = enc.head(pooled_t)
    mu_full, scale_full = enc.head(pooled_full)
    z = gaussian.draws(mu_full, scale_full, torch.randn_like(mu_full).unsqueeze(-2))
    logits = model.logits(tgt, z).squeeze(1)
    bce = F.binary_cross_entropy_with_logits(logits, batch["target_labels"].to(logits.dtype))
    kl = gaussian.kl(mu_full, scale_full, mu_t, scale_t).mean()
    loss = bce + kl_weight * kl / logits.shape[-1]
    theta = batch["dynamics"]
    if dynamics_stats is not None:
        theta = (theta - dynamics_stats[0]) / dynamics_stats[1]
    if mu_full.shape[-1] < theta.shape[-1]:  # a latent too small to read as the dynamics
        return LossTerms(loss, bce, kl, torch.full_like(kl, float("nan")))
    nll = dynamics_nll(mu_full, scale_full, theta)
    if partial_size > 0:
        nll = 0.5 * (nll + dynamics_nll(mu_t, scale_t, theta))
    nll = nll.mean()
    if dynamics_weight > 0:
        loss = loss + dynamics_weight * nll
    return LossTerms(loss, bce, kl, nll.detach())


def observation_loss(model: ObservationModel, batch: Batch) -> Tensor:
    """Mean BCE of every labelled grasp in the batch (context and targets) given true dynamics."""
    grasps = torch.cat([batch["context_grasps"], batch["target_grasps"]], 1)
    local = torch.cat([batch["context_local"], batch["target_local"]], 1)
    labels = torch.cat([batch["context_labels"], batch["target_labels"]], 1)
    emb = model.embed(batch["object_cloud"], grasps, local)
    logits = model.logits(emb, batch["dynamics"].unsqueeze(1)).squeeze(1)
    return F.binary_cross_entropy_with_logits(logits, labels.to(logits.dtype))
