"""The GNP belief: the posterior after t grasps is one encoder pass, q(z | D_t) (paper §III-A).

The encoder's pooled state of two disjoint sets merges exactly (a max, or a sum and a count), so
the belief keeps the pooled state of its history: an update encodes only the new grasps, and the
posterior is still exactly head(pool(all grasps)).

A one-pass belief on a model with NumPy arithmetic (`GNPModel.online`, a float32 model on the
CPU) keeps that state and q in NumPy arrays, and its update and linearised information gain
never leave NumPy: at these sizes the tensor-array conversions around each call cost a third of
the arithmetic (docs/design.md §6, "online cost"). The tensors are made when asked for.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from gnp.inference.belief import AmortizedModel, Belief, check_grasps, check_labels
from gnp.inference.importance import effective_sample_size, importance_sample
from gnp.inference.online import OnlineGNP, float32_array
from gnp.inference.refine import refine
from gnp.models.components import gaussian
from gnp.models.components.support import BoxLogit

PREDICT_METHODS = ("mc", "mean")
INFORMATION_GAINS = ("encoder", "weighted", "unscented", "linearised")


class AmortizedBelief(Belief):
    """q(z | D) from an amortized model; predictions integrate the decoder over z.

    `predict` averages p over `n_samples` draws of z ("mc"), or takes p at the posterior mean
    ("mean", deterministic). With `refine_steps` > 0, each update then refines q by that many
    gradient steps on the ELBO of the whole history (`gnp.inference.refine`); the pooled features,
    hence information gain's hypothetical posteriors, stay the encoder's.

    With `importance_samples` = K > 0, each update then draws K z from (widened) q and weights
    them by the decoder's likelihood of the whole history (`gnp.inference.importance`): the
    belief's predictions, mean and samples are the weighted draws' (`n_samples` no longer applies
    to "mc"), while `posterior` and `entropy` stay q's. `information_gain` says which posterior
    the information gain (`gnp.acquisition.info_gain`) measures: "encoder", the encoder's Gaussian
    q(z | D ∪ (a, y)) (the paper's Eq. 2), "weighted", the weighted draws themselves (the
    mutual information of the outcome and z, as for the particle filter; needs the weights), or
    "unscented", that mutual information under q's 2d sigma points (one decoder pass over 2d
    latents and the pool, no encoder pass), or "linearised", that mutual information with the
    decoder's logit linearised in z at q's mean (one decoder pass over the pool at one latent).
    `prior_box` = (low, high) over the first latent dims makes the prior uniform there (the
    particle filter's, for a latent that reads as the standardised dynamics); None = N(0, I).
    q is the model's Gaussian family, diagonal or full-covariance (`gnp.models.components.
    gaussian`); refining needs the diagonal one. A model whose q lives on the prior box
    (`AmortizedModel.bounded`, `gnp.models.components.support`) needs `prior_box`: `posterior`
    and `entropy` are then q's in the box's logit coordinates u, and the draws, predictions,
    mean (q's median, z(μ)) and sigma points are mapped to z.
    """

    def __init__(
        self, model: AmortizedModel, n_samples: int = 32, method: str = "mc", seed: int = 0,
        refine_steps: int = 0, importance_samples: int = 0,
        prior_box: tuple[Tensor, Tensor] | None = None, information_gain: str = "encoder",
    ):
        if method not in PREDICT_METHODS:
            raise ValueError(f"method must be one of {PREDICT_METHODS}, got {method!r}")
        if n_samples < 1:
            raise ValueError(f"n_samples must be at least 1, got {n_samples}")
        if refine_steps < 0:
            raise ValueError(f"refine_steps must be at least 0, got {refine_steps}")
        if importance_samples < 0:
            raise ValueError(f"importance_samples must be at least 0, got {importance_samples}")
        if information_gain not in INFORMATION_GAINS:
            raise ValueError(f"information_gain must be one of {INFORMATION_GAINS}, "
                             f"got {information_gain!r}")
        if model.bounded and prior_box is None:
            raise ValueError("this GNP's q lives on each object's prior box "
                             "(model.encoder_support: prior_box): give the belief its prior_box")
        if refine_steps and model.bounded:
            raise ValueError("refine_steps refines a q in the latent: this model's q lives on the "
                             "prior box (model.encoder_support)")
        if refine_steps and gaussian.is_full(*model.prior(())):
            raise ValueError("refine_steps refines a diagonal q: this model's encoder has a full "
                             "covariance (model.encoder_covariance)")
        if information_gain == "weighted" and not importance_samples:
            raise ValueError("information_gain 'weighted' measures the importance-weighted draws: "
                             "needs importance_samples > 0")
        self.information_gain = information_gain
        self.refine_steps = refine_steps
        self.importance_samples = importance_samples
        self.prior_box = prior_box
        self.support = BoxLogit(*prior_box) if model.bounded else None
        self.model = model
        self._online: OnlineGNP | None = None if refine_steps or importance_samples else model.online
        self._box = None if self._online is None or self.support is None else self.support.arrays()
        self.n_samples = n_samples
        self.method = method
        self.seed = seed
        self.generator = torch.Generator()
        self.reset()

    def reset(self) -> None:
        self.generator.manual_seed(self.seed)
        self._pooled: Tensor | None = None
        self._arrays: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self.n_observed = 0
        self._dx: int | None = None
        self._history: list[tuple[Tensor, Tensor]] = []
        self._mu, self._scale = self.model.prior(())
        self._draws: Tensor | None = None
        self._weights: Tensor | None = None

    @property
    def pooled(self) -> Tensor | None:
        """The encoder's pooled state `[S]` of the history (None before any grasp)."""
        if self._arrays is not None:
            return torch.from_numpy(self._arrays[0])
        return self._pooled

    def update(self, grasps: Tensor, labels: Tensor) -> None:
        n = self.validate(grasps)
        labels = check_labels(labels, n, grasps.dtype)
        self.n_observed += n
        self._dx = grasps.shape[1]
        if self._online is not None:
            state = None if self._arrays is None else self._arrays[0]
            self._arrays = self._online.observe(state, float32_array(grasps), float32_array(labels))
            return
        self._pooled, self._mu, self._scale = self.model.observe(self._pooled, grasps, labels)
        if not (self.refine_steps or self.importance_samples):
            return
        self._history.append((grasps.detach(), labels.detach()))
        history = [torch.cat(parts) for parts in zip(*self._history)]
        if self.refine_steps:
            self._mu, self._scale = refine(self.model, *history, self._mu, self._scale,
                                           self.refine_steps, self.generator)
        if self.importance_samples:
            with torch.inference_mode():
                self._draws, self._weights = importance_sample(
                    self.model, *history, self._mu, self._scale, self.importance_samples,
                    self.generator, self.prior_box, self.support)

    def posterior(self) -> tuple[Tensor, Tensor]:
        """`(mu, scale)` of q(z | D) for the whole history (the prior when it is empty): `mu [d]`
        and σ `[d]` or L `[d, d]` (`gnp.models.components.gaussian`)."""
        if self._arrays is not None:
            return torch.from_numpy(self._arrays[1]), torch.from_numpy(self._arrays[2])
        return self._mu, self._scale

    def mean(self) -> Tensor:
        if self._draws is not None:
            return (self._weights @ self._draws.double()).to(self._draws.dtype)
        return self._latent(self.posterior()[0])

    def _latent(self, u: Tensor) -> Tensor:
        """z of q's coordinates (themselves, unless q lives on the prior box)."""
        return u if self.support is None else self.support.latent(u)

    def sample(self, n: int) -> Tensor:
        if self._draws is not None:
            idx = torch.multinomial(self._weights, n, replacement=True, generator=self.generator)
            return self._draws[idx]
        mu, scale = self.posterior()
        eps = torch.randn(n, mu.shape[-1], generator=self.generator, dtype=mu.dtype)
        return self._latent(gaussian.draws(mu, scale, eps))

    def weighted_draws(self) -> tuple[Tensor, Tensor]:
        """The importance-weighted draws `[K, d]` and their weights `[K]` (float64); before any
        grasp, K draws of q (the prior) with equal weights."""
        if self._draws is not None:
            return self._draws, self._weights
        k = self.importance_samples
        return self.sample(k), torch.full((k,), 1.0 / k, dtype=torch.float64)

    def entropy(self) -> float:
        """Entropy of q (the encoder's Gaussian, refined if asked), also with importance weights."""
        return float(gaussian.entropy(*self.posterior()))

    def ess(self) -> float | None:
        """Effective sample size of the importance weights; None without them (or grasps)."""
        return None if self._weights is None else effective_sample_size(self._weights)

    @torch.inference_mode()
    def probabilities(self, params: Tensor, grasps: Tensor) -> Tensor:
        self.validate(grasps)
        return self.model.logits(grasps, params).sigmoid()

    def predict(
        self, grasps: Tensor, method: str | None = None, n_samples: int | None = None
    ) -> Tensor:
        """p(stable | grasp, D) `[n]`; `method`/`n_samples` override the belief's defaults."""
        method = method or self.method
        if method not in PREDICT_METHODS:
            raise ValueError(f"method must be one of {PREDICT_METHODS}, got {method!r}")
        if method == "mean":
            return self.probabilities(self.mean().unsqueeze(0), grasps)[0]
        if self._draws is not None:
            p = self.probabilities(self._draws, grasps)
            return (self._weights @ p.double()).to(p.dtype)
        return self.probabilities(self.sample(n_samples or self.n_samples), grasps).mean(0)

    def sigma_points(self) -> Tensor:
        """q's 2d sigma points `[2d, d]` (`gaussian.sigma_points`): with equal weights their
        mean and covariance are q's exactly."""
        return self._latent(gaussian.sigma_points(*self.posterior()))

    def linearised(self, grasps: Tensor) -> tuple[Tensor, Tensor]:
        """The decoder's logit `[n]` of each grasp `[n, Dx]` at q's mean (z of it, on the prior
        box) and its variance `[n]` under q with the logit linearised there
        (`AmortizedModel.logit_moments`)."""
        if self._arrays is None:
            return self.model.logit_moments(grasps, *self.posterior(), self.support)
        _, mu, scale = self._arrays
        logit, var = self._online.logit_moments(float32_array(grasps), mu, scale, self._box)
        return torch.from_numpy(logit), torch.from_numpy(var)

    def validate(self, grasps: Tensor, what: str = "grasps") -> int:
        """Number of grasps in `[n, Dx]` embeddings; ValueError on an empty or misshapen tensor."""
        n = check_grasps(grasps, what)
        if grasps.dim() != 2:
            raise ValueError(f"{what} must be embeddings [n, Dx], got shape {list(grasps.shape)}")
        if self._dx is not None and grasps.shape[1] != self._dx:
            raise ValueError(f"{what} have {grasps.shape[1]} features, the history {self._dx}")
        return n

