"""The GNP belief of a sweep, built in one place from the config's `evaluation` section.

The sweep (`gnp.evaluation.runner.run`), the timing bench (`gnp.bench.inference`) and the Fig. 10
demo build their `AmortizedBelief` here, so that an option added to it reaches all three through
one line of `gnp_belief`.
"""

from __future__ import annotations

from torch import Tensor

from gnp.config import EvaluationConfig
from gnp.inference.amortized import AmortizedBelief
from gnp.inference.belief import AmortizedModel

ONE_PASS: dict[str, object] = {"refine_steps": 0, "importance_samples": 0, "information_gain": "encoder"}
"""Overrides that leave the encoder's posterior alone: the paper's one-pass belief."""


def belief_options(evaluation: EvaluationConfig, **overrides: object) -> dict[str, object]:
    """The `AmortizedBelief` options of the GNP belief `evaluation` configures, any keyword in
    `overrides` replacing the config's value: what `gnp_belief` builds and `belief_params` logs."""
    return {"n_samples": evaluation.gnp_samples, "refine_steps": evaluation.gnp_refine_steps,
            "importance_samples": evaluation.gnp_importance_samples,
            "information_gain": evaluation.gnp_information_gain} | overrides


def gnp_belief(evaluation: EvaluationConfig, model: AmortizedModel, seed: int = 0,
               prior_box: tuple[Tensor, Tensor] | None = None, **overrides: object) -> AmortizedBelief:
    """The GNP belief `evaluation` configures (docs/design.md §6), any `AmortizedBelief`
    keyword in `overrides` replacing the config's value."""
    return AmortizedBelief(model, seed=seed, prior_box=prior_box, **belief_options(evaluation, **overrides))


def belief_params(evaluation: EvaluationConfig, importance_samples: int | None) -> dict[str, str]:
    """The GNP belief of a sweep point as `evaluate`-run params (`gnp_samples`, `gnp_refine_steps`,
    `gnp_importance_samples`, `gnp_information_gain`): the sweep's own GNP (`importance_samples`
    None) or a GNP of the front with K draws, as the runner builds them, so that two different
    GNP beliefs never log the same params under `belief = gnp`."""
    front = {} if importance_samples is None else front_options(importance_samples)
    options = belief_options(evaluation, **front)
    return {"gnp_samples": str(options["n_samples"]), "gnp_refine_steps": str(options["refine_steps"]),
            "gnp_importance_samples": str(options["importance_samples"]),
            "gnp_information_gain": str(options["information_gain"])}


def front_options(importance_samples: int) -> dict[str, object]:
    """Overrides of a GNP of the front (`gnp.evaluation.front`): the encoder's one-pass posterior
    with `importance_samples` = K weighted draws (none for K = 0). Its information gain is that
    of the weighted draws for K > 0 (the belief that predicts, as `gnp_information_gain:
    weighted`), the encoder's Gaussians for K = 0; it matters for the bench's IG time only, as
    these GNPs replay grasps rather than choose them."""
    if not importance_samples:
        return dict(ONE_PASS)
    return ONE_PASS | {"importance_samples": importance_samples, "information_gain": "weighted"}
