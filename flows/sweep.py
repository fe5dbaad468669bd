"""Flow: the sweep — every point of the config on the test objects, tracked and plotted.

Points run as Prefect tasks on the config's task runner (a process pool or a Dask cluster); each
writes its per-object records to the sweep folder, so a rerun skips finished points. MLflow gets
one parent run (stage `sweep`, figures and tables as artifacts), made before any point runs so
that a tracking store that cannot be used fails the sweep at once, and one child run per point
and planner (stage `evaluate`, SPEC §8 params, step metrics, per-object parquet), also skipped on
a rerun when already logged. Tables in the sweep folder are written atomically.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import mlflow
import pandas as pd
import torch
from mlflow.entities import Metric
from mlflow.utils.mlflow_tags import MLFLOW_PARENT_RUN_ID, MLFLOW_RUN_NAME
from prefect import flow, get_run_logger, task
from prefect.futures import wait

from gnp.analysis.figures import save_all
from gnp.config import Config
from gnp.data.store import sha256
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
from gnp.models.bundle import load_bundle
from gnp.runtime import task_runner
from gnp.tracking import experiment_id as get_experiment_id
from gnp.tracking import tracking_uri as resolve_uri

STEP_METRICS = ("ap_median", "ap_q25", "ap_q75", "success_f20", "success_f15", "success_f10",
                "minforce_success", "minforce_regret")


@task(name="evaluate-point", task_run_name="{family}-{method.key}", retries=1)
def evaluate_point(cfg: Config, dataset_root: Path, sweep_root: Path, family: str, method: runner.Method,
                   models: Path, depends_on: object = None) -> str:
    """Evaluate one point on the family's test objects and save its records (unless done)."""
    store = SweepStore(sweep_root)
    if store.done(family, method):
        return method.key
    torch.set_num_threads(1)
    gnp, observation = load_bundle(models)
    ev = cfg.evaluation
    tests = runner.prepare(dataset_root, gnp, observation, ev.max_objects, (family,))
    replays = store.load(family, REPLAY_SOURCE)[1] if method.replay else None
    records, acquired = runner.run(method, tests, gnp, observation, set(ev.steps), ev.n_steps,
                                   ev.pool_size, cfg.seed, replays)
    store.save(family, method, records, acquired)
    return method.key


@task(name="reference-ap", task_run_name="{family}-references")
def reference_levels(cfg: Config, dataset_root: Path, sweep_root: Path, family: str,
                     models: Path) -> pd.DataFrame:
    """The family's per-object reference APs (`gnp.evaluation.reference`), kept in the sweep
    folder so that a rerun reuses them."""
    store = SweepStore(sweep_root)
    name = f"references-{family}.csv"
    if (sweep_root / name).exists():
        return pd.read_csv(sweep_root / name)
    torch.set_num_threads(1)
    gnp, observation = load_bundle(models)
    tests = runner.prepare(dataset_root, gnp, observation, cfg.evaluation.max_objects, (family,))
    table = reference_ap(observation, tests, family)
    store.write_table(name, table)
    return table


def sweep_id(cfg: Config, models: dict[str, Path]) -> str:
    """Identity of a sweep: the config and the exact model weights of every family."""
    weights = ",".join(f"{fam}={sha256(Path(path))}" for fam, path in sorted(models.items()))
    return hashlib.sha256(f"{cfg.hash()}:{weights}".encode()).hexdigest()[:16]


def _parent_run(client: mlflow.MlflowClient, experiment_id: str, cfg: Config, sid: str) -> str:
    found = client.search_runs([experiment_id], f"tags.`gnp.sweep_id` = '{sid}' and tags.`gnp.stage` = 'sweep'")
    if found:
        return found[0].info.run_id
    run = client.create_run(experiment_id, tags={"gnp.stage": "sweep", "gnp.sweep_id": sid,
                                                 "gnp.config_hash": cfg.hash(), MLFLOW_RUN_NAME: f"sweep-{sid}"})
    client.log_batch(run.info.run_id, params=[
        mlflow.entities.Param(k, v) for k, v in
        {"seed": str(cfg.seed), "n_steps": str(cfg.evaluation.n_steps),
         "steps": ",".join(map(str, cfg.evaluation.steps)),
         "max_objects": str(cfg.evaluation.max_objects), "pool_size": str(cfg.evaluation.pool_size)}.items()])
    return run.info.run_id


