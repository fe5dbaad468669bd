"""Deployments: the pipeline and the sweep served on a running Prefect server (`gnp serve`).

`prefect server start` runs the server and its UI; `gnp serve` registers two deployments and
runs each flow run they get, in a process of its own, in the folder it was started in:

- `pipeline/gnp`: the whole pipeline of a config (`flows.pipeline.pipeline_flow`);
- `sweep-config/gnp`: a config's sweep, of the models it trains or reuses or of registered
  models given by URI (`gnp sweep CONFIG [--model URI]`).

Both take `config` (a YAML path relative to that folder, or the config's mapping) and
`overrides` (`gnp.config.resolve_config`), so a run is triggered with
`prefect deployment run 'pipeline/gnp' --param config=configs/boxes_cpu.yaml`, from the UI's
Run button, or on a schedule; `tracking_uri` and `workers` are those of the command line.
"""

from __future__ import annotations

from typing import Any

from prefect import flow

from gnp.config import resolve_config

DEPLOYMENT = "gnp"
"""The name of both deployments (`pipeline/gnp`, `sweep-config/gnp`)."""


@flow(name="sweep-config")
def sweep_config_flow(config: str | dict[str, Any] = "configs/smoke.yaml",
                      overrides: dict[str, Any] | None = None, models: list[str] | None = None,
                      tracking_uri: str | None = None, workers: int | None = None) -> dict:
    """Every sweep point of a config (`gnp.config.resolve_config`) on its dataset (generated or reused):
    of the registered GNPs in `models` (`models:/gnp-boxes-gnp@champion`, one per family, each
    with its observation model), else of the config's own trainings (trained or reused)."""
    from flows.generate import generate_flow
    from flows.pipeline import registered
    from flows.sweep import sweep_flow
    from flows.train import train_flow
    from gnp.models import registry
    from gnp.runtime import task_runner
    from gnp.tracking import check_reachable

    cfg = resolve_config(config, overrides)
    uri = check_reachable(tracking_uri)
    given = [registry.resolve(u, uri) for u in models or ()]  # fail before any work
    dataset = generate_flow.with_options(task_runner=task_runner(cfg.runner, workers))(cfg, None, uri)
    pairs = {m.family: m for m in given} or registered(train_flow(cfg, dataset, uri))
    return sweep_flow.with_options(task_runner=task_runner(cfg.runner, workers))(
        cfg, dataset, pairs, None, uri, workers)


def serve(tracking_uri: str | None = None, workers: int | None = None, limit: int | None = None) -> None:
    """Serve both deployments on the Prefect server of `PREFECT_API_URL` until interrupted,
    with `tracking_uri` and `workers` as their default parameters and at most `limit` flow
    runs at once."""
    from prefect import serve as prefect_serve
    from prefect.deployments.runner import EntrypointType

    from flows.pipeline import pipeline_flow

    defaults = {"tracking_uri": tracking_uri, "workers": workers}
    deployments = [f.to_deployment(name=DEPLOYMENT, parameters=defaults,
                                   entrypoint_type=EntrypointType.MODULE_PATH)
                   for f in (pipeline_flow, sweep_config_flow)]
    prefect_serve(*deployments, limit=limit)
