"""What q's Gaussian family costs before any training (docs/design.md §5, "posterior family" and
"posterior support"): the particle filter's posterior against its moment-matched Gaussians.

A GNP's q is a Gaussian of some family (`model.encoder_covariance` × `model.encoder_support`), and
the best q of a family predicts as the Gaussian of that family moment-matched to the filter's
posterior: the AP it loses to the filter's particles is the most that training q in that family
can reach. On a sweep's test objects, IBIS replays the sweep GNP's information-gain grasps; after
each scored step, the per-object AP of the particles' predictions is set beside that of draws
from each family's moment-matched Gaussian — diagonal or full covariance, on the latent z or on
the prior box's logit coordinates u (mapped to z) — all through the same observation model, and
the paired mean gaps with their bootstrap intervals are reported. For a GNP whose q lives on
the prior box, its own q after the same grasps is set beside the filter's (`gnp_fit`: z² and σ
ratio to the particles' logit moments, `gnp.evaluation.posterior_fit.fit_scores`): the fit on the
histories its information gain picks, which the training probe's random histories do not show.
"""

from __future__ import annotations

import logging
import warnings
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch
from sklearn.metrics import average_precision_score
from torch import Tensor

from gnp.evaluation.names import Point
from gnp.evaluation.parity import bootstrap_gaps
from gnp.evaluation.posterior_fit import fit_scores
from gnp.evaluation.runner import prepare
from gnp.evaluation.sweep import SweepStore
from gnp.inference.models import ObservationLikelihood
from gnp.inference.moves import fit_gaussian
from gnp.inference.particle_filter import ParticleFilter
from gnp.models import registry
from gnp.models.components import gaussian
from gnp.models.components.support import BoxLogit
from gnp.models.histories import prefix_posteriors

FAMILIES = ("latent_diagonal", "latent_full", "prior_box_diagonal", "prior_box_full")
"""The families scored, each `SUPPORT_COVARIANCE` in `model.encoder_support`'s and
`model.encoder_covariance`'s values."""
log = logging.getLogger(__name__)

def family_predictions(pf: ParticleFilter, box: BoxLogit, grasps: Tensor, draws: int,
                       generator: torch.Generator) -> dict[str, Tensor]:
    """p(stable) `[n]` of `grasps` under the filter's particles ("particles") and under each
    family's Gaussian moment-matched to them, `draws` draws each (the same normal draws for all)."""
    weights, theta = pf.weights(), pf.particles
    eps = torch.randn(draws, theta.shape[1], generator=generator, dtype=torch.float64)
    out = {"particles": pf.predict(grasps)}
    for support in ("latent", "prior_box"):
        fit = fit_gaussian(theta if support == "latent" else box.logit(theta), weights)
        for covariance, scale in (("diagonal", fit.cov.diagonal().sqrt()), ("full", fit.chol)):
            z = gaussian.draws(fit.mean, scale, eps)
            if support == "prior_box":
                z = box.latent(z)
            out[f"{support}_{covariance}"] = pf.likelihood(z.to(theta.dtype), grasps).mean(0)
    return out


def family_gaps(dataset: Path, models: str, sweep_root: Path, family: str, n_objects: int = 100,
                n_particles: int = 1000, steps: Sequence[int] = (2, 5, 8, 10, 15, 25),
                draws: int = 512, seed: int = 0, tracking_uri: str | None = None) -> dict:
    """Per step of `steps` that the sweep's grasps reach: the median AP of the particles and, per
    family of `FAMILIES`, the paired mean gap of its moment-matched Gaussian to them with a 95 %
    bootstrap interval (`mean_gap`, `mean_gap_lo`, `mean_gap_hi`), on the first `n_objects` test objects of
    `dataset`, IBIS@`n_particles` replaying the information-gain grasps of the sweep at
    `sweep_root` with the registered models `models` (a GNP URI: its pair); and for a GNP on the
    prior box, `gnp_fit` (module docstring)."""
    acquired = SweepStore(sweep_root).load(family, Point("gnp", "ig"))[1]
    gnp, observation = registry.load_pair(models, tracking_uri)
    tests = prepare(dataset, gnp, observation, n_objects, (family,))
    likelihood = ObservationLikelihood(observation)
    wanted = set(steps)
    scores: dict[int, dict[str, list[float]]] = {t: {} for t in wanted}
    generator = torch.Generator().manual_seed(seed)
    for i, object_id in enumerate(tests.object_ids):
        obj = tests.pf[i]
        if not obj.eval_labels.any() or object_id not in acquired:
            continue
        low, high = tests.prior_boxes[i]
        pf = ParticleFilter(likelihood, low, high, n_particles, "ibis", seed=seed + i)
        box = BoxLogit(low.double(), high.double())
        history = acquired[object_id][:max(wanted)]
        if gnp.bounded:
            own = tests.gnp[i]
            with torch.no_grad():
                q_mu, q_scale = prefix_posteriors(gnp.eval().encoder, own.pool_inputs[history][None],
                                                  torch.as_tensor(own.pool_labels[history])[None].float())
        for t, index in enumerate(history, start=1):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                pf.update(obj.pool_inputs[index : index + 1],
                          torch.tensor([float(obj.pool_labels[index])]))
            if t in wanted:
                predictions = family_predictions(pf, box, obj.eval_inputs, draws, generator)
                for name, p in predictions.items():
                    ap = float(average_precision_score(obj.eval_labels, p.numpy()))
                    scores[t].setdefault(name, []).append(ap)
                if gnp.bounded:
                    fit = fit_gaussian(box.logit(pf.particles), pf.weights())
                    z2, ratio = fit_scores(q_mu[0, t - 1].double(), q_scale[0, t - 1].double(),
                                           fit.mean, fit.cov.diagonal())
                    scores[t].setdefault("gnp_z2", []).append(float(z2))
                    scores[t].setdefault("gnp_sd_ratio", []).append(float(ratio))
        if (i + 1) % 10 == 0 or i + 1 == len(tests.object_ids):
            log.info("bench family: %d/%d test objects filtered", i + 1, len(tests.object_ids))
    rng = np.random.default_rng(seed)
    reached = sorted(t for t in wanted if scores[t])  # a sweep of fewer steps stops short of some
    out: dict = {"objects": len(scores[reached[0]]["particles"]) if reached else 0,
                 "particles": n_particles, "draws": draws, "steps": {}}
    for t in reached:
        base = np.asarray(scores[t]["particles"])
        row = {"particles_median_ap": float(np.median(base))}
        for name in FAMILIES:
            gaps = bootstrap_gaps(np.asarray(scores[t][name]), base, 2000, rng)
            row[name] = {k: gaps[k] for k in ("mean_gap", "mean_gap_lo", "mean_gap_hi")}
        if "gnp_z2" in scores[t]:
            row["gnp_fit"] = {"z2_mean": float(np.mean(scores[t]["gnp_z2"])),
                              "sd_ratio_median": float(np.median(scores[t]["gnp_sd_ratio"]))}
        out["steps"][str(t)] = row
    return out

