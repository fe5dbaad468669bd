"""`gnp bench sim`: labelling speed, fast vs reference mode on the same grasps, and agreement.

Per family, objects are made exactly as the dataset makes them (same geometries, dynamics and
grasp distribution); each grasp is labelled by both modes in the same process. Agreement is
reported overall and away from the slip threshold F* = m·a / (2μ), where labels are chaotic
(SPEC §2): "away" means |F / F* − 1| > 0.25.
"""

from __future__ import annotations

import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from gnp.config import Config
from gnp.data.objects import ObjectSpec, geometry_for
from gnp.objects import sample_dynamics
from gnp.sim.grasps import GraspError, sample_grasps
from gnp.sim.labeller import Labeller

AWAY_FROM_THRESHOLD = 0.25


def _bench_family(family: str, n_grasps: int, per_object: int, seed: int) -> dict:
    cfg = Config.model_validate({
        "name": "bench-sim", "seed": seed,
        "families": [{"name": family, "train_geometries": 10_000, "test_geometries": 0}],
    })
    fast = Labeller(cfg.label)
    ref = Labeller(cfg.label.model_copy(update={"mode": "reference"}))
    y_fast, y_ref, ratio = [], [], []
    wall = {"fast": 0.0, "reference": 0.0}
    cpu = {"fast": 0.0, "reference": 0.0}
    index = 0
    while sum(len(y) for y in y_fast) < n_grasps:
        spec = ObjectSpec(family, "train", index, 0)
        index += 1
        geometry = geometry_for(cfg.family(family), spec.geometry_index, seed)
        dynamics = sample_dynamics(geometry, spec.rng(seed, 0), cfg.dynamics)
        fast.load(geometry, dynamics)
        ref.load(geometry, dynamics)
        want = min(per_object, n_grasps - sum(len(y) for y in y_fast))
        try:
            grasps = sample_grasps(geometry, want, spec.rng(seed, 1), cfg.grasps, fast.collides)
        except GraspError:
            continue
        for name, labeller, out in (("fast", fast, y_fast), ("reference", ref, y_ref)):
            w, c = time.perf_counter(), time.process_time()
            labels, _ = labeller.label(grasps)
            wall[name] += time.perf_counter() - w
            cpu[name] += time.process_time() - c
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
        "s_per_label_fast_wall": wall["fast"] / n,
        "s_per_label_reference_wall": wall["reference"] / n,
        "speedup_cpu": cpu["reference"] / cpu["fast"],
        "speedup_wall": wall["reference"] / wall["fast"],
    }


def run(n_grasps: int = 500, families: tuple[str, ...] = ("boxes", "shapenet_style"),
        per_object: int = 10, seed: int = 0, workers: int = 2) -> dict:
    """Benchmark each family (one process per family, at most `workers` at a time)."""
    args = [(f, n_grasps, per_object, seed) for f in families]
    if workers <= 1 or len(families) == 1:
        results = [_bench_family(*a) for a in args]
    else:
        with ProcessPoolExecutor(max_workers=min(workers, len(families))) as pool:
            results = list(pool.map(_bench_family, *zip(*args)))
    return {"bench": "sim", "seed": seed, "families": dict(zip(families, results))}
