"""The MLflow model registry as the source of models (docs/design.md §9).

Training registers each new model as a version of `gnp-FAMILY-KIND` (`gnp.models.train_run`),
tagged with its training identity (`gnp.train_key`), config hash, dataset hash, git commit and a
digest of its weights, and points two aliases at it: `@NAME-latest`, the newest of config NAME
(e.g. `models:/gnp-boxes-gnp@smoke-latest`), and `@champion`, set on a model's first version and
then left for a user to move (`MlflowClient().set_registered_model_alias(...)`).

Evaluation, sweeps, `gnp evaluate --model URI`, the report and robots load models by URI:
`models:/gnp-boxes-gnp/3`, `models:/gnp-boxes-gnp@champion` or `models:/gnp-boxes-gnp/latest`.
A GNP comes with the observation model trained beside it (same `gnp.train_key`), which the
particle filters and the reference levels need: `resolve` finds it. Torch is imported where
weights are read or written, so that naming and finding versions (a cached rerun) does without it.
"""

from __future__ import annotations

import hashlib
import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import mlflow
from mlflow.entities.model_registry import ModelVersion
from mlflow.exceptions import MlflowException

from gnp import tracking
from gnp.config import ConfigError

if TYPE_CHECKING:
    from torch import nn

CHAMPION = "champion"
"""The alias a user moves to the version everyone should use; training sets it only once."""
URI = re.compile(r"^models:/(?P<name>[^/@]+)(?:/(?P<version>\d+|latest)|@(?P<alias>[\w\-]+))$")
NAME = re.compile(r"^gnp-(?P<family>.+)-(?P<kind>gnp|observation)$")


def registered_name(family: str, kind: str) -> str:
    """`gnp-FAMILY-KIND`: the registered model whose versions the trainings of `kind` (gnp,
    observation) of a family are."""
    return f"gnp-{family}-{kind}"


def registry_store(tracking_uri: str | None = None) -> str:
    """Where models are registered: `MLFLOW_REGISTRY_URI` (a lab's central registry), else the
    tracking store (argument, `MLFLOW_TRACKING_URI`, or `sqlite:///mlflow.db`)."""
    return os.environ.get("MLFLOW_REGISTRY_URI") or tracking.tracking_uri(tracking_uri)


def latest_alias(config_name: str) -> str:
    """`NAME-latest`: the alias of the newest version trained by config NAME."""
    return re.sub(r"[^\w\-]", "-", config_name) + "-latest"


def weights_digest(model: nn.Module) -> str:
    """sha256 of a module's parameters and buffers (names, dtypes, shapes, values)."""
    import torch

    h = hashlib.sha256()
    for key, value in sorted(model.state_dict().items()):
        t = value.detach().cpu().contiguous()
        h.update(f"{key}:{t.dtype}:{tuple(t.shape)}".encode())
        h.update(t.numpy().tobytes() if t.dtype != torch.bfloat16 else t.float().numpy().tobytes())
    return h.hexdigest()


def version_uri(mv: ModelVersion) -> str:
    return f"models:/{mv.name}/{mv.version}"


def get_version(client: mlflow.MlflowClient, uri: str) -> ModelVersion:
    """The registered version a `models:/NAME/VERSION`, `models:/NAME@ALIAS` or
    `models:/NAME/latest` URI names."""
    m = URI.match(uri)
    if m is None:
        raise ConfigError(f"model URI {uri!r}: expected models:/NAME/VERSION or models:/NAME@ALIAS")
    name = m["name"]
    try:
        if m["alias"]:
            return client.get_model_version_by_alias(name, m["alias"])
        if m["version"] == "latest":
            versions = client.search_model_versions(f"name = '{name}'")
            if not versions:
                raise ConfigError(f"model URI {uri!r}: {name} has no versions")
            return max(versions, key=lambda v: int(v.version))
        return client.get_model_version(name, m["version"])
    except MlflowException as e:
        raise ConfigError(f"model URI {uri!r}: {e.message}") from None


