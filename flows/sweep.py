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
the Fig. 10 demo, the figures and the MLflow logging are tasks too, each reusing what the sweep
folder already holds; a finished sweep (`sweep.json`) is returned as it is.
"""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

import mlflow
import pandas as pd
import torch
from filelock import FileLock
from mlflow.entities import Metric, Param
from mlflow.utils.mlflow_tags import MLFLOW_PARENT_RUN_ID, MLFLOW_RUN_NAME
from prefect import flow, get_run_logger, task
from prefect.cache_policies import NO_CACHE
from prefect.futures import wait

from gnp import tracking
from gnp.analysis.figures import save_all
from gnp.atomic import open_atomic
from gnp.config import Config, ConfigError
from gnp.evaluation import runner
from gnp.evaluation.demo import run_demo
from gnp.evaluation.reference import reference_ap
from gnp.evaluation.reference import summary as reference_summary
from gnp.evaluation.sweep import (
    REPLAY_SOURCE,
    SweepStore,
    metrics_table,
    point_params,
    points,
    timing_table,
)
from gnp.models import registry
from gnp.models.registry import FamilyModels
from gnp.runtime import task_runner

STEP_METRICS = ("ap_median", "ap_q25", "ap_q75", "success_f20", "success_f15", "success_f10",
                "minforce_success", "minforce_regret")
DONE_FILE = "sweep.json"
"""Written when a sweep has finished: a rerun returns it and does nothing else."""
PARENT_FILE = "parent_run_id"


@task(name="evaluate-point", task_run_name="{family}-{method.key}", retries=1, cache_policy=NO_CACHE)
def evaluate_point(cfg: Config, dataset_root: Path, sweep_root: Path, family: str, method: runner.Method,
                   models: FamilyModels, tracking_uri: str | None = None) -> str:
    """Evaluate one point on the family's test objects and save its records and the time it
    ran (unless done); returns the point's key."""
    store = SweepStore(sweep_root)
    if store.done(family, method):
        return method.key
    torch.set_num_threads(1)
    start = time.time()
    gnp, observation = registry.load_pair(models, tracking_uri)
    ev = cfg.evaluation
    tests = runner.prepare(dataset_root, gnp, observation, ev.max_objects, (family,))
    replays = store.load(family, REPLAY_SOURCE)[1] if method.replay else None
    records, acquired = runner.run(method, tests, gnp, observation, set(ev.steps), ev.n_steps,
                                   ev.pool_size, cfg.seed, replays)
    store.save_times(family, method, start, time.time())
    store.save(family, method, records, acquired)
    return method.key


def _references_file(family: str) -> str:
    return f"references-{family}.csv"


@task(name="reference-ap", task_run_name="{family}-references", cache_policy=NO_CACHE)
def reference_levels(cfg: Config, dataset_root: Path, sweep_root: Path, family: str,
                     models: FamilyModels, tracking_uri: str | None = None) -> pd.DataFrame:
    """The family's per-object reference APs (`gnp.evaluation.reference`), kept in the sweep
    folder so that a rerun reuses them."""
    store = SweepStore(sweep_root)
    name = _references_file(family)
    if (sweep_root / name).exists():
        return pd.read_csv(sweep_root / name)
    torch.set_num_threads(1)
    gnp, observation = registry.load_pair(models, tracking_uri)
    tests = runner.prepare(dataset_root, gnp, observation, cfg.evaluation.max_objects, (family,))
    table = reference_ap(observation, tests, family)
    store.write_table(name, table)
    return table


@task(name="fig10-demo", cache_policy=NO_CACHE)
def demo_table(cfg: Config, sweep_root: Path, models: FamilyModels,
               tracking_uri: str | None = None) -> pd.DataFrame:
    """The Fig. 10 table (`gnp.evaluation.demo`) of the Boxes GNP, simulated once per sweep and
    kept as `fig10_demo.csv`."""
    path = Path(sweep_root) / "fig10_demo.csv"
    if path.is_file():
        return pd.read_csv(path)
    gnp, _ = registry.load_pair(models, tracking_uri)
    table = run_demo(cfg, gnp, n_pool=cfg.evaluation.demo_pool, seed=cfg.seed)
    SweepStore(sweep_root).write_table(path.name, table)
    return table


def sweep_id(cfg: Config, models: dict[str, FamilyModels]) -> str:
    """Identity of a sweep: the config and the exact model weights of every family (as the
    bundle files' digests where every family has one, so that older sweeps keep their IDs)."""
    legacy = all(m.bundle_sha256 for m in models.values())
    weights = ",".join(f"{fam}={m.bundle_sha256 if legacy else m.digest}" for fam, m in sorted(models.items()))
    return hashlib.sha256(f"{cfg.hash()}:{weights}".encode()).hexdigest()[:16]


