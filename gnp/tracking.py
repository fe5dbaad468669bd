"""MLflow conventions (docs/design.md §9): one experiment per config, runs tagged `gnp.stage`.

The store defaults to a local SQLite file (`sqlite:///mlflow.db`); `MLFLOW_TRACKING_URI` or an
explicit `tracking_uri` selects another store or a tracking server (`mlflow server`).

Several processes may write to one store at once (concurrent sweeps): a new SQLite file gets its
tables under a file lock (MLflow's schema migrations race otherwise and a process fails), and
experiments are created race-free (`experiment_id`).
"""

from __future__ import annotations

import functools
import os
import subprocess
import urllib.error
import urllib.request
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import mlflow
from filelock import FileLock
from mlflow.exceptions import MlflowException

from gnp.config import Config, ConfigError

DEFAULT_TRACKING_URI = "sqlite:///mlflow.db"
_READY: set[str] = set()
"""SQLite files whose tables this process has checked."""


def tracking_uri(uri: str | None = None) -> str:
    """The store to use (argument, `MLFLOW_TRACKING_URI`, or the default), ready for writing."""
    uri = uri or os.environ.get("MLFLOW_TRACKING_URI") or DEFAULT_TRACKING_URI
    _prepare_sqlite(uri)
    return uri


def _prepare_sqlite(uri: str) -> None:
    """Create a SQLite store's tables while holding `<file>.lock`, once per process and file."""
    if not uri.startswith("sqlite:///"):
        return
    path = Path(uri.removeprefix("sqlite:///").split("?", 1)[0]).resolve()
    if str(path) in _READY:
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    with FileLock(f"{path}.lock"):
        mlflow.MlflowClient(uri).search_experiments(max_results=1)
    _READY.add(str(path))


EXPERIMENT_KIND = "mlflow.experimentKind"
MODEL_TRAINING = "custom_model_development"
"""MLflow 3's experiment-kind tag and its value for model training. UIs before the GenAI / Model
training switch open a tagged experiment on its runs table; MLflow 3.18's UI reads its switch
instead (`UI_VIEW`)."""
UI_VIEW = "?workflowType=machine_learning"
"""The query that puts MLflow 3.18's UI in its *Model training* view: without it (or a click on
the switch) a fresh browser opens every experiment on the GenAI "send your first trace" page,
whatever the tag says. Every `mlflow ui` address gnp prints or writes ends with it."""


def ui_address(base_url: str, experiment: str, run_id: str | None = None, tab: str = "") -> str:
    """The `mlflow ui` address of an experiment, or of one of its runs (and a tab of its page),
    in the Model training view; `base_url` "" gives the relative `#/…` link."""
    path = f"#/experiments/{experiment}" + (f"/runs/{run_id}" if run_id else "") + (f"/{tab}" if tab else "")
    return f"{base_url.rstrip('/')}/{path}{UI_VIEW}" if base_url else f"{path}{UI_VIEW}"


def experiment_id(client: mlflow.MlflowClient, name: str) -> str:
    """The id of experiment `name`, created if missing, also when another process creates it
    at the same moment (MLflow's `set_experiment` then leaves the previous one active).
    The experiment is tagged as model training (`EXPERIMENT_KIND`), an existing one too unless
    its kind is set already."""
    found = client.get_experiment_by_name(name)
    if found is None:
        try:
            return client.create_experiment(name, tags={EXPERIMENT_KIND: MODEL_TRAINING})
        except MlflowException as e:
            if e.error_code != "RESOURCE_ALREADY_EXISTS":
                raise
        found = client.get_experiment_by_name(name)
    if EXPERIMENT_KIND not in found.tags:
        client.set_experiment_tag(found.experiment_id, EXPERIMENT_KIND, MODEL_TRAINING)
    return found.experiment_id


class TrackingError(ConfigError):
    """The tracking store cannot be reached: raised before any work starts."""


