"""The adaptation loop of the paper (§V): acquire grasps one at a time, measure after each.

Protocol (docs/design.md §8): one random grasp from the candidate pool, then each step a fresh pool of
`pool_size` unused candidates, from which the strategy picks one; only the chosen grasp's label
is revealed. Every step records the belief-update wall and CPU time; after the steps listed in
`steps` (number of adaptation grasps so far) the belief is also scored on the evaluation grasps:
- `ap`: average precision of p(stable) (None when no evaluation grasp is stable);
- `success_f20/15/10`: label of the most feasible evaluation grasp under that force limit (Eq. 3);
- `minforce_success_{mc,ml}`, `minforce_regret_{mc,ml}`: the min-force task (Eq. 4) with the
  Monte Carlo and the Most Likely planner; regret only for successful choices. Its reward and
  regret scale come from the force range the grasps were drawn from (`grasps.force`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import torch
from sklearn.metrics import average_precision_score
from torch import Tensor

from gnp.acquisition import choose
from gnp.inference.belief import Belief
from gnp.planning.feasible import most_feasible_given
from gnp.planning.reward import PLANNERS, min_force, normalised_regret

FORCE_LIMITS = (20.0, 15.0, 10.0)


@dataclass(frozen=True)
class ObjectGrasps:
    """One test object's grasps as a belief takes them (rows: evaluation set, candidate pool)."""

    object_id: str
    eval_inputs: Tensor
    eval_labels: np.ndarray
    eval_forces: np.ndarray
    pool_inputs: Tensor
    pool_labels: np.ndarray
    pool_forces: np.ndarray


def score_belief(belief: Belief, obj: ObjectGrasps, force_range: tuple[float, float],
                 mc_samples: int = 128) -> dict[str, float | None]:
    """Classifier and planning metrics of a belief on the object's evaluation grasps, whose
    forces lie in `force_range` (N)."""
    labels, forces = obj.eval_labels, obj.eval_forces
    p = belief.predict(obj.eval_inputs).double().numpy()
    out: dict[str, float | None] = {
        "ap": float(average_precision_score(labels, p)) if labels.any() else None}
    forces_t = torch.as_tensor(forces)
    for limit in FORCE_LIMITS:
        chosen = most_feasible_given(torch.from_numpy(p), forces_t, limit)
        out[f"success_f{int(limit)}"] = None if chosen is None else float(labels[chosen])
    for planner in PLANNERS:
        chosen = min_force(belief, obj.eval_inputs, forces_t, force_range, planner, mc_samples)
        ok = bool(labels[chosen])
        out[f"minforce_success_{planner}"] = float(ok)
        out[f"minforce_regret_{planner}"] = (
            normalised_regret(forces_t, torch.as_tensor(labels), chosen, force_range) if ok else None)
    return out


def adapt(belief: Belief, obj: ObjectGrasps, strategy: str, n_steps: int, steps: set[int],
          pool_size: int, seed: int, force_range: tuple[float, float],
          replay: list[int] | None = None) -> tuple[list[dict], list[int]]:
    """Run the adaptation loop; returns per-step records and the candidate indices acquired.

    With `replay`, the belief is given exactly those candidates in that order (the paper's PF
    replayed the GNP's grasps); otherwise it chooses with `strategy` from seeded fresh pools.
    """
    rng = np.random.default_rng(seed)
    trng = torch.Generator().manual_seed(seed)
    belief.reset()
    records = []
    acquired: list[int] = []
    unused = np.arange(len(obj.pool_labels))
    if 0 in steps:
        records.append({"step": 0, "update_wall_s": None, "update_cpu_s": None, "scored": True}
                       | score_belief(belief, obj, force_range))
    for step in range(1, n_steps + 1):
        if replay is not None:
            index = replay[step - 1]
        elif step == 1 or strategy == "random":
            index = int(rng.choice(unused))
        else:
            pool = rng.choice(unused, size=min(pool_size, len(unused)), replace=False)
            index = int(pool[choose(strategy, belief, obj.pool_inputs[pool], trng)])
        unused = unused[unused != index]
        acquired.append(index)
        label = torch.tensor([float(obj.pool_labels[index])])
        wall, cpu = time.perf_counter(), time.process_time()
        belief.update(obj.pool_inputs[index : index + 1], label)
        wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
        record = {"step": step, "update_wall_s": wall, "update_cpu_s": cpu, "scored": step in steps}
        records.append(record | (score_belief(belief, obj, force_range) if step in steps else {}))
    return records, acquired
