"""Trained networks seen through the belief protocols of `gnp.inference.belief`.

`GNPModel` exposes a trained GNP as an `AmortizedModel` whose grasp inputs are its grasp
embeddings (`GNP.embed`); `ObservationLikelihood` exposes the particle-filter observation model as
a `Likelihood` whose grasp inputs are the decoder's precomputed grasp features (embed once, then
score any number of particles through the split first layer).
"""

from __future__ import annotations

import torch
from torch import Tensor

from gnp.inference.belief import logit_moments, observe
from gnp.inference.online import OnlineGNP
from gnp.models.components.support import BoxLogit
from gnp.models.gnp import GNP, ObservationModel


class GNPModel:
    """`AmortizedModel` view of a `GNP` (inputs: grasp embeddings `[..., n, Eg]`): its encoder's
    stages, and its `logits`.

    A model on the CPU in float32 also answers a belief's update (`observe`) and the linearised
    information gain (`linearised_logits`, `logit_moments`) of float32 inputs with `OnlineGNP`,
    a NumPy snapshot of its weights taken here: build the view after training, not before.
    """

    def __init__(self, gnp: GNP):
        self.gnp = gnp.eval()
        self.encoder = gnp.encoder
        self.bounded = gnp.bounded
        params = list(gnp.parameters())
        cpu32 = all(p.device.type == "cpu" and p.dtype == torch.float32 for p in params)
        self.online = OnlineGNP(gnp.encoder, gnp.decoder) if cpu32 else None

    def _online(self, x: Tensor) -> bool:
        """Whether `OnlineGNP` takes inputs like `x` (the others have its dtype and device)."""
        return (self.online is not None and x.dtype == torch.float32 and x.is_cpu
                and not x.requires_grad)

    def observe(self, pooled: Tensor | None, x: Tensor, labels: Tensor) -> tuple[Tensor, Tensor, Tensor]:
        if not self._online(x):
            return observe(self, pooled, x, labels)
        state = None if pooled is None else pooled.numpy()
        return tuple(map(torch.from_numpy, self.online.observe(state, x.numpy(), labels.numpy())))

    def point_features(self, x: Tensor, labels: Tensor) -> Tensor:
        return self.encoder.point_features(x, labels)

    def outcome_features(self, x: Tensor) -> Tensor:
        return self.encoder.outcome_features(x)

    def pool(self, features: Tensor) -> Tensor:
        return self.encoder.pool(features)

    def merge(self, a: Tensor, b: Tensor) -> Tensor:
        return self.encoder.merge(a, b)

    def extend(self, pooled: Tensor, new_features: Tensor) -> Tensor:
        return self.encoder.extend(pooled, new_features)

    def head(self, pooled: Tensor) -> tuple[Tensor, Tensor]:
        return self.encoder.head(pooled)

    def prior(self, batch_shape: tuple[int, ...]) -> tuple[Tensor, Tensor]:
        return self.encoder.prior(batch_shape)

    def logits(self, x: Tensor, z: Tensor) -> Tensor:
        return self.gnp.logits(x, z)

    def linearised_logits(self, x: Tensor, z: Tensor) -> tuple[Tensor, Tensor]:
        if not (self._online(x) and self._online(z)):
            return self.gnp.linearised_logits(x, z)
        logit, grad = self.online.linearised_logits(x.numpy(), z.numpy())
        return torch.from_numpy(logit), torch.from_numpy(grad)

    def logit_moments(self, x: Tensor, mu: Tensor, scale: Tensor, support: BoxLogit | None
                      ) -> tuple[Tensor, Tensor]:
        if not (self._online(x) and self._online(mu) and self._online(scale)
                and (support is None or (support.low.dim() == 1 and support.low.is_cpu))):
            return logit_moments(self, x, mu, scale, support)
        box = None if support is None else support.arrays()
        logit, var = self.online.logit_moments(x.numpy(), mu.numpy(), scale.numpy(), box)
        return torch.from_numpy(logit), torch.from_numpy(var)


class ObservationLikelihood:
    """`Likelihood` of an `ObservationModel`: `(params [N, 5], h [n, H]) -> p(stable) [N, n]`."""

    def __init__(self, model: ObservationModel):
        self.model = model.eval()

    @torch.no_grad()
    def __call__(self, params: Tensor, grasps: Tensor) -> Tensor:
        return self.model.decoder.logits(grasps, params.to(grasps.dtype)).sigmoid()

    @torch.no_grad()
    def features(self, object_cloud: Tensor, grasps: Tensor, local: Tensor) -> Tensor:
        """Decoder grasp features `[n, H]` of one object's grasps (computed once per grasp)."""
        emb = self.model.embed(object_cloud[None], grasps[None], local[None])[0]
        return self.model.decoder.grasp_features(emb)
