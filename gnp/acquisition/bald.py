"""Weighted BALD for particle beliefs: the mutual information between a grasp's outcome and θ.

I(y; θ | a, D) = H[Σᵢ wᵢ pᵢ] − Σᵢ wᵢ H[pᵢ] with pᵢ = p(stable | a, θᵢ): the expected entropy
reduction of the weighted particle posterior, from one likelihood call for the whole pool
(O(N M), no per-candidate filter updates). Non-negative by concavity of the entropy.
"""

from __future__ import annotations

import torch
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


@torch.no_grad()
def score(belief: ParticleFilter, candidates: Tensor) -> Tensor:
    """Mutual information `[M]` (float64, nats) of each candidate grasp with the particles."""
    if not isinstance(belief, ParticleFilter):
        raise TypeError(f"bald needs a ParticleFilter, got {type(belief).__name__}")
    belief.validate(candidates, "candidate pool")
    return mutual_information(belief.probabilities(belief.particles, candidates), belief.weights())
