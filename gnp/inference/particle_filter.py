"""Particle-filter beliefs over the normalised dynamics, from a uniform prior box (an object's is
`gnp.data.prior.prior_box`; docs/design.md §6).

`sis` reweights the prior particles by every observation (what the original experiments ran);
`ibis` is Chopin's (2002) iterated batch importance sampling: after each observation, if the ESS
falls below N/2, resample (systematic) and move every particle with an MCMC kernel that leaves the
current posterior invariant, re-scoring the full history. Weights live in float64 log space and
likelihoods are floored at `floor`, so an observation that every particle calls impossible leaves
the weights as they were (counted in `n_degenerate`, with a warning) instead of making them NaN.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence

import torch
from torch import Tensor

from gnp.data.prior import Box
from gnp.inference.belief import Belief, Likelihood, check_grasps, check_labels
from gnp.inference.moves import KERNELS, Kernel, fit_gaussian, weighted_moments
from gnp.inference.resampling import ess, normalise, support, systematic

PF_ALGORITHMS = ("ibis", "sis")
PREDICT_TOLERANCE = 1e-9
"""Total weight of the particles that predictions may skip (each p is in [0, 1])."""


class DegenerateWeightsWarning(RuntimeWarning):
    """Every particle gave an observation a probability at or below the likelihood floor."""


class ParticleFilter(Belief):
    """Weighted particles θᵢ ~ U(prior box) conditioned on labelled grasps through `likelihood`,
    by `pf_algorithm` ("sis" or "ibis").

    Predictions average p(stable | θᵢ) over all particles with their weights.
    """

    def __init__(
        self,
        likelihood: Likelihood,
        prior_low: Sequence[float] | Tensor,
        prior_high: Sequence[float] | Tensor,
        n_particles: int = 1000,
        pf_algorithm: str = "ibis",
        seed: int = 0,
        n_moves: int = 5,
        kernel: str | Kernel = "independent",
        ess_threshold: float = 0.5,
        floor: float = 1e-12,
    ):
        if pf_algorithm not in PF_ALGORITHMS:
            raise ValueError(f"pf_algorithm must be one of {PF_ALGORITHMS}, got {pf_algorithm!r}")
        if n_particles < 1:
            raise ValueError(f"n_particles must be at least 1, got {n_particles}")
        low = torch.as_tensor(prior_low, dtype=torch.get_default_dtype())
        high = torch.as_tensor(prior_high, dtype=torch.get_default_dtype())
        if low.dim() != 1 or low.shape != high.shape or not bool((low < high).all()):
            raise ValueError(f"need 1-d prior bounds with low < high, got {low} and {high}")
        if isinstance(kernel, str):
            if kernel not in KERNELS:
                raise ValueError(f"kernel must be one of {tuple(KERNELS)}, got {kernel!r}")
            kernel = KERNELS[kernel]()
        self.likelihood = likelihood
        self.box = Box(low, high)
        self.n_particles = n_particles
        self.pf_algorithm = pf_algorithm
        self.seed = seed
        self.n_moves = n_moves
        self.kernel = kernel
        self.ess_threshold = ess_threshold
        self.floor = floor
        self.generator = torch.Generator()
        self.reset()

    def reset(self) -> None:
        self.generator.manual_seed(self.seed)
        low, high = self.box
        u = torch.rand(self.n_particles, low.shape[0], generator=self.generator, dtype=low.dtype)
        self.particles = low + (high - low) * u
        self.log_weights = torch.zeros(self.n_particles, dtype=torch.float64)
        self.log_lik = torch.zeros(self.n_particles, dtype=torch.float64)
        self.grasps: Tensor | None = None
        self.labels = torch.zeros(0, dtype=torch.float64)
        self.n_degenerate = 0
        self.n_resampled = 0

    def validate(self, grasps: Tensor, what: str = "grasps") -> int:
        """Number of grasps in `[n, ...]`; ValueError if empty or shaped unlike the history."""
        n = check_grasps(grasps, what)
        if self.grasps is not None and grasps.shape[1:] != self.grasps.shape[1:]:
            raise ValueError(
                f"{what} have shape {list(grasps.shape)}, the history {list(self.grasps.shape)}"
            )
        return n

    @torch.no_grad()
    def update(self, grasps: Tensor, labels: Tensor) -> None:
        n = self.validate(grasps)
        labels = check_labels(labels, n)
        for i in range(n):
            self._observe(grasps[i : i + 1], labels[i : i + 1])

    def _observe(self, grasp: Tensor, label: Tensor) -> None:
        factors = self.factors(self.particles, grasp, label)
        ll = factors.log().sum(-1)
        if bool((factors <= self.floor).all()):
            self.n_degenerate += 1
            warnings.warn(
                f"observation {self.labels.shape[0] + 1} (label {int(label)}) has probability "
                f"<= {self.floor:g} under every particle; weights left unchanged",
                DegenerateWeightsWarning,
                stacklevel=3,
            )
        self.grasps = grasp if self.grasps is None else torch.cat([self.grasps, grasp])
        self.labels = torch.cat([self.labels, label])
        self.log_lik += ll
        self.log_weights += ll
        self.log_weights -= torch.logsumexp(self.log_weights, 0)
        if self.pf_algorithm == "ibis" and self.ess() < self.ess_threshold * self.n_particles:
            self._resample_move()

    def _resample_move(self) -> None:
        fit = fit_gaussian(self.particles, self.weights())
        idx = systematic(self.log_weights, self.generator)
        theta, log_lik = self.particles[idx], self.log_lik[idx]
        grasps, labels = self.grasps, self.labels

        def score(params: Tensor) -> Tensor:
            return self.log_likelihood(params, grasps, labels)

        for _ in range(self.n_moves):
            move = self.kernel(theta, log_lik, score, fit, self.box, self.generator)
            theta, log_lik = move.theta, move.log_lik
        self.particles, self.log_lik = theta, log_lik
        self.log_weights = torch.zeros(self.n_particles, dtype=torch.float64)
        self.n_resampled += 1

    def factors(self, params: Tensor, grasps: Tensor, labels: Tensor) -> Tensor:
        """p(label | params, grasp) `[N, n]` (float64), floored at `floor`."""
        p = self.likelihood(params, grasps).to(torch.float64)
        return torch.where(labels == 1, p, 1 - p).clamp(self.floor, 1.0)

    def log_likelihood(self, params: Tensor, grasps: Tensor, labels: Tensor) -> Tensor:
        """log L(labels | params, grasps) `[N]` (float64) of the floored factors."""
        return self.factors(params, grasps, labels).log().sum(-1)

    def weights(self) -> Tensor:
        """Normalised particle weights `[N]` (float64)."""
        return normalise(self.log_weights)

    def ess(self) -> float:
        """Effective sample size of the current weights."""
        return ess(self.log_weights)

    def mean(self) -> Tensor:
        return (self.weights() @ self.particles.to(torch.float64)).to(self.particles.dtype)

    def covariance(self) -> Tensor:
        """Weighted covariance `[d, d]` (float64)."""
        return weighted_moments(self.particles, self.weights())[1]

    def entropy(self) -> float:
        """Entropy of the Gaussian moment-matched to the weighted particles."""
        cov = fit_gaussian(self.particles, self.weights()).cov
        return 0.5 * float(torch.logdet(2 * math.pi * math.e * cov))

    def sample(self, n: int) -> Tensor:
        idx = torch.multinomial(self.weights(), n, replacement=True, generator=self.generator)
        return self.particles[idx]

    @torch.no_grad()
    def probabilities(self, params: Tensor, grasps: Tensor) -> Tensor:
        self.validate(grasps)
        return self.likelihood(params, grasps)

    @torch.no_grad()
    def predict(self, grasps: Tensor) -> Tensor:
        """Σᵢ wᵢ p(stable | θᵢ) over every weighted particle, to within `PREDICT_TOLERANCE`
        (duplicates merged, negligible weights skipped: `resampling.support`)."""
        particles, weights = support(self.particles, self.weights(), PREDICT_TOLERANCE)
        p = self.probabilities(particles, grasps)
        return (weights @ p.to(torch.float64)).to(p.dtype)
