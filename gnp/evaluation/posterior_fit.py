"""How near the encoder's posterior is to the particle filter's on real histories (docs/design.md §5).

The posterior objective and the distilled filter fit q(θ | D_t) to the filter's posterior under the
same observation model; this measures that fit after t grasps of histories the encoder did not
train on: z², the mean over the dynamics of the squared error of q's mean in units of the
filter's posterior σ, and the median ratio of q's σ to the filter's (1 = the same spread). A
trained posterior estimator that is accurate has z² well below 1 and ratios near 1 at every t;
its AP gap to the filter follows (the filter's moment-matched Gaussian predicts as its particles).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor

from gnp.models.components import gaussian
from gnp.models.distil import FilterTargets
from gnp.models.gnp import GNP
from gnp.models.histories import prefix_posteriors

FIT_STEPS = (1, 5, 10, 25)
"""Grasps after which `posterior_fit` reports the fit."""


def fit_scores(mu: Tensor, scale: Tensor, mean: Tensor, var: Tensor) -> tuple[Tensor, Tensor]:
    """z² (the mean over the filter's dims of q's squared mean error in the filter's σ) and the
    mean ratio of q's σ to the filter's, `[...]`, for q `(mu, scale)` (`gaussian`; its first dims
    are the filter's) against the filter's mean and marginal variances `[..., d]`."""
    mu, scale = gaussian.leading(mu, scale, mean.shape[-1])
    z2 = ((mu - mean) ** 2 / var).mean(-1)
    return z2, (gaussian.marginal_std(mu, scale) / var.sqrt()).mean(-1)


@torch.no_grad()
def posterior_fit(model: GNP, targets: FilterTargets, steps: Sequence[int] = FIT_STEPS) -> dict[str, float]:
    """`fit_z2_tT` and `fit_sd_ratio_tT` for each T in `steps` (up to the histories' length) of
    q's posterior against the filter's (`targets`, standardised as the latent; for a q on the
    prior box, in the logit coordinates where it lives)."""
    mu, scale = prefix_posteriors(model.eval().encoder, targets.grasps, targets.labels)
    mean, var = targets.mean, targets.var
    if model.bounded:
        mean, var = targets.logit_mean, targets.logit_cov.diagonal(dim1=-2, dim2=-1)
    z2, ratio = fit_scores(mu, scale, mean, var)
    out = {}
    for t in steps:
        if t <= targets.mean.shape[1]:
            out[f"fit_z2_t{t}"] = float(z2[:, t - 1].mean())
            out[f"fit_sd_ratio_t{t}"] = float(ratio[:, t - 1].median())
    return out
