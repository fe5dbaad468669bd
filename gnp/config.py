"""Typed configuration: YAML files validated into pydantic models.

One `Config` describes an experiment end to end; each stage reads its own group
(`families`, `grasps`, `label`, `features`, ...). `Config.hash()` is the cache key of what a
stage produces, so a change to any field that matters gives a new dataset or model. It stays one
module: the sections are validated and hashed together, and `load_config` is their one reader.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from gnp.model_config import RUNTIME_TRAIN_FIELDS, ModelConfig, TrainConfig

Range = tuple[float, float]


class ConfigError(ValueError):
    """A config file that cannot be used; the message names the file and the field."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


def _check_range(name: str, r: Range, low: float | None = None, high: float | None = None) -> None:
    if not r[0] <= r[1]:
        raise ValueError(f"{name}: lower bound {r[0]} is above upper bound {r[1]}")
    if low is not None and r[0] < low:
        raise ValueError(f"{name}: lower bound {r[0]} is below {low}")
    if high is not None and r[1] > high:
        raise ValueError(f"{name}: upper bound {r[1]} is above {high}")


class DynamicsConfig(_Strict):
    """Ranges of the unobserved properties (docs/design.md §1); CoM is uniform inside the convex hull."""

    mass: Range = (0.1, 0.3)
    friction: Range = (0.1, 0.3)

    @model_validator(mode="after")
    def _ranges(self) -> DynamicsConfig:
        _check_range("mass", self.mass, low=1e-3)
        _check_range("friction", self.friction, low=0.0, high=2.0)
        return self


ShapeKind = Literal[
    "cylinder", "cone", "hourglass", "bottle", "bowl", "capsule", "ellipsoid", "torus",
    "box_union", "extrusion", "convex_hull", "mug",
]
ALL_SHAPES: tuple[str, ...] = ShapeKind.__args__  # type: ignore[attr-defined]

Strategy = Literal["random", "ig"]
STRATEGIES: tuple[str, ...] = Strategy.__args__  # type: ignore[attr-defined]
"""The acquisition strategies by name (`gnp.acquisition`): random, and information gain."""


class FamilyConfig(_Strict):
    """One object family and how many geometries of it go to each split."""

    name: Literal["boxes", "shapenet_style", "meshes"]
    train_geometries: int = Field(ge=0)
    test_geometries: int = Field(ge=0)
    dynamics_per_geometry: int = Field(default=5, ge=1)
    box_width: Range = (0.04, 0.07)
    """Boxes: the two sides of the cross-section the gripper closes across (m)."""
    box_length: Range = (0.05, 0.16)
    """Boxes: the long side (m), on a random axis; the robot blocks of Fig. 10 are 9 and 14 cm."""
    shapes: tuple[ShapeKind, ...] = ALL_SHAPES
    mesh_dir: Path | None = None

    @model_validator(mode="before")
    @classmethod
    def _box_side(cls, data: object) -> object:
        """`box_side` (configs and manifests from before the box sizes) sets all three sides."""
        if not (isinstance(data, dict) and "box_side" in data):
            return data
        if "box_width" in data or "box_length" in data:
            raise ValueError("box_side: give either box_side (the old name) or box_width/box_length")
        data = dict(data)
        side = data.pop("box_side")
        return {**data, "box_width": side, "box_length": side}

    @model_validator(mode="after")
    def _family(self) -> FamilyConfig:
        _check_range("box_width", self.box_width, low=0.002, high=0.3)
        _check_range("box_length", self.box_length, low=0.002, high=0.3)
        if self.name == "meshes" and self.mesh_dir is None:
            raise ValueError("mesh_dir is required for the 'meshes' family")
        if not self.shapes:
            raise ValueError("shapes: at least one shape kind is needed")
        return self


class GraspConfig(_Strict):
    """Antipodal sampling (docs/design.md §2) and how many grasps each object role gets."""

    antipodal_deg: float = Field(default=30.0, gt=0, le=90)
    min_width: float = Field(default=0.001, ge=0)
    max_width: float = Field(default=0.08, gt=0, le=0.08)
    force: Range = (5.0, 20.0)
    train_per_object: int = Field(default=50, ge=0)
    val_per_object: int = Field(default=10, ge=0)
    eval_per_object: int = Field(default=200, ge=0)
    pool_per_object: int = Field(default=500, ge=0)

    @model_validator(mode="after")
    def _grasps(self) -> GraspConfig:
        _check_range("force", self.force, low=0.1, high=100.0)
        if self.min_width >= self.max_width:
            raise ValueError("min_width must be below max_width")
        return self


