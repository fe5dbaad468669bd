"""MCMC kernels leaving the current posterior π(θ) ∝ 1_box(θ) L(D | θ) invariant (IBIS moves).

Each kernel proposes for every particle at once and re-scores the full history with one batched
likelihood call; proposals outside the prior box have π = 0 and are rejected. The proposal scale
comes from a Gaussian fitted to the weighted particles (Chopin 2002).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple, Protocol

import torch
from torch import Tensor

from gnp.data.prior import Box

Score = Callable[[Tensor], Tensor]
"""`params [N, d] -> log L(D | params) [N]` (float64) for the whole history."""


class Gaussian(NamedTuple):
    """A full-covariance Gaussian in float64; `chol` is the lower Cholesky factor of `cov`."""

    mean: Tensor
    cov: Tensor
    chol: Tensor


class Move(NamedTuple):
    """Particles after a move, their log-likelihoods, and which proposals were accepted."""

    theta: Tensor
    log_lik: Tensor
    accepted: Tensor


class Kernel(Protocol):
    """One π-invariant move of every particle: `(θ, log L(θ), score, fit, box, rng) -> Move`."""

    def __call__(
        self, theta: Tensor, log_lik: Tensor, score: Score, fit: Gaussian, box: Box,
        generator: torch.Generator | None = None,
    ) -> Move: ...


def weighted_moments(theta: Tensor, weights: Tensor) -> tuple[Tensor, Tensor]:
    """Mean `[d]` and covariance `[d, d]` (float64) of particles `[N, d]`, normalised weights."""
    t = theta.to(torch.float64)
    mean = weights @ t
    c = t - mean
    return mean, (weights[:, None] * c).T @ c


def fit_gaussian(theta: Tensor, weights: Tensor, jitter: float = 1e-9) -> Gaussian:
    """The weighted particles' Gaussian, its covariance regularised to stay positive definite."""
    mean, cov = weighted_moments(theta, weights)
    eye = torch.eye(theta.shape[1], dtype=torch.float64)
    cov = cov + eye * jitter * max(float(cov.diagonal().max()), 1.0)
    return Gaussian(mean, cov, torch.linalg.cholesky(cov))


def _accept(
    theta: Tensor, log_lik: Tensor, proposal: Tensor, log_ratio: Tensor, ok: Tensor,
    score: Score, generator: torch.Generator | None,
) -> Move:
    """Score `proposal`, accept with probability min(1, exp(Δ log L + log_ratio)) where `ok`."""
    new_ll = score(proposal)
    log_u = torch.rand(theta.shape[0], generator=generator, dtype=torch.float64).log()
    accepted = ok & (log_u < new_ll - log_lik + log_ratio)
    return Move(
        torch.where(accepted[:, None], proposal, theta),
        torch.where(accepted, new_ll, log_lik),
        accepted,
    )


class IndependentMH:
    """Independent Metropolis–Hastings from the fitted Gaussian (covariance × `scale`²), truncated
    to the box by drawing up to `tries` proposals per particle and keeping the first inside.

    The truncation constant cancels in the acceptance ratio; a particle with no proposal inside
    stays put, with a probability that does not depend on its state, so π stays invariant.
    """

    def __init__(self, scale: float = 1.5, tries: int = 8):
        self.scale = scale
        self.tries = tries

    def __call__(
        self, theta: Tensor, log_lik: Tensor, score: Score, fit: Gaussian, box: Box,
        generator: torch.Generator | None = None,
    ) -> Move:
        n, d = theta.shape
        chol = fit.chol * self.scale
        eps = torch.randn(self.tries, n, d, generator=generator, dtype=torch.float64)
        draws = (fit.mean + eps @ chol.T).to(theta.dtype)
        inside = box.contains(draws)
        first = inside.to(torch.uint8).argmax(0)
        proposal = draws[first, torch.arange(n)]

        def log_q(t: Tensor) -> Tensor:
            r = torch.linalg.solve_triangular(chol, (t.to(torch.float64) - fit.mean).T, upper=False)
            return -0.5 * (r * r).sum(0)

        return _accept(
            theta, log_lik, proposal, log_q(theta) - log_q(proposal), inside.any(0), score,
            generator,
        )


class RandomWalkMH:
    """Gaussian random-walk Metropolis with the fitted covariance × `scale`² (default 2.38²/d)."""

    def __init__(self, scale: float | None = None):
        self.scale = scale

    def __call__(
        self, theta: Tensor, log_lik: Tensor, score: Score, fit: Gaussian, box: Box,
        generator: torch.Generator | None = None,
    ) -> Move:
        n, d = theta.shape
        scale = self.scale if self.scale is not None else 2.38 / math.sqrt(d)
        eps = torch.randn(n, d, generator=generator, dtype=torch.float64)
        proposal = (theta.to(torch.float64) + scale * eps @ fit.chol.T).to(theta.dtype)
        zero = torch.zeros(n, dtype=torch.float64)
        return _accept(theta, log_lik, proposal, zero, box.contains(proposal), score, generator)


KERNELS: dict[str, Callable[[], Kernel]] = {
    "independent": IndependentMH,
    "random_walk": RandomWalkMH,
}
