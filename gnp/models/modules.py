"""Lightning modules training the GNP (Eq. 1) and the particle-filter observation model (BCE).

Batches are dicts of tensors with a fixed context size per batch (no masks): `object_cloud`,
`context_grasps/_local/_labels`, `target_grasps/_local/_labels`, `dynamics`. Metrics are logged per
epoch: `train/loss`, `train/bce`, `train/kl`, `train/kl_weight`, `val/bce`, `val/accuracy`,
`val/ap` and, for the GNP, `val/ap_prior` (z = 0, a latent-free reference); averaged over ranks
when several devices train one model.
"""

from __future__ import annotations

from typing import Any, TypeVar

import lightning as L
import torch
import torch.nn.functional as F
from pydantic import BaseModel
from torch import Tensor
from torchmetrics.classification import BinaryAccuracy, BinaryAveragePrecision

from gnp.model_config import ModelConfig, TrainConfig
from gnp.models.augment import rotate_batch
from gnp.models.components.support import BoxLogit
from gnp.models.gnp import GNP, Batch, ObservationModel
from gnp.models.histories import distil_loss, posterior_loss, synthetic_labels
from gnp.models.loss import gnp_loss, observation_loss
from gnp.models.synthetic import SyntheticObjects

_C = TypeVar("_C", bound=BaseModel)
_CONTEXT_KEYS = ("context_grasps", "context_local", "context_labels")


def _validated(cls: type[_C], value: _C | dict[str, Any] | None) -> _C:
    if isinstance(value, cls):
        return value
    return cls.model_validate(value or {})


def _randint(low: int, high: int) -> int:
    """Uniform integer in [low, high] from torch's RNG (seeded by `lightning.seed_everything`)."""
    return int(torch.randint(low, high + 1, ()).item())


class _Module(L.LightningModule):
    """Shared config handling, optimiser and validation metrics."""

    def __init__(
        self, model_config: ModelConfig | dict | None, train_config: TrainConfig | dict | None
    ):
        super().__init__()
        self.model_config = _validated(ModelConfig, model_config)
        self.train_config = _validated(TrainConfig, train_config)
        self.save_hyperparameters({
            "model_config": self.model_config.model_dump(mode="json"),
            "train_config": self.train_config.model_dump(mode="json"),
        })
        self.val_accuracy = BinaryAccuracy()
        self.val_ap = BinaryAveragePrecision()

    def configure_optimizers(self) -> torch.optim.Optimizer | dict:
        """Adam at `train.lr`, decayed per step along a cosine to 0 if `train.lr_schedule` asks."""
        optimizer = torch.optim.Adam(self.parameters(), lr=self.train_config.lr)
        if self.train_config.lr_schedule == "constant":
            return optimizer
        steps = int(self.trainer.estimated_stepping_batches)
        schedule = torch.optim.lr_scheduler.CosineAnnealingLR(optimizer, T_max=steps)
        return {"optimizer": optimizer, "lr_scheduler": {"scheduler": schedule, "interval": "step"}}

    def _log_validation(self, logits: Tensor, labels: Tensor) -> None:
        probs, target = logits.sigmoid().flatten(), labels.flatten().long()
        bce = F.binary_cross_entropy_with_logits(logits, labels.to(logits.dtype))
        self.val_accuracy.update(probs, target)
        self.val_ap.update(probs, target)
        self.log("val/bce", bce, on_epoch=True, batch_size=target.numel(), sync_dist=True)
        self.log("val/accuracy", self.val_accuracy, on_epoch=True)
        self.log("val/ap", self.val_ap, on_epoch=True)


