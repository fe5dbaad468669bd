"""GNP encoder q(z | D): a PointNet over the set of labelled grasps -> diagonal Gaussian.

The set pooling is a max, whose identity element is -inf: the pooled feature of the empty set is
all -inf, `head` maps it to exactly N(0, I), and pool(D ∪ {a}) = max(pool(D), f(a)). Information
gain over M candidates × 2 labels therefore needs one pooled vector for D and M·2 per-grasp
features (`extend`), not 2M re-encodings of the whole history.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from gnp.models.components.pointnet import mlp

SIGMA_MIN = 1e-4


class Encoder(nn.Module):
    """Per-grasp MLP on concat(embedding, label), max over the set, MLP head to (mu, sigma)."""

    def __init__(
        self,
        in_dim: int,
        widths: Sequence[int] = (128, 128),
        head_widths: Sequence[int] = (64,),
        latent_dim: int = 5,
    ):
        super().__init__()
        if not widths:
            raise ValueError("Encoder needs at least one per-grasp width")
        self.point_mlp = mlp(in_dim + 1, widths[:-1], widths[-1])
        self.head_mlp = mlp(widths[-1], head_widths, 2 * latent_dim)
        self.feature_dim = widths[-1]
        self.latent_dim = latent_dim

    def point_features(self, grasp_emb: Tensor, labels: Tensor) -> Tensor:
        """`[..., n, Eg]`, labels `[..., n]` in {0, 1} -> `[..., n, F]`."""
        y = labels.to(grasp_emb.dtype).unsqueeze(-1)
        return self.point_mlp(torch.cat([grasp_emb, y], dim=-1))

    def pool(self, features: Tensor, mask: Tensor | None = None) -> Tensor:
        """Max over the set, `[..., n, F] -> [..., F]`; masked-out grasps count as -inf."""
        if mask is not None:
            features = features.masked_fill(~mask.bool().unsqueeze(-1), float("-inf"))
        if features.shape[-2] == 0:
            return features.new_full((*features.shape[:-2], features.shape[-1]), float("-inf"))
        return features.amax(dim=-2)

    @staticmethod
    def extend(pooled: Tensor, new_features: Tensor) -> Tensor:
        """Pooled features of D ∪ {a_m} for each a_m: `[..., F]`, `[..., M, F] -> [..., M, F]`."""
        return torch.maximum(pooled.unsqueeze(-2), new_features)

    def head(self, pooled: Tensor) -> tuple[Tensor, Tensor]:
        """`[..., F] -> (mu, sigma)` `[..., d]`; sigma = 1e-4 + softplus; empty set -> N(0, I).

        A set is empty exactly when its pooled features are -inf, and then all of them are, so
        the first feature decides (one cheap mask instead of a reduction over F).
        """
        empty = torch.isneginf(pooled[..., :1])
        mu, raw = self.head_mlp(pooled.masked_fill(empty, 0.0)).chunk(2, dim=-1)
        return mu.masked_fill(empty, 0.0), (SIGMA_MIN + F.softplus(raw)).masked_fill(empty, 1.0)

    def posterior(
        self, grasp_emb: Tensor, labels: Tensor, mask: Tensor | None = None
    ) -> tuple[Tensor, Tensor]:
        """q(z | D) for `grasp_emb [..., n, Eg]`, `labels [..., n]`; n = 0 gives N(0, I)."""
        return self.head(self.pool(self.point_features(grasp_emb, labels), mask))
