"""Random acquisition: every candidate scores the same, so `choose` picks one uniformly."""

from __future__ import annotations

import torch
from torch import Tensor

from gnp.inference.belief import Belief, check_grasps


def score(belief: Belief, candidates: Tensor) -> Tensor:
    """Zeros `[M]` (float64): no candidate is preferred."""
    return torch.zeros(check_grasps(candidates, "candidate pool"), dtype=torch.float64)