@task(name="sweep-run", cache_policy=NO_CACHE)
def parent_run(cfg: Config, sweep_root: Path, sid: str, dataset_root: Path,
               models: dict[str, FamilyModels], tracking_uri: str | None = None) -> str:
    """The sweep's parent run: found by its `gnp.sweep_id`, else created with the config's
    params, the models it evaluates (tags `gnp.models.FAMILY` and model inputs) and the dataset
    input. Found-or-created under a lock in the sweep folder, so that two sweeps started
    together with the same ID make one parent run."""
    client = mlflow.MlflowClient(tracking.tracking_uri(tracking_uri))
    experiment_id = tracking.experiment_id(client, cfg.name)
    Path(sweep_root).mkdir(parents=True, exist_ok=True)
    with FileLock(Path(sweep_root) / ".parent.lock"):
        found = client.search_runs([experiment_id], f"tags.`gnp.sweep_id` = '{sid}' and "
                                   "tags.`gnp.stage` = 'sweep'", order_by=["attributes.start_time ASC"])
        if found:
            return found[0].info.run_id
        tags = {"gnp.stage": "sweep", "gnp.sweep_id": sid, MLFLOW_RUN_NAME: f"sweep-{sid}",
                **tracking.lineage_tags(cfg)}
        tags |= {f"gnp.models.{fam}": m.label for fam, m in models.items()}
        run = client.create_run(experiment_id, tags=tags)
        run_id = run.info.run_id
        ev = cfg.evaluation
        client.log_batch(run_id, params=[Param(k, v) for k, v in {
            "seed": str(cfg.seed), "n_steps": str(ev.n_steps), "steps": ",".join(map(str, ev.steps)),
            "max_objects": str(ev.max_objects), "pool_size": str(ev.pool_size)}.items()])
        tracking.log_dataset(client, run_id, dataset_root, "evaluation")
        tracking.log_models(client, run_id, [i for m in models.values()
                                             for i in (m.gnp_model_id, m.observation_model_id)])
        with open_atomic(Path(sweep_root) / PARENT_FILE) as f:
            f.write(run_id)
        return run_id


def _ms(seconds: float) -> int:
    return int(round(seconds * 1000))


@task(name="log-points", cache_policy=NO_CACHE)
def log_points(cfg: Config, sweep_root: Path, parent: str, dataset_root: Path,
               models: dict[str, FamilyModels], metrics: pd.DataFrame,
               tracking_uri: str | None = None) -> list[str]:
    """One `evaluate` child run of `parent` per point and planner not logged yet: params, step
    metrics, per-object records, the dataset and the evaluated model version as inputs, and the
    start and end of the point's evaluation. Returns the ids of the runs it made."""
    client = mlflow.MlflowClient(tracking.tracking_uri(tracking_uri))
    experiment_id = client.get_run(parent).info.experiment_id
    store = SweepStore(sweep_root)
    logged = {r.data.tags.get("gnp.point_run") for r in client.search_runs(
        [experiment_id], f"tags.`{MLFLOW_PARENT_RUN_ID}` = '{parent}'", max_results=10_000)}
    made = []
    for family in models:
        fm = models[family]
        for method in points(cfg):
            times = store.times(family, method)
            for planner in cfg.evaluation.planners:
                name = f"{family}-{method.key}-{planner}"
                if name in logged:
                    continue
                model = fm.gnp if method.method == "gnp" else fm.observation
                tags = {MLFLOW_PARENT_RUN_ID: parent, "gnp.stage": "evaluate", "gnp.point_run": name,
                        MLFLOW_RUN_NAME: name, "gnp.model": model, "gnp.gnp_model": fm.gnp,
                        "gnp.observation_model": fm.observation, **tracking.lineage_tags(cfg)}
                run = client.create_run(experiment_id, start_time=None if times is None else _ms(times[0]),
                                        tags=tags)
                run_id = run.info.run_id
                rows = metrics[(metrics["family"] == family) & (metrics["key"] == method.key)
                               & (metrics["planner"] == planner)]
                batch = [Metric(m, float(r[m]), 0 if times is None else _ms(times[1]), int(r["step"]))
                         for _, r in rows.iterrows() for m in STEP_METRICS if pd.notna(r[m])]
                params = [Param(k, v) for k, v in point_params(family, method, planner).items()]
                for i in range(0, max(len(batch), 1), 900):
                    client.log_batch(run_id, metrics=batch[i:i + 900], params=params if i == 0 else [])
                tracking.log_dataset(client, run_id, dataset_root, "evaluation")
                tracking.log_models(client, run_id, [fm.gnp_model_id if method.method == "gnp"
                                                     else fm.observation_model_id])
                client.log_artifact(run_id, str(store.path(family, method)), "per_object")
                client.set_terminated(run_id, end_time=None if times is None else _ms(times[1]))
                made.append(run_id)
    return made


