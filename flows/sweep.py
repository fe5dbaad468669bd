"""Flow: the sweep — every point of the config on the test objects, tracked and plotted.

Points run as Prefect tasks on the config's task runner (a process pool or a Dask cluster); each
loads its family's models from the MLflow registry (`gnp.models.registry`) and writes its
per-object records to the sweep folder, so a rerun submits only the points that are missing. A
replaying PF point waits for the GNP point it replays (`wait_for`). MLflow gets one parent run
(stage `sweep`, figures and tables as artifacts, the dataset and the model versions as inputs),
made before any point runs so that a tracking store that cannot be used fails the sweep at once,
and one child run per point and planner (stage `evaluate`, the params and step metrics of
docs/design.md §9, per-object parquet, the dataset and the model version as inputs, start and
end the evaluation's own), also skipped on a rerun when already logged. The reference levels,
the GNP's paired gap to each filter that replayed its grasps (`gnp.evaluation.parity`), the
Fig. 10 demo, the timing of the front's beliefs (`gnp.evaluation.front`; run once every point
is done, so that nothing else of the sweep disturbs it), the MLflow logging
(`gnp.evaluation.mlflow_runs`) and the figures (`gnp.analysis.sweep_artifacts`) are tasks too,
each reusing what the sweep folder already holds; a finished sweep (`sweep.json`) is returned
as it is. Torch, the models and the figures are imported in the tasks that use them, so that a
flow run (a served one is a fresh process) starts without them.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import mlflow
import pandas as pd
from prefect import flow, get_run_logger, task
from prefect.cache_policies import NO_CACHE
from prefect.futures import wait

from flows import sweep_cache
from gnp import tracking
from gnp.atomic import open_atomic
from gnp.config import Config, ConfigError
from gnp.evaluation.front import BENCH_FILE, front_table
from gnp.evaluation.names import Point
from gnp.evaluation.parity import parity_table
from gnp.evaluation.sweep import (
    DEMO_FILE,
    DONE_FILE,
    REPLAY_SOURCE,
    WHOLE,
    Shard,
    SweepStore,
    figure_note,
    metrics_table,
    points,
    references_name,
    sweep_id,
    timing_table,
)
from gnp.models import registry
from gnp.models.registry import FamilyModels
from gnp.runtime import task_runner


@task(name="evaluate-point", task_run_name="{family}-{point.key}-{shard[0]}of{shard[1]}", retries=1,
      **sweep_cache.POINT)
def evaluate_point(cfg: Config, dataset_root: Path, sweep_root: Path, family: str, point: Point,
                   models: FamilyModels, tracking_uri: str | None = None, shard: Shard = WHOLE) -> str:
    """Evaluate one point (or one object shard of it) on the family's test objects and save its
    records and the time it ran (unless done); returns the point's key."""
    import torch

    from gnp.evaluation import runner

    store = SweepStore(sweep_root)
    if store.done(family, point, shard):
        return point.key
    torch.set_num_threads(1)
    start = time.time()
    gnp, observation = registry.load_pair(models, tracking_uri)
    ev = cfg.evaluation
    tests = runner.prepare(dataset_root, gnp, observation, ev.max_objects, (family,))
    replays = store.load(family, REPLAY_SOURCE)[1] if point.replay else None
    records, acquired = runner.run(point, tests, gnp, observation, set(ev.steps), ev.n_steps,
                                   ev.pool_size, cfg.seed, cfg.grasps.force, replays, ev,
                                   runner.latent_stats(cfg, dataset_root, family), shard)
    store.save_times(family, point, start, time.time(), shard)
    store.save(family, point, records, acquired, shard)
    return point.key


@task(name="merge-point", task_run_name="{family}-{point.key}-merge", **sweep_cache.MERGE)
def merge_point(sweep_root: Path, family: str, point: Point, n: int) -> str:
    """Join a point's `n` finished object shards into the point (`SweepStore.merge`)."""
    SweepStore(sweep_root).merge(family, point, n)
    return point.key


@task(name="reference-ap", task_run_name="{family}-references", **sweep_cache.REFERENCES)
def reference_levels(cfg: Config, dataset_root: Path, sweep_root: Path, family: str,
                     models: FamilyModels, tracking_uri: str | None = None) -> pd.DataFrame:
    """The family's per-object reference APs (`gnp.evaluation.reference`), kept in the sweep
    folder so that a rerun reuses them."""
    import torch

    from gnp.evaluation import runner
    from gnp.evaluation.reference import reference_ap

    store = SweepStore(sweep_root)
    name = references_name(family)
    if (kept := store.read_table(name)) is not None:
        return kept
    torch.set_num_threads(1)
    gnp, observation = registry.load_pair(models, tracking_uri)
    tests = runner.prepare(dataset_root, gnp, observation, cfg.evaluation.max_objects, (family,))
    table = reference_ap(observation, tests, family)
    store.write_table(name, table)
    return table


