"""Per-grasp embedding shared by encoder and decoder.

A grasp is described by its 13-d grasp vector, a PointNet embedding of its local cloud (gripper
frame) and a PointNet embedding of the object's global cloud. None of it depends on the latent z,
so it is computed once per grasp and reused for every latent sample or particle.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import Tensor, nn

from gnp.models.components.pointnet import PointNet


class GraspEmbedder(nn.Module):
    """Global-cloud and local-cloud PointNets; `embedding_dim` = grasp_dim + local + global."""

    def __init__(
        self,
        grasp_dim: int,
        global_widths: Sequence[int] = (64, 128, 256),
        global_dim: int = 16,
        local_widths: Sequence[int] = (64, 128, 256),
        local_dim: int = 16,
    ):
        super().__init__()
        self.global_net = PointNet(3, global_widths, global_dim)
        self.local_net = PointNet(3, local_widths, local_dim)
        self.grasp_dim = grasp_dim
        self.object_dim = global_dim
        self.embedding_dim = grasp_dim + local_dim + global_dim

    def embed_object(self, cloud: Tensor) -> Tensor:
        """`[..., P, 3] -> [..., Eo]`."""
        return self.global_net(cloud)

    def embed_grasps(self, obj_emb: Tensor, grasps: Tensor, local: Tensor) -> Tensor:
        """`obj_emb [..., Eo]`, `grasps [..., n, grasp_dim]`, `local [..., n, L, 3]`
        -> `[..., n, Eg]`."""
        obj = obj_emb.unsqueeze(-2).expand(*grasps.shape[:-1], obj_emb.shape[-1])
        return torch.cat([grasps, self.local_net(local), obj], dim=-1)
