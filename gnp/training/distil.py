"""The distilled filter's targets: IBIS run on the training objects' real histories
(docs/design.md §5, "distilled filter").

On `train.distil_histories` histories of each training object's labelled grasps, IBIS with
`train.distil_particles` particles (the sweep's filter, on the same observation model) runs once,
and its posterior mean and covariance after every prefix, standardised as the latent, and those
of its particles' logit coordinates in the prior box (`gnp.models.components.support`), are
the targets (`gnp.models.distil.FilterTargets`) of `gnp.models.histories.distil_loss`. A history
is a random ordering of the grasps, or, for a `train.distil_ig_fraction` of them, the grasps the
filter itself picks one by one by information gain (BALD, `gnp.acquisition.bald`) among the
object's grasps not yet taken: at test time the GNP meets the histories its information gain
picks, which random orderings do not resemble. With `train.distil_own_ig_epochs`, the GNP
being trained picks more histories by its own information gain at those epochs
(`own_ig_orders`), and the filter runs along them. It is part of training, not of the model package,
because it runs a particle filter (docs/design.md §12).
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import warnings
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import torch
from torch import Tensor

from gnp.acquisition import bald
from gnp.acquisition.strategies import choose
from gnp.data.dataset import GraspDataset
from gnp.data.prior import prior_box
from gnp.evaluation.runner import latent_box
from gnp.inference.amortized import AmortizedBelief
from gnp.inference.models import GNPModel, ObservationLikelihood
from gnp.inference.moves import weighted_moments
from gnp.inference.particle_filter import ParticleFilter
from gnp.model_config import DYNAMICS_DIM
from gnp.models.components.support import BoxLogit
from gnp.models.distil import FilterTargets
from gnp.models.gnp import GNP, ObservationModel

log = logging.getLogger(__name__)


def _filter_object(likelihood: ObservationLikelihood, features: Tensor, labels: Tensor,
                   box: tuple[Tensor, Tensor], orders: Tensor, chosen: Tensor, n_particles: int,
                   seeds: list[int]) -> tuple[Tensor, Tensor, Tensor, Tensor, Tensor]:
    """IBIS's posterior mean `[R, n, DYNAMICS_DIM]` and covariance `[R, n, DYNAMICS_DIM,
    DYNAMICS_DIM]` after each prefix of every history of one object's grasps (decoder features
    `[G, H]`), then the same of its particles' logit coordinates in `box`, then the histories
    `[R, n]`: the ordering `orders[r]`, or where `chosen[r]`, the grasps the filter picks by
    information gain among those not yet taken (`orders[r]` is then unused but for its length)."""
    torch.set_num_threads(1)
    support = BoxLogit(*box)
    out: list[list[Tensor]] = [[], [], [], [], []]
    for order, by_gain, seed in zip(orders, chosen.tolist(), seeds):
        pf = ParticleFilter(likelihood, *box, n_particles, "ibis", seed=seed)
        steps: list[list[Tensor]] = [[], [], [], []]
        history = []
        left = torch.ones(features.shape[0], dtype=torch.bool)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for i in order.tolist():
                if by_gain:
                    pool = left.nonzero().squeeze(1)
                    i = int(pool[bald.score(pf, features[pool]).argmax()])
                left[i] = False
                history.append(i)
                pf.update(features[i : i + 1], labels[i : i + 1])
                w = pf.weights()
                moments = (*weighted_moments(pf.particles, w),
                           *weighted_moments(support.logit(pf.particles), w))
                for kept, m in zip(steps, moments):
                    kept.append(m)
        for kept, s in zip(out, steps):
            kept.append(torch.stack(s))
        out[4].append(torch.as_tensor(history))
    return tuple(torch.stack(o) for o in out)


def _history_length(objects: GraspDataset, n_grasps: int) -> int:
    return min(n_grasps, *(len(objects.rows[oid]) for oid in objects.objects["object_id"]))


@torch.no_grad()
def own_ig_orders(model: GNP, objects: GraspDataset, stats: tuple[Tensor, Tensor] | None,
                  n_grasps: int, histories: int, seed: int) -> list[Tensor]:
    """`histories` histories `[histories, n]` of each training object's labelled grasps that
    `model` picks one by one by its own information gain (linearised, q's mean predictive, as
    the sweep's GNP; `gnp.acquisition.strategies.choose`, ties broken by a seeded generator)
    among the grasps not yet taken, after a first grasp drawn at random: the histories a
    `train.distil_own_ig_epochs` round distils the filter on. `model` is on the CPU; it is put
    in eval mode (`GNPModel`)."""
    latent = stats if stats is not None else (torch.zeros(DYNAMICS_DIM), torch.ones(DYNAMICS_DIM))
    n = _history_length(objects, n_grasps)
    picker = GNPModel(model)
    out = []
    for i in range(len(objects)):
        item = objects[i]
        cloud = item["object_cloud"]
        grasps = model.embed(cloud[None], item["grasps"][None], item["local"][None])[0]
        belief = AmortizedBelief(picker, method="mean", information_gain="linearised",
                                 prior_box=latent_box(prior_box(cloud), latent) if model.bounded else None)
        rng = torch.Generator().manual_seed(int(np.random.SeedSequence([seed, i]).generate_state(1)[0]))
        orders = []
        for _ in range(histories):
            belief.reset()
            left = torch.ones(len(grasps), dtype=torch.bool)
            history = [int(torch.randint(len(grasps), (), generator=rng))]
            for t in range(n):
                if t:
                    pool = left.nonzero().squeeze(1)
                    history.append(int(pool[choose("ig", belief, grasps[pool], rng)]))
                left[history[-1]] = False
                belief.update(grasps[history[-1]][None], item["labels"][history[-1]][None])
            orders.append(torch.as_tensor(history))
        out.append(torch.stack(orders))
    return out


@torch.no_grad()
def filter_targets(model: GNP, observation: ObservationModel, objects: GraspDataset,
                   stats: tuple[Tensor, Tensor] | None, n_grasps: int, histories: int,
                   n_particles: int, seed: int, workers: int | None = None,
                   ig_fraction: float = 0.0, orders: list[Tensor] | None = None) -> FilterTargets:
    """The filter's posteriors on `histories` histories of `n_grasps` of each training object's
    labelled grasps, random orderings but for the last `round(ig_fraction · histories)`, which
    the filter picks by information gain (module docstring), or the given `orders` (one
    `[histories, n]` tensor per object, e.g. `own_ig_orders`); the filter in `workers` processes
    (default: the CPU count)."""
    mean, std = stats if stats is not None else (torch.zeros(DYNAMICS_DIM), torch.ones(DYNAMICS_DIM))
    likelihood = ObservationLikelihood(observation)
    n = _history_length(objects, n_grasps)
    chosen = (torch.zeros(histories, dtype=torch.bool) if orders is not None else
              torch.arange(histories) >= histories - round(ig_fraction * histories))
    jobs, embedded = [], []
    for i in range(len(objects)):
        item = objects[i]
        cloud = item["object_cloud"]
        if orders is None:
            rng = np.random.default_rng([seed, i])
            given = torch.as_tensor(np.stack([rng.permutation(len(item["labels"]))[:n]
                                              for _ in range(histories)]))
        else:
            given = orders[i]
        embedded.append(model.embed(cloud[None], item["grasps"][None], item["local"][None])[0])
        seeds = [int(s) for s in np.random.SeedSequence([seed, i]).generate_state(histories)]
        jobs.append((likelihood.features(cloud, item["grasps"], item["local"]), item["labels"],
                     prior_box(cloud), given, seeds))
    workers = workers or os.cpu_count() or 1
    picked = ("histories given" if orders is not None else
              f"{int(chosen.sum())} of each object's picked by the filter's information gain")
    log.info("distil: IBIS@%d on %d histories of %d grasps (%d objects, %s, %d processes)",
             n_particles, len(jobs) * histories, n, len(jobs), picked, workers)
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(workers, mp_context=context) as pool:
        futures = [pool.submit(_filter_object, likelihood, f, y, box, o, chosen, n_particles, s)
                   for f, y, box, o, s in jobs]
        results = []
        for k, future in enumerate(futures, 1):
            results.append(future.result())
            if k % max(1, len(futures) // 10) == 0 or k == len(futures):
                log.info("distil: filtered %d/%d objects", k, len(futures))
    m, cov, logit_mean, logit_cov = (torch.cat([r[k] for r in results]).float() for k in range(4))
    cov = cov / (std[:, None] * std[None, :])
    grasps = torch.cat([emb[r[4]] for emb, r in zip(embedded, results)])
    labels = torch.cat([job[1][r[4]] for job, r in zip(jobs, results)])
    return FilterTargets(grasps, labels, (m - mean) / std,
                         cov.diagonal(dim1=-2, dim2=-1).contiguous(), cov, logit_mean, logit_cov)