class LabelConfig(_Strict):
    """The PyBullet stability test (docs/design.md §3); `gnp.sim.labeller` documents the protocol."""

    protocol: Literal["gnp", "authors"] = "gnp"
    """"gnp": the fields below decide the test (`gnp.sim.labeller`); "authors": the authors'
    checker's own fixed schedule, hold and end-pose test (`gnp.sim.authors`), which leaves every
    other field at its default."""
    mode: Literal["fast", "reference"] = "fast"
    n_directions: int = Field(default=20, ge=1)
    acceleration: float = Field(default=10.0, gt=0)
    hold_s: float = Field(default=0.5, gt=0)
    close_s: float = Field(default=0.5, gt=0)
    max_translation: float = Field(default=0.02, gt=0)
    max_rotation_deg: float = Field(default=10.0, gt=0)
    criterion: Literal["translation_rotation", "translation"] = "translation_rotation"
    """What makes a perturbed grasp unstable besides losing a finger contact: moving more than
    `max_translation` or rotating more than `max_rotation_deg` (the default), or moving too far
    only ("translation": the authors' criterion as it ran, whose rotation test never fired)."""
    solver_iterations: int = Field(default=35, ge=1)
    """Fast mode's constraint-solver iterations per step (the reference mode uses the next)."""
    reference_solver_iterations: int = Field(default=150, ge=1)

    @model_validator(mode="after")
    def _protocol(self) -> LabelConfig:
        if self.protocol == "authors":
            changed = sorted(n for n in self.model_fields_set - {"protocol"}
                             if getattr(self, n) != type(self).model_fields[n].default)
            if changed:
                raise ValueError(f"protocol: 'authors' runs the authors' fixed schedule, so "
                                 f"{', '.join(changed)} (protocol 'gnp' only) must stay at the default")
        return self


class FeatureConfig(_Strict):
    """Point-cloud features (docs/design.md §4)."""

    global_points: int = Field(default=256, ge=8)
    local_points: int = Field(default=64, ge=4)
    local_radius: float = Field(default=0.03, gt=0)
    scale: float = Field(default=0.15, gt=0)


