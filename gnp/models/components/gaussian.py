"""q's Gaussian family (docs/design.md §5, "posterior family"): diagonal, N(μ, diag σ²), or full
covariance, N(μ, L Lᵀ) with L lower-triangular and a positive diagonal (`ModelConfig.
encoder_covariance`).

A posterior is `(mu, scale)`: `mu [..., d]` and `scale` either σ `[..., d]` or L `[..., d, d]`
(one more dimension than `mu`). Every consumer of q — the training losses, sampling, entropies,
the linearised information gain, sigma points — goes through these functions, so that either
family works wherever q is used. The full family carries the correlations of the filter's
posterior (on Boxes, mass against friction after a few grasps), which a diagonal q drops.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor
from torch.distributions import MultivariateNormal, Normal, kl_divergence


def is_full(mu: Tensor, scale: Tensor) -> bool:
    """Whether `scale` is a Cholesky factor `[..., d, d]` (else σ `[..., d]`)."""
    return scale.dim() == mu.dim() + 1


def lower_triangular(sigma: Tensor, below: Tensor) -> Tensor:
    """L `[..., d, d]` with diagonal `sigma [..., d]` and the d(d-1)/2 entries `below`
    `[..., d(d-1)/2]` under it, row by row (`torch.tril_indices(d, d, -1)`'s order)."""
    d = sigma.shape[-1]
    rows, cols = torch.tril_indices(d, d, -1, device=sigma.device)
    scale = torch.diag_embed(sigma)
    scale[..., rows, cols] = below
    return scale


def marginal_std(mu: Tensor, scale: Tensor) -> Tensor:
    """Each dimension's standard deviation `[..., d]`."""
    return scale.square().sum(-1).sqrt() if is_full(mu, scale) else scale


def leading(mu: Tensor, scale: Tensor, d: int) -> tuple[Tensor, Tensor]:
    """The marginal of the first `d` dimensions (for L, its leading block is that marginal's
    Cholesky factor)."""
    return mu[..., :d], (scale[..., :d, :d] if is_full(mu, scale) else scale[..., :d])


def draws(mu: Tensor, scale: Tensor, eps: Tensor) -> Tensor:
    """μ + scale · ε for standard normal `eps [..., S, d]` -> `[..., S, d]`."""
    if is_full(mu, scale):
        return mu.unsqueeze(-2) + eps @ scale.mT
    return mu.unsqueeze(-2) + scale.unsqueeze(-2) * eps


def log_prob(mu: Tensor, scale: Tensor, x: Tensor) -> Tensor:
    """log q(x) `[...]` (summed over the dimensions) of `x [..., d]` broadcasting against q."""
    if is_full(mu, scale):
        return MultivariateNormal(mu, scale_tril=scale).log_prob(x)
    return Normal(mu, scale).log_prob(x).sum(-1)


def kl(mu: Tensor, scale: Tensor, mu_other: Tensor, scale_other: Tensor) -> Tensor:
    """KL(q ‖ q_other) `[...]` of two posteriors of one family."""
    if is_full(mu, scale):
        return kl_divergence(MultivariateNormal(mu, scale_tril=scale),
                             MultivariateNormal(mu_other, scale_tril=scale_other))
    return kl_divergence(Normal(mu, scale), Normal(mu_other, scale_other)).sum(-1)


def entropy(mu: Tensor, scale: Tensor) -> Tensor:
    """Entropy (nats, float64) `[...]`: ½ d log(2πe) + log |L| (Σ log σ for the diagonal)."""
    d = mu.shape[-1]
    sigma = (scale.diagonal(dim1=-2, dim2=-1) if is_full(mu, scale) else scale).to(torch.float64)
    return 0.5 * d * math.log(2 * math.pi * math.e) + sigma.log().sum(-1)


def variance_along(mu: Tensor, scale: Tensor, directions: Tensor) -> Tensor:
    """gᵀ Σ g `[n]` for each row g of `directions [n, d]` (one posterior `[d]`)."""
    if is_full(mu, scale):
        return (directions @ scale).square().sum(-1)
    return directions.square() @ scale.square()


def sigma_points(mu: Tensor, scale: Tensor) -> Tensor:
    """The 2d sigma points `[2d, d]` of one posterior, μ ± √d Lᵢ (Lᵢ the i-th column of L, σᵢ eᵢ
    for the diagonal): with equal weights their mean and covariance are q's exactly."""
    d = mu.shape[-1]
    columns = scale.mT if is_full(mu, scale) else torch.diag_embed(scale)
    offsets = columns * math.sqrt(d)
    return torch.cat([mu + offsets, mu - offsets])


def cross_entropy(mu: Tensor, scale: Tensor, mean: Tensor, spread: Tensor) -> Tensor:
    """E_N(mean, C)[−log q(x)] `[...]` (nats) in closed form: the target's mean `[..., d]` and its
    covariance C `[..., d, d]`, or its marginal variances `[..., d]` for a diagonal q (which
    sees only C's diagonal)."""
    d = mu.shape[-1]
    const = 0.5 * d * math.log(2 * math.pi)
    if not is_full(mu, scale):
        var = spread if spread.dim() == mean.dim() else spread.diagonal(dim1=-2, dim2=-1)
        return (scale.log() + (var + (mean - mu) ** 2) / (2 * scale**2)).sum(-1) + const
    if spread.dim() == mean.dim():
        raise ValueError("a full-covariance q is fitted to the target's covariance [..., d, d], "
                         "got its marginal variances only")
    inverse = torch.linalg.solve_triangular(scale, torch.eye(d, dtype=scale.dtype, device=scale.device)
                                            .expand_as(scale), upper=False)
    trace = ((inverse @ spread) * inverse).sum((-2, -1))
    mahalanobis = (inverse @ (mean - mu).unsqueeze(-1)).squeeze(-1).square().sum(-1)
    log_det = scale.diagonal(dim1=-2, dim2=-1).log().sum(-1)
    return log_det + 0.5 * (trace + mahalanobis) + const
