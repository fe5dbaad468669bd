"""Reading a dataset directory: per-object items for PyTorch, clouds memory-mapped.

An item is one object: its global cloud, the grasps of the requested roles (vectors, local
clouds, labels) and its normalised true dynamics (for the particle-filter observation model).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import torch
from torch.utils.data import Dataset

from gnp.config import Config, DynamicsConfig, FeatureConfig
from gnp.data import store
from gnp.data.generate import read_manifest
from gnp.data.features import to_unit

REQUIRED_OBJECT_COLUMNS = ("object_id", "family", "mass", "friction", "com_x", "com_y", "com_z", "split")
REQUIRED_GRASP_COLUMNS = ("object_id", "force", "label", "role", "p1_x", "p1_y", "p1_z",
                          "p2_x", "p2_y", "p2_z", "n1_x", "n1_y", "n1_z", "n2_x", "n2_y", "n2_z")


def _require(df: pd.DataFrame, columns: tuple[str, ...], path: Path) -> None:
    missing = [c for c in columns if c not in df.columns]
    if missing:
        raise store.DatasetError(f"{path}: missing columns {missing}")


def grasp_vectors_from_table(grasps: pd.DataFrame, features: FeatureConfig,
                             force_range: tuple[float, float]) -> np.ndarray:
    """The GRASP_DIM grasp vectors of `gnp.data.features.grasp_vectors`, from table columns."""
    cols = [f"{p}_{a}" for p in ("p1", "p2") for a in "xyz"]
    normals = [f"{p}_{a}" for p in ("n1", "n2") for a in "xyz"]
    return np.concatenate([
        grasps[cols].to_numpy(float) / features.scale,
        grasps[normals].to_numpy(float),
        to_unit(grasps["force"].to_numpy(float), force_range)[:, None],
    ], axis=1).astype(np.float32)


def dynamics_vectors_from_table(objects: pd.DataFrame, features: FeatureConfig,
                                ranges: DynamicsConfig) -> np.ndarray:
    """Normalised true dynamics [n_objects, 5] (see `gnp.data.features.dynamics_vector`)."""
    com = objects[["com_x", "com_y", "com_z"]].to_numpy(float) / features.scale
    mass = to_unit(objects["mass"].to_numpy(float), ranges.mass)[:, None]
    friction = to_unit(objects["friction"].to_numpy(float), ranges.friction)[:, None]
    return np.concatenate([com, mass, friction], axis=1).astype(np.float32)


class GraspDataset(Dataset):
    """Objects of one split (optionally some families) with their grasps of the given roles."""

    def __init__(self, root: str | Path, split: str, roles: tuple[str, ...],
                 families: tuple[str, ...] | None = None):
        self.root = Path(root)
        manifest = read_manifest(self.root)
        self.config = Config.model_validate(manifest["config"])
        objects = pd.read_parquet(self.root / store.OBJECTS)
        grasps = pd.read_parquet(self.root / store.GRASPS)
        _require(objects, REQUIRED_OBJECT_COLUMNS, self.root / store.OBJECTS)
        _require(grasps, REQUIRED_GRASP_COLUMNS, self.root / store.GRASPS)
        self.clouds = np.load(self.root / store.OBJECT_CLOUDS, mmap_mode="r")
        self.local = np.load(self.root / store.LOCAL_CLOUDS, mmap_mode="r")
        if len(self.clouds) != len(objects) or len(self.local) != len(grasps):
            raise store.DatasetError(f"{self.root}: cloud arrays do not match the tables' row counts")
        grasps = grasps.reset_index(drop=True)
        grasps["row"] = np.arange(len(grasps))
        objects = objects.reset_index(drop=True)
        objects["row"] = np.arange(len(objects))
        keep = objects["split"] == split
        if families is not None:
            keep &= objects["family"].isin(families)
        self.objects = objects[keep].reset_index(drop=True)
        chosen = grasps[grasps["role"].isin(roles) & grasps["object_id"].isin(self.objects["object_id"])]
        self.rows = {oid: g["row"].to_numpy() for oid, g in chosen.groupby("object_id", sort=False)}
        self.objects = self.objects[self.objects["object_id"].isin(self.rows)].reset_index(drop=True)
        cfg = self.config
        self.grasp_vectors = grasp_vectors_from_table(grasps, cfg.features, cfg.grasps.force)
        self.labels = grasps["label"].to_numpy(np.float32)
        self.forces = grasps["force"].to_numpy(np.float32)
        self.dynamics = dynamics_vectors_from_table(self.objects, cfg.features, cfg.dynamics)

    def __len__(self) -> int:
        return len(self.objects)

    def __getitem__(self, i: int) -> dict:
        obj = self.objects.iloc[i]
        rows = self.rows[obj["object_id"]]
        return {
            "object_id": obj["object_id"],
            "object_cloud": torch.from_numpy(np.array(self.clouds[obj["row"]])),
            "grasps": torch.from_numpy(self.grasp_vectors[rows]),
            "local": torch.from_numpy(np.array(self.local[rows])),
            "labels": torch.from_numpy(self.labels[rows]),
            "forces": torch.from_numpy(self.forces[rows]),
            "dynamics": torch.from_numpy(self.dynamics[i]),
        }
