"""What every belief over an object's unseen dynamics offers, and the models beliefs are built on.

A belief is updated with labelled grasps and answers p(stable) for new ones. Grasps are tensors
whose first dimension indexes grasps; what a grasp row holds is up to the model (decoder-ready
embeddings for the GNP, precomputed decoder features for the particle filter's observation model).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, Protocol

import torch
from torch import Tensor

from gnp.models.components import gaussian

if TYPE_CHECKING:
    from gnp.inference.online import OnlineGNP
    from gnp.models.components.support import BoxLogit


class AmortizedModel(Protocol):
    """An amortized posterior q(z | D) (a set encoder) with its decoder p(y | grasp, z).

    `x [..., n, Dx]` are per-grasp embeddings, computed once per grasp and independent of z.
    `bounded`: q lives in the logit coordinates of each object's prior box, not on z
    (`gnp.models.components.support`). `online`: the model's encoder and decoder arithmetic
    in NumPy (`gnp.inference.online.OnlineGNP`), which a one-pass belief then runs on, or None.
    """

    bounded: bool
    online: OnlineGNP | None

    def point_features(self, x: Tensor, labels: Tensor) -> Tensor:
        """`x [..., n, Dx]`, `labels [..., n]` -> per-grasp encoder features `[..., n, F]`."""

    def pool(self, features: Tensor) -> Tensor:
        """`[..., n, F]` -> `[..., S]`: the pooled state of the set."""

    def outcome_features(self, x: Tensor) -> Tensor:
        """`x [..., n, Dx]` -> `[2, ..., n, F]`: `point_features` with every label 0, then 1."""

    def merge(self, a: Tensor, b: Tensor) -> Tensor:
        """`[..., S]`, `[..., S]` -> `[..., S]`: the state of the union of two disjoint sets."""

    def extend(self, pooled: Tensor, new_features: Tensor) -> Tensor:
        """`pooled [..., S]`, `new_features [..., M, F]` -> `[..., M, S]`: pool(D ∪ {a}) per a."""

    def head(self, pooled: Tensor) -> tuple[Tensor, Tensor]:
        """`[..., S]` -> `(mu, scale)` of the Gaussian q(z | D): `mu [..., d]`, σ `[..., d]` or L
        `[..., d, d]` (`gnp.models.components.gaussian`)."""

    def observe(self, pooled: Tensor | None, x: Tensor, labels: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        """A belief's update: the state `[S]` of the history `pooled` (None: empty) with grasps
        `x [n, Dx]` labelled `labels [n]` added, and `(mu, scale)` of q there; what
        `gnp.inference.belief.observe` composes from the stages above."""

    def prior(self, batch_shape: tuple[int, ...]) -> tuple[Tensor, Tensor]:
        """`(mu, scale)` of q(z | ∅) = N(0, I), `mu [*batch_shape, d]` (scale in q's family)."""

    def logits(self, x: Tensor, z: Tensor) -> Tensor:
        """`x [..., n, Dx]`, `z [..., S, d]` -> logit of p(stable) `[..., S, n]`."""

    def linearised_logits(self, x: Tensor, z: Tensor) -> tuple[Tensor, Tensor]:
        """`x [n, Dx]`, one latent `z [d]` -> the logits `[n]` there and their gradients in z
        `[n, d]`."""

    def logit_moments(self, x: Tensor, mu: Tensor, scale: Tensor, support: BoxLogit | None
                      ) -> tuple[Tensor, Tensor]:
        """The logit of each grasp `x [n, Dx]` linearised at the mean of q `(mu, scale)` and its
        variance under q `([n], [n])` (information gain "linearised"); what
        `gnp.inference.belief.logit_moments` composes from `linearised_logits`."""


def logit_moments(model: AmortizedModel, x: Tensor, mu: Tensor, scale: Tensor,
                  support: BoxLogit | None) -> tuple[Tensor, Tensor]:
    """`AmortizedModel.logit_moments` from `linearised_logits`: the logit at q's mean (z of it
    on the prior box `support`) and gᵀΣg for g its gradient in q's coordinates (the chain rule
    through the box map on the prior box)."""
    with torch.inference_mode():
        if support is None:
            logit, grad = model.linearised_logits(x, mu)
        else:
            z, jacobian = support.point(mu)
            logit, grad = model.linearised_logits(x, z)
            grad = grad * jacobian
        return logit, gaussian.variance_along(mu, scale, grad)


def observe(model: AmortizedModel, pooled: Tensor | None, x: Tensor, labels: Tensor
            ) -> tuple[Tensor, Tensor, Tensor]:
    """`AmortizedModel.observe` from the model's stages: pool the new grasps' features, merge
    them into the history's state, and read q from the head."""
    with torch.inference_mode():
        state = model.pool(model.point_features(x, labels))
        if pooled is not None:
            state = model.merge(pooled, state)
        return state, *model.head(state)


class Likelihood(Protocol):
    """PF observation model: `(params [N, d], grasps [n, ...]) -> p(stable) [N, n]`."""

    def __call__(self, params: Tensor, grasps: Tensor) -> Tensor: ...


class Belief(ABC):
    """A posterior over an object's unseen dynamics, updated with batches of labelled grasps."""

    @abstractmethod
    def update(self, grasps: Tensor, labels: Tensor) -> None:
        """Condition on `grasps [n, ...]` with outcomes `labels [n]` in {0, 1}."""

    @abstractmethod
    def predict(self, grasps: Tensor) -> Tensor:
        """Posterior predictive p(stable | grasp, D) `[n]`."""

    @abstractmethod
    def probabilities(self, params: Tensor, grasps: Tensor) -> Tensor:
        """p(stable | grasp, params) for given latents or dynamics: `params [S, d]` -> `[S, n]`."""

    @abstractmethod
    def sample(self, n: int) -> Tensor:
        """`n` draws from the posterior, `[n, d]`."""

    @abstractmethod
    def mean(self) -> Tensor:
        """Posterior mean `[d]`."""

    @abstractmethod
    def entropy(self) -> float:
        """Differential entropy of the posterior (nats)."""

    @abstractmethod
    def reset(self) -> None:
        """Forget every observation and return to the initial (prior) belief."""


def check_labels(labels: Tensor, n: int, dtype: torch.dtype = torch.float64) -> Tensor:
    """`labels` as a `dtype` tensor `[n]`; ValueError naming values outside {0, 1}, or bad shape."""
    try:
        labels = torch.as_tensor(labels)
    except (TypeError, ValueError, RuntimeError) as err:
        raise ValueError(f"labels must be a tensor of 0/1, got {type(labels).__name__}") from err
    if labels.dim() != 1 or labels.shape[0] != n:
        raise ValueError(f"labels must have shape [{n}] (one per grasp), got {list(labels.shape)}")
    if labels.dtype != dtype:
        labels = labels.to(dtype)
    values = labels.tolist()  # a Python check: a belief update is a handful of grasps
    bad = {v for v in values if v != 0 and v != 1}
    if bad:
        raise ValueError(f"labels must be 0 or 1; got {sorted(bad, key=str)}")
    return labels


def check_grasps(grasps: Tensor, what: str = "grasps") -> int:
    """Number of grasps in a `[n, ...]` tensor; ValueError if it is not a tensor with n ≥ 1."""
    if not isinstance(grasps, Tensor) or grasps.dim() == 0:
        raise ValueError(f"{what} must be a tensor [n, ...], got {type(grasps).__name__}")
    if grasps.shape[0] == 0:
        raise ValueError(f"{what} is empty: need at least one grasp")
    return grasps.shape[0]