@task(name="sweep-figures", cache_policy=NO_CACHE)
def figures_and_tables(sweep_root: Path, parent: str, metrics: pd.DataFrame, timings: pd.DataFrame,
                       references: pd.DataFrame, demo: pd.DataFrame | None, note: str,
                       tracking_uri: str | None = None) -> list[str]:
    """Figures 4–9 and the sweep's tables, written to the sweep folder and logged to `parent`
    (with the reference levels as metrics); returns the figures' paths."""
    client = mlflow.MlflowClient(tracking.tracking_uri(tracking_uri))
    store = SweepStore(sweep_root)
    client.log_batch(parent, metrics=[Metric(f"reference.{k}", v, 0, 0)
                                      for k, v in reference_summary(references).items()])
    client.log_artifact(parent, str(store.write_table("references.csv", references)))
    figures = save_all(metrics, timings, Path(sweep_root) / "figures", note, references)
    for path in figures:
        client.log_artifact(parent, str(path), "figures")
    client.log_artifact(parent, str(store.write_table("step_metrics.csv", metrics)))
    client.log_artifact(parent, str(store.write_table("timings.csv", timings)))
    if demo is not None:
        client.log_artifact(parent, str(Path(sweep_root) / "fig10_demo.csv"))
    return [str(p) for p in figures]


@flow(name="sweep")
def sweep_flow(cfg: Config, dataset_root: Path, models: dict[str, FamilyModels], out: Path | None = None,
               tracking_uri: str | None = None) -> dict:
    """Run (or resume) every sweep point, log the runs, write figures 4–9 and the Fig. 10 table.

    `models` maps each family to evaluate to its registered pair (`gnp.models.registry`): as in
    the paper, each family is evaluated with the models trained on it.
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
    if done_file.is_file() and client.get_run(parent).info.status == "FINISHED":
        logger.info(f"sweep {sid}: already complete in {sweep_root} (MLflow run {parent})")
        return json.loads(done_file.read_text())
    store = SweepStore(sweep_root)
    todo = [(fam, m) for fam in families for m in points(cfg)]
    pending = [(fam, m) for fam, m in todo if not store.done(fam, m)]
    logger.info(f"sweep {sid}: {len(todo)} points, {len(todo) - len(pending)} already done -> {sweep_root}")
    futures = {}
    for fam, method in pending:
        source = futures.get((fam, REPLAY_SOURCE)) if method.replay else None
        futures[(fam, method)] = evaluate_point.submit(cfg, dataset_root, sweep_root, fam, method,
                                                       models[fam], uri,
                                                       wait_for=[source] if source is not None else [])
    levels = {fam: reference_levels.submit(cfg, dataset_root, sweep_root, fam, models[fam], uri)
              for fam in families if not (sweep_root / _references_file(fam)).exists()}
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
    results = {(fam, m): store.load(fam, m)[0] for fam, m in todo}
    metrics = metrics_table(results, ev.planners)
    timings = timing_table(results)
    made = log_points(cfg, sweep_root, parent, dataset_root, models, metrics, uri)
    logger.info(f"sweep {sid}: {len(made)} evaluate runs logged under MLflow run {parent}")
    references = pd.concat([levels[fam].result() if fam in levels
                            else pd.read_csv(sweep_root / _references_file(fam)) for fam in families],
                           ignore_index=True)
    note = (f"{results[todo[0]]['object_id'].nunique()} test objects per family; "
            f"scored at steps {','.join(map(str, ev.steps))}")
    logger.info(f"sweep {sid}: figures 4-9 and tables -> {sweep_root}")
    figures = figures_and_tables(sweep_root, parent, metrics, timings, references, demo, note, uri)
    client.set_terminated(parent)
    summary = {"sweep_root": str(sweep_root), "parent_run_id": parent, "figures": figures,
               "demo": None if demo is None else demo.to_dict("records"),
               "models": {fam: m.label for fam, m in models.items()}}
    with open_atomic(done_file) as f:
        json.dump(summary, f, indent=1)
    logger.info(f"sweep {sid} done: figures in {sweep_root / 'figures'}, MLflow parent run {parent}")
    return summary


def sweep(cfg: Config, dataset_root: Path, models: dict[str, FamilyModels], out: Path | None = None,
          workers: int | None = None, tracking_uri: str | None = None) -> dict:
    """Run the sweep flow on the config's runner, with `workers` processes if given."""
    runner_ = task_runner(cfg.runner, workers)
    return sweep_flow.with_options(task_runner=runner_)(cfg, dataset_root, models, out, tracking_uri)
