"""A trained pair (GNP + observation model) in one file: what evaluation and robots load."""

from __future__ import annotations

from pathlib import Path

import torch

from gnp.atomic import publish, temporary_path
from gnp.model_config import ModelConfig
from gnp.models.gnp import GNP, ObservationModel


def save_bundle(path: Path, gnp: GNP, observation: ObservationModel) -> Path:
    """Write both models' weights and their ModelConfig atomically."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_path(path)
    torch.save({"model_config": gnp.config.model_dump(mode="json"), "gnp": gnp.state_dict(),
                "observation": observation.state_dict()}, tmp)
    publish(tmp, path)
    return path


def load_bundle(path: Path) -> tuple[GNP, ObservationModel]:
    """The models of a bundle, in eval mode."""
    data = torch.load(path, map_location="cpu", weights_only=True)
    config = ModelConfig.model_validate(data["model_config"])
    gnp, observation = GNP(config), ObservationModel(config)
    gnp.load_state_dict(data["gnp"])
    observation.load_state_dict(data["observation"])
    return gnp.eval(), observation.eval()
