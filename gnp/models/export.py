"""The registered form of a trained model: a predictor logged to MLflow in the torch.export format.

A predictor is a `forward` over plain tensors (what a robot or another language can call without
gnp); the model's own weights and config travel with it (`extra_files/weights.pt`), from which
`gnp.models.registry` rebuilds the full GNP or observation model for evaluation.
"""

from __future__ import annotations

import tempfile
from importlib import metadata
from pathlib import Path

import mlflow
import numpy as np
from mlflow.models import ModelSignature
from mlflow.types import Schema, TensorSpec
from torch import Tensor, nn

from gnp.models import registry
from gnp.models.gnp import GNP, Batch, ObservationModel
from gnp.models.identity import Kind


class GNPPredictor(nn.Module):
    """p(stable) of an object's target grasps given its labelled context, at the posterior mean.

    `forward(object_cloud [B,P,3], context_grasps [B,n,GRASP_DIM], context_local [B,n,L,3],
    context_labels [B,n], target_grasps [B,M,GRASP_DIM], target_local [B,M,L,3]) -> [B,M]`.
    """

    input_names = ("object_cloud", "context_grasps", "context_local", "context_labels",
                   "target_grasps", "target_local")

    def __init__(self, model: GNP):
        super().__init__()
        self.model = model

    def forward(self, object_cloud: Tensor, context_grasps: Tensor, context_local: Tensor,
                context_labels: Tensor, target_grasps: Tensor, target_local: Tensor) -> Tensor:
        m = self.model
        mu, _ = m.posterior(m.embed(object_cloud, context_grasps, context_local), context_labels)
        if (support := m.support(object_cloud)) is not None:
            mu = support.latent(mu)
        targets = m.embed(object_cloud, target_grasps, target_local)
        return m.logits(targets, mu.unsqueeze(-2)).squeeze(-2).sigmoid()


class ObservationPredictor(nn.Module):
    """p(stable) of target grasps under given normalised dynamics.

    `forward(object_cloud [B,P,3], target_grasps [B,M,GRASP_DIM], target_local [B,M,L,3],
    dynamics [B,DYNAMICS_DIM]) -> [B,M]`.
    """

    input_names = ("object_cloud", "target_grasps", "target_local", "dynamics")

    def __init__(self, model: ObservationModel):
        super().__init__()
        self.model = model

    def forward(self, object_cloud: Tensor, target_grasps: Tensor, target_local: Tensor,
                dynamics: Tensor) -> Tensor:
        targets = self.model.embed(object_cloud, target_grasps, target_local)
        return self.model.logits(targets, dynamics.unsqueeze(-2)).squeeze(-2).sigmoid()


PREDICTORS: dict[Kind, type[GNPPredictor] | type[ObservationPredictor]] = {
    "gnp": GNPPredictor, "observation": ObservationPredictor}


def _signature(kind: Kind, example: tuple[np.ndarray, ...]) -> ModelSignature:
    """Objects, points and grasps are variable dimensions; feature sizes (xyz, GRASP_DIM,
    DYNAMICS_DIM) are not."""
    names = PREDICTORS[kind].input_names
    inputs = [TensorSpec(a.dtype, (-1,) * (a.ndim - 1)
                         + ((-1,) if name.endswith("labels") else (a.shape[-1],)), name)
              for name, a in zip(names, example, strict=True)]
    return ModelSignature(Schema(inputs), Schema([TensorSpec(np.dtype(np.float32), (-1, -1))]))


def log_model(kind: Kind, model: GNP | ObservationModel, example_batch: Batch,
              name: str) -> mlflow.models.model.ModelInfo:
    """Log the predictor of `model` in the active run, exported on the first two objects of
    `example_batch`, and register it as a new version of `name`."""
    predictor = PREDICTORS[kind](model).eval()
    example = tuple(example_batch[k][:2].numpy() for k in predictor.input_names)
    requirements = [f"{p}=={metadata.version(p)}" for p in ("torch", "numpy", "mlflow")]
    with tempfile.TemporaryDirectory() as tmp:
        weights = registry.save_weights(Path(tmp) / registry.WEIGHTS_FILE, kind, model)
        return mlflow.pytorch.log_model(
            predictor, name=kind, input_example=example, signature=_signature(kind, example),
            registered_model_name=name, pip_requirements=requirements, extra_files=[str(weights)],
        )
