"""GNP encoder q(z | D): a PointNet over the set of labelled grasps -> a Gaussian, diagonal or
full-covariance (`gnp.models.components.gaussian`).

The set is pooled into a fixed-size state that two disjoint sets combine exactly (`merge`), so a
belief keeps the state of its history and information gain over M candidates × 2 labels needs
one state for D and M·2 per-grasp features (`extend`), not 2M re-encodings of the whole history.

`pool` says how (docs/design.md §5, "set pooling"):
- "max" (the paper's PointNet): the per-feature max; the empty set's state is all -inf, which
  `head` maps to exactly N(0, I). A max is idempotent: a grasp seen twice, or ten grasps that
  agree, pool like one, so the posterior cannot narrow with repeated evidence.
- "mean": the per-feature sum and the number of grasps n; `head` reads the mean and log(1 + n),
  so evidence accumulates as in a posterior's sum of log-likelihoods; n = 0 gives N(0, I).
- "max_mean": both, side by side.
- "max_mean_sites": "max_mean" with Bayesian aggregation of Gaussian sites (Volpp et al. 2021,
  "Bayesian context aggregation for neural processes"): each grasp's features also give a site,
  a natural mean r and a rank-one precision v vᵀ from two linear maps, appended to its features
  and so summed by the pool; q's precision is a learned diagonal prior precision plus the sum of
  the sites', its mean that precision's solve of the summed r, and the head MLP corrects that
  Gaussian in its own whitened coordinates (μ = μ_s + L_s Δμ, L = L_s L_Δ). Where mean pooling
  must learn how a posterior narrows with the count, the sites' precision grows with evidence by
  construction. Needs the full covariance.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import get_args

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from gnp.model_config import Covariance, Pool
from gnp.models.components.gaussian import lower_triangular
from gnp.models.components.pointnet import mlp, run_mlp

SIGMA_MIN = 1e-4


class Encoder(nn.Module):
    """Per-grasp MLP on concat(embedding, label), pooled over the set, MLP head to (mu, scale):
    σ `[..., d]` for `covariance="diagonal"`, the Cholesky factor L `[..., d, d]` for "full"
    (its diagonal as σ, the d(d-1)/2 entries under it unconstrained)."""

    def __init__(
        self,
        in_dim: int,
        widths: Sequence[int] = (128, 128),
        head_widths: Sequence[int] = (64,),
        latent_dim: int = 5,
        pool: Pool = "max",
        covariance: Covariance = "diagonal",
    ):
        super().__init__()
        if not widths:
            raise ValueError("Encoder needs at least one per-grasp width")
        if pool not in get_args(Pool):
            raise ValueError(f"pool must be one of {get_args(Pool)}, got {pool!r}")
        if covariance not in get_args(Covariance):
            raise ValueError(f"covariance must be one of {get_args(Covariance)}, got {covariance!r}")
        self.full_covariance = covariance == "full"
        self.sites = pool == "max_mean_sites"
        if self.sites and not self.full_covariance:
            raise ValueError("pool 'max_mean_sites' needs covariance 'full' (its sites' precisions "
                             "are rank-one matrices)")
        d = latent_dim
        self.feature_dim = widths[-1] + (d + d * d if self.sites else 0)
        """Per-grasp features F: the MLP's output, and with sites r [d] and v vᵀ [d²] after it."""
        self.latent_dim = latent_dim
        self._max = pool in ("max", "max_mean", "max_mean_sites")
        self._sum = pool in ("mean", "max_mean", "max_mean_sites")
        head_in = self.feature_dim * (self._max + self._sum) + self._sum
        self.point_mlp = mlp(in_dim + 1, widths[:-1], widths[-1])
        below = d * (d - 1) // 2 if self.full_covariance else 0
        self.head_mlp = mlp(head_in, head_widths, 2 * d + below)
        if self.sites:
            self.site_layer = nn.Linear(widths[-1], 2 * d)
            self.prior_precision = nn.Parameter(torch.full((d,), math.log(math.e - 1.0)))
            """softplus⁻¹ of the sites' diagonal prior precision (1 at initialisation)."""

    @property
    def pools_max(self) -> bool:
        """The state holds a per-feature max ("max", "max_mean")."""
        return self._max

    @property
    def pools_sum(self) -> bool:
        """The state holds a per-feature sum and a count ("mean", "max_mean")."""
        return self._sum

    def point_features(self, grasp_emb: Tensor, labels: Tensor) -> Tensor:
        """`[..., n, Eg]`, labels `[..., n]` in {0, 1} -> `[..., n, F]`."""
        y = (labels if labels.dtype == grasp_emb.dtype else labels.to(grasp_emb.dtype)).unsqueeze(-1)
        return self._with_sites(run_mlp(self.point_mlp, torch.cat([grasp_emb, y], dim=-1)))

    def outcome_features(self, grasp_emb: Tensor) -> Tensor:
        """Features of each grasp with label 0 and with label 1, `[..., n, Eg] -> [2, ..., n, F]`
        (what information gain's hypothetical posteriors need): the first layer's grasp part is
        computed once and the label's column added for y = 1."""
        first = self.point_mlp[0]
        h0 = F.linear(grasp_emb, first.weight[:, :-1], first.bias)
        h = torch.stack([h0, h0 + first.weight[:, -1]])
        return self._with_sites(run_mlp(self.point_mlp, h, start=1))

    def _with_sites(self, features: Tensor) -> Tensor:
        """The MLP's features `[..., n, W]` with each grasp's site appended (r, then v vᵀ row by
        row), or as they are without sites."""
        if not self.sites:
            return features
        d = self.latent_dim
        r, v = F.linear(features, self.site_layer.weight, self.site_layer.bias).split(d, -1)
        outer = (v.unsqueeze(-1) * v.unsqueeze(-2)).flatten(-2)
        return torch.cat([features, r, outer], -1)

    def pool(self, features: Tensor, mask: Tensor | None = None) -> Tensor:
        """State of the set, `[..., n, F] -> [..., S]` (S = F for "max", F + 1 for "mean",
        2F + 1 for "max_mean"); masked-out grasps are left out."""
        if mask is None and features.shape[-2] == 1:  # one grasp: its own state, no reduction
            return self._singletons(features.squeeze(-2))
        keep = None if mask is None else mask.bool().unsqueeze(-1)
        parts = []
        if self._max:
            x = features if keep is None else features.masked_fill(~keep, float("-inf"))
            if x.shape[-2] == 0:
                parts.append(x.new_full((*x.shape[:-2], x.shape[-1]), float("-inf")))
            else:
                parts.append(x.amax(dim=-2))
        if self._sum:
            ones = torch.ones_like(features[..., :1])
            if keep is not None:
                features, ones = features.masked_fill(~keep, 0.0), ones.masked_fill(~keep, 0.0)
            parts += [features.sum(-2), ones.sum(-2)]
        return parts[0] if len(parts) == 1 else torch.cat(parts, dim=-1)

    def merge(self, a: Tensor, b: Tensor) -> Tensor:
        """State of the union of two disjoint sets from theirs (broadcasting): a max, a sum."""
        if not self._sum:
            return torch.maximum(a, b)
        if not self._max:
            return a + b
        f = self.feature_dim
        return torch.cat([torch.maximum(a[..., :f], b[..., :f]), a[..., f:] + b[..., f:]], -1)

    def extend(self, pooled: Tensor, new_features: Tensor) -> Tensor:
        """States of D ∪ {a_m} for each a_m: `[..., S]`, `[..., M, F] -> [..., M, S]`."""
        return self.merge(pooled.unsqueeze(-2), self._singletons(new_features))

    def _singletons(self, features: Tensor) -> Tensor:
        """The state of each grasp as a set of its own, `[..., M, F] -> [..., M, S]`: its
        features as the max and as the sum, and a count of 1 (no reduction, no copy for "max")."""
        if not self._sum:
            return features
        parts = [features] * (self._max + self._sum) + [torch.ones_like(features[..., :1])]
        return torch.cat(parts, dim=-1)

    def prior(self, batch_shape: tuple[int, ...] = ()) -> tuple[Tensor, Tensor]:
        """q(z | ∅) = N(0, I) `(mu, scale)` of `batch_shape`, in this encoder's family."""
        d = self.latent_dim
        mu = torch.zeros(*batch_shape, d)
        if self.full_covariance:
            return mu, torch.eye(d).expand(*batch_shape, d, d).clone()
        return mu, torch.ones(*batch_shape, d)

    def _gaussian(self, out: Tensor, pooled: Tensor) -> tuple[Tensor, Tensor]:
        """The head MLP's output `[..., 2d (+ d(d-1)/2)]` -> `(mu, scale)`; σ = 1e-4 + softplus.
        With sites, that Gaussian is the correction of the sites' one, whose sums the state
        `pooled` holds."""
        d = self.latent_dim
        mu, raw, below = out[..., :d], out[..., d:2 * d], out[..., 2 * d:]
        sigma = SIGMA_MIN + F.softplus(raw)
        scale = lower_triangular(sigma, below) if self.full_covariance else sigma
        if not self.sites:
            return mu, scale
        mu_s, scale_s = self._site_gaussian(pooled)
        return mu_s + (scale_s @ mu.unsqueeze(-1)).squeeze(-1), scale_s @ scale

    def _site_gaussian(self, pooled: Tensor) -> tuple[Tensor, Tensor]:
        """The sites' Gaussian `(mu [..., d], L [..., d, d])` of a state (its sum part's last
        d + d² entries): precision P = diag(softplus(prior)) + Σ v vᵀ, mean P⁻¹ Σ r."""
        d = self.latent_dim
        sums = pooled[..., -1 - d - d * d:-1]
        r, outer = sums[..., :d], sums[..., d:].unflatten(-1, (d, d))
        precision = outer + torch.diag_embed(F.softplus(self.prior_precision).expand_as(r))
        chol = torch.linalg.cholesky(precision)
        mu = torch.cholesky_solve(r.unsqueeze(-1), chol).squeeze(-1)
        scale = torch.linalg.cholesky(torch.cholesky_inverse(chol))
        return mu, scale

    def head(self, pooled: Tensor) -> tuple[Tensor, Tensor]:
        """State `[..., S] -> (mu, scale)` (σ `[..., d]` or L `[..., d, d]`); empty set ->
        N(0, I). A set is empty when its max is -inf (then every feature's is, so the first
        decides) or its count is 0. A single state that is not empty (a belief's, after a
        grasp) skips the masks: the few-row path of an update."""
        if pooled.dim() == 1 and (x := self._head_input(pooled)) is not None:
            return self._gaussian(run_mlp(self.head_mlp, x), pooled)
        if self._sum:
            f = self.feature_dim
            count = pooled[..., -1:]
            empty = count == 0
            maxed = [pooled[..., :f].masked_fill(empty, 0.0)] if self._max else []
            mean = pooled[..., -1 - f:-1] / count.clamp(min=1.0)
            x = torch.cat([*maxed, mean, torch.log1p(count)], dim=-1)
        else:
            empty = torch.isneginf(pooled[..., :1])
            x = pooled.masked_fill(empty, 0.0)
        mu, scale = self._gaussian(run_mlp(self.head_mlp, x), pooled)
        if self.full_covariance:
            eye = torch.eye(self.latent_dim, dtype=scale.dtype, device=scale.device)
            return mu.masked_fill(empty, 0.0), torch.where(empty.unsqueeze(-1), eye, scale)
        return mu.masked_fill(empty, 0.0), scale.masked_fill(empty, 1.0)

    def _head_input(self, state: Tensor) -> Tensor | None:
        """The head's input from one state `[S]` (the max, the mean and log(1 + n)), read with
        one Python number; None for the empty set's."""
        if not self._sum:
            return None if bool(torch.isneginf(state[0])) else state
        count = float(state[-1])
        if count == 0:
            return None
        f = self.feature_dim
        parts = [state[:f]] if self._max else []
        return torch.cat([*parts, state[-1 - f:-1] * (1.0 / count),
                          state.new_full((1,), math.log1p(count))])

    def posterior(
        self, grasp_emb: Tensor, labels: Tensor, mask: Tensor | None = None
    ) -> tuple[Tensor, Tensor]:
        """q(z | D) `(mu, scale)` for `grasp_emb [..., n, Eg]`, `labels [..., n]`; n = 0 gives
        N(0, I)."""
        return self.head(self.pool(self.point_features(grasp_emb, labels), mask))