class GNPModule(_Module):
    """Trains a `GNP` (Eq. 1) with one partial-context size t drawn per batch, on the batch's
    objects or, where `synthetic` picks them, on synthetic ones, rotated if `train.rotation`
    asks; with `train.objective: posterior`, its encoder on batches of synthetic histories
    (`gnp.models.histories`) instead."""

    def __init__(
        self,
        model_config: ModelConfig | dict | None = None,
        train_config: TrainConfig | dict | None = None,
        dynamics_stats: tuple[list[float], list[float]] | None = None,
        synthetic: SyntheticObjects | None = None,
    ):
        super().__init__(model_config, train_config)
        self.save_hyperparameters({"dynamics_stats": dynamics_stats})
        self.synthetic = synthetic
        """Relabels training batches (`train.synthetic_fraction`); not part of the checkpoint."""
        self.model = GNP(self.model_config)
        self.val_ap_prior = BinaryAveragePrecision()
        stats = None if dynamics_stats is None else torch.tensor(dynamics_stats)
        self.register_buffer("dynamics_stats", stats, persistent=False)

    def kl_weight(self) -> float:
        """KL weight at the current step: the authors' per-epoch schedule (`kl_ramp`), a linear
        warm-up from 0 (`kl_warmup_steps` > 0), or constant."""
        cfg = self.train_config
        if cfg.kl_ramp is not None:
            return cfg.kl_ramp.weight(self.current_epoch, cfg.kl_weight)
        if cfg.kl_warmup_steps == 0:
            return cfg.kl_weight
        return cfg.kl_weight * min(1.0, (self.global_step + 1) / cfg.kl_warmup_steps)

    def sample_context(self, batch: Batch) -> tuple[dict[str, Tensor], int]:
        """The batch's context in a random order (one permutation for all its objects) and a
        partial size t: the loss takes the first t grasps as D_t, whatever order the loader
        gave. The full-context size T is the data module's (`ContextSplit`)."""
        size = batch["context_grasps"].shape[1]
        order = torch.randperm(size, device=batch["context_grasps"].device)
        shuffled = {**batch, **{k: batch[k][:, order] for k in _CONTEXT_KEYS}}
        low, high = self.train_config.partial_context or (0, size)
        return shuffled, _randint(min(low, size), min(high, size))

    def on_fit_start(self) -> None:
        if self.synthetic is not None:
            self.synthetic.to(self.device)

    def training_step(self, batch: Batch, batch_idx: int) -> Tensor:
        if self.train_config.objective == "posterior":
            return self._posterior_step(batch)
        if self.synthetic is not None:
            batch = self.synthetic(batch)
        batch = rotate_batch(batch, self.train_config.rotation)
        shuffled, t = self.sample_context(batch)
        weight = self.kl_weight()
        stats = None if self.dynamics_stats is None else tuple(self.dynamics_stats)
        terms = gnp_loss(self.model, shuffled, t, weight, self.train_config.dynamics_weight, stats)
        self.log_dict(
            {
                "train/loss": terms.loss, "train/bce": terms.bce, "train/kl": terms.kl,
                "train/kl_weight": weight, "train/dynamics_nll": terms.dynamics_nll,
            },
            on_step=False, on_epoch=True, batch_size=batch["object_cloud"].shape[0], sync_dist=True,
        )
        return terms.loss

    def _posterior_step(self, batch: Batch) -> Tensor:
        """−log q(θ | D_t) over the prefixes of synthetic histories labelled by the decoder, plus
        `train.distil_weight` times the distilled filter's term on the batch's real histories."""
        labels = synthetic_labels(self.model, batch["grasps"], batch["theta"])
        support = BoxLogit(batch["low"], batch["high"]) if self.model.bounded else None
        nll = posterior_loss(self.model, batch["grasps"], labels, batch["theta"], support)
        terms = {"train/dynamics_nll": nll}
        loss = nll
        if "real_grasps" in batch:
            if self.model.bounded:
                target = batch["real_logit_mean"], batch["real_logit_cov"]
            else:
                target = batch["real_mean"], batch.get("real_cov", batch["real_var"])
            distil = distil_loss(self.model, batch["real_grasps"], batch["real_labels"], *target)
            loss = nll + self.train_config.distil_weight * distil
            terms["train/distil"] = distil
        self.log_dict(terms | {"train/loss": loss}, on_step=False, on_epoch=True,
                      batch_size=batch["grasps"].shape[0], sync_dist=True)
        return loss

    def validation_step(self, batch: Batch, batch_idx: int) -> None:
        ctx, tgt = self.model.embed_batch(batch)
        mu, _ = self.model.posterior(ctx, batch["context_labels"])
        if (support := self.model.support(batch["object_cloud"])) is not None:
            mu = support.latent(mu)
        z = torch.stack([mu, torch.zeros_like(mu)], dim=1)
        logits, prior_logits = self.model.logits(tgt, z).unbind(1)
        self._log_validation(logits, batch["target_labels"])
        labels = batch["target_labels"].flatten().long()
        self.val_ap_prior.update(prior_logits.sigmoid().flatten(), labels)
        self.log("val/ap_prior", self.val_ap_prior, on_epoch=True)


class ObservationModule(_Module):
    """Trains an `ObservationModel` with plain BCE under the batch's true dynamics."""

    def __init__(
        self,
        model_config: ModelConfig | dict | None = None,
        train_config: TrainConfig | dict | None = None,
    ):
        super().__init__(model_config, train_config)
        self.model = ObservationModel(self.model_config)

    def training_step(self, batch: Batch, batch_idx: int) -> Tensor:
        loss = observation_loss(self.model, batch)
        self.log_dict(
            {"train/loss": loss, "train/bce": loss},
            on_step=False, on_epoch=True, batch_size=batch["object_cloud"].shape[0], sync_dist=True,
        )
        return loss

    def validation_step(self, batch: Batch, batch_idx: int) -> None:
        model = self.model
        emb = model.embed(batch["object_cloud"], batch["target_grasps"], batch["target_local"])
        logits = model.logits(emb, batch["dynamics"].unsqueeze(1)).squeeze(1)
        self._log_validation(logits, batch["target_labels"])
