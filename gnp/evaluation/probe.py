"""The latent probe: does the GNP's posterior carry each object's own dynamics?

Two questions, asked of held-out test objects after k of their evaluation grasps
(docs/design.md §5):

- **Read-out.** A linear map from the posterior mean to the true normalised dynamics, fitted by
  least squares on the training objects (their posterior after k train grasps), scores the test
  objects: R² of the CoM (its three coordinates pooled), of mass and of friction. A latent that
  only learned an object's overall stability level reads out nothing.
- **Own vs other.** Per-object AP of the remaining evaluation grasps under the object's own
  posterior mean and under the posterior of a sibling — the same geometry with other dynamics
  (another object when a geometry has one dynamics sample) — after the same number of grasps.
  Equal medians mean the latent does not tell this object from another.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import torch
from sklearn.metrics import average_precision_score

from gnp.data.dataset import GraspDataset
from gnp.models.gnp import GNP

PROBE_CONTEXTS = (0, 5, 10, 25, 50)
HELD_OUT_TARGETS = 50
"""Test objects' evaluation grasps after the first `max(contexts)` that are scored (at least)."""
_CHUNK = 64


def _r2(truth: np.ndarray, predicted: np.ndarray) -> float:
    """Coefficient of determination over all entries (columns pooled, each about its own mean)."""
    residual = ((truth - predicted) ** 2).sum()
    total = ((truth - truth.mean(axis=0)) ** 2).sum()
    return float(1.0 - residual / total) if total > 0 else float("nan")


@torch.inference_mode()
def _embed(model: GNP, data: GraspDataset, n_grasps: int
           ) -> tuple[torch.Tensor, torch.Tensor, Callable[[torch.Tensor], torch.Tensor]]:
    """Embeddings `[n, n_grasps, E]` and labels `[n, n_grasps]` of each object's first grasps
    (computed once; every context size slices them), and the map from q's coordinates `[n, d]`
    to the latent (each object's prior box for a q on it, else the identity)."""
    embeddings, labels, clouds = [], [], []
    for start in range(0, len(data), _CHUNK):
        items = [data[i] for i in range(start, min(start + _CHUNK, len(data)))]
        cloud = torch.stack([it["object_cloud"] for it in items])
        grasps = torch.stack([it["grasps"][:n_grasps] for it in items])
        local = torch.stack([it["local"][:n_grasps] for it in items])
        embeddings.append(model.embed(cloud, grasps, local))
        labels.append(torch.stack([it["labels"][:n_grasps] for it in items]))
        clouds.append(cloud)
    support = model.support(torch.cat(clouds))
    return torch.cat(embeddings), torch.cat(labels), (lambda u: u) if support is None else support.latent


def _siblings(data: GraspDataset) -> np.ndarray:
    """For each object, another object of the same geometry (else the next object)."""
    geometry = data.objects["geometry_id"].to_numpy() if "geometry_id" in data.objects else None
    n = len(data)
    other = (np.arange(n) + 1) % n
    if geometry is not None:
        for i in range(n):
            same = np.flatnonzero((geometry == geometry[i]) & (np.arange(n) != i))
            if same.size:
                other[i] = same[0]
    return other


def _median_ap(labels: np.ndarray, probs: np.ndarray) -> float:
    aps = [average_precision_score(y, p) for y, p in zip(labels, probs, strict=True) if y.any()]
    return float(np.median(aps)) if aps else float("nan")


def latent_probe(model: GNP, train: GraspDataset, test: GraspDataset,
                 contexts: Sequence[int] = PROBE_CONTEXTS) -> dict[str, float]:
    """`com_r2_ctx_k`, `mass_r2_ctx_k`, `friction_r2_ctx_k`, `ap_own_ctx_k`, `ap_other_ctx_k`
    for each context size k that every train and test object has (see the module docstring).

    `train` holds training objects with their train grasps, `test` the test objects with their
    evaluation grasps; targets are each test object's evaluation grasps after the largest k.
    """
    model.eval()
    n_train = min(len(train.rows[o]) for o in train.objects["object_id"])
    n_test = min(len(test.rows[o]) for o in test.objects["object_id"])
    usable = [k for k in contexts if k <= n_train and k <= n_test - HELD_OUT_TARGETS]
    if not usable or len(test) < 2:
        return {}
    first_target = max(usable)
    emb_train, y_train, latent_train = _embed(model, train, first_target)
    emb_test, y_test, latent_test = _embed(model, test, n_test)
    labels = y_test[:, first_target:].numpy()
    other = _siblings(test)
    theta_train, theta_test = train.dynamics, test.dynamics
    out: dict[str, float] = {}
    targets = emb_test[:, first_target:]
    for k in usable:
        with torch.inference_mode():
            z_train = latent_train(model.posterior(emb_train[:, :k], y_train[:, :k])[0]).numpy()
            z = latent_test(model.posterior(emb_test[:, :k], y_test[:, :k])[0])
            own = model.logits(targets, z.unsqueeze(1)).squeeze(1).sigmoid().numpy()
            swapped = model.logits(targets, z[other].unsqueeze(1)).squeeze(1).sigmoid().numpy()
        z_test = z.numpy()
        design = np.column_stack([z_train, np.ones(len(z_train))])
        weights, *_ = np.linalg.lstsq(design, theta_train, rcond=None)
        predicted = np.column_stack([z_test, np.ones(len(z_test))]) @ weights
        out[f"com_r2_ctx_{k}"] = _r2(theta_test[:, :3], predicted[:, :3])
        out[f"mass_r2_ctx_{k}"] = _r2(theta_test[:, 3:4], predicted[:, 3:4])
        out[f"friction_r2_ctx_{k}"] = _r2(theta_test[:, 4:5], predicted[:, 4:5])
        out[f"ap_own_ctx_{k}"] = _median_ap(labels, own)
        out[f"ap_other_ctx_{k}"] = _median_ap(labels, swapped)
    return out
