"""Offline validation metrics of a trained model, logged as `eval/*` on its training run.

For the GNP: pooled validation AP of its posterior predictive (mean over latent samples of
q(z | first k train grasps)) for k in `EVAL_CONTEXTS`, the median per-object AP, the mean σ of q
(posterior contraction) and the same decoder at z = 0 (a latent-free reference); for the
observation model, its AP given the true dynamics.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np
import torch
from sklearn.metrics import average_precision_score
from torch import Tensor

from gnp.models.components import gaussian
from gnp.models.export import ObservationPredictor
from gnp.models.gnp import GNP, Batch, ObservationModel

EVAL_CONTEXTS = (0, 1, 5, 10, 25, 50)
EVAL_SAMPLES = 32
"""Latent samples per object for the posterior predictive."""


def _ap(labels: list[Tensor], probs: list[Tensor]) -> float:
    y = torch.cat([t.flatten() for t in labels]).numpy()
    if not y.any():
        return float("nan")
    return float(average_precision_score(y, torch.cat([p.flatten() for p in probs]).numpy()))


def _median_object_ap(labels: list[Tensor], probs: list[Tensor]) -> float:
    """Median over objects (rows) with a stable target of each object's own AP."""
    y, p = torch.cat(labels).numpy(), torch.cat(probs).numpy()
    aps = [average_precision_score(yi, pi) for yi, pi in zip(y, p, strict=True) if yi.any()]
    return float(np.median(aps)) if aps else float("nan")


@torch.no_grad()
def evaluate_gnp(model: GNP, batches: Iterable[Batch], contexts: Sequence[int] = EVAL_CONTEXTS,
                 samples: int = EVAL_SAMPLES, seed: int = 0) -> dict[str, float]:
    """`ap_ctx_k` (pooled over objects), `ap_obj_ctx_k` (median per-object AP), `sigma_ctx_k`
    for each context size k all objects have, and `ap_z0`.

    The context is the first k of an object's train grasps, the targets its val grasps. Pooled
    AP rewards a latent that only shifts each object's overall stability level; per-object AP
    only rises when the posterior reorders an object's own grasps.
    """
    model.eval()
    g = torch.Generator().manual_seed(seed)
    probs: dict[int, list[Tensor]] = {k: [] for k in contexts}
    sigmas: dict[int, list[Tensor]] = {k: [] for k in contexts}
    prior, labels = [], []
    smallest = None
    for batch in batches:
        ctx, tgt = model.embed_batch(batch)
        support = model.support(batch["object_cloud"])
        n = ctx.shape[1]
        smallest = n if smallest is None else min(smallest, n)
        for k in contexts:
            if k > n:
                continue
            mu, scale = model.posterior(ctx[:, :k], batch["context_labels"][:, :k])
            eps = torch.randn(*mu.shape[:-1], samples, mu.shape[-1], generator=g)
            z = gaussian.draws(mu, scale, eps)
            if support is not None:
                z = support.latent(z)
            probs[k].append(model.logits(tgt, z).sigmoid().mean(-2))
            sigmas[k].append(gaussian.marginal_std(mu, scale).mean(-1))
        zero = torch.zeros(tgt.shape[0], 1, model.decoder.latent_dim)
        prior.append(model.logits(tgt, zero).squeeze(-2).sigmoid())
        labels.append(batch["target_labels"])
    out = {}
    for k in contexts:
        if smallest is not None and k <= smallest:
            out[f"ap_ctx_{k}"] = _ap(labels, probs[k])
            out[f"ap_obj_ctx_{k}"] = _median_object_ap(labels, probs[k])
            out[f"sigma_ctx_{k}"] = float(torch.cat(sigmas[k]).mean())
    out["ap_z0"] = _ap(labels, prior)
    return out


@torch.no_grad()
def evaluate_observation(model: ObservationModel, batches: Iterable[Batch]) -> dict[str, float]:
    """`ap_dynamics`: validation AP of the observation model (as registered, its predictor)
    given each object's true dynamics."""
    model.eval()
    predictor = ObservationPredictor(model)
    probs, labels = [], []
    for batch in batches:
        probs.append(predictor(*(batch[k] for k in predictor.input_names)))
        labels.append(batch["target_labels"])
    return {"ap_dynamics": _ap(labels, probs)}
