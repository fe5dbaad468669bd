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
from torch import Tensor

from gnp.inference.online import float32_array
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


LOGIT_RANGE = 15.0
"""The quadrature's logits are clipped to ±15, where H[σ(f)] < 5e-6 nats: float32 then keeps
σ(f) and 1 − σ(f) away from 0."""


@functools.cache
def _standard_normal_quadrature(nodes: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Hermite nodes and weights (float32) for E f(x), x ~ N(0, 1), computed once per size."""
    x, w = np.polynomial.hermite.hermgauss(nodes)
    return (x * math.sqrt(2.0)).astype(np.float32), (w / math.sqrt(math.pi)).astype(np.float32)


def logit_gaussian_mutual_information(mean: Tensor, var: Tensor, nodes: int = HERMITE_NODES) -> Tensor:
    """I(y; f) (nats, float64) of y ~ Bernoulli(σ(f)) with a Gaussian logit f ~ N(mean, var),
    elementwise: H[E σ(f)] − E H[σ(f)], both expectations by Gauss-Hermite quadrature in one
    dimension (`nodes` points); H[σ(f)] = log(1 + eᶠ) − f σ(f) from the logit. A few
    elementwise operations on candidates × nodes numbers whatever the latent's size, done in
    NumPy (float32, `LOGIT_RANGE`), whose per-operation cost on so few numbers is a fraction of
    torch's."""
    x, w = _standard_normal_quadrature(nodes)
    f = float32_array(mean)[..., None] + np.sqrt(float32_array(var))[..., None] * x
    np.minimum(np.maximum(f, -LOGIT_RANGE, out=f), LOGIT_RANGE, out=f)
    u = 1.0 + np.exp(f)
    p = 1.0 - 1.0 / u
    expected = (np.log(u) - f * p) @ w
    q = p @ w
    entropy = -(q * np.log(q) + (1.0 - q) * np.log1p(-q))
    return torch.from_numpy(np.asarray(entropy - expected, dtype=np.float64))


@torch.no_grad()
def score(belief: ParticleFilter, candidates: Tensor) -> Tensor:
    """Mutual information `[M]` (float64, nats) of each candidate grasp with the particles."""
    if not isinstance(belief, ParticleFilter):
        raise TypeError(f"bald needs a ParticleFilter, got {type(belief).__name__}")
    belief.validate(candidates, "candidate pool")
    return mutual_information(belief.probabilities(belief.particles, candidates), belief.weights())
