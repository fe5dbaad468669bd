"""The GNP's online arithmetic in NumPy: a belief update and a linearised information-gain pass.

A robot pays one belief update per grasp and one information-gain pass per choice. For the GNP
both are a handful of dense operations on one to a few dozen rows: the encoder's per-grasp MLP,
the merge of its pooled state and the head (`Encoder`), and the decoder's logit with its
gradient in z at one latent (`Decoder.linearised`). On a CPU core torch dispatches each operation
in 3–7 µs, more than the arithmetic of these sizes costs; NumPy's dispatch is about 1 µs, which
makes a one-pass update about three times cheaper (docs/design.md §6, "online cost").

`OnlineGNP` is a snapshot of a trained GNP's weights, taken when it is built (rebuild it after
the weights change), and computes exactly what the torch modules compute (float32; the tests
compare them). `gnp.inference.models.GNPModel` uses it for a model on the CPU in float32.
"""

from __future__ import annotations

import math

import numpy as np
from torch import Tensor, nn

from gnp.models.components.decoder import Decoder
from gnp.models.components.encoder import SIGMA_MIN, Encoder
from gnp.models.components.pointnet import mlp_plan
from gnp.models.components.support import point_arrays

Layer = tuple[np.ndarray, np.ndarray]


def float32_array(t: Tensor) -> np.ndarray:
    """`t` as a float32 array (no copy for a float32 CPU tensor without gradient)."""
    if not (t.is_cpu and not t.requires_grad):
        t = t.detach().cpu()
    return t.numpy().astype(np.float32, copy=False)


def _array(t: Tensor) -> np.ndarray:
    return np.array(t.detach().cpu().numpy(), dtype=np.float32, order="C")


def _linear_layers(layers: nn.Sequential) -> list[Layer]:
    """The `(weight.T, bias)` of each linear layer of an `mlp` (ReLU between them), as arrays:
    `x @ weight.T` is the layer's product for one row (a vector) and for many."""
    return [(_array(w.T), _array(b)) for w, b in mlp_plan(layers) if w is not None]


def _run(layers: list[Layer], x: np.ndarray) -> np.ndarray:
    """An `mlp` from its second linear layer on, `x` being the first layer's output."""
    for weight_t, bias in layers:
        x = np.maximum(x, 0.0) @ weight_t + bias
    return x