class EvaluationConfig(_Strict):
    """The adaptation experiments (docs/design.md §7–§8) and the sweep over their points."""

    model_config = ConfigDict(serialize_by_alias=True)

    n_steps: int = Field(default=25, ge=1)
    steps: tuple[int, ...] = tuple(range(26))
    """Steps (adaptation grasps so far) at which beliefs are scored; a CPU config may thin them."""
    pool_size: int = Field(default=20, ge=1)
    gnp_samples: int = Field(default=32, ge=1)
    """Latent draws z ~ q(z | D) in the GNP's Monte-Carlo predictive of the evaluation grasps
    (docs/design.md §6); at 32, redrawing them moved a sweep's median AP by up to 0.035.
    Information gain keeps its own 32 draws."""
    gnp_refine_steps: int = Field(default=0, ge=0)
    """Gradient steps refining the GNP's q(z | D) on the ELBO of the history after each update
    (`gnp.inference.refine`, docs/design.md §6); 0 = the encoder's posterior alone, the paper's."""
    gnp_importance_samples: int = Field(default=0, ge=0)
    """Draws of z from the GNP's q(z | D), importance-weighted by its decoder's likelihood of the
    history after each update, that then make its predictions (`gnp.inference.importance`,
    docs/design.md §6); 0 = the encoder's posterior alone, the paper's. The prior is the particle
    filter's box on the latent dims that read as the dynamics when the GNP learned them
    (`train.dynamics_weight` > 0), else N(0, I)."""
    gnp_information_gain: Literal["encoder", "weighted", "unscented", "linearised"] = "encoder"
    """Which posterior the GNP's information gain measures (`gnp.acquisition.info_gain`):
    "encoder", the encoder's Gaussian q(z | D ∪ (a, y)) for either outcome of each candidate (the
    paper's Eq. 2), "weighted", the importance-weighted draws that make its predictions (the
    mutual information of outcome and z, as the particle filter's; needs gnp_importance_samples),
    "unscented", that mutual information under q's 2d sigma points (one decoder pass, no
    encoder pass), or "linearised", that mutual information with the decoder's logit linearised
    in z at q's mean (one decoder pass at one latent, the outcome's mutual information with
    the Gaussian logit by quadrature: the cheapest)."""
    front_importance_samples: tuple[int, ...] = ()
    """Importance-weighted draws K of the front's GNP beliefs (`gnp.evaluation.front`,
    docs/design.md §8): for each K the sweep adds a GNP that replays its `gnp-ig` grasps with the
    encoder's posterior and K weighted draws (`gnp-isK-replay`), and the one-pass GNP
    (`gnp-is0-replay`) when its own GNP is not one-pass; () = none. Each K is at least 1."""
    max_objects: int | None = Field(default=None, ge=1)
    """Evaluate only the first test objects (CPU configs); None = all."""
    strategies: tuple[Strategy, ...] = ("random", "ig")
    particle_counts: tuple[int, ...] = (10, 100, 1000, 10000)
    pf_algorithms: tuple[Literal["sis", "ibis"], ...] = Field(default=("sis", "ibis"),
                                                             serialization_alias="pf_methods")
    """Particle-filter algorithms of the PF points. Dumped, hashed and logged under its earlier
    name `pf_methods`, so that config hashes, sweep IDs and MLflow params stay what they were; a
    config may give either name."""
    planners: tuple[Literal["mc", "ml"], ...] = ("mc", "ml")
    pf_sources: tuple[Literal["replay", "random", "ig"], ...] = ("replay", "ig")
    """Where PF grasps come from: replaying the GNP's IG choices (as in the paper), or its own."""
    demo: bool = True
    """Also run the simulated robot demo of Fig. 10 (needs a Boxes-trained model)."""
    demo_pool: int = Field(default=200, ge=20)
    """Labelled 5 N candidates per demo block for adaptation, and as many for the test trials."""

    @model_validator(mode="before")
    @classmethod
    def _pf_methods(cls, data: object) -> object:
        """`pf_methods` (configs and manifests from before `pf_algorithms`) sets `pf_algorithms`."""
        if not (isinstance(data, dict) and "pf_methods" in data):
            return data
        if "pf_algorithms" in data:
            raise ValueError("pf_methods: give either pf_algorithms or pf_methods (the old name)")
        data = dict(data)
        data["pf_algorithms"] = data.pop("pf_methods")
        return data

    @model_validator(mode="after")
    def _steps(self) -> EvaluationConfig:
        bad = [s for s in self.steps if not 0 <= s <= self.n_steps]
        if bad:
            raise ValueError(f"steps: {bad} outside 0..n_steps ({self.n_steps})")
        if any(n < 1 for n in self.particle_counts):
            raise ValueError("particle_counts: each must be at least 1")
        if any(k < 1 for k in self.front_importance_samples):
            raise ValueError(f"front_importance_samples: each must be at least 1 (the front adds the "
                             f"one-pass GNP, K = 0, itself), got {list(self.front_importance_samples)}")
        if len(set(self.front_importance_samples)) != len(self.front_importance_samples):
            raise ValueError(f"front_importance_samples: each K once, got "
                             f"{list(self.front_importance_samples)}")
        if self.gnp_information_gain == "weighted" and not self.gnp_importance_samples:
            raise ValueError("gnp_information_gain: 'weighted' measures the importance-weighted "
                             "draws, so it needs gnp_importance_samples > 0")
        return self


class RunnerConfig(_Strict):
    """Where generation chunks and sweep points run (`gnp.runtime.task_runner`)."""

    kind: Literal["process", "dask"] = "process"
    """`process`: a local process pool; `dask`: a Dask cluster (needs `pip install gnp[cluster]`)."""
    workers: int = Field(default=1, ge=1)
    """Processes of the local pool, or of the Dask `LocalCluster` started for each flow."""
    address: str | None = Field(default=None, min_length=1)
    """Scheduler of a running Dask cluster (`tcp://127.0.0.1:8786`) instead of a LocalCluster."""

    @model_validator(mode="after")
    def _address(self) -> RunnerConfig:
        if self.address is not None and self.kind != "dask":
            raise ValueError(f"address: a scheduler address needs kind 'dask', not {self.kind!r}")
        return self


RUNTIME_FIELDS: dict[str, object] = {"runner": True, "objects_per_chunk": True,
                                     "train": {f: True for f in RUNTIME_TRAIN_FIELDS}}
"""Fields that change how or where work runs, never what it produces: left out of hashes."""


