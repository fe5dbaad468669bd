"""The prior of an object's unseen dynamics, in the normalised coordinates of the features
(docs/design.md §4, §6).

The particle filter's particles start in it and its moves stay in it, the GNP's
importance-weighted draws are weighed against it, and synthetic objects and histories draw their
dynamics from it. It is data because it is the support of θ as the features normalise it (the CoM
scaled as the cloud, mass and friction mapped to [-1, 1]), which every belief and training shares.
"""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch import Tensor


class Box(NamedTuple):
    """The support of the uniform prior, `[low, high]` per dimension."""

    low: Tensor
    high: Tensor

    def contains(self, theta: Tensor) -> Tensor:
        return ((theta >= self.low) & (theta <= self.high)).all(-1)


def prior_box(object_cloud: Tensor) -> Box:
    """The prior of an object's normalised dynamics: its CoM anywhere in the bounding box of
    its cloud, mass and friction anywhere in [-1, 1]. `object_cloud [..., P, 3]` -> bounds
    `[..., 5]` (the CoM first, as in θ)."""
    ones = object_cloud.new_ones((*object_cloud.shape[:-2], 2))
    return Box(torch.cat([object_cloud.amin(-2), -ones], -1),
               torch.cat([object_cloud.amax(-2), ones], -1))
