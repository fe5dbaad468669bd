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


def gnp_belief(evaluation: EvaluationConfig, model: AmortizedModel, seed: int = 0,
               prior_box: tuple[Tensor, Tensor] | None = None, **overrides: object) -> AmortizedBelief:
    """The GNP belief `evaluation` configures (docs/design.md §6), any `AmortizedBelief`
    keyword in `overrides` replacing the config's value."""
    options = {"n_samples": evaluation.gnp_samples, "refine_steps": evaluation.gnp_refine_steps,
               "importance_samples": evaluation.gnp_importance_samples,
               "information_gain": evaluation.gnp_information_gain} | overrides
    return AmortizedBelief(model, seed=seed, prior_box=prior_box, **options)


def front_options(importance_samples: int) -> dict[str, object]:
    """Overrides of a GNP of the front (`gnp.evaluation.front`): the encoder's one-pass posterior
    with `importance_samples` = K weighted draws (none for K = 0). Its information gain is that
    of the weighted draws for K > 0 (the belief that predicts, as `gnp_information_gain:
    weighted`), the encoder's Gaussians for K = 0; it matters for the bench's IG time only, as
    these GNPs replay grasps rather than choose them."""
    if not importance_samples:
        return dict(ONE_PASS)
    return ONE_PASS | {"importance_samples": importance_samples, "information_gain": "weighted"}