UNHASHED_DEFAULTS: dict[str, dict[str, object]] = {
    "label": {"protocol": "gnp"},
    "model": {"encoder_pool": "max", "encoder_covariance": "diagonal", "encoder_support": "latent"},
    "train": {"synthetic_fraction": 0.0, "from_observation": "no", "kl_ramp": None,
              "rotation": "none", "objective": "elbo", "histories_per_epoch": 16384,
              "history_batch_size": 64, "history_grasps": 25, "distil_weight": 0.0,
              "distil_particles": 1000, "distil_histories": 4, "distil_ig_fraction": 0.0,
              "distil_own_ig_epochs": [], "distil_own_ig_histories": 2,
              "checkpoint": "best",
              "lr_schedule": "constant"},
    "evaluation": {"gnp_samples": 32, "gnp_refine_steps": 0, "gnp_importance_samples": 0,
                   "gnp_information_gain": "encoder", "front_importance_samples": []}}
"""Fields added after sweeps were published, left out of the hash at these values (their
defaults, what those sweeps ran), so that every earlier config keeps its hash and sweep ID."""


DATA_FIELDS = {"seed", "families", "dynamics", "grasps", "label", "features"}
"""The groups a dataset depends on."""


class Config(_Strict):
    """An experiment: which objects, which grasps, how they are labelled and featurised."""

    name: str = Field(min_length=1)
    seed: int = Field(default=0, ge=0)
    families: tuple[FamilyConfig, ...] = Field(min_length=1)
    dynamics: DynamicsConfig = DynamicsConfig()
    grasps: GraspConfig = GraspConfig()
    label: LabelConfig = LabelConfig()
    features: FeatureConfig = FeatureConfig()
    model: ModelConfig = ModelConfig()
    train: TrainConfig = TrainConfig()
    evaluation: EvaluationConfig = EvaluationConfig()
    runner: RunnerConfig = RunnerConfig()
    objects_per_chunk: int = Field(default=10, ge=1)

    @model_validator(mode="before")
    @classmethod
    def _moved(cls, data: object) -> object:
        """A top-level `workers` (configs and dataset manifests written before the runner
        section) becomes `runner.workers`."""
        if not (isinstance(data, dict) and "workers" in data):
            return data
        data = dict(data)
        workers = data.pop("workers")
        runner = data.get("runner") or {}
        if not isinstance(runner, dict):
            return data
        if "workers" in runner:
            raise ValueError("workers: give it once, as runner.workers (top-level workers is the old name)")
        data["runner"] = {**runner, "workers": workers}
        return data

    @model_validator(mode="after")
    def _families(self) -> Config:
        names = [f.name for f in self.families]
        if len(set(names)) != len(names):
            raise ValueError(f"families: each family may appear once, got {names}")
        if self.train.synthetic_fraction > 0 and self.train.dynamics_weight == 0:
            raise ValueError("train.synthetic_fraction: synthetic objects train the dynamics term, "
                             "so they need train.dynamics_weight > 0")
        if self.train.from_observation != "no" and self.train.dynamics_weight == 0:
            raise ValueError("train.from_observation: the decoder reads the latent as the dynamics, "
                             "which only the dynamics term teaches the encoder: needs "
                             "train.dynamics_weight > 0")
        if self.train.dynamics_weight > 0 and self.model.latent_dim < self.model.dynamics_dim:
            raise ValueError(f"train.dynamics_weight: needs model.latent_dim >= "
                             f"{self.model.dynamics_dim} (the dynamics it supervises), got "
                             f"{self.model.latent_dim}")
        if self.model.encoder_covariance == "full" and self.evaluation.gnp_refine_steps:
            raise ValueError("evaluation.gnp_refine_steps: refining works on a diagonal q, and "
                             "model.encoder_covariance is 'full'")
        if self.model.encoder_support == "prior_box":
            if self.train.objective != "posterior":
                raise ValueError("model.encoder_support: 'prior_box' is trained by the posterior "
                                 f"objective (train.objective: posterior), got {self.train.objective!r}")
            if self.evaluation.gnp_refine_steps:
                raise ValueError("evaluation.gnp_refine_steps: refining works on a q in the latent, "
                                 "and model.encoder_support is 'prior_box'")
        return self

    def hash(self, *, include: set[str] | None = None) -> str:
        """Stable content hash of the config (runtime fields left out; only `include` if given)."""
        data = self.model_dump(mode="json", include=include, exclude=RUNTIME_FIELDS)
        for group, fields in UNHASHED_DEFAULTS.items():
            for name, value in fields.items():
                if group in data and data[group].get(name) == value:
                    del data[group][name]
        blob = json.dumps(data, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def data_hash(self) -> str:
        """Hash of the fields that decide the dataset (not its name, model or evaluation)."""
        return self.hash(include=DATA_FIELDS)

    def family(self, name: str) -> FamilyConfig:
        for f in self.families:
            if f.name == name:
                return f
        raise KeyError(f"config {self.name!r} has no family {name!r}")


def _format_errors(path: Path, err: ValidationError) -> str:
    lines = [f"{path}: invalid config"]
    for e in err.errors():
        where = ".".join(str(p) for p in e["loc"]) or "(top level)"
        lines.append(f"  {where}: {e['msg']}")
    return "\n".join(lines)


def _read_yaml(path: Path) -> dict:
    """The mapping in a YAML file; `ConfigError` naming the file otherwise."""
    if not path.is_file():
        raise ConfigError(f"{path}: config file not found")
    try:
        data = yaml.safe_load(path.read_bytes().decode("utf-8"))
    except UnicodeDecodeError as e:
        raise ConfigError(f"{path}: not UTF-8 text ({e.reason} at byte {e.start})") from None
    except (yaml.YAMLError, ValueError, KeyError, AttributeError, TypeError, RecursionError) as e:
        raise ConfigError(f"{path}: not valid YAML: {type(e).__name__}: {e}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at the top level, got {type(data).__name__}")
    return data


def _merged(base: dict, update: dict) -> dict:
    """`update` over `base`: mappings merge key by key, anything else is replaced."""
    out = dict(base)
    for key, value in update.items():
        out[key] = _merged(out[key], value) if isinstance(value, dict) and isinstance(
            out.get(key), dict) else value
    return out


def _resolve(path: Path, seen: tuple[Path, ...] = ()) -> dict:
    """The YAML mapping of `path` with its parents merged in: `extends: BASE.yaml` or a list
    `extends: [A.yaml, B.yaml]` (paths relative to the file), merged left to right, then the file."""
    data = _read_yaml(path)
    parents = data.pop("extends", None)
    if parents is None:
        return data
    if isinstance(parents, str):
        parents = [parents]
    if not isinstance(parents, list) or not all(isinstance(p, str) for p in parents):
        raise ConfigError(f"{path}: extends: expected a file name or a list of file names, got "
                          f"{parents!r}")
    here = (*seen, path.resolve())
    out: dict = {}
    for parent in parents:
        parent_path = (path.parent / parent).resolve()
        if parent_path == path.resolve():
            raise ConfigError(f"{path}: extends: {parent} extends itself")
        if parent_path in here:
            cycle = " -> ".join(str(p) for p in (*here[here.index(parent_path):], parent_path))
            raise ConfigError(f"{path}: extends: {parent} makes a cycle: {cycle}")
        if not parent_path.is_file():
            raise ConfigError(f"{path}: extends: {parent}: config file not found ({parent_path})")
        out = _merged(out, _resolve(parent_path, here))
    return _merged(out, data)


def load_config(path: str | Path, **overrides: object) -> Config:
    """Read and validate a YAML config; errors name the file and each bad field.

    A config may start from others with `extends: other.yaml` or `extends: [a.yaml, b.yaml]`
    (paths relative to it): the parents are merged left to right and the file over them, mappings
    key by key and anything else (lists too) replaced, so a variant states only what it changes.
    """
    path = Path(path)
    data = _resolve(path)
    data.update({k: v for k, v in overrides.items() if v is not None})
    try:
        return Config.model_validate(data)
    except ValidationError as e:
        raise ConfigError(_format_errors(path, e)) from None


def resolve_config(config: str | Path | dict[str, Any], overrides: dict[str, Any] | None = None) -> Config:
    """The config a flow run or a command asks for: the YAML file `config` (its `extends` resolved)
    or the mapping `config`, with `overrides` merged over it. Overrides are nested mappings or
    dotted keys (`{"train.epochs": 5, "evaluation": {"particle_counts": [10]}}`): mappings merge
    key by key, anything else (lists too) is replaced. Errors name the field, as `load_config`'s."""
    is_file = isinstance(config, str | Path)
    base = load_config(Path(config)).model_dump(mode="json") if is_file else config
    where = config if is_file else "config"
    try:
        return Config.model_validate(_merged(base, _nested(overrides or {})))
    except ValidationError as e:
        fields = "; ".join(f"{'.'.join(map(str, err['loc']))}: {err['msg']}" for err in e.errors())
        raise ConfigError(f"{where} with overrides {overrides}: invalid config: {fields}") from None


def _nested(overrides: dict[str, Any]) -> dict[str, Any]:
    """Dotted keys (`train.epochs`) as nested mappings."""
    out: dict[str, Any] = {}
    for key, value in overrides.items():
        *parents, last = key.split(".")
        node = out
        for part in parents:
            node = node.setdefault(part, {})
        node[last] = _nested(value) if isinstance(value, dict) else value
    return out
