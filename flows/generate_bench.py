"""`gnp bench generate`: dataset-generation throughput with 1 and with 2 worker processes.

The same Boxes objects (the Boxes config's families, grasps and labeller, fewer geometries) are
generated through the real flow into two fresh folders; labels/s comes from the chunk phase's
wall time in each manifest, so Prefect's server start-up is left out but worker start-up is not.
It runs the generate flow, so it sits with the flows, above `gnp.bench` (docs/design.md §12).
"""

from __future__ import annotations

import statistics
import tempfile
from pathlib import Path

from gnp.config import Config, load_config
from gnp.runtime import prefect_server


GEOMETRIES = 144
"""Geometries a run generates by default: about 100 s on one worker, so that what every run pays
once (spawning the workers and importing Prefect in them, about 3 s) is not what is measured; at
48 geometries it was a sixth of a two-worker run."""


def run(config: Path = Path("configs/boxes.yaml"), geometries: int = GEOMETRIES, objects_per_chunk: int = 4,
        workers: tuple[int, ...] = (1, 2), tracking_uri: str | None = None, repeats: int = 1) -> dict:
    """Generate `geometries` train geometries (1 dynamics sample each) per worker count, the
    worker counts alternating `repeats` times; the speed-up is the median over repeats.

    Each run also reports the chunks' own CPU seconds: on a machine whose cores share caches
    or a host, the same chunks cost more CPU when run side by side, which bounds the speed-up
    whatever the orchestration does.
    """
    from gnp.data import store
    from gnp.data.generate import read_manifest

    if repeats < 1:
        raise ValueError(f"repeats must be at least 1, got {repeats}")
    base = load_config(config)
    family = base.families[0].model_copy(update={"train_geometries": geometries, "test_geometries": 0,
                                                 "dynamics_per_geometry": 1})
    cfg = Config.model_validate(base.model_dump() | {
        "name": f"bench-{base.name}", "objects_per_chunk": objects_per_chunk, "families": [family.model_dump()]})
    runs: list[dict[int, dict]] = []
    with tempfile.TemporaryDirectory() as tmp, prefect_server():
        from flows.generate import generate  # Prefect after its server (`prefect_server`)

        uri = tracking_uri or f"sqlite:///{Path(tmp) / 'mlflow.db'}"
        for r in range(repeats):
            results = {}
            for n in workers:
                root = generate(cfg, out=Path(tmp) / f"r{r}-w{n}", workers=n, tracking_uri=uri)
                manifest = read_manifest(root)
                chunks = [store.read_done(root, i)["summary"] for i in range(manifest["chunks"])]
                results[n] = {"wall_s": manifest["wall_s"], "labels": manifest["counts"]["grasps"],
                              "labels_per_s": manifest["labels_per_s"],
                              "chunk_cpu_s": sum(c["cpu_s"] for c in chunks),
                              "chunk_wall_s": sum(c["wall_s"] for c in chunks)}
            runs.append(results)
    out = {"bench": "generate", "config": str(config), "geometries": geometries,
           "objects_per_chunk": objects_per_chunk, "repeats": repeats, "workers": runs[-1], "runs": runs}
    if 1 in workers and 2 in workers:
        speedups = [r[2]["labels_per_s"] / r[1]["labels_per_s"] for r in runs]
        out["speedups_2_vs_1"] = speedups
        out["speedup_2_vs_1"] = statistics.median(speedups)
    return out
