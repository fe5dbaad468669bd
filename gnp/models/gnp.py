"""The Grasp Neural Process and the particle-filter observation model (docs/design.md §5).

Both are a `GraspEmbedder` plus a split-first-layer `Decoder`; the GNP conditions the decoder on a
learned latent z ~ q(z | D) from its `Encoder`, the observation model on the normalised true
dynamics. Every caller (loss, Lightning modules, metrics, export, beliefs) goes through the same
stages, without a `forward`: `embed` an object's grasps once (independent of z), `posterior`
(GNP) from labelled embeddings, and `logits` of any number of latents or dynamics against them.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
from torch import Tensor, nn

from gnp.data.prior import Box, prior_box
from gnp.model_config import ModelConfig
from gnp.models.components.decoder import Decoder
from gnp.models.components.encoder import Encoder
from gnp.models.components.grasp_embedding import GraspEmbedder
from gnp.models.components.support import BoxLogit

Batch = Mapping[str, Tensor]


class _GraspClassifier(nn.Module):
    """Embedder + decoder conditioned on a `latent_dim`-vector."""

    def __init__(self, config: ModelConfig, latent_dim: int):
        super().__init__()
        self.config = config
        self.embedder = GraspEmbedder(
            config.grasp_dim, config.global_widths, config.global_dim,
            config.local_widths, config.local_dim,
        )
        self.decoder = Decoder(self.embedder.embedding_dim, latent_dim, config.decoder_widths)

    def embed(self, object_cloud: Tensor, grasps: Tensor, local: Tensor) -> Tensor:
        """Grasp embeddings: `object_cloud [B, P, 3]`, `grasps [B, n, GRASP_DIM]`,
        `local [B, n, L, 3]` -> `[B, n, Eg]`."""
        return self.embedder.embed_grasps(self.embedder.embed_object(object_cloud), grasps, local)

    def embed_batch(self, batch: Batch) -> tuple[Tensor, Tensor]:
        """Embeddings of a batch's context and target grasps, `[B, T, Eg]` and `[B, M, Eg]`,
        the object cloud embedded once for both."""
        obj = self.embedder.embed_object(batch["object_cloud"])
        return (self.embedder.embed_grasps(obj, batch["context_grasps"], batch["context_local"]),
                self.embedder.embed_grasps(obj, batch["target_grasps"], batch["target_local"]))

    def logits(self, grasp_emb: Tensor, z: Tensor) -> Tensor:
        """Stability logits of every (z, grasp) pair: `grasp_emb [..., n, Eg]`, `z [..., S, d]`
        -> `[..., S, n]` (`Decoder.logits` on the embeddings' grasp features)."""
        return self.decoder.logits(self.decoder.grasp_features(grasp_emb), z)

    def linearised_logits(self, grasp_emb: Tensor, z: Tensor) -> tuple[Tensor, Tensor]:
        """Logits `[n]` of grasps `[n, Eg]` at one latent `z [d]` and their gradients in z
        `[n, d]` (`Decoder.linearised`)."""
        return self.decoder.linearised(self.decoder.grasp_features(grasp_emb), z)


class GNP(_GraspClassifier):
    """Grasp Neural Process: embedder, set encoder q(z | D) and decoder p(y | grasp, z).

    With `encoder_support: prior_box` (`bounded`), q is a Gaussian in the logit coordinates of
    each object's prior box (`gnp.models.components.support`); the GNP then keeps the dynamics'
    standardisation (buffers `dynamics_mean`, `dynamics_std`, set by `init_from_observation`)
    so that it maps an object's cloud to that box itself (`support`)."""

    def __init__(self, config: ModelConfig | None = None):
        config = config or ModelConfig()
        super().__init__(config, config.latent_dim)
        self.encoder = Encoder(
            self.embedder.embedding_dim, config.encoder_widths,
            config.encoder_head_widths, config.latent_dim, config.encoder_pool,
            config.encoder_covariance,
        )
        self.bounded = config.encoder_support == "prior_box"
        if self.bounded:
            self.register_buffer("dynamics_mean", torch.zeros(config.dynamics_dim))
            self.register_buffer("dynamics_std", torch.ones(config.dynamics_dim))

    def support(self, object_cloud: Tensor) -> BoxLogit | None:
        """The map from q's coordinates to z for objects with clouds `[..., P, 3]`: the prior
        box of their standardised dynamics (None when q lives on z itself)."""
        return self.latent_box(prior_box(object_cloud)) if self.bounded else None

    def latent_box(self, box: Box) -> BoxLogit:
        """A prior box of the dynamics `[..., 5]` as the map from q's coordinates to z (its
        bounds standardised as the latent reads the dynamics); only for a `bounded` GNP."""
        return BoxLogit((box.low - self.dynamics_mean) / self.dynamics_std,
                        (box.high - self.dynamics_mean) / self.dynamics_std)

    def posterior(
        self, grasp_emb: Tensor, labels: Tensor, mask: Tensor | None = None
    ) -> tuple[Tensor, Tensor]:
        """q(z | D): `grasp_emb [..., n, Eg]`, `labels [..., n]` -> `(mu, scale)`, `mu [..., d]`
        and σ `[..., d]` or L `[..., d, d]` (`gnp.models.components.gaussian`)."""
        return self.encoder.posterior(grasp_emb, labels, mask)


class ObservationModel(_GraspClassifier):
    """p(y | grasp, dynamics) for the particle filter: the GNP decoder with z = true dynamics."""

    def __init__(self, config: ModelConfig | None = None):
        config = config or ModelConfig()
        super().__init__(config, config.dynamics_dim)


@torch.no_grad()
def init_from_observation(gnp: GNP, observation: ObservationModel,
                          dynamics_stats: tuple[Tensor, Tensor] | None = None) -> GNP:
    """Start `gnp` as the observation model read through its latent (docs/design.md §5, "warm
    start"): embedder and decoder take the observation model's weights, and the decoder's latent
    layer maps z to θ = mean + std · z[:5] (the standardisation of the dynamics term; identity
    without `dynamics_stats`), the other latent dims to nothing. Before training,
    p(y | grasp, z) = p_obs(y | grasp, θ(z)) exactly; the encoder keeps its own initialisation.
    """
    d = observation.decoder.latent_dim
    if gnp.decoder.latent_dim < d:
        raise ValueError(f"latent_dim {gnp.decoder.latent_dim} < the observation model's {d} dynamics")
    gnp.embedder.load_state_dict(observation.embedder.state_dict())
    src, dst = observation.decoder, gnp.decoder
    dst.grasp_layer.load_state_dict(src.grasp_layer.state_dict())
    dst.rest.load_state_dict(src.rest.state_dict())
    w = src.latent_layer.weight
    mean, std = dynamics_stats if dynamics_stats is not None else (torch.zeros(d), torch.ones(d))
    dst.latent_layer.weight.zero_()
    dst.latent_layer.weight[:, :d] = w * std.to(w)
    dst.grasp_layer.bias += w @ mean.to(w)
    if gnp.bounded:
        gnp.dynamics_mean.copy_(mean)
        gnp.dynamics_std.copy_(std)
    return gnp
