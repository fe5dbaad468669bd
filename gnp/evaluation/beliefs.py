"""The GNP belief of a sweep, built in one place from the config's `evaluation` section.

The sweep (`gnp.evaluation.runner.run`), the timing bench (`gnp.bench.inference`), the Fig. 10
demo and a robot (`registered_belief`) build their `AmortizedBelief` here, so that an option
added to it reaches all four through one line of `gnp_belief`. The belief's spec — how many
draws predict, refinement steps, importance samples, the information-gain estimator — is
written with every registered GNP version (`belief_tags`), so that a robot loading the model
gets the belief its config's sweep evaluated.
"""

from __future__ import annotations

import mlflow
from torch import Tensor

from gnp.config import ConfigError, EvaluationConfig
from gnp.inference.amortized import AmortizedBelief
from gnp.inference.belief import AmortizedModel
from gnp.inference.models import GNPModel
from gnp.models import registry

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
    return _params(belief_options(evaluation, **front))


def _params(options: dict[str, object]) -> dict[str, str]:
    """`AmortizedBelief` options as the `gnp_*` params and tags that name a belief."""
    return {"gnp_samples": str(options["n_samples"]), "gnp_refine_steps": str(options["refine_steps"]),
            "gnp_importance_samples": str(options["importance_samples"]),
            "gnp_information_gain": str(options["information_gain"])}


BELIEF_TAG = "gnp.belief."
"""Prefix of a registered GNP version's tags that hold its belief's spec (`belief_tags`)."""


def belief_tags(evaluation: EvaluationConfig) -> dict[str, str]:
    """The spec of the GNP belief `evaluation` configures, as model-version tags
    (`gnp.belief.gnp_samples`, ...): the `belief_params` of the sweep's own GNP."""
    return {BELIEF_TAG + k: v for k, v in belief_params(evaluation, None).items()}


def describe(belief: AmortizedBelief) -> dict[str, str]:
    """A built belief's spec, read off the belief, with `belief_params`' keys and formatting."""
    return _params({"n_samples": belief.n_samples, "refine_steps": belief.refine_steps,
                    "importance_samples": belief.importance_samples,
                    "information_gain": belief.information_gain})


def registered_belief(model_uri: str, tracking_uri: str | None = None, seed: int = 0,
                      prior_box: tuple[Tensor, Tensor] | None = None,
                      object_cloud: Tensor | None = None) -> AmortizedBelief:
    """The belief of a registered GNP (`models:/gnp-FAMILY-gnp/VERSION` or `@ALIAS`), as its
    version's `gnp.belief.*` tags specify it: what a robot runs. A GNP whose q lives on the prior
    box (`model.encoder_support`) takes the box from the object's cloud `[P, 3]` (or `prior_box`,
    in the latent's coordinates). `ConfigError` for a version registered before those tags were
    written (build it with `gnp_belief` and the config)."""
    store = registry.registry_store(tracking_uri)
    version = registry.get_version(mlflow.MlflowClient(store, store), model_uri)
    spec = {k.removeprefix(BELIEF_TAG): v for k, v in version.tags.items() if k.startswith(BELIEF_TAG)}
    if not spec:
        raise ConfigError(f"{model_uri}: version {version.version} carries no {BELIEF_TAG}* tags "
                          "(registered before gnp wrote them): build its belief with "
                          "gnp.evaluation.beliefs.gnp_belief(config.evaluation, GNPModel(gnp))")
    evaluation = EvaluationConfig.model_validate_strings(spec)
    gnp = registry.load_model(registry.version_uri(version), tracking_uri)
    if prior_box is None and object_cloud is not None:
        prior_box = gnp.support(object_cloud)
    if gnp.bounded and prior_box is None:
        raise ConfigError(f"{model_uri}: its q lives on each object's prior box "
                          "(model.encoder_support: prior_box): give the object's cloud (object_cloud)")
    return gnp_belief(evaluation, GNPModel(gnp), seed, prior_box)


def front_options(importance_samples: int) -> dict[str, object]:
    """Overrides of a GNP of the front (`gnp.evaluation.front`): the encoder's one-pass posterior
    with `importance_samples` = K weighted draws (none for K = 0). Its information gain is that
    of the weighted draws for K > 0 (the belief that predicts, as `gnp_information_gain:
    weighted`), the encoder's Gaussians for K = 0; it matters for the bench's IG time only, as
    these GNPs replay grasps rather than choose them."""
    if not importance_samples:
        return dict(ONE_PASS)
    return ONE_PASS | {"importance_samples": importance_samples, "information_gain": "weighted"}
