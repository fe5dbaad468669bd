"""Hyper-parameters of the neural models (docs/design.md §5) and of their training: the `model`
and `train` sections of `gnp.config.Config`, with the sizes they share with the features.

A foundation module (docs/design.md §12), below `gnp.config` that holds these sections, so that
the config does not import the model package it configures."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, PositiveInt, model_validator

GRASP_DIM = 13
"""Grasp vector: p1, p2, n1, n2 (object frame, lengths scaled) and the normalised force."""
DYNAMICS_DIM = 5
"""Known dynamics for the observation model (CoM, mass, friction), normalised to about [-1, 1]."""

Widths = tuple[PositiveInt, ...]
Rotation = Literal["none", "z", "any"]
"""`TrainConfig.rotation`: none, about the vertical axis, or uniform on SO(3)."""
Pool = Literal["max", "mean", "max_mean", "max_mean_sites"]
"""`ModelConfig.encoder_pool`: how the set encoder pools its grasps (`components/encoder.py`)."""
Covariance = Literal["diagonal", "full"]
"""`ModelConfig.encoder_covariance`: q's Gaussian family (`components/gaussian.py`)."""
Support = Literal["latent", "prior_box"]
"""`ModelConfig.encoder_support`: where q's Gaussian lives (`components/support.py`)."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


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
    encoder_pool: Pool = "max"
    """How the set encoder pools its grasps: "max" (the paper's PointNet), "mean" (sum and
    count, so that agreeing evidence accumulates), "max_mean" (both) or "max_mean_sites" (both,
    and Bayesian aggregation of per-grasp Gaussian sites; needs encoder_covariance "full";
    docs/design.md §5)."""
    encoder_covariance: Covariance = "diagonal"
    """q's Gaussian family: "diagonal" (the paper's) or "full" (a Cholesky factor, which carries
    the correlations of the filter's posterior between the dynamics; docs/design.md §5)."""
    encoder_support: Support = "latent"
    """Where q's Gaussian lives: "latent" (the paper's: on z itself) or "prior_box" (on the logit
    coordinates of each object's prior box, mapped to z by a scaled sigmoid, so that q stays in
    the prior's support and can take its truncated shape; needs a latent read as the
    standardised dynamics; docs/design.md §5)."""
    decoder_widths: Widths = Field(default=(128, 64), min_length=1)
    """Hidden layers of the decoder; the first one is split into grasp and latent parts."""

    @model_validator(mode="after")
    def _sites_need_full(self) -> ModelConfig:
        if self.encoder_pool == "max_mean_sites" and self.encoder_covariance != "full":
            raise ValueError("encoder_pool: 'max_mean_sites' needs encoder_covariance: full (its "
                             f"sites' precisions are rank-one matrices), got {self.encoder_covariance!r}")
        return self


GNP_ONLY_MODEL_FIELDS = frozenset({"latent_dim", "encoder_widths", "encoder_head_widths",
                                   "encoder_pool", "encoder_covariance", "encoder_support"})
"""ModelConfig fields of the GNP's latent and encoder: the observation model has neither."""


class KLRamp(_Strict):
    """The authors' KL schedule: weight `start` up to epoch `after`, then `per_epoch` more each
    epoch, capped at `TrainConfig.kl_weight` (their values: 0.01, 10, 0.1; 1 from epoch 20)."""

    start: float = Field(default=0.01, ge=0)
    after: int = Field(default=10, ge=0)
    per_epoch: float = Field(default=0.1, ge=0)

    def weight(self, epoch: int, cap: float) -> float:
        """The KL weight of (zero-based) `epoch`."""
        return min(cap, self.start + self.per_epoch * max(0, epoch - self.after))


class TrainConfig(_Strict):
    """Optimisation and context sampling (paper Eq. 1, docs/design.md §5)."""

    lr: float = Field(default=1e-3, gt=0)
    lr_schedule: Literal["constant", "cosine"] = "constant"
    """Adam's learning rate through the GNP's training: constant, or decayed to 0 along a cosine
    over its steps (then `epochs` is part of the training's identity: a resume keeps it)."""
    kl_weight: float = Field(default=1.0, ge=0)
    dynamics_weight: float = Field(default=30.0, ge=0)
    """Weight of the auxiliary −log q(θ_true | D) per training object (`gnp.models.loss`,
    docs/design.md §5); 0 = the paper's plain ELBO, whose latent learned each object's overall
    stability but not its CoM. Needs latent_dim ≥ 5: the first five dims read as θ."""
    dynamics_standardise: bool = True
    """Standardise θ by the training objects' mean and std before that NLL, so that the prior
    N(0, I) of q(z | D_0) spans the dynamics as they vary (docs/design.md §5); False = θ as
    normalised in §4 (the CoM's spread is then about a seventh of the prior's)."""
    synthetic_fraction: float = Field(default=0.0, ge=0, le=1)
    """Chance that an object of a GNP training batch is replaced by a synthetic one: its
    geometry and grasps with dynamics drawn from the particle filter's prior and labels drawn
    from the trained observation model (`gnp.models.synthetic`, docs/design.md §5), so that
    the dynamics term amortizes the filter's posterior. 0 = the dataset's objects only. Needs
    dynamics_weight > 0 and the family's observation model trained first."""
    from_observation: Literal["no", "init", "frozen"] = "no"
    """The GNP's embedder and decoder from the trained observation model, its latent read as the
    standardised dynamics (`gnp.models.gnp.init_from_observation`, docs/design.md §5): "no" =
    the paper's random initialisation; "init" = start there and train everything; "frozen" =
    keep them there and train the encoder alone, so that the GNP is an amortized posterior of the
    particle filter's own model. Needs dynamics_weight > 0 and the family's observation model
    trained first."""
    objective: Literal["elbo", "posterior"] = "elbo"
    """What trains the GNP's encoder: "elbo" = paper Eq. 1 on the dataset's objects (with the
    terms above); "posterior" = neural posterior estimation on synthetic histories of the
    particle filter's own model (`gnp.models.histories`, docs/design.md §5): θ from each training
    geometry's prior box, labels from the frozen decoder, −log q(θ | D_t) at every prefix t.
    Needs from_observation: frozen."""
    histories_per_epoch: int = Field(default=16384, ge=1)
    """Synthetic histories per epoch with objective "posterior" (fresh ones every epoch)."""
    history_batch_size: int = Field(default=64, ge=1)
    """Synthetic histories per batch with objective "posterior" (`batch_size` counts objects)."""
    history_grasps: int = Field(default=25, ge=1)
    """Grasps per synthetic history (capped at the fewest a training geometry has); the loss
    scores the posterior after each prefix of 1..history_grasps."""
    distil_weight: float = Field(default=0.0, ge=0)
    """With objective "posterior", the weight of the distilled filter's term (`gnp.models.distil`,
    docs/design.md §5): the cross-entropy of q from IBIS's posterior on real histories of the
    training objects, added to every batch of synthetic histories; 0 = off."""
    distil_particles: int = Field(default=1000, ge=1)
    """IBIS particles of the distilled filter's targets."""
    distil_histories: int = Field(default=4, ge=1)
    """Histories of each training object's labelled grasps (`history_grasps` of them) that the
    distilled filter's targets follow: random orderings, but for `distil_ig_fraction`."""
    distil_ig_fraction: float = Field(default=0.0, ge=0, le=1)
    """The fraction of those histories (rounded) whose grasps the filter picks by information
    gain, one by one among the object's grasps not yet taken, as the GNP's information gain
    picks them at test time (`gnp.training.distil`); 0 = random orderings only."""
    distil_own_ig_epochs: list[int] = Field(default_factory=list)
    """Epochs at whose start the GNP being trained picks `distil_own_ig_histories` more histories
    of each training object's grasps by its own information gain (linearised, as the sweep's
    GNP picks them), and the filter's posteriors along them join the distilled targets from that
    epoch on: q is fit on the histories its own choices lead to (DAgger); [] = none."""
    distil_own_ig_histories: int = Field(default=2, ge=1)
    """Histories of each training object that every `distil_own_ig_epochs` round adds."""
    kl_warmup_steps: int = Field(default=0, ge=0)
    """Linear ramp of the KL weight from 0 over this many steps; 0 = off."""
    kl_ramp: KLRamp | None = None
    """The authors' per-epoch KL schedule instead (`kl_ramp: {}` = their values); None = off."""
    rotation: Rotation = "none"
    """Rotate every GNP training object, fresh in every batch, about the vertical axis ("z") or
    uniformly ("any"): its cloud, contacts, normals and CoM together (`gnp.models.augment`,
    docs/design.md §5; the authors' augmentation). Labels do not change: the labeller's
    perturbations are relative to the grasp, not to the world."""
    full_context: tuple[int, int] | None = None
    """Range of the full-context size T that `GraspDataModule` draws per batch (capped so that
    every object keeps `targets` grasps); None = all but the targets."""
    partial_context: tuple[int, int] | None = None
    """Range of the partial-context size t drawn per batch (capped at T); None = uniform 0..T."""
    targets: int | None = Field(default=10, ge=1)
    """Target grasps per object and batch (the BCE term), taken from the object's train grasps
    outside the context; None = all of those."""
    epochs: int = Field(default=100, ge=1)
    batch_size: int = Field(default=16, ge=1)
    """Objects per batch."""
    patience: int | None = Field(default=None, ge=1)
    """Stop after this many epochs without a better validation BCE; None = never."""
    checkpoint: Literal["best", "last"] = "best"
    """Which of the GNP's checkpoints the training evaluates and registers: "best", the epoch of
    lowest validation BCE, or "last", the last epoch's, for a fit that validation BCE does not
    measure (the posterior objective fits q to the filter, whose gains move BCE by less than its
    noise). The observation model always keeps its best."""
    accelerator: str = "cpu"
    """Any accelerator name Lightning accepts ("cpu", "gpu", "cuda", "mps", "auto")."""
    devices: int | str = 1
    """Devices per training (Lightning's `devices`); more than one trains in a subprocess that
    runs every rank (`gnp.training.launch`), e.g. `devices: 2` with `accelerator: cpu`."""
    strategy: str = "auto"
    """Lightning's strategy ("auto", "ddp", "fsdp", ...); "auto" is DDP on several devices."""
    num_workers: int = Field(default=0, ge=0)
    """DataLoader worker processes."""
    threads: int | None = Field(default=None, ge=1)
    """`torch.set_num_threads` for training on a CPU; None = torch's default."""

    @model_validator(mode="after")
    def _ranges(self) -> TrainConfig:
        for name in ("full_context", "partial_context"):
            r = getattr(self, name)
            if r is not None and not 0 <= r[0] <= r[1]:
                raise ValueError(f"{name}: need 0 <= low <= high, got {r}")
        if self.kl_ramp is not None and self.kl_warmup_steps:
            raise ValueError("kl_ramp: set either kl_ramp or kl_warmup_steps, not both")
        if self.rotation != "none" and self.from_observation != "no":
            raise ValueError(f"rotation: {self.rotation!r} needs from_observation: no (the copied "
                             "decoder was trained on objects in their own frames)")
        if self.objective == "posterior" and self.from_observation != "frozen":
            raise ValueError(f"objective: 'posterior' fits the encoder to the posterior of the frozen "
                             f"observation decoder: needs from_observation: frozen, got "
                             f"{self.from_observation!r}")
        if self.objective == "posterior" and self.synthetic_fraction > 0:
            raise ValueError("synthetic_fraction: applies to the 'elbo' objective; 'posterior' trains "
                             "on synthetic histories alone (set it to 0)")
        if self.distil_own_ig_epochs and self.distil_weight == 0:
            raise ValueError("distil_own_ig_epochs: its rounds add distilled filter targets: needs "
                             "distil_weight > 0")
        rounds = self.distil_own_ig_epochs
        if any(e < 1 for e in rounds) or rounds != sorted(set(rounds)):
            raise ValueError(f"distil_own_ig_epochs: need increasing epochs of at least 1 (after "
                             f"the GNP has trained), got {rounds}")
        if self.distil_weight > 0 and self.objective != "posterior":
            raise ValueError("distil_weight: the distilled filter's term is part of the 'posterior' "
                             f"objective, got objective {self.objective!r}")
        if self.full_context is None and self.targets is None:
            raise ValueError("targets: None (all grasps outside the context) needs a full_context "
                             "range, else no grasp is left as a target")
        return self


RUNTIME_TRAIN_FIELDS = frozenset({"accelerator", "devices", "strategy", "num_workers", "threads"})
"""TrainConfig fields that change where and how fast training runs, not the model it gives."""
GNP_ONLY_TRAIN_FIELDS = frozenset({"kl_weight", "kl_warmup_steps", "partial_context",
                                   "dynamics_weight", "dynamics_standardise",
                                   "synthetic_fraction", "from_observation", "kl_ramp",
                                   "rotation", "objective", "histories_per_epoch",
                                   "history_batch_size", "history_grasps", "distil_weight",
                                   "distil_particles", "distil_histories", "distil_ig_fraction",
                                   "distil_own_ig_epochs", "distil_own_ig_histories", "checkpoint",
                                   "lr_schedule"})
"""TrainConfig fields of the GNP's loss and checkpoint alone: the observation model is trained without them."""


def observation_train_config(train: TrainConfig) -> TrainConfig:
    """`train` with the GNP-only fields at their defaults: what the observation model depends on."""
    fields = TrainConfig.model_fields
    return train.model_copy(update={f: fields[f].get_default(call_default_factory=True)
                                    for f in GNP_ONLY_TRAIN_FIELDS})
