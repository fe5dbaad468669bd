"""PointNet (Qi et al. 2017): a per-point MLP shared across points, then a max-pool.

The max makes the embedding invariant to point order and count; `mlp` is the plain MLP used by
every component.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn


def mlp(in_dim: int, hidden: Sequence[int], out_dim: int) -> nn.Sequential:
    """Linear layers with ReLU between them; the output layer is linear."""
    layers: list[nn.Module] = []
    d = in_dim
    for w in hidden:
        layers += [nn.Linear(d, w), nn.ReLU()]
        d = w
    layers.append(nn.Linear(d, out_dim))
    return nn.Sequential(*layers)


def run_mlp(layers: nn.Sequential, x: Tensor, start: int = 0, stop: int | None = None) -> Tensor:
    """`layers[start:stop](x)` for an `mlp`, as functional calls: the same result without a
    module call per layer, which dominates the cost of the few-row inputs that a belief update
    or an information-gain choice passes."""
    for weight, bias in mlp_plan(layers)[start:stop]:
        x = torch.relu(x) if weight is None else F.linear(x, weight, bias)
    return x


def mlp_plan(layers: nn.Sequential) -> list[tuple[Tensor | None, Tensor | None]]:
    """`(weight, bias)` per layer of an `mlp`, `(None, None)` for a ReLU, found once: the
    parameters stay the same objects through training, `load_state_dict` and `.to`."""
    plan = layers.__dict__.get("_run_plan")
    if plan is None:
        plan = [(m.weight, m.bias) if isinstance(m, nn.Linear) else (None, None)
                for m in layers._modules.values()]
        layers.__dict__["_run_plan"] = plan
    return plan


class PointNet(nn.Module):
    """`[..., N, in_dim] -> [..., out_dim]`: shared per-point MLP (ReLU), max over N, linear."""

    def __init__(self, in_dim: int, widths: Sequence[int] = (64, 128, 256), out_dim: int = 16):
        super().__init__()
        if not widths:
            raise ValueError("PointNet needs at least one per-point width")
        self.point_mlp = nn.Sequential(mlp(in_dim, widths[:-1], widths[-1]), nn.ReLU())
        self.out = nn.Linear(widths[-1], out_dim)
        self.out_dim = out_dim

    def forward(self, points: Tensor) -> Tensor:
        return self.out(self.point_mlp(points).amax(dim=-2))