def _log_point(client: mlflow.MlflowClient, experiment_id: str, parent: str, cfg: Config, family: str,
               method: runner.Method, records_path: Path, metrics: pd.DataFrame) -> None:
    for planner in cfg.evaluation.planners:
        name = f"{family}-{method.key}-{planner}"
        existing = client.search_runs([experiment_id], f"tags.`{MLFLOW_PARENT_RUN_ID}` = '{parent}' "
                                                       f"and tags.`gnp.point_run` = '{name}'")
        if existing:
            continue
        run = client.create_run(experiment_id, tags={MLFLOW_PARENT_RUN_ID: parent, "gnp.stage": "evaluate",
                                                     "gnp.point_run": name, MLFLOW_RUN_NAME: name})
        rows = metrics[(metrics["family"] == family) & (metrics["key"] == method.key)
                       & (metrics["planner"] == planner)]
        batch = [Metric(m, float(r[m]), 0, int(r["step"])) for _, r in rows.iterrows()
                 for m in STEP_METRICS if pd.notna(r[m])]
        params = [mlflow.entities.Param(k, v) for k, v in point_params(family, method, planner).items()]
        for i in range(0, max(len(batch), 1), 900):
            client.log_batch(run.info.run_id, metrics=batch[i:i + 900], params=params if i == 0 else [])
        client.log_artifact(run.info.run_id, str(records_path), "per_object")
        client.set_terminated(run.info.run_id)


@flow(name="sweep")
def sweep_flow(cfg: Config, dataset_root: Path, models: dict[str, Path], out: Path | None = None,
               tracking_uri: str | None = None) -> dict:
    """Run (or resume) every sweep point, log the runs, write figures 4–9 and the Fig. 10 table.

    `models` maps each family to its trained bundle (`gnp.models.bundle`): as in the paper, each
    family is evaluated with the models trained on it.
    """
    logger = get_run_logger()
    sid = sweep_id(cfg, models)
    sweep_root = Path(out) if out is not None else Path("runs") / f"{cfg.name}-sweep-{sid}"
    store = SweepStore(sweep_root)
    families = [f.name for f in cfg.families]
    todo = [(fam, m) for fam in families for m in points(cfg)]
    logger.info(f"sweep {sid}: {len(todo)} points ({sum(store.done(f, m) for f, m in todo)} already done) -> {sweep_root}")
    missing = [fam for fam in families if fam not in models]
    if missing:
        raise ValueError(f"sweep: no trained models for families {missing}")
    mlflow.set_tracking_uri(resolve_uri(tracking_uri))
    client = mlflow.MlflowClient()
    experiment_id = get_experiment_id(client, cfg.name)
    parent = _parent_run(client, experiment_id, cfg, sid)
    sources = {fam: evaluate_point.submit(cfg, dataset_root, sweep_root, fam, REPLAY_SOURCE, models[fam])
               for fam in families if REPLAY_SOURCE in points(cfg)}
    levels = [reference_levels.submit(cfg, dataset_root, sweep_root, fam, models[fam]) for fam in families]
    futures = []
    for fam, method in todo:
        if method == REPLAY_SOURCE:
            futures.append(sources[fam])
            continue
        dep = sources.get(fam) if method.replay else None
        futures.append(evaluate_point.submit(cfg, dataset_root, sweep_root, fam, method, models[fam], dep))
    for finished, fut in enumerate(futures, 1):
        key = fut.result()
        logger.info(f"sweep points {finished}/{len(todo)} ({key})")
    wait(futures)
    results = {(fam, m): store.load(fam, m)[0] for fam, m in todo}
    metrics = metrics_table(results, cfg.evaluation.planners)
    timings = timing_table(results)
    for fam, method in todo:
        _log_point(client, experiment_id, parent, cfg, fam, method, store.path(fam, method), metrics)
    ev = cfg.evaluation
    note = (f"{results[todo[0]]['object_id'].nunique()} test objects per family; "
            f"scored at steps {','.join(map(str, ev.steps))}")
    references = pd.concat([f.result() for f in levels], ignore_index=True)
    client.log_batch(parent, metrics=[Metric(f"reference.{k}", v, 0, 0)
                                      for k, v in reference_summary(references).items()])
    client.log_artifact(parent, str(store.write_table("references.csv", references)))
    figures = save_all(metrics, timings, sweep_root / "figures", note, references)
    for path in figures:
        client.log_artifact(parent, str(path), "figures")
    client.log_artifact(parent, str(store.write_table("step_metrics.csv", metrics)))
    client.log_artifact(parent, str(store.write_table("timings.csv", timings)))
    demo = None
    if ev.demo and "boxes" in families:
        gnp, _ = load_bundle(models["boxes"])
        demo = run_demo(cfg, gnp, n_pool=ev.demo_pool, seed=cfg.seed)
        client.log_artifact(parent, str(store.write_table("fig10_demo.csv", demo)))
    client.set_terminated(parent)
    logger.info(f"sweep {sid} done: figures in {sweep_root / 'figures'}, MLflow parent run {parent}")
    return {"sweep_root": str(sweep_root), "parent_run_id": parent, "figures": [str(p) for p in figures],
            "demo": None if demo is None else demo.to_dict("records")}


def sweep(cfg: Config, dataset_root: Path, models: dict[str, Path], out: Path | None = None,
          workers: int | None = None, tracking_uri: str | None = None) -> dict:
    """Run the sweep flow on the config's runner, with `workers` processes if given."""
    runner_ = task_runner(cfg.runner, workers)
    return sweep_flow.with_options(task_runner=runner_)(cfg, dataset_root, models, out, tracking_uri)
