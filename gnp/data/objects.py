"""From a config to labelled objects: which objects exist, and everything simulated for one.

An object is a (geometry, dynamics sample) pair. Every random choice for an object draws from
streams keyed by (seed, family, geometry index, dynamics index), so an object's dynamics,
grasps, labels and features never depend on the order or the worker it was made in.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from gnp.config import Config, FamilyConfig
from gnp.data.features import dense_cloud, global_cloud, local_clouds
from gnp.objects import FAMILY_CODE, Dynamics, Geometry, MeshCollection, make_geometry, sample_dynamics
from gnp.sim.grasps import Grasps, sample_grasps
from gnp.sim.labeller import Labeller

Split = Literal["train", "test"]
STREAM_DYNAMICS, STREAM_GRASPS, STREAM_FEATURES = 0, 1, 2


@dataclass(frozen=True, order=True)
class ObjectSpec:
    """Where one object comes from: family, split, geometry index and dynamics sample."""

    family: str
    split: Split
    geometry_index: int
    dynamics_index: int

    @property
    def object_id(self) -> str:
        return f"{self.family}-{self.geometry_index:05d}-{self.dynamics_index}"

    def rng(self, seed: int, stream: int) -> np.random.Generator:
        code = FAMILY_CODE[self.family]
        return np.random.default_rng([seed, code, self.geometry_index, self.dynamics_index, stream])


def object_specs(cfg: Config) -> list[ObjectSpec]:
    """All objects of a config: per family, train geometries first, then held-out test ones."""
    specs = []
    for fam in cfg.families:
        n_train = fam.train_geometries
        for g in range(n_train + fam.test_geometries):
            split: Split = "train" if g < n_train else "test"
            specs.extend(ObjectSpec(fam.name, split, g, k) for k in range(fam.dynamics_per_geometry))
    return specs


def role_counts(cfg: Config, split: Split) -> dict[str, int]:
    """How many grasps of each role an object of this split gets (docs/design.md §2)."""
    g = cfg.grasps
    if split == "train":
        return {"train": g.train_per_object, "val": g.val_per_object}
    return {"eval": g.eval_per_object, "pool": g.pool_per_object}


@functools.cache
def _mesh_collection(mesh_dir: str) -> MeshCollection:
    from gnp.data.generate import mesh_cache_dir

    return MeshCollection(mesh_dir, mesh_cache_dir())


def mesh_family(fam: FamilyConfig) -> MeshCollection:
    """The mesh collection of a meshes family (indexed once per process; files are loaded when a
    geometry is asked for, through the mesh cache, `gnp.data.generate.mesh_cache_dir`)."""
    return _mesh_collection(str(fam.mesh_dir))


def usable_geometries(fam: FamilyConfig) -> int | None:
    """How many of the geometries a meshes family asks for (train + test) its folder offers;
    None for the generated families, which have no limit."""
    if fam.name != "meshes":
        return None
    return mesh_family(fam).usable(fam.train_geometries + fam.test_geometries)


def geometry_for(fam: FamilyConfig, index: int, seed: int) -> Geometry:
    """Geometry `index` of a family: generated, or the index-th usable file of a mesh folder."""
    if fam.name == "meshes":
        return mesh_family(fam).geometry(index)
    return make_geometry(fam, index, seed)


@dataclass
class LabelledObject:
    """Everything simulated for one object: its dynamics, grasps (by role), labels and clouds."""

    spec: ObjectSpec
    geometry: Geometry
    dynamics: Dynamics
    grasps: Grasps
    roles: np.ndarray
    labels: np.ndarray
    cloud: np.ndarray
    local: np.ndarray
    outcomes: list = field(default_factory=list)


def label_object(spec: ObjectSpec, geometry: Geometry, cfg: Config, labeller: Labeller) -> LabelledObject:
    """Sample dynamics and feasible grasps for one object, label them, compute its features."""
    dynamics = sample_dynamics(geometry, spec.rng(cfg.seed, STREAM_DYNAMICS), cfg.dynamics)
    labeller.load(geometry, dynamics)
    counts = role_counts(cfg, spec.split)
    n = sum(counts.values())
    grasps = sample_grasps(geometry, n, spec.rng(cfg.seed, STREAM_GRASPS), cfg.grasps, labeller.collides)
    labels, outcomes = labeller.label(grasps)
    roles = np.concatenate([np.full(c, r) for r, c in counts.items()]).astype(object)
    frng = spec.rng(cfg.seed, STREAM_FEATURES)
    cloud = global_cloud(geometry, cfg.features, frng)
    local = local_clouds(dense_cloud(geometry, frng), grasps, cfg.features, frng)
    return LabelledObject(spec, geometry, dynamics, grasps, roles, labels, cloud, local, outcomes)
