"""Synthetic objects (`gnp.models.synthetic`): dynamics from the particle filter's prior, labels
from the observation model, and the config field that turns them on without changing any
earlier config's identity."""

from __future__ import annotations

import pytest
import torch

from gnp.config import Config
from gnp.data.prior import prior_box
from gnp.model_config import ModelConfig
from gnp.models.datamodule import random_batch
from gnp.models.gnp import ObservationModel
from gnp.models.identity import train_key
from gnp.models.synthetic import SyntheticObjects

SMALL = ModelConfig(global_widths=(16,), local_widths=(16,), encoder_widths=(16,),
                    encoder_head_widths=(16,), decoder_widths=(16, 16))


def _batch(objects: int = 64, context: int = 30, targets: int = 10) -> dict[str, torch.Tensor]:
    return random_batch(objects, context, targets, points=32, local_points=8,
                        generator=torch.Generator().manual_seed(0))


def test_prior_box_is_the_cloud_box_and_unit_mass_and_friction() -> None:
    cloud = torch.tensor([[[0.1, -0.2, 0.3], [-0.4, 0.5, 0.0]], [[1.0, 1.0, 1.0], [2.0, 0.0, -1.0]]])
    low, high = prior_box(cloud)
    assert torch.equal(low, torch.tensor([[-0.4, -0.2, 0.0, -1, -1], [1.0, 0.0, -1.0, -1, -1]]))
    assert torch.equal(high, torch.tensor([[0.1, 0.5, 0.3, 1, 1], [2.0, 1.0, 1.0, 1, 1]]))
    single = prior_box(cloud[0])
    assert torch.equal(single.low, low[0]) and torch.equal(single.high, high[0])


def test_synthetic_objects_draw_prior_dynamics_and_observation_model_labels() -> None:
    torch.manual_seed(0)
    observation = ObservationModel(SMALL)
    last = [m for m in observation.decoder.rest.modules() if isinstance(m, torch.nn.Linear)][-1]
    last.weight.data.mul_(30)  # probabilities spread over (0, 1), not all near 0.5
    batch = _batch()
    out = SyntheticObjects(observation, 1.0)(batch)
    low, high = prior_box(batch["object_cloud"])
    assert bool(((out["dynamics"] >= low) & (out["dynamics"] <= high)).all())
    assert not torch.equal(out["dynamics"], batch["dynamics"])
    grasps = torch.cat([batch["context_grasps"], batch["target_grasps"]], 1)
    local = torch.cat([batch["context_local"], batch["target_local"]], 1)
    with torch.no_grad():
        p = observation.logits(observation.embed(batch["object_cloud"], grasps, local),
                               out["dynamics"].unsqueeze(1)).squeeze(1).sigmoid()
    labels = torch.cat([out["context_labels"], out["target_labels"]], 1)
    assert set(labels.unique().tolist()) <= {0.0, 1.0}
    assert abs(float(labels.mean() - p.mean())) < 0.02  # 2,560 Bernoulli draws
    assert float(labels[p > 0.7].mean()) > float(labels[p < 0.3].mean()) + 0.3
    for key in ("object_cloud", "context_grasps", "target_grasps", "context_local"):
        assert torch.equal(out[key], batch[key])


def test_synthetic_objects_replace_only_the_chosen_objects() -> None:
    torch.manual_seed(1)
    batch = _batch()
    out = SyntheticObjects(ObservationModel(SMALL), 0.5)(batch)
    changed = (out["dynamics"] != batch["dynamics"]).any(-1)
    assert 16 <= int(changed.sum()) <= 48
    for key in ("context_labels", "target_labels", "dynamics"):
        assert torch.equal(out[key][~changed], batch[key][~changed])
    with pytest.raises(ValueError, match="fraction"):
        SyntheticObjects(ObservationModel(SMALL), 0.0)


def test_synthetic_fraction_validates_and_leaves_earlier_identities_alone() -> None:
    base = {"name": "s", "families": [{"name": "boxes", "train_geometries": 1, "test_geometries": 0}]}
    cfg = Config.model_validate(base)
    explicit = Config.model_validate(base | {"train": {"synthetic_fraction": 0.0}})
    on = Config.model_validate(base | {"train": {"synthetic_fraction": 0.5}})
    assert cfg.hash() == explicit.hash() != on.hash()
    assert train_key(cfg, "d") != train_key(on, "d")
    assert train_key(cfg, "d", "observation") == train_key(on, "d", "observation")
    with pytest.raises(ValueError, match="train.synthetic_fraction.*dynamics_weight"):
        Config.model_validate(base | {"train": {"synthetic_fraction": 0.5, "dynamics_weight": 0.0}})


def test_from_observation_validates_and_leaves_earlier_identities_alone() -> None:
    base = {"name": "s", "families": [{"name": "boxes", "train_geometries": 1, "test_geometries": 0}]}
    cfg = Config.model_validate(base)
    explicit = Config.model_validate(base | {"train": {"from_observation": "no"}})
    frozen = Config.model_validate(base | {"train": {"from_observation": "frozen"}})
    assert cfg.hash() == explicit.hash() != frozen.hash()
    assert train_key(cfg, "d") != train_key(frozen, "d")
    assert train_key(cfg, "d", "observation") == train_key(frozen, "d", "observation")
    with pytest.raises(ValueError, match="train.from_observation.*dynamics_weight > 0"):
        Config.model_validate(base | {"train": {"from_observation": "init", "dynamics_weight": 0.0}})
    with pytest.raises(ValueError, match="from_observation"):
        Config.model_validate(base | {"train": {"from_observation": "yes"}})
