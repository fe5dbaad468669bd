"""An experiment as MLflow holds it, loaded into pandas for figures, notebooks and reports.

Everything comes from the tracking store (a local SQLite file or a remote server): step metrics
are rebuilt from the `evaluate` child runs' metric histories, the timing, parity, front and
Fig. 10 tables are the `sweep` run's artifacts, training curves are the `train` runs' per-epoch metrics, and the
dataset summary is the `dataset` run's metrics (docs/design.md §9 names throughout). Tables carry
the current column names of `gnp.evaluation.names` also for sweeps logged before them. The module
stays whole: every loader is a few lines over the same client and artifact helpers.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import mlflow
import pandas as pd
from mlflow.entities import Run
from mlflow.utils.mlflow_tags import MLFLOW_PARENT_RUN_ID, MLFLOW_RUN_NAME

from gnp.evaluation.front import FRONT_FILE
from gnp.evaluation.names import STEP_METRICS, current_names
from gnp.evaluation.parity import PARITY_FILE
from gnp.tracking import tracking_uri as resolve_uri

TRAIN_METRICS = ("train/loss", "train/bce", "train/kl", "val/bce", "val/accuracy", "val/ap",
                 "val/ap_prior")
NEWEST = ["attributes.start_time DESC"]
PROGRESS_BAR = "MLFLOW_ENABLE_ARTIFACTS_PROGRESS_BAR"


class AnalysisError(ValueError):
    """An experiment or sweep that is not in the tracking store (the message names it)."""


@dataclass(frozen=True)
class Sweep:
    """One `sweep` run: its step metrics, timing and Fig. 10 tables, and its `evaluate` runs."""

    experiment: str
    run: Run
    metrics: pd.DataFrame
    """One row per (family, point, planner, step), the columns `gnp.analysis.figures` reads."""
    timings: pd.DataFrame
    demo: pd.DataFrame | None
    points: pd.DataFrame
    """One row per `evaluate` run: run_id, run_name and its params (current names added)."""
    n_objects: int | None
    """Test objects per family (from one point's per-object records), None if unknown."""
    references: pd.DataFrame | None = None
    """Per-object reference APs (`gnp.evaluation.reference`), None for sweeps without them."""
    parity: pd.DataFrame | None = None
    """The GNP's paired gap to each replaying filter (`gnp.evaluation.parity`), None for sweeps
    without one."""
    front: pd.DataFrame | None = None
    """Each belief's cost against its AP (`gnp.evaluation.front`), None for sweeps without it."""

    @property
    def run_id(self) -> str:
        return self.run.info.run_id

    @property
    def sweep_id(self) -> str:
        return self.run.data.tags.get("gnp.sweep_id", self.run_id)

    @property
    def note(self) -> str:
        """What the figures average over, for their subtitles."""
        steps = self.run.data.params.get("steps", ",".join(map(str, sorted(self.metrics["step"].unique()))))
        objects = f"{self.n_objects} test objects per family; " if self.n_objects else ""
        return f"{objects}scored at steps {steps}"


def labels(a: Sweep, b: Sweep) -> tuple[str, str]:
    """Legend names of two sweeps: their experiments, with sweep ids when those are the same."""
    if a.experiment != b.experiment:
        return a.experiment, b.experiment
    return f"{a.experiment} {a.sweep_id[:8]}", f"{b.experiment} {b.sweep_id[:8]}"


@dataclass(frozen=True)
class Experiment:
    """The runs of one experiment (one config) that a report or notebook shows."""

    name: str
    experiment_id: str
    tracking_uri: str
    sweep: Sweep
    train_runs: list[Run]
    history: pd.DataFrame
    """Per-epoch training metrics: run_id, family, kind, metric, epoch, step, value."""
    dataset_run: Run | None

    @property
    def config(self) -> dict[str, str]:
        """The flattened config the models were trained with (else the dataset's, else the sweep's).

        Lightning's own copies of the model and train sections (`model_config/…`) are left out.
        """
        for run in (*self.train_runs, self.dataset_run, self.sweep.run):
            if run is not None and run.data.params:
                return {k: v for k, v in sorted(run.data.params.items()) if "/" not in k}
        return {}


def client(tracking_uri: str | None = None) -> mlflow.MlflowClient:
    """A client of `tracking_uri` (default: `MLFLOW_TRACKING_URI`, else `sqlite:///mlflow.db`)."""
    return mlflow.MlflowClient(tracking_uri=resolve_uri(tracking_uri))


def experiment_id(c: mlflow.MlflowClient, name: str) -> str:
    """The id of experiment `name`; AnalysisError listing the known experiments otherwise."""
    found = c.get_experiment_by_name(name)
    if found is None:
        known = sorted(e.name for e in c.search_experiments() if e.name != "Default")
        raise AnalysisError(f"experiment {name!r} not found in {c.tracking_uri} "
                            f"(experiments there: {', '.join(map(repr, known)) or 'none'})")
    return found.experiment_id


def stage_runs(c: mlflow.MlflowClient, exp_id: str, stage: str, extra: str = "") -> list[Run]:
    """Runs of one `gnp.stage`, newest first."""
    where = f"tags.`gnp.stage` = '{stage}'" + (f" and {extra}" if extra else "")
    return list(c.search_runs([exp_id], where, max_results=10_000, order_by=NEWEST))


def sweep_runs(name: str, tracking_uri: str | None = None) -> pd.DataFrame:
    """The sweeps of an experiment, newest first: run_id, sweep_id, status, start time."""
    c = client(tracking_uri)
    runs = stage_runs(c, experiment_id(c, name), "sweep")
    return pd.DataFrame([{"run_id": r.info.run_id, "sweep_id": r.data.tags.get("gnp.sweep_id"),
                          "status": r.info.status,
                          "start": pd.Timestamp(r.info.start_time, unit="ms")} for r in runs],
                        columns=["run_id", "sweep_id", "status", "start"])


def _pick_sweep(c: mlflow.MlflowClient, exp_id: str, name: str, sweep: str | None) -> Run:
    runs = stage_runs(c, exp_id, "sweep")
    if sweep is not None:
        runs = [r for r in runs if sweep in (r.info.run_id, r.data.tags.get("gnp.sweep_id"))]
        if not runs:
            raise AnalysisError(f"experiment {name!r} has no sweep run with id {sweep!r}")
        return runs[0]
    if not runs:
        raise AnalysisError(f"experiment {name!r} has no sweep run (stage 'sweep'): run "
                            f"`gnp sweep CONFIG` or `gnp pipeline CONFIG` first")
    finished = [r for r in runs if r.info.status == "FINISHED"]
    return (finished or runs)[0]


@contextmanager
def _download(c: mlflow.MlflowClient, run_id: str, path: str) -> Iterator[Path]:
    """One artifact in a temporary folder, without MLflow's progress bar on stderr."""
    previous = os.environ.get(PROGRESS_BAR)
    os.environ[PROGRESS_BAR] = "false"
    try:
        with tempfile.TemporaryDirectory() as tmp:
            yield Path(c.download_artifacts(run_id, path, tmp))
    finally:
        if previous is None:
            del os.environ[PROGRESS_BAR]
        else:
            os.environ[PROGRESS_BAR] = previous


def _artifact_csv(c: mlflow.MlflowClient, run_id: str, path: str) -> pd.DataFrame | None:
    if path not in {a.path for a in c.list_artifacts(run_id)}:
        return None
    with _download(c, run_id, path) as local:
        return pd.read_csv(local)


def _n_objects(c: mlflow.MlflowClient, run_id: str) -> int | None:
    files = [a.path for a in c.list_artifacts(run_id, "per_object")]
    if not files:
        return None
    with _download(c, run_id, files[0]) as local:
        return int(pd.read_parquet(local)["object_id"].nunique())


def step_metrics(c: mlflow.MlflowClient, runs: list[Run]) -> pd.DataFrame:
    """The step-metric table of `evaluate` runs, rebuilt from their metric histories (their params
    under the current names, `current_names`, whichever names they were logged under)."""
    params = current_names(pd.DataFrame([r.data.params for r in runs], index=range(len(runs))))
    rows: dict[tuple[str, int], dict] = {}
    for run, (_, p) in zip(runs, params.iterrows(), strict=True):
        point = {"family": p["family"], "key": _present(p, "point", run.data.tags.get(MLFLOW_RUN_NAME, "")),
                 "planner": p["planner"], "belief": p["belief"], "strategy": p["strategy"],
                 "n_particles": int(p["n_particles"]), "pf_algorithm": _present(p, "pf_algorithm", ""),
                 "replay": p.get("replay") == "True"}
        for name in STEP_METRICS:
            if name not in run.data.metrics:
                continue
            for m in c.get_metric_history(run.info.run_id, name):
                rows.setdefault((run.info.run_id, m.step), {"step": m.step, **point})[name] = m.value
    columns = ["step", "family", "key", "planner", "belief", "strategy", "n_particles", "pf_algorithm",
               "replay", *STEP_METRICS]
    table = pd.DataFrame(list(rows.values()), columns=columns)
    return table.sort_values(["family", "key", "planner", "step"], ignore_index=True)


def _present(params: pd.Series, name: str, default: str) -> str:
    """Param `name` of one run, or `default` where the run did not log it."""
    value = params.get(name)
    return default if value is None or pd.isna(value) else value


def load_sweep(name: str, tracking_uri: str | None = None, sweep: str | None = None) -> Sweep:
    """A sweep of experiment `name` (default: the newest finished one; or by sweep or run id), its
    params and tables under the current names (`current_names`)."""
    c = client(tracking_uri)
    exp_id = experiment_id(c, name)
    run = _pick_sweep(c, exp_id, name, sweep)
    children = stage_runs(c, exp_id, "evaluate", f"tags.`{MLFLOW_PARENT_RUN_ID}` = '{run.info.run_id}'")
    if not children:
        raise AnalysisError(f"experiment {name!r}: sweep run {run.info.run_id} has no evaluate runs yet")
    points = pd.DataFrame([{"run_id": r.info.run_id, "run_name": r.data.tags.get(MLFLOW_RUN_NAME, ""),
                            **r.data.params} for r in children]).sort_values("run_name", ignore_index=True)
    timings = _artifact_csv(c, run.info.run_id, "timings.csv")
    if timings is None:
        timings = pd.DataFrame(columns=["family", "key", "belief", "n_particles", "pf_algorithm", "updates",
                                        "update_wall_mean", "update_wall_std", "update_cpu_mean",
                                        "update_cpu_std"])
    return Sweep(experiment=name, run=run, metrics=step_metrics(c, children), timings=current_names(timings),
                 points=current_names(points),
                 demo=_artifact_csv(c, run.info.run_id, "fig10_demo.csv"),
                 n_objects=_n_objects(c, children[0].info.run_id),
                 references=_artifact_csv(c, run.info.run_id, "references.csv"),
                 parity=_artifact_csv(c, run.info.run_id, PARITY_FILE),
                 front=_artifact_csv(c, run.info.run_id, FRONT_FILE))


def training_history(c: mlflow.MlflowClient, runs: list[Run]) -> pd.DataFrame:
    """Per-epoch metrics of `train` runs (Lightning logs epoch metrics at the global step)."""
    rows = []
    for run in runs:
        rid = run.info.run_id
        epoch_at = {m.step: int(m.value) for m in c.get_metric_history(rid, "epoch")}
        for name in TRAIN_METRICS:
            if name not in run.data.metrics:
                continue
            for i, m in enumerate(c.get_metric_history(rid, name)):
                rows.append({"run_id": rid, "family": run.data.tags.get("gnp.family", ""),
                             "kind": run.data.tags.get("gnp.kind", ""), "metric": name,
                             "epoch": epoch_at.get(m.step, i), "step": m.step, "value": m.value})
    return pd.DataFrame(rows, columns=["run_id", "family", "kind", "metric", "epoch", "step", "value"])


def _train_runs(c: mlflow.MlflowClient, exp_id: str, config_hash: str | None) -> list[Run]:
    """The newest `train` run per (family, kind), preferring those of the sweep's config."""
    runs = stage_runs(c, exp_id, "train")
    same = [r for r in runs if r.data.tags.get("gnp.config_hash") == config_hash]
    newest: dict[tuple[str, str], Run] = {}
    for run in same or runs:
        newest.setdefault((run.data.tags.get("gnp.family", ""), run.data.tags.get("gnp.kind", "")), run)
    return [newest[k] for k in sorted(newest)]


def _dataset_run(c: mlflow.MlflowClient, exp_id: str, train_runs: list[Run]) -> Run | None:
    for run in train_runs:
        if (rid := run.data.tags.get("gnp.dataset_run_id")) is not None:
            return c.get_run(rid)
    runs = stage_runs(c, exp_id, "dataset")
    return runs[0] if runs else None


def load_experiment(name: str, tracking_uri: str | None = None, sweep: str | None = None) -> Experiment:
    """The sweep (newest finished, or `sweep`), training runs and dataset run of experiment `name`."""
    c = client(tracking_uri)
    exp_id = experiment_id(c, name)
    s = load_sweep(name, tracking_uri, sweep)
    train = _train_runs(c, exp_id, s.run.data.tags.get("gnp.config_hash"))
    return Experiment(name=name, experiment_id=exp_id, tracking_uri=resolve_uri(tracking_uri), sweep=s,
                      train_runs=train, history=training_history(c, train),
                      dataset_run=_dataset_run(c, exp_id, train))


def dataset_summary(run: Run | None) -> pd.DataFrame:
    """Objects, grasps and stable fraction per dataset split (`FAMILY.SPLIT.*` metrics), and in all."""
    if run is None:
        return pd.DataFrame(columns=["split", "objects", "grasps", "stable_fraction"])
    m = run.data.metrics
    splits = sorted({k.rsplit(".", 1)[0] for k in m if k.count(".") >= 1 and k.endswith(".objects")})
    rows = [{"split": s, "objects": m.get(f"{s}.objects"), "grasps": m.get(f"{s}.grasps"),
             "stable_fraction": m.get(f"{s}.stable_fraction")} for s in splits]
    rows.append({"split": "all", "objects": m.get("objects"), "grasps": m.get("grasps"),
                 "stable_fraction": m.get("stable_fraction")})
    table = pd.DataFrame(rows)
    return table.astype({"objects": "Int64", "grasps": "Int64"})
