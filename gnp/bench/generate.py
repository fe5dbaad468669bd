"""`gnp bench generate`: dataset-generation throughput with 1 and with 2 worker processes.

The same Boxes objects (the Boxes config's families, grasps and labeller, fewer geometries) are
generated through the real flow into two fresh folders; labels/s comes from the chunk phase's
wall time in each manifest, so Prefect's server start-up is left out but worker start-up is not.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from gnp.config import Config, load_config
from gnp.runtime import prefect_server


def run(config: Path = Path("configs/boxes.yaml"), geometries: int = 48, objects_per_chunk: int = 4,
        workers: tuple[int, ...] = (1, 2), tracking_uri: str | None = None) -> dict:
    """Generate `geometries` train geometries (1 dynamics sample each) per worker count."""
    from flows.generate import generate
    from gnp.data.generate import read_manifest

    base = load_config(config)
    family = base.families[0].model_copy(update={"train_geometries": geometries, "test_geometries": 0,
                                                 "dynamics_per_geometry": 1})
    cfg = Config.model_validate(base.model_dump() | {
        "name": f"bench-{base.name}", "objects_per_chunk": objects_per_chunk, "families": [family.model_dump()]})
    results = {}
    with tempfile.TemporaryDirectory() as tmp, prefect_server():
        uri = tracking_uri or f"sqlite:///{Path(tmp) / 'mlflow.db'}"
        for n in workers:
            manifest = read_manifest(generate(cfg, out=Path(tmp) / f"w{n}", workers=n, tracking_uri=uri))
            results[n] = {"wall_s": manifest["wall_s"], "labels": manifest["counts"]["grasps"],
                          "labels_per_s": manifest["labels_per_s"]}
    out = {"bench": "generate", "config": str(config), "geometries": geometries,
           "objects_per_chunk": objects_per_chunk, "workers": results}
    if 1 in results and 2 in results:
        out["speedup_2_vs_1"] = results[2]["labels_per_s"] / results[1]["labels_per_s"]
    return out