def find_version(client: mlflow.MlflowClient, name: str, run_id: str) -> ModelVersion | None:
    """The newest version of `name` registered from run `run_id`, if any."""
    try:
        versions = client.search_model_versions(f"name = '{name}' and run_id = '{run_id}'")
    except MlflowException:
        return None
    return max(versions, key=lambda v: int(v.version)) if versions else None


def run_link(experiment_id: str, run_id: str, name: str, tab: str = "") -> str:
    """A Markdown link to a run's page in `mlflow ui` (relative: it opens in the same UI)."""
    return f"[{name}]({tracking.ui_address('', experiment_id, run_id, tab)})"


def tag_version(client: mlflow.MlflowClient, mv: ModelVersion, tags: dict[str, str],
                config_name: str) -> None:
    """Tag a new version, name its training run in its description (the UI's model-version
    page links it) and point `@NAME-latest` (and `@champion`, if unset) at it."""
    for key, value in tags.items():
        client.set_model_version_tag(mv.name, mv.version, key, value)
    if mv.run_id:
        run = client.get_run(mv.run_id)
        link = run_link(run.info.experiment_id, mv.run_id, run.info.run_name or mv.run_id, "model-metrics")
        client.update_model_version(mv.name, mv.version, description=(
            f"Trained by run {link} of config `{config_name}` (its per-epoch losses and "
            "evaluation metrics)."))
    client.set_registered_model_alias(mv.name, latest_alias(config_name), mv.version)
    if CHAMPION not in client.get_registered_model(mv.name).aliases:
        client.set_registered_model_alias(mv.name, CHAMPION, mv.version)


@dataclass(frozen=True)
class FamilyModels:
    """One family's registered pair: the GNP and the observation model trained beside it."""

    family: str
    gnp: str
    """`models:/gnp-FAMILY-gnp/VERSION`"""
    observation: str
    """`models:/gnp-FAMILY-observation/VERSION`"""
    digest: str
    """sha256 of both models' weights: the sweep's identity does not depend on version numbers."""
    gnp_model_id: str | None = None
    observation_model_id: str | None = None
    """MLflow 3 logged-model ids, which evaluate runs log as inputs."""
    bundle_sha256: str | None = None
    """sha256 of the pair's bundle file (`FAMILY-models.pt`) that gnp wrote before the registry
    was the source of models, when it holds these weights: sweeps made then keep their IDs."""

    @property
    def label(self) -> str:
        return f"{self.gnp.removeprefix('models:/')},{self.observation.removeprefix('models:/')}"


def note_sweep(models: dict[str, FamilyModels], experiment_id: str, run_id: str, sweep_id: str,
               tracking_uri: str | None = None) -> None:
    """Add the sweep that evaluates each family's pair to both versions' descriptions (once per
    sweep: a resumed sweep adds nothing; a version this registry does not hold is left out)."""
    uri = tracking.tracking_uri(tracking_uri)
    client = mlflow.MlflowClient(uri, registry_store(uri))
    line = f"Evaluated by sweep {run_link(experiment_id, run_id, f'sweep-{sweep_id}')}."
    for fm in models.values():
        for version in (fm.gnp, fm.observation):
            try:
                mv = get_version(client, version)
            except ConfigError:
                continue
            text = mv.description or ""
            if run_id not in text:
                client.update_model_version(mv.name, mv.version,
                                            description=f"{text}\n\n{line}" if text else line)


def _digest(client: mlflow.MlflowClient, mv: ModelVersion, uri: str) -> str:
    if digest := mv.tags.get("gnp.weights_sha256"):
        return digest
    return weights_digest(load_model(version_uri(mv), uri))


def logged_model_id(mv: ModelVersion) -> str | None:
    """The MLflow 3 logged model (`m-…`) a version was registered from."""
    if getattr(mv, "model_id", None):
        return mv.model_id
    source = mv.source or ""
    return source.removeprefix("models:/") if source.startswith("models:/m-") else None


