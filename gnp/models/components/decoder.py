"""GNP decoder p(stable | grasp, z): an MLP whose first layer is split into grasp and latent parts.

W·[e; z] + b = (W_g·e + b) + W_z·z, so the grasp part `h` is computed once per grasp and the
latent part once per z; scoring S latents × n grasps then costs one broadcast add plus the rest of
the MLP, chunked over S to bound memory.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from gnp.models.components.pointnet import mlp, mlp_plan, run_mlp

MAX_ELEMENTS = 1 << 20
"""Largest hidden activation (leading × S-chunk × n × width) `logits` builds at once: 4 MiB fp32
keeps each chunk cache-sized, which is several times faster than one big chunk on a CPU."""


class Decoder(nn.Module):
    """MLP on concat(grasp embedding, z) -> stability logit, first layer split."""

    def __init__(self, in_dim: int, latent_dim: int, widths: Sequence[int] = (128, 128)):
        super().__init__()
        if not widths:
            raise ValueError("Decoder needs at least one hidden width")
        self.grasp_layer = nn.Linear(in_dim, widths[0])
        self.latent_layer = nn.Linear(latent_dim, widths[0], bias=False)
        self.rest = mlp(widths[0], widths[1:], 1)
        self.hidden_dim = widths[0]
        self.latent_dim = latent_dim
        self._max_width = max(widths)

    def grasp_features(self, grasp_emb: Tensor) -> Tensor:
        """`[..., n, Eg] -> [..., n, H]` (= W_g·e + b), independent of z."""
        return self.grasp_layer(grasp_emb)

    def logits(self, h: Tensor, z: Tensor, max_elements: int = MAX_ELEMENTS) -> Tensor:
        """Logits of every (z, grasp) pair: `h [..., n, H]`, `z [..., S, d] -> [..., S, n]`.

        Leading dims broadcast. The S axis is processed in chunks so that no hidden activation
        exceeds about `max_elements` elements. One latent (S = 1) is a single chunk whatever the
        shapes, computed without the chunk-size arithmetic, which torch.export would otherwise
        freeze to its example's batch size (`gnp.models.export`).
        """
        hz = self.latent_layer(z)
        hg = h.unsqueeze(-3)
        if hz.shape[-2] == 1:
            return self._rest(torch.relu_(hg + hz.unsqueeze(-2)))
        lead = torch.broadcast_shapes(h.shape[:-2], z.shape[:-2]).numel()
        chunk = max(1, max_elements // max(1, lead * h.shape[-2] * self._max_width))
        parts = (hz,) if chunk >= hz.shape[-2] else hz.split(chunk, dim=-2)
        outs = [self._rest(torch.relu_(hg + part.unsqueeze(-2))) for part in parts]
        return outs[0] if len(outs) == 1 else torch.cat(outs, dim=-2)

    def linearised(self, h: Tensor, z: Tensor) -> tuple[Tensor, Tensor]:
        """The logit of each grasp `h [n, H]` at one latent `z [d]`, and its gradient in z,
        `([n], [n, d])`: the network is piecewise linear (ReLU), so the gradient is the product
        of the layers' weights through the units active at z, one matrix product per layer."""
        latent = self.latent_layer.weight
        layers = [(w, b) for w, b in mlp_plan(self.rest) if w is not None]
        pre = [h + F.linear(z, latent)]
        for weight, bias in layers[:-1]:
            pre.append(F.linear(torch.relu(pre[-1]), weight, bias))
        w_out, b_out = layers[-1]
        logit = F.linear(torch.relu(pre[-1]), w_out, b_out).squeeze(-1)
        grad = torch.where(pre[-1] > 0, w_out, 0.0)
        for (weight, _), a in zip(reversed(layers[:-1]), reversed(pre[:-1])):
            grad = torch.where(a > 0, grad @ weight, 0.0)
        return logit, grad @ latent

    def _rest(self, hidden: Tensor) -> Tensor:
        """The layers after the first, `[..., H] -> [...]`; the one-unit output layer as a
        matrix-vector product, which on a CPU is several times faster than `linear` with one
        output column."""
        out = self.rest[-1]
        return run_mlp(self.rest, hidden, stop=-1) @ out.weight[0] + out.bias[0]
