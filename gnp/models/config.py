"""Hyper-parameters of the neural models (SPEC §4) and of their training."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field, model_validator

GRASP_DIM = 13
"""Grasp vector: p1, p2, n1, n2 (object frame, lengths scaled) and the normalised force."""
DYNAMICS_DIM = 5
"""Known dynamics for the observation model (CoM, mass, friction), normalised to about [-1, 1]."""

Widths = tuple[int, ...]


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class ModelConfig(_Strict):
    """Sizes of the GNP and of the particle-filter observation model."""

    grasp_dim: int = Field(default=GRASP_DIM, ge=1)
    dynamics_dim: int = Field(default=DYNAMICS_DIM, ge=1)
    latent_dim: int = Field(default=5, ge=1)
    global_widths: Widths = Field(default=(64, 128, 256), min_length=1)
    global_dim: int = Field(default=16, ge=1)
    local_widths: Widths = Field(default=(64, 128, 256), min_length=1)
    local_dim: int = Field(default=16, ge=1)
    encoder_widths: Widths = Field(default=(128, 128), min_length=1)
    """Per-grasp MLP of the set encoder; the last width is the pooled feature size F."""
    encoder_head_widths: Widths = (64,)
    decoder_widths: Widths = Field(default=(128, 64), min_length=1)
    """Hidden layers of the decoder; the first one is split into grasp and latent parts."""


class TrainConfig(_Strict):
    """Optimisation and context sampling (paper Eq. 1, SPEC §4)."""

    lr: float = Field(default=1e-3, gt=0)
    kl_weight: float = Field(default=1.0, ge=0)
    kl_warmup_steps: int = Field(default=0, ge=0)
    """Linear ramp of the KL weight from 0 over this many steps; 0 = off."""
    full_context: tuple[int, int] | None = None
    """Range of the full-context size T drawn per batch (capped at the batch's); None = all."""
    partial_context: tuple[int, int] | None = None
    """Range of the partial-context size t drawn per batch (capped at T); None = uniform 0..T."""

    @model_validator(mode="after")
    def _ranges(self) -> TrainConfig:
        for name in ("full_context", "partial_context"):
            r = getattr(self, name)
            if r is not None and not 0 <= r[0] <= r[1]:
                raise ValueError(f"{name}: need 0 <= low <= high, got {r}")
        return self
