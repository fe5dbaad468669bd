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
picks, which random orderings do not resemble. It is part of training, not of the model package,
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
from gnp.data.dataset import GraspDataset
from gnp.data.prior import prior_box
from gnp.inference.models import ObservationLikelihood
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


@torch.no_grad()
def filter_targets(model: GNP, observation: ObservationModel, objects: GraspDataset,
                   stats: tuple[Tensor, Tensor] | None, n_grasps: int, histories: int,
                   n_particles: int, seed: int, workers: int | None = None,
                   ig_fraction: float = 0.0) -> FilterTargets:
    """The filter's posteriors on `histories` histories of `n_grasps` of each training object's
    labelled grasps, random orderings but for the last `round(ig_fraction · histories)`, which
    the filter picks by information gain (module docstring); the filter in `workers` processes
    (default: the CPU count)."""
    mean, std = stats if stats is not None else (torch.zeros(DYNAMICS_DIM), torch.ones(DYNAMICS_DIM))
    likelihood = ObservationLikelihood(observation)
    n = min(n_grasps, *(len(objects.rows[oid]) for oid in objects.objects["object_id"]))
    chosen = torch.arange(histories) >= histories - round(ig_fraction * histories)
    jobs, embedded = [], []
    for i in range(len(objects)):
        item = objects[i]
        cloud = item["object_cloud"]
        rng = np.random.default_rng([seed, i])
        orders = torch.as_tensor(np.stack([rng.permutation(len(item["labels"]))[:n]
                                           for _ in range(histories)]))
        embedded.append(model.embed(cloud[None], item["grasps"][None], item["local"][None])[0])
        seeds = [int(s) for s in np.random.SeedSequence([seed, i]).generate_state(histories)]
        jobs.append((likelihood.features(cloud, item["grasps"], item["local"]), item["labels"],
                     prior_box(cloud), orders, seeds))
    workers = workers or os.cpu_count() or 1
    log.info("distil: IBIS@%d on %d histories of %d grasps (%d training objects, %d of each "
             "object's picked by information gain, %d processes)", n_particles,
             len(jobs) * histories, n, len(jobs), int(chosen.sum()), workers)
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
