"""Toy problems for the inference tests: a logistic grasp model with a grid-computable posterior,
and a small amortized model implementing `gnp.inference.belief.AmortizedModel`."""

from __future__ import annotations

import torch
from torch import Tensor, nn
from torch.nn.functional import softplus

from gnp.inference.belief import logit_moments, observe
from gnp.models.components.support import BoxLogit

LOW, HIGH = (-1.0, -1.0), (1.0, 1.0)


class Logistic:
    """p(y = 1 | x, θ) = sigmoid(a (θ·x − b)), θ ∈ [-1, 1]², grasps x ∈ R² (one row each)."""

    def __init__(self, a: float = 4.0, b: float = 0.0):
        self.a, self.b = a, b

    def __call__(self, params: Tensor, grasps: Tensor) -> Tensor:
        return torch.sigmoid(self.a * (params @ grasps.T.to(params.dtype) - self.b))

    def simulate(
        self, n_tasks: int, n_grasps: int, generator: torch.Generator
    ) -> tuple[Tensor, Tensor, Tensor]:
        """Tasks θ `[B, 2]` from the prior, grasps `[B, n, 2]`, labels `[B, n]`."""
        theta = torch.rand(n_tasks, 2, generator=generator) * 2 - 1
        x = torch.randn(n_tasks, n_grasps, 2, generator=generator)
        p = torch.sigmoid(self.a * ((x @ theta.unsqueeze(-1)).squeeze(-1) - self.b))
        return theta, x, torch.bernoulli(p, generator=generator)


class Grid:
    """The exact posterior of `Logistic` on a regular grid over the prior box (float64)."""

    def __init__(self, model: Logistic, size: int = 301):
        axis = torch.linspace(-1, 1, size, dtype=torch.float64)
        self.model = model
        self.points = torch.cartesian_prod(axis, axis)
        self.log_post = torch.zeros(self.points.shape[0], dtype=torch.float64)

    def update(self, x: Tensor, y: Tensor) -> None:
        p = self.model(self.points, x.to(torch.float64))
        self.log_post += torch.where(y.to(torch.float64) == 1, p, 1 - p).log().sum(-1)

    def weights(self) -> Tensor:
        return torch.softmax(self.log_post, 0)

    def mean(self) -> Tensor:
        return self.weights() @ self.points

    def predict(self, x: Tensor) -> Tensor:
        return self.weights() @ self.model(self.points, x.to(torch.float64))


class ToyGNP(nn.Module):
    """A tiny GNP: per-grasp MLP encoder, max pool, Gaussian head, split-first-layer decoder.

    The head's log σ is ≤ 0 and non-increasing in the (non-negative) pooled features, so adding a
    grasp never widens q(z | D): information gain is non-negative by construction.
    """

    bounded = False
    """q lives on z itself (`AmortizedModel.bounded`)."""
    online = None
    """No NumPy arithmetic (`AmortizedModel.online`): beliefs run the torch stages."""

    def __init__(self, dx: int = 2, d: int = 2, width: int = 64):
        super().__init__()
        self.d = d
        self.encoder = nn.Sequential(
            nn.Linear(dx + 1, width), nn.ReLU(), nn.Linear(width, width), nn.ReLU()
        )
        self.mu = nn.Linear(width, d)
        self.sigma_bias = nn.Parameter(torch.zeros(d))
        self.sigma_weight = nn.Parameter(torch.randn(d, width) * 0.1 - 3)
        self.grasp = nn.Linear(dx, width)
        self.latent = nn.Linear(d, width, bias=False)
        self.decoder = nn.Sequential(
            nn.ReLU(), nn.Linear(width, width), nn.ReLU(), nn.Linear(width, 1)
        )

    def point_features(self, x: Tensor, labels: Tensor) -> Tensor:
        return self.encoder(torch.cat([x, labels.unsqueeze(-1)], -1))

    def outcome_features(self, x: Tensor) -> Tensor:
        labels = torch.tensor([0.0, 1.0]).view(2, *[1] * (x.dim() - 1)).expand(2, *x.shape[:-1])
        return self.point_features(x.expand(2, *x.shape), labels)

    def pool(self, features: Tensor) -> Tensor:
        return features.max(-2).values

    def merge(self, a: Tensor, b: Tensor) -> Tensor:
        return torch.maximum(a, b)

    def extend(self, pooled: Tensor, new_features: Tensor) -> Tensor:
        return torch.maximum(pooled.unsqueeze(-2), new_features)

    def head(self, pooled: Tensor) -> tuple[Tensor, Tensor]:
        log_sigma = -softplus(self.sigma_bias) - pooled @ softplus(self.sigma_weight).T
        return self.mu(pooled), 1e-4 + (1 - 1e-4) * log_sigma.exp()

    def observe(self, pooled: Tensor | None, x: Tensor, labels: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        return observe(self, pooled, x, labels)

    def prior(self, batch_shape: tuple[int, ...]) -> tuple[Tensor, Tensor]:
        return torch.zeros(*batch_shape, self.d), torch.ones(*batch_shape, self.d)

    def logits(self, x: Tensor, z: Tensor) -> Tensor:
        return self.decoder(self.grasp(x).unsqueeze(-3) + self.latent(z).unsqueeze(-2)).squeeze(-1)

    def linearised_logits(self, x: Tensor, z: Tensor) -> tuple[Tensor, Tensor]:
        with torch.inference_mode(False), torch.enable_grad():  # autograd, also under a belief's
            x, z = x.clone(), z.clone().requires_grad_(True)
            logits = self.logits(x, z[None])[0]
            grads = [torch.autograd.grad(f, z, retain_graph=True)[0] for f in logits]
        return logits.detach(), torch.stack(grads)

    def logit_moments(self, x: Tensor, mu: Tensor, scale: Tensor, support: BoxLogit | None
                      ) -> tuple[Tensor, Tensor]:
        return logit_moments(self, x, mu, scale, support)

    def posterior(self, x: Tensor, labels: Tensor) -> tuple[Tensor, Tensor]:
        """q(z | D) of a whole set `x [..., n, Dx]` in one pass (what the belief must match)."""
        return self.head(self.pool(self.point_features(x, labels)))


def train(
    model: ToyGNP, task: Logistic, steps: int, generator: torch.Generator,
    batch: int = 64, n_grasps: int = 30, x_scale: float = 2.0, lr: float = 3e-3,
) -> ToyGNP:
    """Fit `model` by paper Eq. 1: BCE of D_T under z ~ q(z | D_T) + KL(q(z | D_T) ‖ q(z | D_t)),
    t uniform in 0..T (the prior N(0, I) at t = 0), one t per batch."""
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, steps)
    for _ in range(steps):
        _, x, y = task.simulate(batch, n_grasps, generator)
        x = x * x_scale
        mu_t, sigma_t = model.posterior(x, y)
        t = int(torch.randint(0, n_grasps + 1, (), generator=generator))
        mu_c, sigma_c = model.posterior(x[:, :t], y[:, :t]) if t else model.prior((batch,))
        z = mu_t + sigma_t * torch.randn(mu_t.shape, generator=generator)
        logits = model.logits(x, z.unsqueeze(-2)).squeeze(-2)
        bce = nn.functional.binary_cross_entropy_with_logits(logits, y, reduction="sum")
        q_t = torch.distributions.Normal(mu_t, sigma_t)
        q_c = torch.distributions.Normal(mu_c, sigma_c)
        kl = torch.distributions.kl_divergence(q_t, q_c).sum()
        loss = (bce + kl) / (batch * n_grasps)
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
    return model.eval()
