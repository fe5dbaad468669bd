"""The minimum-force task (paper Eq. 4, docs/design.md §7): grasp stably with as little force
as possible.

R(a) = F_max − F if the grasp is stable, else −F_max (F_max = 20 N). The planner picks
argmax E[R] = p (F_max − F) − (1 − p) F_max, with p(stable) from the posterior either averaged
over samples ("mc", Monte Carlo) or taken at the posterior mean ("ml", Most Likely).
"""

from __future__ import annotations

import torch
from torch import Tensor

from gnp.inference.belief import Belief, check_grasps
from gnp.planning.feasible import check_forces

F_MAX = 20.0
REGRET_SCALE = 15.0
"""Largest possible reward gap between stable grasps: forces lie in [5, 20] N."""
PLANNERS = ("mc", "ml")


def reward(forces: Tensor, stable: Tensor, f_max: float = F_MAX) -> Tensor:
    """Realised reward of grasps with `forces` and outcomes `stable` (float64)."""
    forces = torch.as_tensor(forces, dtype=torch.float64)
    return torch.where(torch.as_tensor(stable).bool(), f_max - forces, -f_max)


def expected_reward(p: Tensor, forces: Tensor, f_max: float = F_MAX) -> Tensor:
    """E[R] = p (F_max − F) − (1 − p) F_max for success probabilities `p`."""
    p = p.to(torch.float64)
    return p * (f_max - torch.as_tensor(forces, dtype=torch.float64)) - (1 - p) * f_max


def success_probability(
    belief: Belief, candidates: Tensor, planner: str = "mc", n_samples: int = 128
) -> Tensor:
    """p(stable) `[M]`: the mean over `n_samples` posterior draws ("mc") or at the mean ("ml")."""
    if planner == "mc":
        return belief.probabilities(belief.sample(n_samples), candidates).mean(0)
    if planner == "ml":
        return belief.probabilities(belief.mean().unsqueeze(0), candidates)[0]
    raise ValueError(f"planner must be one of {PLANNERS}, got {planner!r}")


def min_force(
    belief: Belief, candidates: Tensor, forces: Tensor, planner: str = "mc",
    n_samples: int = 128, f_max: float = F_MAX,
) -> int:
    """Index of the candidate with the highest expected reward."""
    forces = check_forces(forces, check_grasps(candidates, "candidate pool"))
    p = success_probability(belief, candidates, planner, n_samples)
    return int(expected_reward(p, forces, f_max).argmax())


def normalised_regret(
    forces: Tensor, labels: Tensor, chosen: int, f_max: float = F_MAX
) -> float | None:
    """(best stable reward in the pool − reward of `chosen`) / 15, or None when no grasp in the
    pool is stable. In [0, 1] for a stable choice; the evaluation averages it over those."""
    stable = torch.as_tensor(labels).bool()
    forces = check_forces(forces, stable.shape[0])
    if not bool(stable.any()):
        return None
    r = reward(forces, stable, f_max)
    return float((r[stable].max() - r[chosen]) / REGRET_SCALE)
