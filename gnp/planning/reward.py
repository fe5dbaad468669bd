"""The minimum-force task (paper Eq. 4, docs/design.md §7): grasp stably with as little force
as possible.

R(a) = F_max − F if the grasp is stable, else −F_max, with [F_min, F_max] the config's force range
(`grasps.force`, 5–20 N by default), which callers pass in. The planner picks
argmax E[R] = p (F_max − F) − (1 − p) F_max, with p(stable) from the posterior either averaged
over samples ("mc", Monte Carlo) or taken at the posterior mean ("ml", Most Likely).
"""

from __future__ import annotations

import torch
from torch import Tensor

from gnp.inference.belief import Belief, check_grasps
from gnp.planning.feasible import check_forces

PLANNERS = ("mc", "ml")
"""The planners of the min-force task: Monte Carlo and Most Likely."""


def reward(forces: Tensor, stable: Tensor, f_max: float) -> Tensor:
    """Realised reward of grasps with `forces` and outcomes `stable` (float64)."""
    forces = torch.as_tensor(forces, dtype=torch.float64)
    return torch.where(torch.as_tensor(stable).bool(), f_max - forces, -f_max)


def expected_reward(p: Tensor, forces: Tensor, f_max: float) -> Tensor:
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
    belief: Belief, candidates: Tensor, forces: Tensor, force_range: tuple[float, float],
    planner: str = "mc", n_samples: int = 128,
) -> int:
    """Index of the candidate with the highest expected reward; F_max is `force_range[1]`."""
    forces = check_forces(forces, check_grasps(candidates, "candidate pool"))
    p = success_probability(belief, candidates, planner, n_samples)
    return int(expected_reward(p, forces, force_range[1]).argmax())


def normalised_regret(
    forces: Tensor, labels: Tensor, chosen: int, force_range: tuple[float, float]
) -> float | None:
    """(best stable reward in the pool − reward of `chosen`) / (F_max − F_min), or None when no
    grasp in the pool is stable. F_max − F_min is the largest possible gap between stable
    grasps, so this is in [0, 1] for a stable choice (0 when the range is a single force); the
    evaluation averages it over those."""
    stable = torch.as_tensor(labels).bool()
    forces = check_forces(forces, stable.shape[0])
    if not bool(stable.any()):
        return None
    f_min, f_max = force_range
    r = reward(forces, stable, f_max)
    gap = float(r[stable].max() - r[chosen])
    return gap / (f_max - f_min) if f_max > f_min else 0.0