def pair(gnp: ModelVersion, observation: ModelVersion, tracking_uri: str | None = None) -> FamilyModels:
    uri = registry_store(tracking_uri)
    client = mlflow.MlflowClient(uri, uri)
    m = NAME.match(gnp.name)
    if m is None or m["kind"] != "gnp":
        raise ConfigError(f"model {gnp.name!r}: expected a GNP registered as gnp-FAMILY-gnp")
    combined = hashlib.sha256(f"{_digest(client, gnp, uri)}:{_digest(client, observation, uri)}"
                              .encode()).hexdigest()
    return FamilyModels(m["family"], version_uri(gnp), version_uri(observation), combined,
                        logged_model_id(gnp), logged_model_id(observation))


def resolve(uri: str, tracking_uri: str | None = None) -> FamilyModels:
    """A GNP's URI → its family's pair: the observation model is the newest version of
    `gnp-FAMILY-observation` with the GNP's training identity (`gnp.train_key`), else the one
    with the same alias (`@champion`, ...) or `@champion`."""
    store = registry_store(tracking_uri)
    client = mlflow.MlflowClient(store, store)
    gnp = get_version(client, uri)
    m = NAME.match(gnp.name)
    if m is None or m["kind"] != "gnp":
        raise ConfigError(f"--model {uri!r}: expected a GNP model, registered as gnp-FAMILY-gnp")
    obs_name = registered_name(m["family"], "observation")
    key = gnp.tags.get("gnp.train_key")
    try:
        versions = client.search_model_versions(f"name = '{obs_name}'")
    except MlflowException:
        versions = []
    same = [v for v in versions if key is not None and v.tags.get("gnp.train_key") == key]
    if same:
        observation = max(same, key=lambda v: int(v.version))
    else:
        alias = URI.match(uri)["alias"] or CHAMPION
        try:
            observation = client.get_model_version_by_alias(obs_name, alias)
        except MlflowException:
            raise ConfigError(f"--model {uri!r}: no {obs_name} version trained with it "
                              f"(gnp.train_key {key}) and no {obs_name}@{alias}") from None
    return pair(gnp, observation, store)


WEIGHTS_FILE = "weights.pt"
"""A registered model's own weights and ModelConfig, in its `extra_files/` (the logged predictor
itself is a torch.export program, which keeps only the forward pass)."""


def save_weights(path: Path, kind: str, model: nn.Module) -> Path:
    import torch

    torch.save({"kind": kind, "model_config": model.config.model_dump(mode="json"),
                "state_dict": model.state_dict()}, path)
    return path


_LOADED: dict[tuple[str, str], nn.Module] = {}


def load_model(uri: str, tracking_uri: str | None = None) -> nn.Module:
    """The GNP or observation model of a registered version, in eval mode (rebuilt from its
    `extra_files/weights.pt`); cached per process and version."""
    import torch

    from gnp.model_config import ModelConfig
    from gnp.models.gnp import GNP, ObservationModel

    store = registry_store(tracking_uri)
    client = mlflow.MlflowClient(store, store)
    mv = get_version(client, uri)
    key = (store, version_uri(mv))
    if key not in _LOADED:
        # the version's own artifact location: a models:/ URI would be resolved through
        # MLflow's global registry URI, not this store
        source = client.get_model_version_download_uri(mv.name, mv.version)
        with tempfile.TemporaryDirectory() as tmp:
            local = Path(mlflow.artifacts.download_artifacts(
                artifact_uri=source, dst_path=tmp, tracking_uri=store))
            path = local / "extra_files" / WEIGHTS_FILE
            if not path.is_file():
                raise ConfigError(f"{version_uri(mv)}: no extra_files/{WEIGHTS_FILE} (registered "
                                  "before gnp kept the weights with the model): retrain it")
            data = torch.load(path, map_location="cpu", weights_only=True)
        model = (GNP if data["kind"] == "gnp" else ObservationModel)(
            ModelConfig.model_validate(data["model_config"]))
        model.load_state_dict(data["state_dict"])
        _LOADED[key] = model.eval()
    return _LOADED[key]


def load_pair(models: FamilyModels | str, tracking_uri: str | None = None):
    """`(GNP, ObservationModel)` of a family's pair, or of a GNP URI (`resolve`)."""
    if isinstance(models, str):
        models = resolve(models, tracking_uri)
    return load_model(models.gnp, tracking_uri), load_model(models.observation, tracking_uri)
