"""Training the GNP and the observation model end to end: `train.train` fits, evaluates and
registers one model (docs/design.md §5).

Its own layer above the beliefs and the evaluation (docs/design.md §12): the posterior
objective's distilled filter runs IBIS (`distil`, `histories`), and a trained GNP is measured by
the latent probe and its fit to the filter (`gnp.evaluation.probe`,
`gnp.evaluation.posterior_fit`). What it trains and keeps, the networks, their losses, data
modules and registry, is `gnp.models`.
"""