@task(name="fig10-demo", **sweep_cache.DEMO)
def demo_table(cfg: Config, sweep_root: Path, models: FamilyModels,
               tracking_uri: str | None = None) -> pd.DataFrame:
    """The Fig. 10 table (`gnp.evaluation.demo`) of the Boxes GNP, simulated once per sweep and
    kept as `fig10_demo.csv`."""
    from gnp.evaluation.demo import run_demo

    store = SweepStore(sweep_root)
    if (kept := store.read_table(DEMO_FILE)) is not None:
        return kept
    gnp, observation = registry.load_pair(models, tracking_uri)
    table = run_demo(cfg, gnp, observation, n_pool=cfg.evaluation.demo_pool, seed=cfg.seed)
    store.write_table(DEMO_FILE, table)
    return table


@task(name="bench-front", **sweep_cache.BENCH)
def bench_front(cfg: Config, dataset_root: Path, sweep_root: Path, models: dict[str, FamilyModels],
                tracking_uri: str | None = None) -> dict[str, dict]:
    """CPU time of each belief of the front, per family (`gnp.bench.inference.run_on_sweep`, one
    thread), kept as `bench.json` so that a rerun reuses it. Run it when nothing else of the
    sweep runs."""
    from gnp.bench.inference import run_on_sweep

    path = Path(sweep_root) / BENCH_FILE
    if path.is_file():
        return json.loads(path.read_text())
    result = {}
    for family, fm in models.items():
        gnp, observation = registry.load_pair(fm, tracking_uri)
        result[family] = run_on_sweep(cfg, dataset_root, family, gnp, observation)
    with open_atomic(path) as f:
        json.dump(result, f, indent=1)
    return result


@task(name="sweep-run", **sweep_cache.PARENT)
def parent_run(cfg: Config, sweep_root: Path, sid: str, dataset_root: Path, models: dict[str, FamilyModels],
               tracking_uri: str | None = None) -> str:
    """The sweep's MLflow parent run (`gnp.evaluation.mlflow_runs.parent_run`)."""
    from gnp.evaluation import mlflow_runs

    return mlflow_runs.parent_run(cfg, sweep_root, sid, dataset_root, models, tracking_uri)


@task(name="log-points", cache_policy=NO_CACHE)
def log_points(cfg: Config, sweep_root: Path, parent: str, dataset_root: Path, models: dict[str, FamilyModels],
               metrics: pd.DataFrame, tracking_uri: str | None = None) -> list[str]:
    """The points' `evaluate` runs not logged yet (`gnp.evaluation.mlflow_runs.log_points`)."""
    from gnp.evaluation import mlflow_runs

    return mlflow_runs.log_points(cfg, sweep_root, parent, dataset_root, models, metrics, tracking_uri)


@task(name="sweep-figures", cache_policy=NO_CACHE)
def figures_and_tables(sweep_root: Path, parent: str, metrics: pd.DataFrame, timings: pd.DataFrame,
                       references: pd.DataFrame, parity: pd.DataFrame, front: pd.DataFrame,
                       demo: pd.DataFrame | None, note: str, tracking_uri: str | None = None) -> list[str]:
    """The sweep's figures and tables, logged to its parent run
    (`gnp.analysis.sweep_artifacts.figures_and_tables`)."""
    from gnp.analysis import sweep_artifacts

    return sweep_artifacts.figures_and_tables(sweep_root, parent, metrics, timings, references, parity,
                                              front, demo, note, tracking_uri)


def set_bench_aside(sweep_root: Path) -> Path | None:
    """Move the sweep's `bench.json` to the first free `bench.K.json` (None: there was none), so
    that the sweep times its front again; the earlier timing is kept."""
    path = Path(sweep_root) / BENCH_FILE
    if not path.is_file():
        return None
    k = 1
    while (kept := path.with_suffix(f".{k}.json")).exists():
        k += 1
    return path.rename(kept)


