"""Information gain of a candidate grasp for the amortized belief (paper Eq. 2).

IG(a) = H[q(z | D)] − Σ_y p(y | a, D) H[q(z | D ∪ (a, y))]. The 2M posteriors for a pool of M
candidates and y ∈ {0, 1} come from one batched encoder pass: each candidate's features with
either label are pooled into the history's pooled state (`extend`) and sent through the head
together. Entropies are closed-form Gaussian; p(y | a, D) is the belief's predictive (K = 32
samples of z, or the posterior mean). IG is not clamped: an encoder whose posterior can widen
with more data can give negative values, and they are reported as they are.

A belief with importance weights and `information_gain="weighted"` measures its weighted draws
instead: IG(a) = I(y; z | a, D) = H[Σ wₖ pₖ] − Σ wₖ H[pₖ], the same quantity by the symmetry of
mutual information, estimated as the particle filter's BALD (`gnp.acquisition.bald`) from one
decoder pass over the pool: the posterior it scores is then the one that predicts.
`information_gain="unscented"` estimates the same mutual information from q's 2d sigma points
μ ± √d σᵢ eᵢ with equal weights: deterministic, exact in q's first two moments, and one decoder
pass over 2d latents × M candidates. `information_gain="linearised"` is the cheapest: the
decoder's logit of each candidate linearised in z at q's mean (its exact gradient there, the
network being piecewise linear) makes the logit Gaussian under q, N(f(μ), Jᵀ Σ J), whose
mutual information with the outcome is a one-dimensional integral
(`gnp.acquisition.bald.logit_gaussian_mutual_information`, by quadrature): one decoder pass
over the M candidates at one latent, and one backward product per layer.
"""

from __future__ import annotations

import torch
from torch import Tensor

from gnp.acquisition.bald import logit_gaussian_mutual_information, mutual_information
from gnp.inference.amortized import AmortizedBelief
from gnp.models.components import gaussian


@torch.inference_mode()
def posterior_entropies(belief: AmortizedBelief, candidates: Tensor) -> Tensor:
    """H[q(z | D ∪ (a, y))] `[2, M]` (float64) for y = 0, 1 and every candidate a `[M, Dx]`."""
    model = belief.model
    features = model.outcome_features(candidates)
    if belief.pooled is None:
        pooled = model.pool(features.unsqueeze(-2))
    else:
        pooled = model.extend(belief.pooled.expand(2, -1), features)
    return gaussian.entropy(*model.head(pooled))


def score(
    belief: AmortizedBelief, candidates: Tensor, n_samples: int = 32, prediction: str | None = None
) -> Tensor:
    """Information gain `[M]` (float64, nats) of each candidate `[M, Dx]`; p(y | a, D) as the
    belief predicts unless `prediction` says how ("mc" with `n_samples` draws of z, or "mean").
    The weighted, unscented and linearised estimators take p from their own draws or their
    Gaussian logit: `prediction` and `n_samples` do not apply. The linearised one runs outside
    torch's inference mode, whose entry costs more than its NumPy pass (`gnp.inference.online`)."""
    if not isinstance(belief, AmortizedBelief):
        raise TypeError(f"info_gain needs an AmortizedBelief, got {type(belief).__name__}")
    belief.validate(candidates, "candidate pool")
    if belief.information_gain == "linearised":
        return logit_gaussian_mutual_information(*belief.linearised(candidates))
    with torch.inference_mode():
        if belief.information_gain in ("weighted", "unscented"):
            if belief.information_gain == "weighted":
                z, w = belief.weighted_draws()
            else:
                z = belief.sigma_points()
                w = torch.full((z.shape[0],), 1.0 / z.shape[0], dtype=torch.float64)
            return mutual_information(belief.probabilities(z, candidates), w)
        h = posterior_entropies(belief, candidates)
        p = belief.predict(candidates, method=prediction, n_samples=n_samples).to(torch.float64)
        return belief.entropy() - torch.lerp(h[0], h[1], p)
