"""The authors' training options: per-batch random rotations and the per-epoch KL schedule."""

from __future__ import annotations

import pytest
import torch

from gnp.config import Config
from gnp.model_config import KLRamp, ModelConfig, TrainConfig
from gnp.models import datamodule
from gnp.models.augment import random_rotations, rotate_batch
from gnp.models.identity import train_key
from gnp.models.modules import GNPModule

BASE = {"name": "a", "families": [{"name": "boxes", "train_geometries": 1, "test_geometries": 0}]}


def _batch() -> dict[str, torch.Tensor]:
    return datamodule.random_batch(3, 5, 4, 16, 8, torch.Generator().manual_seed(0))


@pytest.mark.parametrize("kind", ["z", "any"])
def test_rotations_are_proper_and_z_keeps_the_vertical(kind: str) -> None:
    torch.manual_seed(0)
    rot = random_rotations(64, kind)
    eye = torch.eye(3).expand(64, 3, 3)
    assert torch.allclose(rot @ rot.transpose(-1, -2), eye, atol=1e-5)
    assert torch.allclose(torch.linalg.det(rot), torch.ones(64), atol=1e-5)
    if kind == "z":
        assert torch.allclose(rot[:, 2], torch.tensor([0.0, 0.0, 1.0]).expand(64, 3))
    else:
        assert rot[:, 2, 2].abs().mean() < 0.8, "uniform on SO(3) tips the vertical axis"


@pytest.mark.parametrize("kind", ["z", "any"])
def test_a_rotated_object_keeps_every_frame_free_quantity(kind: str) -> None:
    """Distances between cloud points, contacts and the CoM, the angles between normals and the
    contact axis, and everything outside the object frame stay as they were."""
    torch.manual_seed(1)
    batch = _batch()
    out = rotate_batch(batch, kind)
    assert not torch.allclose(out["object_cloud"], batch["object_cloud"])
    for key in ("context_local", "target_local", "context_labels", "target_labels"):
        assert torch.equal(out[key], batch[key])
    assert torch.equal(out["dynamics"][:, 3:], batch["dynamics"][:, 3:])
    for key in ("context_grasps", "target_grasps"):
        assert torch.equal(out[key][..., 12], batch[key][..., 12])

    def frame_free(b: dict) -> list[torch.Tensor]:
        g, com = b["context_grasps"], b["dynamics"][:, None, :3]
        p1, p2, n1, n2 = g[..., 0:3], g[..., 3:6], g[..., 6:9], g[..., 9:12]
        return [torch.cdist(b["object_cloud"], b["object_cloud"]), (p1 - com).norm(dim=-1),
                (p2 - com).norm(dim=-1), ((p2 - p1) * n1).sum(-1), ((p2 - p1) * n2).sum(-1),
                torch.cdist(b["object_cloud"], com)]

    for before, after in zip(frame_free(batch), frame_free(out), strict=True):
        assert torch.allclose(before, after, atol=1e-4)
    assert rotate_batch(batch, "none") is batch


def test_the_authors_kl_schedule() -> None:
    ramp = KLRamp()
    weights = [ramp.weight(epoch, 1.0) for epoch in range(25)]
    assert weights[:11] == [0.01] * 11
    assert weights[11] == pytest.approx(0.11) and weights[15] == pytest.approx(0.51)
    assert weights[20:] == [1.0] * 5
    assert KLRamp(start=0.0, after=0, per_epoch=0.5).weight(3, 0.7) == 0.7
    module = GNPModule(ModelConfig(), TrainConfig(kl_ramp=KLRamp()))
    assert module.kl_weight() == pytest.approx(0.01), "epoch 0 without a trainer"


def test_the_options_validate_and_key_the_gnp_alone() -> None:
    cfg = Config.model_validate(BASE)
    elbo = {"dynamics_weight": 0.0}
    plain = Config.model_validate(BASE | {"train": elbo})
    explicit = Config.model_validate(BASE | {"train": elbo | {"kl_ramp": None, "rotation": "none"}})
    ramp = Config.model_validate(BASE | {"train": elbo | {"kl_ramp": {}}})
    turned = Config.model_validate(BASE | {"train": elbo | {"rotation": "z"}})
    assert plain.hash() == explicit.hash() != ramp.hash() != turned.hash()
    assert len({train_key(c, "d") for c in (plain, ramp, turned)}) == 3, "the ELBO GNP changes too"
    assert train_key(plain, "d") == train_key(explicit, "d")
    assert len({train_key(c, "d", "observation") for c in (plain, ramp, turned)}) == 1
    uniform = Config.model_validate(BASE | {"train": {"rotation": "any"}})
    assert train_key(cfg, "d") != train_key(uniform, "d")
    with pytest.raises(ValueError, match="kl_ramp.*kl_warmup_steps"):
        Config.model_validate(BASE | {"train": {"kl_ramp": {}, "kl_warmup_steps": 5}})
    with pytest.raises(ValueError, match="rotation.*from_observation"):
        Config.model_validate(BASE | {"train": {"rotation": "z", "from_observation": "frozen"}})
    with pytest.raises(ValueError, match="rotation"):
        Config.model_validate(BASE | {"train": {"rotation": "x"}})
