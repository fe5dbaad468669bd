"""The distilled filter's targets: the particle filter's posteriors on the training objects' real
histories, which distil the filter into the encoder (docs/design.md §5, "distilled filter").

The posterior objective (`gnp.models.histories`) fits q to the posterior of the frozen
observation model on histories drawn from that model. On such histories q is as good as the
filter, but on the simulator's labels it trails it: real histories are not the observation
model's draws, so they sit where the posterior estimator was not trained. Here the encoder also
sees real histories, with the filter's answer after every prefix (`FilterTargets`), the targets of
`gnp.models.histories.distil_loss`. IBIS computes them during training (`gnp.training.distil`);
they are kept in the training's folder (`cached_filter_targets`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, fields
from pathlib import Path

import torch
from torch import Tensor

from gnp.atomic import publish, temporary_path


@dataclass(frozen=True)
class FilterTargets:
    """`H` real histories of `n` grasps: the GNP's grasp embeddings `grasps [H, n, Eg]`, their
    labels `[H, n]`, and the filter's posterior mean and marginal variances after each prefix,
    in the latent's standardised coordinates, `mean`, `var` `[H, n, DYNAMICS_DIM]`, and its
    covariance `cov [H, n, DYNAMICS_DIM, DYNAMICS_DIM]`, and the mean and covariance of the
    particles' logit coordinates in the object's prior box, `logit_mean`, `logit_cov` (what a q
    on the prior box fits, `gnp.models.components.support`). Targets cached before `cov` and
    the logit moments were kept have None there: a diagonal q in the latent needs only `var`."""

    grasps: Tensor
    labels: Tensor
    mean: Tensor
    var: Tensor
    cov: Tensor | None = None
    logit_mean: Tensor | None = None
    logit_cov: Tensor | None = None

    def __len__(self) -> int:
        return self.grasps.shape[0]


def concat_targets(parts: list[FilterTargets]) -> FilterTargets:
    """The histories of all `parts` as one set of targets (a field that any part lacks, None)."""
    def cat(name: str) -> Tensor | None:
        values = [getattr(p, name) for p in parts]
        return None if any(v is None for v in values) else torch.cat(values)

    return FilterTargets(**{f.name: cat(f.name) for f in fields(FilterTargets)})


def cached_filter_targets(path: Path, compute: Callable[[], FilterTargets]) -> FilterTargets:
    """`compute()`'s targets, saved to `path` (atomically) and read from there on a rerun."""
    if path.is_file():
        return FilterTargets(**torch.load(path, map_location="cpu"))
    targets = compute()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_path(path)
    try:
        torch.save(vars(targets), tmp)
        publish(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return targets
