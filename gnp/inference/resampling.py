"""Weights of a particle system: normalisation in log space, effective sample size, resampling."""

from __future__ import annotations

import torch
from torch import Tensor


def normalise(log_weights: Tensor) -> Tensor:
    """Normalised weights `[N]` (float64) from unnormalised log-weights."""
    return torch.softmax(log_weights.to(torch.float64), dim=0)


def ess(log_weights: Tensor) -> float:
    """Effective sample size 1 / Σ w² of the normalised weights, in [1, N]."""
    lw = log_weights.to(torch.float64)
    return float(torch.exp(2 * torch.logsumexp(lw, 0) - torch.logsumexp(2 * lw, 0)))


def systematic(log_weights: Tensor, generator: torch.Generator | None = None) -> Tensor:
    """Ancestor indices `[N]` by systematic resampling: one uniform, N evenly spaced points.

    Particle i is copied ⌊N wᵢ⌋ or ⌈N wᵢ⌉ times, the lowest-variance of the standard schemes.
    """
    w = normalise(log_weights)
    n = w.shape[0]
    u = (torch.rand((), generator=generator, dtype=torch.float64) + torch.arange(n)) / n
    cdf = torch.cumsum(w, 0)
    return torch.searchsorted(cdf, u, right=True).clamp_(max=n - 1)


def support(particles: Tensor, weights: Tensor, tolerance: float = 1e-9) -> tuple[Tensor, Tensor]:
    """The particles that carry the weight, and their weights: duplicates merged (exact), and the
    lightest particles dropped while their total weight stays within `tolerance`.

    Averaging any quantity in [0, 1] over the result differs from the full average by at most
    `tolerance`; after SIS collapses or IBIS resamples, far fewer particles remain to evaluate.
    """
    unique, inverse = torch.unique(particles, dim=0, return_inverse=True)
    merged = torch.zeros(unique.shape[0], dtype=weights.dtype).index_add_(0, inverse, weights)
    order = torch.argsort(merged)
    light = torch.cumsum(merged[order], 0) <= tolerance
    keep = order[~light]
    return unique[keep], merged[keep]
