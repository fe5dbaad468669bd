"""Random rotations of GNP training objects (the authors' augmentation, docs/design.md §5).

An object and its grasps are rotated together about the object frame's origin: the global cloud,
both contacts and normals of every grasp, and the CoM. Local clouds are in the gripper frame and
forces, mass, friction and labels are frame-free, so they stay as they are.
"""

from __future__ import annotations

import torch
from torch import Tensor

from gnp.model_config import Rotation
from gnp.models.gnp import Batch

_VECTORS = (slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12))
"""p1, p2, n1, n2 in a grasp vector (`gnp.data.features.grasp_vectors`)."""


def random_rotations(n: int, kind: Rotation, device: torch.device | str = "cpu") -> Tensor:
    """`n` rotation matrices [n, 3, 3] from torch's global RNG: uniform about z, or uniform on
    SO(3) (normalised Gaussian quaternions)."""
    if kind == "z":
        angle = 2 * torch.pi * torch.rand(n, device=device)
        c, s = angle.cos(), angle.sin()
        zero, one = torch.zeros_like(angle), torch.ones_like(angle)
        return torch.stack([c, -s, zero, s, c, zero, zero, zero, one], -1).view(n, 3, 3)
    if kind == "any":
        quaternion = torch.nn.functional.normalize(torch.randn(n, 4, device=device), dim=-1)
        w, x, y, z = quaternion.unbind(-1)
        return torch.stack([
            1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
            2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
            2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1).view(n, 3, 3)
    raise ValueError(f"rotation: expected 'z' or 'any', got {kind!r}")


def _rotate_grasps(grasps: Tensor, rot: Tensor) -> Tensor:
    """Grasp vectors [B, n, GRASP_DIM] with their contacts and normals rotated by rot [B, 3, 3]."""
    out = grasps.clone()
    for part in _VECTORS:
        out[..., part] = grasps[..., part] @ rot.transpose(-1, -2)
    return out


def rotate_batch(batch: Batch, kind: Rotation) -> Batch:
    """`batch` with each object rotated by its own random rotation ("none": unchanged)."""
    if kind == "none":
        return batch
    cloud = batch["object_cloud"]
    rot = random_rotations(cloud.shape[0], kind, cloud.device).to(cloud.dtype)
    dynamics = batch["dynamics"].clone()
    dynamics[:, :3] = (rot @ dynamics[:, :3].unsqueeze(-1)).squeeze(-1)
    return {**batch, "object_cloud": cloud @ rot.transpose(-1, -2), "dynamics": dynamics,
            "context_grasps": _rotate_grasps(batch["context_grasps"], rot),
            "target_grasps": _rotate_grasps(batch["target_grasps"], rot)}
