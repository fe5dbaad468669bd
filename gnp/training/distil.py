"""The distilled filter's targets: IBIS run on the training objects' real histories
(docs/design.md §5, "distilled filter").

On `train.distil_histories` random orderings of each training object's labelled grasps, IBIS with
`train.distil_particles` particles (the sweep's filter, on the same observation model) runs once,
and its posterior mean and covariance after every prefix, standardised as the latent, and those
of its particles' logit coordinates in the prior box (`gnp.models.components.support`), are
the targets (`gnp.models.distil.FilterTargets`) of `gnp.models.histories.distil_loss`. It is part of
training, not of the model package, because it runs a particle filter (docs/design.md §12).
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
                   box: tuple[Tensor, Tensor], orders: Tensor, n_particles: int,
                   seeds: list[int]) -> tuple[Tensor, Tensor, Tensor, Tensor]:
    """IBIS's posterior mean `[R, n, DYNAMICS_DIM]` and covariance `[R, n, DYNAMICS_DIM,
    DYNAMICS_DIM]` after each prefix of every ordering `orders [R, n]` of one object's grasps
    (decoder features `[G, H]`), then the same of its particles' logit coordinates in `box`."""
    torch.set_num_threads(1)
    support = BoxLogit(*box)
    out: list[list[Tensor]] = [[], [], [], []]
    for order, seed in zip(orders, seeds):
        pf = ParticleFilter(likelihood, *box, n_particles, "ibis", seed=seed)
        steps: list[list[Tensor]] = [[], [], [], []]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            for i in order:
                pf.update(features[i : i + 1], labels[i : i + 1])
                w = pf.weights()
                moments = (*weighted_moments(pf.particles, w),
                           *weighted_moments(support.logit(pf.particles), w))
                for kept, m in zip(steps, moments):
                    kept.append(m)
        for kept, s in zip(out, steps):
            kept.append(torch.stack(s))
    return tuple(torch.stack(o) for o in out)


@torch.no_grad()
def filter_targets(model: GNP, observation: ObservationModel, objects: GraspDataset,
                   stats: tuple[Tensor, Tensor] | None, n_grasps: int, histories: int,
                   n_particles: int, seed: int, workers: int | None = None) -> FilterTargets:
    """The filter's posteriors on `histories` random orderings of `n_grasps` of each training
    object's labelled grasps (module docstring), the filter in `workers` processes (default:
    the CPU count)."""
    mean, std = stats if stats is not None else (torch.zeros(DYNAMICS_DIM), torch.ones(DYNAMICS_DIM))
    likelihood = ObservationLikelihood(observation)
    n = min(n_grasps, *(len(objects.rows[oid]) for oid in objects.objects["object_id"]))
    jobs, embedded, labels = [], [], []
    for i in range(len(objects)):
        item = objects[i]
        cloud = item["object_cloud"]
        rng = np.random.default_rng([seed, i])
        orders = torch.as_tensor(np.stack([rng.permutation(len(item["labels"]))[:n]
                                           for _ in range(histories)]))
        emb = model.embed(cloud[None], item["grasps"][None], item["local"][None])[0]
        embedded.append(emb[orders])
        labels.append(item["labels"][orders])
        seeds = [int(s) for s in np.random.SeedSequence([seed, i]).generate_state(histories)]
        jobs.append((likelihood.features(cloud, item["grasps"], item["local"]), item["labels"],
                     prior_box(cloud), orders, seeds))
    workers = workers or os.cpu_count() or 1
    log.info("distil: IBIS@%d on %d histories of %d grasps (%d training objects, %d processes)",
             n_particles, len(jobs) * histories, n, len(jobs), workers)
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(workers, mp_context=context) as pool:
        futures = [pool.submit(_filter_object, likelihood, f, y, box, o, n_particles, s)
                   for f, y, box, o, s in jobs]
        results = []
        for k, future in enumerate(futures, 1):
            results.append(future.result())
            if k % max(1, len(futures) // 10) == 0 or k == len(futures):
                log.info("distil: filtered %d/%d objects", k, len(futures))
    m, cov, logit_mean, logit_cov = (torch.cat([r[k] for r in results]).float() for k in range(4))
    cov = cov / (std[:, None] * std[None, :])
    return FilterTargets(torch.cat(embedded), torch.cat(labels), (m - mean) / std,
                         cov.diagonal(dim1=-2, dim2=-1).contiguous(), cov, logit_mean, logit_cov)
