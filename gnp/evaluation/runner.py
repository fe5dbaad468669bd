"""Evaluate one sweep point on a dataset's test objects, and aggregate per step.

A point is a belief — the GNP, or a particle filter with its particle count and algorithm (SIS,
IBIS) — and an acquisition strategy, and for the PF whether it replays the GNP's acquired grasps
(as in the paper) or chooses its own; the front's other GNP beliefs (`gnp.evaluation.front`)
replay them too. Grasps are embedded once per object: the GNP belief takes
grasp embeddings, the PF takes the observation model's decoder features, and both see the same
objects, the same evaluation grasps and — through per-object seeds — the same candidate pools.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd
import torch
from torch import Tensor

from gnp.config import Config, EvaluationConfig
from gnp.data.dataset import GraspDataset
from gnp.data.prior import prior_box
from gnp.evaluation.adaptation import ObjectGrasps, adapt
from gnp.evaluation.beliefs import front_options, gnp_belief
from gnp.evaluation.names import STEP_METRICS, Point
from gnp.inference.models import GNPModel, ObservationLikelihood
from gnp.inference.particle_filter import ParticleFilter
from gnp.model_config import DYNAMICS_DIM
from gnp.models.datamodule import training_dynamics_stats
from gnp.models.gnp import GNP, ObservationModel
from gnp.planning import PLANNERS


@dataclass(frozen=True)
class TestSet:
    """Test objects prepared for both kinds of belief."""

    object_ids: list[str]
    gnp: list[ObjectGrasps]
    pf: list[ObjectGrasps]
    prior_boxes: list[tuple[torch.Tensor, torch.Tensor]]
    dynamics: list[torch.Tensor]
    """Each object's true (normalised) dynamics, the observation model's input."""


@torch.no_grad()
def prepare(root, gnp: GNP, observation: ObservationModel, max_objects: int | None = None,
            families: tuple[str, ...] | None = None) -> TestSet:
    """Embed every test object's evaluation grasps and candidate pool once, for both models."""
    evals = GraspDataset(root, "test", ("eval",), families)
    pools = GraspDataset(root, "test", ("pool",), families)
    n = len(evals) if max_objects is None else min(max_objects, len(evals))
    likelihood = ObservationLikelihood(observation)
    gnp.eval()
    out_gnp, out_pf, boxes, ids, dynamics = [], [], [], [], []
    for i in range(n):
        e, p = evals[i], pools[i]
        if e["object_id"] != p["object_id"]:
            raise ValueError(f"evaluation and pool sets disagree at {e['object_id']} / {p['object_id']}")
        ids.append(e["object_id"])
        dynamics.append(e["dynamics"])
        cloud = e["object_cloud"]
        labels = (e["labels"].numpy().astype(bool), p["labels"].numpy().astype(bool))
        forces = (e["forces"].numpy().astype(float), p["forces"].numpy().astype(float))
        x = [gnp.embed(cloud[None], d["grasps"][None], d["local"][None])[0] for d in (e, p)]
        h = [likelihood.features(cloud, d["grasps"], d["local"]) for d in (e, p)]
        for store, inputs in ((out_gnp, x), (out_pf, h)):
            store.append(ObjectGrasps(e["object_id"], inputs[0], labels[0], forces[0],
                                      inputs[1], labels[1], forces[1]))
        boxes.append(prior_box(cloud))
    return TestSet(ids, out_gnp, out_pf, boxes, dynamics)


def latent_stats(cfg: Config, dataset_root, family: str) -> tuple[Tensor, Tensor] | None:
    """θ's (mean, std) by which the GNP's latent reads as the dynamics, for its importance
    weights' prior box or a q on the prior box (`model.encoder_support`); None when it does not
    (no dynamics term) or neither asks for it."""
    ev = cfg.evaluation
    boxed = cfg.model.encoder_support == "prior_box"
    weighted = ev.gnp_importance_samples or ev.front_importance_samples
    if not (weighted or boxed) or cfg.train.dynamics_weight == 0:
        return None
    if not cfg.train.dynamics_standardise:
        return torch.zeros(DYNAMICS_DIM), torch.ones(DYNAMICS_DIM)
    mean, std = training_dynamics_stats(dataset_root, family)
    return torch.tensor(mean), torch.tensor(std)


