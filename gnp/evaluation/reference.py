"""Reference levels for a sweep's average precision: the floor and the ceiling of adaptation.

AP ranks one object's evaluation grasps, so a belief moves it only by changing the *order* of
that object's grasps, not their overall level: a posterior that merely shifts every logit (a
lighter object, a rougher surface) leaves AP where it was. Three per-object references tell how
much room a test set leaves:
- `ap_force`: grasps ranked by force alone, the order any dynamics-blind threshold keeps;
- `ap_prior`: the observation model at the centre of the particle filter's prior box;
- `ap_oracle`: the observation model at the object's true dynamics (a perfect posterior).

And the ceiling of the grasp-success rates (`success_f20/15/10`): `reachable_f20/15/10`, whether
any evaluation grasp under that force limit holds (NaN when none is under it, as the success
itself is then undefined). Their mean is the best success rate any belief can reach.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import torch
from sklearn.metrics import average_precision_score

from gnp.evaluation.adaptation import FORCE_LIMITS
from gnp.evaluation.runner import TestSet
from gnp.inference.models import ObservationLikelihood
from gnp.models.gnp import ObservationModel

REFERENCES = ("ap_force", "ap_prior", "ap_oracle")
CEILINGS = {f"reachable_f{int(limit)}": limit for limit in FORCE_LIMITS}


@torch.no_grad()
def reference_ap(observation: ObservationModel, tests: TestSet, family: str) -> pd.DataFrame:
    """One row per test object of `tests`: `family`, `object_id`, the three reference APs (NaN
    when no evaluation grasp is stable) and the success ceilings."""
    likelihood = ObservationLikelihood(observation)
    rows = []
    for object_id, obj, (low, high), truth in zip(tests.object_ids, tests.pf, tests.prior_boxes,
                                                  tests.dynamics, strict=True):
        labels, forces = obj.eval_labels, np.asarray(obj.eval_forces)
        row = {"family": family, "object_id": object_id} | dict.fromkeys(REFERENCES, np.nan)
        if labels.any():
            params = torch.stack([(low + high) / 2, truth]).to(obj.eval_inputs.dtype)
            p_prior, p_oracle = likelihood(params, obj.eval_inputs).double().numpy()
            row |= {"ap_force": float(average_precision_score(labels, forces)),
                    "ap_prior": float(average_precision_score(labels, p_prior)),
                    "ap_oracle": float(average_precision_score(labels, p_oracle))}
        for name, limit in CEILINGS.items():
            under = forces <= limit
            row[name] = float(labels[under].any()) if under.any() else np.nan
        rows.append(row)
    return pd.DataFrame(rows, columns=["family", "object_id", *REFERENCES, *CEILINGS])


def summary(references: pd.DataFrame) -> dict[str, float]:
    """Median and quartiles of each reference AP per family (`{FAMILY.ap_oracle_median: …}`) and
    the mean of each success ceiling (`FAMILY.reachable_f10_mean`), where the table has them."""
    out = {}
    for family, rows in references.groupby("family"):
        for name in REFERENCES:
            values = rows[name].dropna()
            out |= {f"{family}.{name}_median": float(values.median()),
                    f"{family}.{name}_q25": float(values.quantile(0.25)),
                    f"{family}.{name}_q75": float(values.quantile(0.75))}
        for name in CEILINGS:
            if name in rows and rows[name].notna().any():
                out[f"{family}.{name}_mean"] = float(rows[name].mean())
    return out