def check_reachable(uri: str | None = None, timeout: float = 5.0) -> str:
    """The store `uri` resolves to, checked: an HTTP tracking server must answer `/health`
    within `timeout` s (MLflow's client would retry for minutes, after the simulation); a
    SQLite file's folder must be writable. Raises TrackingError otherwise."""
    uri = uri or os.environ.get("MLFLOW_TRACKING_URI") or DEFAULT_TRACKING_URI
    if uri.startswith(("http://", "https://")):
        try:
            with urllib.request.urlopen(f"{uri.rstrip('/')}/health", timeout=timeout) as r:
                r.read()
        except (urllib.error.URLError, OSError) as e:
            raise TrackingError(f"MLflow tracking server {uri} is not reachable ({e}); start it "
                                "or pass another --tracking-uri") from None
    elif uri.startswith("sqlite:///"):
        folder = Path(uri.removeprefix("sqlite:///").split("?", 1)[0]).resolve().parent
        if folder.exists() and not os.access(folder, os.W_OK):
            raise TrackingError(f"MLflow store {uri}: folder {folder} is not writable")
    return tracking_uri(uri)


@functools.cache
def git_commit() -> str | None:
    """The commit of the gnp checkout this code runs from (None outside a git checkout)."""
    try:
        out = subprocess.run(["git", "rev-parse", "HEAD"], cwd=Path(__file__).resolve().parent,
                             capture_output=True, text=True, timeout=10, check=True)
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None


def lineage_tags(cfg: Config) -> dict[str, str]:
    """Tags every gnp run carries: the config hash and the git commit (MLflow's own tag, which
    the UI shows, and `gnp.git_commit`)."""
    tags = {"gnp.config_hash": cfg.hash()}
    if (commit := git_commit()) is not None:
        tags |= {"mlflow.source.git.commit": commit, "gnp.git_commit": commit}
    return tags


@functools.cache
def _dataset(root: str, mtime: float):
    import warnings

    import pandas as pd

    objects = pd.read_parquet(Path(root) / "objects.parquet")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # source-type and integer-schema hints
        return mlflow.data.from_pandas(objects, source=root, name=Path(root).name)


def dataset(root: Path):
    """The MLflow dataset of a dataset folder (its objects table, named after the folder): the
    same entity, with the same digest, in the dataset run and every run that uses it."""
    root = Path(root).resolve()
    return _dataset(str(root), (root / "objects.parquet").stat().st_mtime)


def log_dataset(client: mlflow.MlflowClient, run_id: str, root: Path, context: str) -> None:
    """Log dataset folder `root` as an input of run `run_id` (shown under the run's Inputs)."""
    from mlflow.entities import DatasetInput, InputTag
    from mlflow.utils.mlflow_tags import MLFLOW_DATASET_CONTEXT

    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # the integer-schema hint
        entity = dataset(root)._to_mlflow_entity()
    client.log_inputs(run_id, datasets=[DatasetInput(entity, [InputTag(MLFLOW_DATASET_CONTEXT, context)])])


def log_models(client: mlflow.MlflowClient, run_id: str, model_ids: list[str | None]) -> None:
    """Log MLflow 3 logged models (the registered versions' sources) as inputs of a run."""
    from mlflow.entities import LoggedModelInput

    ids = [m for m in dict.fromkeys(model_ids) if m]
    if ids:
        try:
            client.log_inputs(run_id, models=[LoggedModelInput(m) for m in ids])
        except MlflowException:  # models of another store (MLFLOW_REGISTRY_URI): tags name them
            pass


def flatten(data: dict, prefix: str = "") -> dict[str, str]:
    """Nested config → flat `a.b.c` params (MLflow params are strings of ≤ 6000 chars)."""
    out: dict[str, str] = {}
    for key, value in data.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out |= flatten(value, f"{name}.")
        elif isinstance(value, (list, tuple)) and value and all(isinstance(v, dict) for v in value):
            for i, item in enumerate(value):
                out |= flatten(item, f"{name}.{item.get('name', i)}.")
        else:
            out[name] = str(value)[:6000]
    return out


@contextmanager
def start_run(cfg: Config, stage: str, run_name: str, uri: str | None = None,
              tags: dict[str, str] | None = None, nested: bool = False) -> Iterator[mlflow.ActiveRun]:
    """An MLflow run in the config's experiment, tagged with its stage and config hash."""
    uri = tracking_uri(uri)
    mlflow.set_tracking_uri(uri)
    experiment = experiment_id(mlflow.MlflowClient(uri), cfg.name)
    all_tags = {"gnp.stage": stage} | lineage_tags(cfg) | (tags or {})
    with mlflow.start_run(experiment_id=experiment, run_name=run_name, tags=all_tags,
                          nested=nested) as run:
        yield run
