"""Pick the next adaptation grasp from a pool: the argmax of a strategy's scores, ties at random.

Strategies by name (docs/design.md §7): "random", and "ig" — information gain (Eq. 2) for the
amortized belief, weighted BALD for particle filters. Any `score(belief, candidates) -> [M]` also
works.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import Tensor

from gnp.acquisition import bald, info_gain, random
from gnp.config import STRATEGIES
from gnp.inference.amortized import AmortizedBelief
from gnp.inference.belief import Belief, check_grasps
from gnp.inference.particle_filter import ParticleFilter

Score = Callable[[Belief, Tensor], Tensor]


def score(strategy: str | Score, belief: Belief, candidates: Tensor) -> Tensor:
    """Scores `[M]` of the candidates under `strategy` (higher is better)."""
    check_grasps(candidates, "candidate pool")
    if callable(strategy):
        return strategy(belief, candidates)
    if strategy == "random":
        return random.score(belief, candidates)
    if strategy == "ig":
        if isinstance(belief, AmortizedBelief):
            return info_gain.score(belief, candidates)
        if isinstance(belief, ParticleFilter):
            return bald.score(belief, candidates)
        raise TypeError(f"no information gain for {type(belief).__name__}")
    raise ValueError(f"strategy must be one of {STRATEGIES} or a score function, got {strategy!r}")


def choose(
    strategy: str | Score, belief: Belief, candidates: Tensor, rng: torch.Generator
) -> int:
    """Index of the best-scoring candidate; ties (all of them, for "random") broken uniformly."""
    s = score(strategy, belief, candidates)
    best = torch.nonzero(s == s.max()).squeeze(-1)
    return int(best[torch.randint(best.numel(), (), generator=rng)])