class OnlineGNP:
    """`Encoder` and `Decoder` arithmetic of one belief on NumPy arrays (float32).

    The pooled state has `Encoder.pool`'s layout: the per-feature max, then the per-feature sum
    and the count, as the encoder's pooling has them.
    """

    def __init__(self, encoder: Encoder, decoder: Decoder):
        first, *rest = _linear_layers(encoder.point_mlp)
        self._grasp_weight_t = np.ascontiguousarray(first[0][:-1])
        self._label_weight = np.ascontiguousarray(first[0][-1])
        self._label_bias = (first[1], first[1] + self._label_weight)
        self._point_rest = rest
        head_first, *head_rest = _linear_layers(encoder.head_mlp)
        self._head_first = head_first
        self._head_rest = head_rest
        self._features = encoder.feature_dim
        self._max, self._sum = encoder.pools_max, encoder.pools_sum
        self._state_dim = self._features * (self._max + self._sum) + self._sum
        self._latent_dim = d = encoder.latent_dim
        self._full = encoder.full_covariance
        # where L's diagonal and the entries below it (row by row) sit in L.ravel()
        self._diagonal = np.arange(d) * (d + 1)
        self._below = np.ravel_multi_index(np.tril_indices(d, -1), (d, d))
        self._sites = encoder.sites
        if self._sites:
            self._site_layer = (_array(encoder.site_layer.weight.T), _array(encoder.site_layer.bias))
            self._prior_precision = np.logaddexp(0.0, _array(encoder.prior_precision)).astype(np.float32)
        self._decoder_grasp = (_array(decoder.grasp_layer.weight.T), _array(decoder.grasp_layer.bias))
        self._decoder_latent = _array(decoder.latent_layer.weight)
        self._decoder_rest = _linear_layers(decoder.rest)

    def point_features(self, x: np.ndarray, labels: np.ndarray) -> np.ndarray:
        """`Encoder.point_features`: `x [n, Eg]`, `labels [n]` -> `[n, F]`."""
        h = x @ self._grasp_weight_t + self._label_bias[0]
        h += labels[:, None] * self._label_weight
        return self._with_sites(_run(self._point_rest, h))

    def _with_sites(self, features: np.ndarray) -> np.ndarray:
        """`Encoder._with_sites`: each grasp's site (r, v vᵀ) after its features `[..., W]`."""
        if not self._sites:
            return features
        d = self._latent_dim
        weight_t, bias = self._site_layer
        rv = features @ weight_t + bias
        r, v = rv[..., :d], rv[..., d:]
        outer = (v[..., :, None] * v[..., None, :]).reshape(*v.shape[:-1], d * d)
        return np.concatenate([features, r, outer], -1)

    def observe(self, pooled: np.ndarray | None, x: np.ndarray, labels: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The state of the history with grasps `x [n, Eg]` labelled `labels [n]` added
        (`pooled` None: the empty history), and q's `(mu, scale)` there."""
        n, f = x.shape[0], self._features
        if n == 1:  # one grasp, as a vector: its features are the max and the sum of its set
            h = x[0] @ self._grasp_weight_t + self._label_bias[int(labels[0])]
            top = total = self._with_sites(_run(self._point_rest, h))
        else:
            features = self.point_features(x, labels)
            top = features.max(0) if self._max else None
            total = features.sum(0) if self._sum else None
        state = np.empty(self._state_dim, dtype=np.float32)
        if self._max:
            if pooled is None:
                state[:f] = top
            else:
                np.maximum(pooled[:f], top, out=state[:f])
        if self._sum:
            if pooled is None:
                state[-1 - f:-1], state[-1] = total, n
            else:
                np.add(pooled[-1 - f:-1], total, out=state[-1 - f:-1])
                state[-1] = pooled[-1] + n
        mu, scale = self.head(state)
        return state, mu, scale

    def head(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """`Encoder.head` of a non-empty state `[S]` -> `(mu, scale)`: `mu [d]`, σ `[d]` or the
        Cholesky factor L `[d, d]`."""
        x = state
        if self._sum:
            f, count = self._features, float(state[-1])
            x = state.copy()
            x[-1 - f:-1] *= np.float32(1.0 / count)
            x[-1] = math.log1p(count)
        weight_t, bias = self._head_first
        out = _run(self._head_rest, x @ weight_t + bias)
        d = self._latent_dim
        sigma = SIGMA_MIN + np.logaddexp(0.0, out[d:2 * d])
        if not self._full:
            return out[:d], sigma
        scale = np.zeros(d * d, dtype=np.float32)
        scale[self._diagonal] = sigma
        scale[self._below] = out[2 * d:]
        scale = scale.reshape(d, d)
        if not self._sites:
            return out[:d], scale
        mu_s, scale_s = self._site_gaussian(state)
        return mu_s + scale_s @ out[:d], scale_s @ scale

    def _site_gaussian(self, state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """`Encoder._site_gaussian` of a non-empty state: the sites' sums are its sum part's
        last d + d² entries."""
        d = self._latent_dim
        sums = state[-1 - d - d * d:-1]
        r, precision = sums[:d], sums[d:].reshape(d, d) + np.diag(self._prior_precision)
        chol_inverse = np.linalg.inv(np.linalg.cholesky(precision))
        inverse = chol_inverse.T @ chol_inverse
        return inverse @ r, np.linalg.cholesky(inverse)

    def linearised_logits(self, x: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """`Decoder.linearised` of grasp embeddings `x [n, Eg]` at one latent `z [d]`: the
        logits `[n]` and their gradients in z `[n, d]`."""
        weight_t, bias = self._decoder_grasp
        latent = self._decoder_latent
        pre = [x @ weight_t + (bias + latent @ z)]
        *hidden, (w_out, b_out) = self._decoder_rest
        for w_t, b in hidden:
            pre.append(np.maximum(pre[-1], 0.0) @ w_t + b)
        logit = np.maximum(pre[-1], 0.0) @ w_out[:, 0] + b_out[0]
        grad = (pre[-1] > 0) * w_out[:, 0]
        for (w_t, _), a in zip(reversed(hidden), reversed(pre[:-1])):
            grad = (grad @ w_t.T) * (a > 0)
        return logit, grad @ latent

    def logit_moments(self, x: np.ndarray, u: np.ndarray, scale: np.ndarray,
                      box: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """`gnp.inference.belief.logit_moments` in one NumPy pass: the logits `[n]` of grasp
        embeddings `x [n, Eg]` linearised at the mean `u [d]` of q (σ `[d]` or L `[d, d]`),
        and their variances gᵀΣg `[n]` under q. With `box` = (low, width) `[b]` q lives in the
        box's logit coordinates (`gnp.models.components.support`): the logits are at z(u) and
        g is the gradient in u, the box map's derivative width·s(1 − s) on the first b dims."""
        if box is None:
            logit, grad = self.linearised_logits(x, u)
        else:
            z, jacobian = point_arrays(u, *box)
            logit, grad = self.linearised_logits(x, z)
            grad *= jacobian
        if scale.ndim == 2:
            return logit, np.square(grad @ scale).sum(1)
        return logit, np.square(grad) @ np.square(scale)