def latent_box(box: tuple[Tensor, Tensor], stats: tuple[Tensor, Tensor]) -> tuple[Tensor, Tensor]:
    """A prior box on θ `(low, high)` in the latent's standardised coordinates (θ − mean) / std."""
    mean, std = stats
    return (box[0] - mean) / std, (box[1] - mean) / std


def run(point: Point, tests: TestSet, gnp: GNP, observation: ObservationModel, steps: set[int],
        n_steps: int, pool_size: int, seed: int, force_range: tuple[float, float],
        replays: dict[str, list[int]] | None = None,
        evaluation: EvaluationConfig = EvaluationConfig(),
        latent_stats: tuple[Tensor, Tensor] | None = None,
        shard: tuple[int, int] = (0, 1)) -> tuple[pd.DataFrame, dict[str, list[int]]]:
    """Per-object, per-step records of one point, and the grasps each object acquired;
    `force_range` is the dataset's `grasps.force`, the min-force task's reward range;
    `evaluation` configures the GNP belief (`gnp.evaluation.beliefs.gnp_belief`; a point of the
    front overrides it, `Point.importance_samples`). `latent_stats` = (mean, std) of θ when the
    GNP's first latent dims read as the standardised dynamics: its importance weights then take
    each object's prior box there (`latent_box`), else N(0, I). `shard` = (k, n) runs only the
    objects k, k + n, k + 2n, ...: each object's seed is its place in the whole test set, so the
    shards of a point together hold exactly its unsharded records."""
    rows, acquired = [], {}
    likelihood = ObservationLikelihood(observation)
    model = GNPModel(gnp)
    k, n = shard
    for i in range(k, len(tests.object_ids), n):
        object_id = tests.object_ids[i]
        object_seed = int(np.random.SeedSequence([seed, i]).generate_state(1)[0])
        if point.belief == "gnp":
            box = None if latent_stats is None else latent_box(tests.prior_boxes[i], latent_stats)
            front = {} if point.importance_samples is None else front_options(point.importance_samples)
            belief = gnp_belief(evaluation, model, object_seed, box, **front)
            obj = tests.gnp[i]
        else:
            low, high = tests.prior_boxes[i]
            belief = ParticleFilter(likelihood, low, high, point.n_particles, point.pf_algorithm,
                                    seed=object_seed)
            obj = tests.pf[i]
        replay = replays[object_id] if point.replay and replays is not None else None
        records, acquired[object_id] = adapt(belief, obj, point.strategy, n_steps, steps,
                                             pool_size, object_seed, force_range, replay)
        rows.extend({"object_id": object_id} | r for r in records)
    return pd.DataFrame(rows), acquired


def aggregate(per_object: pd.DataFrame, planner: str) -> pd.DataFrame:
    """`STEP_METRICS` of one planner per step, over the objects scored at that step: the median
    and quartiles of AP (objects without a stable evaluation grasp have none and are left out),
    the means of the success rates and of the min-force success and regret."""
    if planner not in PLANNERS:
        raise ValueError(f"planner must be one of {PLANNERS}, got {planner!r}")
    g = per_object[per_object["scored"]].groupby("step")
    out = pd.DataFrame({
        "ap_median": g["ap"].median(), "ap_q25": g["ap"].quantile(0.25),
        "ap_q75": g["ap"].quantile(0.75),
        "success_f20": g["success_f20"].mean(), "success_f15": g["success_f15"].mean(),
        "success_f10": g["success_f10"].mean(),
        "minforce_success": g[f"minforce_success_{planner}"].mean(),
        "minforce_regret": g[f"minforce_regret_{planner}"].mean(),
    })
    return out[list(STEP_METRICS)].reset_index()
