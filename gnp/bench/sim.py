"""`gnp bench sim`: labelling speed, fast vs reference mode on the same grasps, and agreement.

Per family, objects are made exactly as the dataset makes them (same geometries, dynamics and
grasp distribution); each grasp is labelled by both modes in the same process. The `meshes`
family is read from the objects that ship inside the pybullet wheel (`random_urdfs`, the
first `MESH_OBJECTS` of them), so the bench runs the same on any machine. Agreement is
reported overall and away from the slip threshold F* = m·a / (2μ), where labels are chaotic
(docs/design.md §3): "away" means |F / F* − 1| > 0.25. Labels per CPU-second move with the host
(up to 2× on one machine in a day); steps per label and the CPU per step (labelling CPU over
simulation steps, so it includes the Python around them) say which half of that cost a change
moved.
"""

from __future__ import annotations

import shutil
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pybullet_data

from gnp.config import Config
from gnp.data.objects import STREAM_DYNAMICS, STREAM_GRASPS, ObjectSpec, geometry_for, usable_geometries
from gnp.objects import sample_dynamics
from gnp.sim.grasps import GraspError, sample_grasps
from gnp.sim.labeller import Labeller

AWAY_FROM_THRESHOLD = 0.25
MESH_OBJECTS = 40


def pybullet_meshes(out: Path, count: int = MESH_OBJECTS) -> Path:
    """A `meshes` folder of the first `count` objects of pybullet's `random_urdfs` (copied)."""
    source = Path(pybullet_data.getDataPath()) / "random_urdfs"
    for folder in sorted(p for p in source.iterdir() if p.is_dir())[:count]:
        shutil.copytree(folder, out / folder.name, dirs_exist_ok=True)
    return out


def _bench_family(family: str, n_grasps: int, per_object: int, seed: int, mesh_objects: int) -> dict:
    with tempfile.TemporaryDirectory(prefix="gnp-bench-meshes-") as tmp:
        meshes = family == "meshes"
        extra = {"mesh_dir": str(pybullet_meshes(Path(tmp), mesh_objects))} if meshes else {}
        count = mesh_objects if meshes else 10_000
        cfg = Config.model_validate({
            "name": "bench-sim", "seed": seed,
            "families": [{"name": family, "train_geometries": count, "test_geometries": 0, **extra}],
        })
        usable = usable_geometries(cfg.family(family))
        return _bench(cfg, family, n_grasps, per_object, seed, count if usable is None else usable)


def _bench(cfg: Config, family: str, n_grasps: int, per_object: int, seed: int, count: int) -> dict:
    fast = Labeller(cfg.label)
    ref = Labeller(cfg.label.model_copy(update={"mode": "reference"}))
    y_fast, y_ref, ratio = [], [], []
    wall = {"fast": 0.0, "reference": 0.0}
    cpu = {"fast": 0.0, "reference": 0.0}
    steps = {"fast": 0, "reference": 0}
    index = 0
    while sum(len(y) for y in y_fast) < n_grasps and index < count:
        spec = ObjectSpec(family, "train", index, 0)
        index += 1
        geometry = geometry_for(cfg.family(family), spec.geometry_index, seed)
        dynamics = sample_dynamics(geometry, spec.rng(seed, STREAM_DYNAMICS), cfg.dynamics)
        fast.load(geometry, dynamics)
        ref.load(geometry, dynamics)
        want = min(per_object, n_grasps - sum(len(y) for y in y_fast))
        try:
            grasps = sample_grasps(geometry, want, spec.rng(seed, STREAM_GRASPS), cfg.grasps,
                                   fast.collides)
        except GraspError:
            continue
        for name, labeller, out in (("fast", fast, y_fast), ("reference", ref, y_ref)):
            w, c, k = time.perf_counter(), time.process_time(), labeller.steps
            labels, _ = labeller.label(grasps)
            wall[name] += time.perf_counter() - w
            cpu[name] += time.process_time() - c
            steps[name] += labeller.steps - k
            out.append(labels)
        threshold = dynamics.mass * cfg.label.acceleration / (2 * dynamics.friction)
        ratio.append(grasps.force / threshold)
    fast.close()
    ref.close()
    yf, yr, r = np.concatenate(y_fast), np.concatenate(y_ref), np.concatenate(ratio)
    away = np.abs(r - 1) > AWAY_FROM_THRESHOLD
    n = len(yf)
    return {
        "grasps": n,
        "objects": len(y_fast),
        "stable_fraction_fast": float(yf.mean()),
        "stable_fraction_reference": float(yr.mean()),
        "agreement": float((yf == yr).mean()),
        "agreement_away_from_threshold": float((yf[away] == yr[away]).mean()) if away.any() else None,
        "grasps_away_from_threshold": int(away.sum()),
        "labels_per_s_per_core_fast": n / cpu["fast"],
        "labels_per_s_per_core_reference": n / cpu["reference"],
        "steps_per_label_fast": steps["fast"] / n,
        "steps_per_label_reference": steps["reference"] / n,
        "cpu_us_per_step_fast": 1e6 * cpu["fast"] / steps["fast"],
        "s_per_label_fast_wall": wall["fast"] / n,
        "s_per_label_reference_wall": wall["reference"] / n,
        "speedup_cpu": cpu["reference"] / cpu["fast"],
        "speedup_wall": wall["reference"] / wall["fast"],
    }


def run(n_grasps: int = 500, families: tuple[str, ...] = ("boxes", "shapenet_style", "meshes"),
        per_object: int = 10, seed: int = 0, workers: int = 2,
        mesh_objects: int = MESH_OBJECTS) -> dict:
    """Benchmark each family (one process per family, at most `workers` at a time)."""
    args = [(f, n_grasps, per_object, seed, mesh_objects) for f in families]
    if workers <= 1 or len(families) == 1:
        results = [_bench_family(*a) for a in args]
    else:
        with ProcessPoolExecutor(max_workers=min(workers, len(families))) as pool:
            results = list(pool.map(_bench_family, *zip(*args)))
    return {"bench": "sim", "seed": seed, "families": dict(zip(families, results))}
