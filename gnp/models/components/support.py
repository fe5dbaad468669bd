"""q on the prior's support (docs/design.md §5, "posterior support"): a Gaussian in the logit
coordinates of each object's prior box, u, mapped to the latent by z = low + (high − low) σ(u)
on the box's dims (the others unchanged) — a logit-normal on the box.

The particle filter's posterior lives in the prior box; after a few grasps it is still broad in
some dims and cut by the box's faces, which a Gaussian in z cannot follow (its draws fall outside
the box, where the decoder extrapolates). On Boxes, the moment-matched Gaussian of IBIS@1,000's
particles in u predicts as the particles from 5 grasps on, the one in z trails them by 0.013 AP
(docs/results.md, "What q's family costs on Boxes"). `ModelConfig.encoder_support: prior_box`
trains the encoder's Gaussian in u; the belief draws in u and maps the draws.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch
from torch import Tensor

EDGE = 1e-4
"""How near a face of the box `logit` takes a point on it (its relative position is clamped to
[EDGE, 1 − EDGE]): a particle on a face would have an infinite logit."""


class BoxLogit(NamedTuple):
    """The map between u and z of one or a batch of boxes: `low`, `high` `[..., b]` broadcast
    against the leading dims of u's and z's `[..., (S,) d]` (b ≤ d: the box covers the first b)."""

    low: Tensor
    high: Tensor

    def _bounds(self, x: Tensor) -> tuple[Tensor, Tensor]:
        """`low`, `high` shaped to broadcast against `x`: a dim added before the last for each
        dim `x` has beyond the box's (a batch of draws per box)."""
        extra = x.dim() - self.low.dim()
        shape = (*self.low.shape[:-1], *(1,) * extra, self.low.shape[-1])
        return self.low.reshape(shape).to(x), self.high.reshape(shape).to(x)

    def latent(self, u: Tensor) -> Tensor:
        """z of u: the box's dims through the scaled sigmoid, the others as they are."""
        low, high = self._bounds(u)
        b = low.shape[-1]
        return torch.cat([low + (high - low) * torch.sigmoid(u[..., :b]), u[..., b:]], -1)

    def logit(self, z: Tensor) -> Tensor:
        """u of z (`latent`'s inverse), z's relative position clamped to [EDGE, 1 − EDGE]."""
        low, high = self._bounds(z)
        b = low.shape[-1]
        p = ((z[..., :b] - low) / (high - low)).clamp(EDGE, 1 - EDGE)
        return torch.cat([torch.logit(p), z[..., b:]], -1)

    def jacobian(self, u: Tensor) -> Tensor:
        """dz/du `[..., d]` (the map is elementwise: its Jacobian is diagonal)."""
        low, high = self._bounds(u)
        b = low.shape[-1]
        s = torch.sigmoid(u[..., :b])
        return torch.cat([(high - low) * s * (1 - s), torch.ones_like(u[..., b:])], -1)

    def log_det(self, u: Tensor) -> Tensor:
        """log |dz/du| `[...]`: log q_z(z) = log q_u(u) − log_det(u)."""
        return self.jacobian(u).log().sum(-1)

    def point(self, u: Tensor) -> tuple[Tensor, Tensor]:
        """`latent(u)` and `jacobian(u)` of one u `[d]` (a belief's linearisation point) of one
        box, in NumPy for a CPU tensor without gradient: the dozen torch operations on five
        numbers cost more than the rest of a linearised information-gain pass
        (`gnp.inference.online`)."""
        if not u.is_cpu or u.requires_grad or self.low.dim() != 1:
            return self.latent(u), self.jacobian(u)
        z, jacobian = point_arrays(u.numpy(), *self.arrays(u.numpy().dtype))
        return torch.from_numpy(z), torch.from_numpy(jacobian)

    def arrays(self, dtype: np.dtype = np.float32) -> tuple[np.ndarray, np.ndarray]:
        """`(low, high − low)` of one box as arrays, what `point_arrays` takes."""
        low = np.asarray(self.low.detach().cpu(), dtype=dtype)
        return low, np.asarray(self.high.detach().cpu(), dtype=dtype) - low


def point_arrays(u: np.ndarray, low: np.ndarray, width: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """`BoxLogit.latent` and `BoxLogit.jacobian` of one u `[d]` in NumPy, the box `(low, width)`
    `[b]` (`BoxLogit.arrays`): the map of a belief's linearisation point."""
    b = low.shape[0]
    s = 1.0 / (1.0 + np.exp(-u[:b]))
    z, jacobian = u.copy(), np.ones_like(u)
    z[:b] = low + width * s
    jacobian[:b] = width * s * (1.0 - s)
    return z, jacobian
