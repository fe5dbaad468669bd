"""What identifies a training, and where it keeps its files (docs/design.md §9).

A training is identified by its dataset, its model sizes and the train fields that a resume
must keep (`train_key`); its folder `runs/NAME-KEY/FAMILY-KIND/` holds its checkpoints, the id
of its MLflow run and, once it has ended, `finished.json`. A rerun finds them there.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Literal

from gnp.config import UNHASHED_DEFAULTS, Config
from gnp.model_config import (GNP_ONLY_MODEL_FIELDS, GNP_ONLY_TRAIN_FIELDS, RUNTIME_TRAIN_FIELDS,
                               ModelConfig, TrainConfig)

Kind = Literal["gnp", "observation"]
KINDS: tuple[Kind, ...] = ("observation", "gnp")
"""The kinds of training, in the order the train flow runs them: a GNP trained on synthetic
objects (`train.synthetic_fraction`) is labelled by the observation model."""
RESUMABLE_FIELDS = RUNTIME_TRAIN_FIELDS | {"epochs", "patience"}
"""TrainConfig fields that may differ between a checkpoint and the training that resumes it."""
LEGACY_TRAIN_VALUES = {"dynamics_standardise": False, **UNHASHED_DEFAULTS["train"]}
"""Train fields added after models were first trained, with the value that trained those models:
a key leaves such a field out at that value, when the field cannot change the model (no dynamics
term) and for the observation model (which does not depend on it), so those trainings are still
found. Fields that config hashes also leave out at their old value come from `UNHASHED_DEFAULTS`."""
ALWAYS_KEYED = frozenset({"kl_ramp", "rotation", "objective", "histories_per_epoch",
                          "history_batch_size", "history_grasps", "distil_weight",
                          "distil_particles", "distil_histories", "distil_own_ig_epochs",
                          "distil_own_ig_histories", "checkpoint", "lr_schedule"})
"""Legacy fields that change a GNP without a dynamics term too: keyed whenever not at their
legacy value."""
DEFAULT_ROOT = Path("runs")
CHECKPOINTS = "checkpoints"
"""The folder of a training's Lightning checkpoints (`best-EPOCH.ckpt`, `last.ckpt`)."""
RUN_ID_FILE = "mlflow_run_id"
FINISHED_FILE = "finished.json"
"""Written when a training ends (max epochs or early stop): a rerun reuses it instead of fitting on."""


def key_train_fields(train: Mapping[str, object], kind: Kind) -> dict[str, object]:
    """The train fields (as dumped to JSON) that a training's key holds: a field missing from
    `train` (dumped before it existed) counts at its legacy value; the observation model's GNP-only
    fields count at their defaults; resumable fields are left out, and so are legacy fields at
    their legacy value; the observation model leaves out every legacy field, a GNP without a
    dynamics term every one but `ALWAYS_KEYED`; `epochs` is resumable unless a cosine schedule
    depends on it."""
    fields = {**LEGACY_TRAIN_VALUES, **train}
    if kind != "gnp":
        defaults = TrainConfig().model_dump(mode="json")
        fields |= {f: defaults[f] for f in GNP_ONLY_TRAIN_FIELDS}
    resumable = set(RESUMABLE_FIELDS) - ({"epochs"} if fields["lr_schedule"] == "cosine" else set())
    skip = resumable | {f for f, legacy in LEGACY_TRAIN_VALUES.items() if fields[f] == legacy}
    if kind != "gnp":
        skip |= set(LEGACY_TRAIN_VALUES)
    elif fields["dynamics_weight"] == 0:
        skip |= set(LEGACY_TRAIN_VALUES) - ALWAYS_KEYED
    return {f: v for f, v in fields.items() if f not in skip}


def key_model_fields(model: Mapping[str, object], kind: Kind) -> dict[str, object]:
    """The model fields (as dumped to JSON) that a training's key holds: all but those added
    later (`UNHASHED_DEFAULTS`) at the value that earlier models had (missing = that value); the
    observation model, which has no encoder, leaves those out whatever their value and counts
    its other GNP-only fields (`GNP_ONLY_MODEL_FIELDS`) at their defaults, so that GNPs of other
    encoders share one observation model."""
    legacy = UNHASHED_DEFAULTS["model"]
    fields = {**legacy, **model}
    if kind != "gnp":
        defaults = ModelConfig().model_dump(mode="json")
        fields |= {f: defaults[f] for f in GNP_ONLY_MODEL_FIELDS if f not in legacy}
    return {f: v for f, v in fields.items()
            if f not in legacy or (kind == "gnp" and v != legacy[f])}


def train_key(cfg: Config, dataset_hash: str, kind: Kind = "gnp") -> str:
    """Identity of a training: the dataset, the model and the train fields a resume must keep
    (for the observation model, only those it depends on)."""
    data = {"dataset": dataset_hash,
            "model": key_model_fields(cfg.model.model_dump(mode="json"), kind),
            "train": key_train_fields(cfg.train.model_dump(mode="json"), kind)}
    blob = json.dumps(data, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def default_out(cfg: Config, dataset_hash: str, family: str, kind: Kind) -> Path:
    """`runs/NAME-KEY/FAMILY-KIND`: a rerun of the same training finds its checkpoints. A
    finished training of the same key under another config name is reused (variants that
    change only the GNP's loss share one observation model)."""
    key = train_key(cfg, dataset_hash, kind)
    own = DEFAULT_ROOT / f"{cfg.name}-{key}" / f"{family}-{kind}"
    if not (own / FINISHED_FILE).is_file():
        for other in sorted(DEFAULT_ROOT.glob(f"*-{key}/{family}-{kind}")):
            if (other / FINISHED_FILE).is_file():
                return other
    return own
