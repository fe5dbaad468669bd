"""The most feasible grasp under a force limit (paper Eq. 3): argmax p(stable | a, D), F ≤ limit."""

from __future__ import annotations

import torch
from torch import Tensor

from gnp.inference.belief import Belief, check_grasps


def check_forces(forces: Tensor, n: int) -> Tensor:
    """`forces` (N) as a float64 tensor `[n]`, one per candidate; ValueError otherwise."""
    forces = torch.as_tensor(forces, dtype=torch.float64)
    if forces.shape != (n,):
        shape = list(forces.shape)
        raise ValueError(f"forces must have shape [{n}] (one per candidate), got {shape}")
    return forces


def most_feasible(belief: Belief, candidates: Tensor, forces: Tensor, limit: float) -> int | None:
    """Index of the candidate with the highest posterior predictive among those with force ≤ `limit`
    (Newtons), or None when no candidate is under the limit."""
    forces = check_forces(forces, check_grasps(candidates, "candidate pool"))
    if not bool((forces <= limit).any()):
        return None
    return most_feasible_given(belief.predict(candidates), forces, limit)


def most_feasible_given(p: Tensor, forces: Tensor, limit: float) -> int | None:
    """`most_feasible` for predictions `p [n]` already made (one prediction, several limits)."""
    p, forces = torch.as_tensor(p, dtype=torch.float64), torch.as_tensor(forces, dtype=torch.float64)
    allowed = forces <= limit
    if not bool(allowed.any()):
        return None
    return int(torch.where(allowed, p, -torch.inf).argmax())
