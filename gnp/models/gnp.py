"""The Grasp Neural Process and the particle-filter observation model (docs/design.md §5).

Both are a `GraspEmbedder` plus a split-first-layer `Decoder`; the GNP conditions the decoder on a
learned latent z ~ q(z | D) from its `Encoder`, the observation model on the normalised true
dynamics. Every caller (loss, Lightning modules, metrics, export, beliefs) goes through the same
stages, without a `forward`: `embed` an object's grasps once (independent of z), `posterior`
(GNP) from labelled embeddings, and `logits` of any number of latents or dynamics against them.
"""

from __future__ import annotations

from collections.abc import Mapping

from torch import Tensor, nn

from gnp.models.components.decoder import Decoder
from gnp.models.components.encoder import Encoder
from gnp.models.components.grasp_embedding import GraspEmbedder
from gnp.models.config import ModelConfig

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


class GNP(_GraspClassifier):
    """Grasp Neural Process: embedder, set encoder q(z | D) and decoder p(y | grasp, z)."""

    def __init__(self, config: ModelConfig | None = None):
        config = config or ModelConfig()
        super().__init__(config, config.latent_dim)
        self.encoder = Encoder(
            self.embedder.embedding_dim, config.encoder_widths,
            config.encoder_head_widths, config.latent_dim,
        )

    def posterior(
        self, grasp_emb: Tensor, labels: Tensor, mask: Tensor | None = None
    ) -> tuple[Tensor, Tensor]:
        """q(z | D): `grasp_emb [..., n, Eg]`, `labels [..., n]` -> `(mu, sigma)` `[..., d]`."""
        return self.encoder.posterior(grasp_emb, labels, mask)


class ObservationModel(_GraspClassifier):
    """p(y | grasp, dynamics) for the particle filter: the GNP decoder with z = true dynamics."""

    def __init__(self, config: ModelConfig | None = None):
        config = config or ModelConfig()
        super().__init__(config, config.dynamics_dim)
