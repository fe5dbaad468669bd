"""Semi-amortized inference: a few gradient steps on the ELBO of the history, started from the
encoder's posterior (docs/design.md §6, "refined posterior").

One encoder pass gives q(z | D) for any history, at the price of an amortization gap: the
encoder's q is not the best Gaussian for this D. Refining its mean and log σ with Adam on
E_q[log p(D | z)] − KL(q ‖ q(z | D_0)) — the decoder as the likelihood, the model's prior (N(0, I)
for the GNP) — moves q
towards the posterior the decoder itself implies, which is what a particle filter computes with
its model (Kim et al. 2018, "Semi-amortized variational autoencoders").
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import Tensor
from torch.distributions import Normal, kl_divergence

from gnp.inference.belief import AmortizedModel

LR = 0.05
"""Adam's step size on the mean and log σ (z is standardised, so steps are in prior units)."""
SAMPLES = 16
"""Reparameterised draws of z per step."""


def refine(model: AmortizedModel, grasps: Tensor, labels: Tensor, mu: Tensor, sigma: Tensor,
           steps: int, generator: torch.Generator) -> tuple[Tensor, Tensor]:
    """`(mu, sigma)` `[d]` after `steps` Adam steps on the negative ELBO of the history
    (`grasps [n, Dx]`, `labels [n]`) from the encoder's `(mu, sigma)`; the model's weights are
    not touched."""
    mu = mu.detach().clone().requires_grad_(True)
    log_sigma = sigma.detach().log().requires_grad_(True)
    optimizer = torch.optim.Adam([mu, log_sigma], lr=LR)
    labels = labels.to(grasps.dtype)
    prior = Normal(*model.prior(()))
    with torch.enable_grad():
        for _ in range(steps):
            eps = torch.randn(SAMPLES, mu.shape[-1], generator=generator, dtype=mu.dtype)
            logits = model.logits(grasps, mu + log_sigma.exp() * eps)
            nll = F.binary_cross_entropy_with_logits(
                logits, labels.expand_as(logits), reduction="sum") / SAMPLES
            kl = kl_divergence(Normal(mu, log_sigma.exp()), prior).sum()
            mu.grad, log_sigma.grad = torch.autograd.grad(nll + kl, [mu, log_sigma])
            optimizer.step()
    return mu.detach(), log_sigma.detach().exp()
