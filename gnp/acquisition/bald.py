"""Weighted BALD for particle beliefs: the mutual information between a grasp's outcome and θ.

I(y; θ | a, D) = H[Σᵢ wᵢ pᵢ] − Σᵢ wᵢ H[pᵢ] with pᵢ = p(stable | a, θᵢ): the expected entropy
reduction of the weighted particle posterior, from one likelihood call for the whole pool
(O(N M), no per-candidate filter updates). Non-negative by concavity of the entropy.
"""

from __future__ import annotations

import functools
import math

import numpy as np
import torch
import torch.nn.functional as F
from torch import Tensor

from gnp.inference.particle_filter import ParticleFilter


def binary_entropy(p: Tensor) -> Tensor:
    """Entropy (nats) of Bernoulli(p), 0 at p ∈ {0, 1}."""
    return -(torch.special.xlogy(p, p) + torch.special.xlogy(1 - p, 1 - p))


def mutual_information(p: Tensor, w: Tensor) -> Tensor:
    """I(y; θ) `[M]` of each candidate from p(stable | a_m, θᵢ) `p [N, M]` of weighted draws
    θᵢ with normalised weights `w [N]` (float64)."""
    p = p.to(torch.float64)
    return binary_entropy(w @ p) - w @ binary_entropy(p)


HERMITE_NODES = 32
"""Gauss-Hermite nodes of `logit_gaussian_mutual_information`."""


@functools.cache
def _standard_normal_quadrature(nodes: int, dtype: torch.dtype) -> tuple[Tensor, Tensor]:
    """Gauss-Hermite nodes and weights for E f(x), x ~ N(0, 1), computed once per size and dtype."""
    x, w = np.polynomial.hermite.hermgauss(nodes)
    return (torch.as_tensor(x * math.sqrt(2.0), dtype=dtype),
            torch.as_tensor(w / math.sqrt(math.pi), dtype=dtype))


def logit_gaussian_mutual_information(mean: Tensor, var: Tensor, nodes: int = HERMITE_NODES) -> Tensor:
    """I(y; f) (nats, float64) of y ~ Bernoulli(σ(f)) with a Gaussian logit f ~ N(mean, var),
    elementwise: H[E σ(f)] − E H[σ(f)], both expectations by Gauss-Hermite quadrature in one
    dimension (`nodes` points), in `mean`'s dtype; H[σ(f)] = softplus(f) − f σ(f) from the logit.
    A few elementwise operations per candidate, whatever the latent's size."""
    x, w = _standard_normal_quadrature(nodes, mean.dtype)
    f = mean.unsqueeze(-1) + var.sqrt().unsqueeze(-1) * x
    p = torch.sigmoid(f)
    expected = (F.softplus(f) - f * p) @ w
    return (binary_entropy(p @ w) - expected).to(torch.float64)


@torch.no_grad()
def score(belief: ParticleFilter, candidates: Tensor) -> Tensor:
    """Mutual information `[M]` (float64, nats) of each candidate grasp with the particles."""
    if not isinstance(belief, ParticleFilter):
        raise TypeError(f"bald needs a ParticleFilter, got {type(belief).__name__}")
    belief.validate(candidates, "candidate pool")
    return mutual_information(belief.probabilities(belief.particles, candidates), belief.weights())
