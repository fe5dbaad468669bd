"""What a training leaves: `TrainResult`, where the trained model is and how it evaluated, and the
summary table of several (`gnp.training.train.train` makes them).

`TrainResult` stays in this module, below the training that makes it (docs/design.md §12),
because Prefect's cache keeps each finished training's result pickled under this module's name
(`flows/train.py`): a rerun of an earlier training reads it back from here. The module imports
neither torch nor the models, so that reading it back loads neither.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

from gnp.models.identity import Kind


@dataclass(frozen=True)
class TrainResult:
    """Where a trained model is (checkpoint, MLflow run and registry) and its evaluation."""

    kind: Kind
    family: str
    tracking_uri: str
    experiment: str
    run_id: str
    model_uri: str
    registered_name: str
    version: str | None
    checkpoint: Path
    """The checkpoint evaluated and registered (`train.checkpoint`: the best or the last epoch's)."""
    best_val_bce: float
    epochs: int
    """Epochs completed, counting those before a resume."""
    evaluation: dict[str, float] = field(default_factory=dict)
    probe: dict[str, float] = field(default_factory=dict)
    """The latent probe on the dataset's test objects (`gnp.evaluation.probe`); empty without any."""
    reused: bool = False
    """A finished, registered training found again: nothing was trained, evaluated or registered."""


def summary(results: Sequence[TrainResult]) -> str:
    """The validation AP table (GNP per context size, z = 0, observation model), mean σ per
    context size, and where the MLflow runs and models are."""
    lines = []
    for family in dict.fromkeys(r.family for r in results):
        by_kind = {r.kind: r for r in results if r.family == family}
        lines.append(f"validation AP, family {family} (held-out grasps of the training objects)")
        if (gnp := by_kind.get("gnp")) is not None:
            sizes = sorted(int(k.rsplit("_", 1)[1]) for k in gnp.evaluation if k.startswith("ap_ctx_"))
            lines.append("  context grasps     " + "".join(f"{k:>8d}" for k in sizes))
            lines.append("  GNP AP             "
                         + "".join(f"{gnp.evaluation[f'ap_ctx_{k}']:8.3f}" for k in sizes))
            lines.append("  GNP mean sigma     "
                         + "".join(f"{gnp.evaluation[f'sigma_ctx_{k}']:8.3f}" for k in sizes))
            lines.append("  GNP per-object AP  "
                         + "".join(f"{gnp.evaluation[f'ap_obj_ctx_{k}']:8.3f}" for k in sizes))
            lines.append(f"  z = 0 ablation AP  {gnp.evaluation['ap_z0']:8.3f}")
            if gnp.probe:
                ks = sorted(int(k.rsplit("_", 1)[1]) for k in gnp.probe if k.startswith("com_r2_"))
                lines.append("  latent probe, test objects after k grasps " + "".join(f"{k:>7d}" for k in ks))
                for what in ("com_r2", "mass_r2", "friction_r2", "ap_own", "ap_other"):
                    lines.append(f"    {what:<38s}  " + "".join(f"{gnp.probe[f'{what}_ctx_{k}']:7.3f}" for k in ks))
        if (obs := by_kind.get("observation")) is not None:
            ap = obs.evaluation["ap_dynamics"]
            lines.append(f"  observation model AP (true dynamics) {ap:.3f}")
    if results:
        lines.append(f"MLflow {results[0].tracking_uri}, experiment {results[0].experiment!r}:")
    for r in results:
        lines.append(f"  {r.family}/{r.kind}: run {r.run_id}, model {r.model_uri}, "
                     f"{r.epochs} epochs, best val BCE {r.best_val_bce:.4f}, kept {r.checkpoint}")
    return "\n".join(lines)