@flow(name="sweep")
def sweep_flow(cfg: Config, dataset_root: Path, models: dict[str, FamilyModels], out: Path | None = None,
               tracking_uri: str | None = None, shards: int | None = None, retime: bool = False) -> dict:
    """Run (or resume) every sweep point, log the runs, time the front's beliefs, write figures
    4–9, the front and the Fig. 10 table.

    `models` maps each family to evaluate to its registered pair (`gnp.models.registry`): as in
    the paper, each family is evaluated with the models trained on it. Each point runs as
    `shards` object shards (default: `runner.workers`), so that the filter replaying the GNP's
    grasps, the slowest point and the last to start, uses every worker; the records do not depend
    on it. `retime` times the front's beliefs again with the code that runs now (the earlier
    `bench.json` set aside as `bench.K.json`) and rewrites the front, figures and tables, also
    for a finished sweep.
    """
    logger = get_run_logger()
    known = [f.name for f in cfg.families]
    unknown = sorted(set(models) - set(known))
    if unknown or not models:
        raise ConfigError(f"sweep: models for families {unknown or '(none)'}; config {cfg.name!r} "
                          f"has {known}")
    families = [fam for fam in known if fam in models]
    sid = sweep_id(cfg, models)
    sweep_root = Path(out) if out is not None else Path("runs") / f"{cfg.name}-sweep-{sid}"
    uri = tracking.tracking_uri(tracking_uri)
    parent = parent_run(cfg, sweep_root, sid, dataset_root, models, uri)
    client = mlflow.MlflowClient(uri)
    done_file = sweep_root / DONE_FILE
    if retime and (kept := set_bench_aside(sweep_root)) is not None:
        logger.info(f"sweep {sid}: timing the front again; the earlier timing kept as {kept}")
    elif done_file.is_file() and client.get_run(parent).info.status == "FINISHED":
        logger.info(f"sweep {sid}: already complete in {sweep_root} (MLflow run {parent})")
        return json.loads(done_file.read_text())
    store = SweepStore(sweep_root)
    todo = [(fam, point) for fam in families for point in points(cfg)]
    pending = [(fam, point) for fam, point in todo if not store.done(fam, point)]
    logger.info(f"sweep {sid}: {len(todo)} points, {len(todo) - len(pending)} already done -> {sweep_root}")
    n = shards or cfg.runner.workers
    if n < 1:
        raise ConfigError(f"sweep: shards must be at least 1, got {n}")
    futures = {}
    for fam, point in pending:
        source = futures.get((fam, REPLAY_SOURCE)) if point.replay else None
        after = [source] if source is not None else []
        parts = [evaluate_point.submit(cfg, dataset_root, sweep_root, fam, point, models[fam], uri,
                                       (k, n) if n > 1 else WHOLE, wait_for=after) for k in range(n)]
        futures[(fam, point)] = parts[0] if n == 1 else merge_point.submit(sweep_root, fam, point, n,
                                                                           wait_for=parts)
    levels = {fam: reference_levels.submit(cfg, dataset_root, sweep_root, fam, models[fam], uri)
              for fam in families if store.read_table(references_name(fam)) is None}
    finished = len(todo) - len(pending)
    for (fam, _), fut in futures.items():
        key = fut.result()
        finished += 1
        logger.info(f"sweep points {finished}/{len(todo)} ({fam} {key})")
    wait(list(levels.values()))
    ev = cfg.evaluation
    demo = None
    if ev.demo and "boxes" in families:
        logger.info(f"sweep {sid}: Fig. 10 demo (two weighted blocks, {ev.demo_pool} grasps each)")
        demo = demo_table(cfg, sweep_root, models["boxes"], uri)
    logger.info(f"sweep {sid}: timing the front's beliefs on one thread -> {sweep_root / BENCH_FILE}")
    bench = bench_front(cfg, dataset_root, sweep_root, {fam: models[fam] for fam in families}, uri)
    results = {(fam, point): store.load(fam, point)[0] for fam, point in todo}
    metrics = metrics_table(results, ev.planners)
    timings = timing_table(results)
    made = log_points(cfg, sweep_root, parent, dataset_root, models, metrics, uri)
    logger.info(f"sweep {sid}: {len(made)} evaluate runs logged under MLflow run {parent}")
    references = pd.concat([levels[fam].result() if fam in levels
                            else store.read_table(references_name(fam)) for fam in families],
                           ignore_index=True)
    logger.info(f"sweep {sid}: figures 4-9, the front and tables -> {sweep_root}")
    parity = parity_table(results, REPLAY_SOURCE, seed=cfg.seed)
    front = front_table(results, bench, REPLAY_SOURCE, ev, seed=cfg.seed)
    figures = figures_and_tables(sweep_root, parent, metrics, timings, references, parity, front, demo,
                                 figure_note(results, ev.steps), uri)
    client.set_terminated(parent)
    summary = {"sweep_root": str(sweep_root), "parent_run_id": parent, "figures": figures,
               "demo": None if demo is None else demo.to_dict("records"),
               "models": {fam: m.label for fam, m in models.items()}}
    with open_atomic(done_file) as f:
        json.dump(summary, f, indent=1)
    logger.info(f"sweep {sid} done: figures in {sweep_root / 'figures'}, MLflow parent run {parent}")
    return summary


def sweep(cfg: Config, dataset_root: Path, models: dict[str, FamilyModels], out: Path | None = None,
          workers: int | None = None, tracking_uri: str | None = None, retime: bool = False) -> dict:
    """Run the sweep flow on the config's runner, with `workers` processes if given."""
    runner_ = task_runner(cfg.runner, workers)
    return sweep_flow.with_options(task_runner=runner_)(cfg, dataset_root, models, out, tracking_uri,
                                                        workers, retime)
