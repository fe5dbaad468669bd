"""Importance-weighted amortized posterior: the encoder's q(z | D) as the proposal of
self-normalised importance sampling against the decoder's likelihood of the history
(docs/design.md §6, "importance-weighted posterior").

The encoder amortizes the posterior its decoder implies, up to an amortization gap (on
ShapeNet-style objects its mean sits a few tenths of a posterior standard deviation away from a
10,000-particle filter's, its spread is right). K draws from q widened by `WIDEN`, weighted by
prior × likelihood of the history / proposal, correct that mean where q already points, at the
cost of K decoder passes over the history per update. With a prior box on the latent dims that
read as the dynamics, a frozen decoder's weighted draws sample the particle filter's own
posterior.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor
from torch.distributions import Normal

from gnp.inference.belief import AmortizedModel
from gnp.models.components import gaussian
from gnp.models.components.support import BoxLogit

WIDEN = 1.5
"""The proposal's σ over q's: heavier than q, so that the weights can move the mean by more
than q's own spread without a few draws taking all the weight."""


def log_prior(model: AmortizedModel, z: Tensor, box: tuple[Tensor, Tensor] | None = None) -> Tensor:
    """log p(z) `[K]` of draws `z [K, d]`: the model's prior N(0, I), or uniform (up to a constant)
    on `box` = (low, high) `[b]` over the first b dims and the model's prior on the others."""
    mu0 = model.prior(())[0]
    log_p = Normal(mu0.to(z), torch.ones_like(mu0).to(z)).log_prob(z)
    if box is None:
        return log_p.sum(-1)
    low, high = (b.to(z) for b in box)
    b = low.shape[-1]
    inside = ((z[:, :b] >= low) & (z[:, :b] <= high)).all(-1)
    return torch.where(inside, log_p[:, b:].sum(-1), -math.inf)


def importance_sample(
    model: AmortizedModel, grasps: Tensor, labels: Tensor, mu: Tensor, scale: Tensor, n: int,
    generator: torch.Generator, box: tuple[Tensor, Tensor] | None = None,
    support: BoxLogit | None = None,
) -> tuple[Tensor, Tensor]:
    """`n` draws `[n, d]` from q widened by WIDEN (its scale, σ or L, times WIDEN) and their
    self-normalised weights `[n]` (float64) under prior × Π p(y_i | x_i, z) of the history
    `grasps [m, Dx]`, `labels [m]`. If no draw has prior support (q entirely outside the box),
    the weights are equal: q alone. For a q on the prior box (`support`) the draws are made in its
    logit coordinates and mapped to z, their proposal density carried over by the map's Jacobian."""
    scale = WIDEN * scale
    u = gaussian.draws(mu, scale, torch.randn(n, mu.shape[-1], generator=generator, dtype=mu.dtype))
    log_proposal = gaussian.log_prob(mu, scale, u)
    z = u
    if support is not None:
        z = support.latent(u)
        log_proposal = log_proposal - support.log_det(u)
    logits = model.logits(grasps, z)
    log_lik = -F.binary_cross_entropy_with_logits(
        logits, labels.to(logits.dtype).expand_as(logits), reduction="none").sum(-1)
    log_w = (log_prior(model, z, box) + log_lik - log_proposal).double()
    if not torch.isfinite(log_w).any():
        return z, torch.full((n,), 1.0 / n, dtype=torch.float64)
    return z, torch.softmax(log_w, 0)


def effective_sample_size(weights: Tensor) -> float:
    """1 / Σ w² of normalised weights: how many equally weighted draws they are worth."""
    return float(1.0 / (weights.double() ** 2).sum())
