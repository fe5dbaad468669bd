"""Dataset generation: layout, resume after a kill, reuse, clear errors, MLflow tracking."""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import platform
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import mlflow
import numpy as np
import pandas as pd
import pybullet_data
import pytest
import trimesh
import yaml

from gnp.config import Config, ConfigError, load_config
from gnp.data import generate as gen
from gnp.data import store
from gnp.data.dataset import GraspDataset
from gnp.model_config import GRASP_DIM

# The table columns that docs/design.md §9 keeps stable.
STABLE_OBJECT_COLUMNS = {"object_id", "geometry_id", "family", "mass", "friction",
                         "com_x", "com_y", "com_z", "split"}
STABLE_GRASP_COLUMNS = {"object_id", "grasp_id", "force", "label", "role",
                        "p1_x", "p1_y", "p1_z", "p2_x", "p2_y", "p2_z"}

TINY = {
    "name": "tiny", "seed": 5, "objects_per_chunk": 2,
    "families": [
        {"name": "boxes", "train_geometries": 2, "test_geometries": 1, "dynamics_per_geometry": 2},
        {"name": "shapenet_style", "train_geometries": 1, "test_geometries": 1,
         "dynamics_per_geometry": 1, "shapes": ["cylinder", "box_union"]},
    ],
    "grasps": {"train_per_object": 4, "val_per_object": 2, "eval_per_object": 3, "pool_per_object": 3},
    "features": {"global_points": 16, "local_points": 8},
}


SMALL = dict(TINY, name="small", objects_per_chunk=1, families=[
    {"name": "boxes", "train_geometries": 1, "test_geometries": 0, "dynamics_per_geometry": 1},
    {"name": "shapenet_style", "train_geometries": 1, "test_geometries": 1, "dynamics_per_geometry": 1,
     "shapes": ["cylinder", "box_union"]}])
"""Three objects in three chunks: boxes and trimesh shapes (point sampling), for digest tests."""


def tiny() -> Config:
    return Config.model_validate(TINY)


def generate_in_process(cfg: Config, out: Path, workers: int = 1, uri: str | None = None) -> Path:
    from flows.generate import generate

    return generate(cfg, out=out, workers=workers, tracking_uri=uri)


def read_all(root: Path) -> tuple[pd.DataFrame, pd.DataFrame, np.ndarray, np.ndarray]:
    return (pd.read_parquet(root / store.OBJECTS), pd.read_parquet(root / store.GRASPS),
            np.load(root / store.OBJECT_CLOUDS), np.load(root / store.LOCAL_CLOUDS))


def assert_same_dataset(a: Path, b: Path) -> None:
    oa, ga, ca, la = read_all(a)
    ob, gb, cb, lb = read_all(b)
    pd.testing.assert_frame_equal(oa, ob)
    pd.testing.assert_frame_equal(ga, gb)
    assert np.array_equal(ca, cb) and np.array_equal(la, lb)


def test_library_steps_write_spec_layout(tmp_path):
    cfg = tiny()
    chunks = gen.plan(cfg)
    summaries = [gen.run_chunk(cfg, tmp_path, i, c) for i, c in enumerate(chunks)]
    manifest = gen.finish(cfg, tmp_path, summaries, wall_s=1.0)
    objects, grasps, clouds, local = read_all(tmp_path)
    assert STABLE_OBJECT_COLUMNS <= set(objects.columns)
    assert STABLE_GRASP_COLUMNS <= set(grasps.columns)
    assert set(objects["family"]) == {"boxes", "shapenet_style"}
    assert set(grasps["role"]) == {"train", "val", "eval", "pool"}
    assert not objects["object_id"].duplicated().any()
    assert not grasps[["object_id", "grasp_id"]].duplicated().any()
    assert clouds.shape == (len(objects), 16, 3) and local.shape == (len(grasps), 8, 3)
    assert manifest["counts"]["objects"] == len(objects) == 2 * 3 + 2
    assert manifest["dataset_hash"] == gen.dataset_hash(cfg)
    per_object = grasps.groupby("object_id").size()
    train_ids = objects.loc[objects["split"] == "train", "object_id"]
    assert (per_object[train_ids] == 6).all()
    # reusing finished chunks does no work and gives the same files
    again = [gen.run_chunk(cfg, tmp_path, i, c) for i, c in enumerate(chunks)]
    assert all(s["reused"] for s in again)
    test = GraspDataset(tmp_path, "test", ("eval",))
    item = test[0]
    assert item["grasps"].shape == (3, GRASP_DIM) and item["local"].shape == (3, 8, 3)
    assert item["object_cloud"].shape == (16, 3) and item["dynamics"].shape == (5,)


def test_corrupt_chunk_is_rebuilt(tmp_path):
    cfg = tiny()
    chunk = gen.plan(cfg)[0]
    gen.run_chunk(cfg, tmp_path, 0, chunk)
    before = (store.chunk_dir(tmp_path, 0) / store.GRASPS).read_bytes()
    (store.chunk_dir(tmp_path, 0) / store.LOCAL_CLOUDS).write_bytes(b"garbage")
    assert store.read_done(tmp_path, 0) is None
    assert gen.run_chunk(cfg, tmp_path, 0, chunk)["reused"] is False
    assert (store.chunk_dir(tmp_path, 0) / store.GRASPS).read_bytes() == before


def test_chunk_digests_are_recorded_and_a_changed_chunk_is_reported(tmp_path, monkeypatch, caplog):
    """done.json and the manifest record each chunk's content digest (the same, computed before
    writing and from the files read back); a resume that rebuilds a chunk into other content, or
    meets a chunk that differs from the manifest, warns naming the chunk and what differs, and the
    new manifest lists it."""
    from gnp.data import chunks as chunk_module

    cfg = Config.model_validate(SMALL)
    plan = gen.plan(cfg)
    summaries = [gen.run_chunk(cfg, tmp_path, i, c) for i, c in enumerate(plan)]
    manifest = gen.finish(cfg, tmp_path, summaries, 1.0)
    assert len(plan) == 3 and manifest["chunks_changed"] == {}
    assert manifest["chunk_digests"] == [store.read_done(tmp_path, i)["digest"] for i in range(3)]
    assert manifest["digest"] == store.combined_digest(manifest["chunk_digests"])
    # the digest is of the content, not of the parquet writer's encoding
    chunk = store.chunk_dir(tmp_path, 0)
    pd.read_parquet(chunk / store.GRASPS).to_parquet(chunk / "other.parquet", compression="gzip",
                                                        row_group_size=2, index=False)
    assert store.sha256(chunk / "other.parquet") != store.sha256(chunk / store.GRASPS)
    (chunk / "other.parquet").replace(chunk / store.GRASPS)
    assert store.content_digest(*store.read_files(chunk)) == manifest["chunk_digests"][0]
    (chunk / store.GRASPS).unlink()
    assert gen.run_chunk(cfg, tmp_path, 0, plan[0]).get("changed") is None  # rebuilt: the same
    assert "differs" not in caplog.text

    real = chunk_module.label_chunk

    def relabelled(cfg, chunk):  # another machine's labels for the same grasps
        objects, rejected = real(cfg, chunk)
        return [dataclasses.replace(o, labels=1 - o.labels) for o in objects], rejected

    def resampled(cfg, chunk):  # another machine's point sampling
        objects, rejected = real(cfg, chunk)
        return [dataclasses.replace(o, cloud=o.cloud + 1e-6) for o in objects], rejected

    caplog.set_level(logging.WARNING, logger="gnp.data.generate")
    (tmp_path / store.GRASPS).write_bytes(b"damaged")
    assert gen.finished(cfg, tmp_path) is None
    assert "grasps.parquet: missing or not the file" in caplog.text
    (store.chunk_dir(tmp_path, 1) / store.LOCAL_CLOUDS).unlink()
    monkeypatch.setattr(chunk_module, "label_chunk", relabelled)
    caplog.clear()
    summary = gen.run_chunk(cfg, tmp_path, 1, plan[1])
    assert summary["changed"] == "labels"
    assert "chunk 00001 differs from what" in caplog.text and "manifest.json" in caplog.text
    assert "in its labels" in caplog.text
    # chunk 2 is swapped for one made elsewhere (intact, other geometry) and reused as it is
    monkeypatch.setattr(chunk_module, "label_chunk", resampled)
    shutil.rmtree(store.chunk_dir(tmp_path, 2))
    (tmp_path / store.MANIFEST).rename(tmp_path / "manifest.saved")
    gen.run_chunk(cfg, tmp_path, 2, plan[2])
    (tmp_path / "manifest.saved").rename(tmp_path / store.MANIFEST)
    caplog.clear()
    summaries = [gen.run_chunk(cfg, tmp_path, i, c) for i, c in enumerate(plan)]
    assert [s["reused"] for s in summaries] == [True, True, True]
    # the flow hands finish the summary of the run that rebuilt chunk 1, which reported it
    again = gen.finish(cfg, tmp_path, [summaries[0], summary, summaries[2]], 1.0)
    assert again["chunks_changed"] == {"00001": "labels", "00002": "geometry"}
    assert caplog.text.count("differs from what") == 1 and "chunk 00002" in caplog.text
    assert again["chunk_digests"][0] == manifest["chunk_digests"][0]
    assert again["digest"]["content"] != manifest["digest"]["content"]
    # without a manifest, a rebuilt chunk is compared with its own earlier done.json
    (tmp_path / store.MANIFEST).unlink()
    (store.chunk_dir(tmp_path, 0) / store.OBJECT_CLOUDS).write_bytes(b"damaged")
    caplog.clear()
    assert gen.run_chunk(cfg, tmp_path, 0, plan[0])["changed"] == "geometry"
    assert "chunk 00000" in caplog.text and "00000/done.json recorded" in caplog.text


RELABEL = """
import json, sys
from pathlib import Path
import torch
from gnp.config import Config
from gnp.data import generate as gen
cfg, out = Config.model_validate(json.loads(sys.argv[1])), Path(sys.argv[2])
torch.set_num_threads(int(sys.argv[3]))
summaries = [gen.run_chunk(cfg, out, i, c) for i, c in enumerate(gen.plan(cfg))]
gen.finish(cfg, out, summaries, wall_s=1.0)
"""


OTHER_CPU = {"OPENBLAS_CORETYPE": "Prescott"} if platform.machine().lower() in ("x86_64", "amd64") else {}
"""OpenBLAS's kernels for another x86-64 CPU (SSE3 only), which it picks at run time by CPU:
before the simulator's inputs were computed without BLAS, they moved every chunk's labels."""


def test_thread_settings_and_blas_kernels_do_not_change_the_digests(tmp_path):
    """The same small dataset labelled in subprocesses with 1 and 2 BLAS/OpenMP and torch threads,
    and with another CPU's OpenBLAS kernels, has the same chunk digests (labels and geometry): the
    hash names one dataset on any machine (docs/design.md §9)."""
    digests = {}
    for name, threads, extra in (("1 thread", 1, {}), ("2 threads", 2, {}), ("other kernels", 1, OTHER_CPU)):
        env = dict(os.environ, OMP_NUM_THREADS=str(threads), MKL_NUM_THREADS=str(threads),
                   OPENBLAS_NUM_THREADS=str(threads), **extra)
        out = tmp_path / name.replace(" ", "_")
        subprocess.run([sys.executable, "-c", RELABEL, json.dumps(SMALL), str(out), str(threads)],
                       env=env, check=True, capture_output=True, timeout=300)
        digests[name] = gen.read_manifest(out)["chunk_digests"]
    for name, other in digests.items():
        differences = {i: store.digest_difference(a, b)
                       for i, (a, b) in enumerate(zip(digests["1 thread"], other, strict=True))}
        assert not any(differences.values()), f"1 thread vs {name}, by chunk: {differences}"


def test_bad_config_values_name_the_field(tmp_path):
    bad = dict(TINY, grasps={"force": [20, 5]})
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(bad))
    with pytest.raises(ConfigError, match=r"bad.yaml.*\n.*grasps.*force.*lower bound"):
        load_config(path)
    path.write_text(yaml.safe_dump(dict(TINY, families=[{"name": "boxes", "train_geometries": -1,
                                                         "test_geometries": 0}])))
    with pytest.raises(ConfigError, match="families.0.train_geometries"):
        load_config(path)
    path.write_text(yaml.safe_dump(dict(TINY, colour="red")))
    with pytest.raises(ConfigError, match="colour"):
        load_config(path)


def test_a_config_extends_another_and_variants_share_its_dataset(tmp_path, monkeypatch):
    """`extends:` merges a variant over its base (mappings key by key, lists replaced); a variant
    that changes only the model finds the base's finished dataset by its hash."""
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(TINY))
    (tmp_path / "variant.yaml").write_text(
        "extends: base.yaml\nname: variant\ntrain: {dynamics_weight: 3.0}\n")
    base, variant = load_config(tmp_path / "base.yaml"), load_config(tmp_path / "variant.yaml")
    assert variant.name == "variant" and variant.train.dynamics_weight == 3.0
    assert variant.train.epochs == base.train.epochs and variant.families == base.families
    assert variant.data_hash() == base.data_hash() and variant.hash() != base.hash()
    monkeypatch.chdir(tmp_path)
    assert gen.default_out(variant) != gen.default_out(base)
    done = gen.default_out(base)
    done.mkdir(parents=True)
    (done / store.MANIFEST).write_text("{}")
    assert gen.default_out(variant) == done
    (tmp_path / "loop.yaml").write_text("extends: loop.yaml\nname: x\n")
    with pytest.raises(ConfigError, match="loop.yaml: extends: loop.yaml extends itself"):
        load_config(tmp_path / "loop.yaml")
    (tmp_path / "orphan.yaml").write_text("extends: missing.yaml\nname: x\n")
    with pytest.raises(ConfigError, match="missing.yaml: config file not found"):
        load_config(tmp_path / "orphan.yaml")


def test_unwritable_output_fails_before_simulation(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(ConfigError, match="output folder .*file/data.*not writable"):
        gen.check_inputs(tiny(), blocker / "data")


def test_mesh_folder_with_nothing_usable_fails_at_once(tmp_path):
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    (meshes / "broken.obj").write_bytes(os.urandom(256))
    cfg = Config.model_validate(dict(TINY, families=[
        {"name": "meshes", "train_geometries": 1, "test_geometries": 0, "mesh_dir": str(meshes)}]))
    with pytest.raises(ConfigError, match=r"mesh_dir .*meshes: 0 usable meshes, 1 needed.*broken.obj"):
        gen.check_inputs(cfg, tmp_path / "out")


def test_mesh_check_loads_only_the_geometries_the_config_uses(tmp_path, monkeypatch):
    """check_inputs reads a mesh folder only until the config's geometries are found (skipping
    a broken file), and caches them: the labelling loads none of them again."""
    from gnp.data.objects import geometry_for
    from gnp.objects import loader

    monkeypatch.setenv(gen.MESH_CACHE_ENV, str(tmp_path / "cache"))
    loads = []
    real = loader._load_mesh
    monkeypatch.setattr(loader, "_load_mesh", lambda path, name: loads.append(name) or real(path, name))
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    for i in range(5):
        trimesh.creation.box(extents=[0.03 + 0.01 * i, 0.03, 0.02]).export(meshes / f"box{i}.obj")
    (meshes / "box1b.obj").write_bytes(os.urandom(256))
    cfg = Config.model_validate(dict(TINY, families=[
        {"name": "meshes", "train_geometries": 2, "test_geometries": 1, "mesh_dir": str(meshes)}]))
    gen.check_inputs(cfg, tmp_path / "out")
    assert loads == ["box0.obj", "box1.obj", "box1b.obj", "box2.obj"], "box3, box4 are not read"
    geometries = [geometry_for(cfg.family("meshes"), i, cfg.seed) for i in range(3)]
    assert [g.geometry_id for g in geometries] == ["box0", "box1", "box2"]
    assert len(loads) == 4, "the geometries come from the mesh cache"


def test_meshes_family_reads_pybullet_random_urdfs_as_they_ship(tmp_path):
    """A meshes family pointed at a nested collection (pybullet's `random_urdfs/NNN/NNN.urdf`,
    three of its objects): checked, labelled and stored under ids from the relative paths."""
    meshes = tmp_path / "random_urdfs"
    for name in ("000", "001", "002"):
        shutil.copytree(Path(pybullet_data.getDataPath()) / "random_urdfs" / name, meshes / name)
    cfg = Config.model_validate(dict(TINY, name="random_urdfs", families=[
        {"name": "meshes", "train_geometries": 2, "test_geometries": 1, "dynamics_per_geometry": 1,
         "mesh_dir": str(meshes)}]))
    out = tmp_path / "ds"
    gen.check_inputs(cfg, out)
    summaries = [gen.run_chunk(cfg, out, i, c) for i, c in enumerate(gen.plan(cfg))]
    manifest = gen.finish(cfg, out, summaries, wall_s=1.0)
    objects, grasps, clouds, local = read_all(out)
    assert manifest["rejected"] == {}
    assert list(objects["geometry_id"]) == ["000/000", "001/001", "002/002"]
    assert list(objects["split"]) == ["train", "train", "test"] and set(objects["family"]) == {"meshes"}
    assert grasps.groupby("object_id").size().tolist() == [6, 6, 6]
    assert set(grasps["role"]) == {"train", "val", "eval", "pool"}
    assert clouds.shape == (3, 16, 3) and local.shape == (len(grasps), 8, 3)
    assert np.abs(clouds).max() * cfg.features.scale < 0.1, "clouds at the URDF scale (metres)"


def test_flow_tracks_dataset_and_reuses_it(prefect_harness, tmp_path, tracking_uri):
    cfg = tiny()
    root = generate_in_process(cfg, tmp_path / "ds", workers=2, uri=tracking_uri)
    manifest = json.loads((root / store.MANIFEST).read_text())
    assert manifest["chunks_reused"] == 0
    single = generate_in_process(cfg, tmp_path / "ds1", workers=1, uri=tracking_uri)
    assert_same_dataset(root, single)
    start = time.perf_counter()
    generate_in_process(cfg, root, uri=tracking_uri)
    assert json.loads((root / store.MANIFEST).read_text()) == manifest
    assert time.perf_counter() - start < 30
    runs = mlflow.search_runs(experiment_names=["tiny"], filter_string="tags.`gnp.stage` = 'dataset'")
    assert len(runs) == 1, "one dataset run per dataset hash, however often it is made or reused"
    run = mlflow.get_run(runs.iloc[0]["run_id"])
    assert run.data.params["seed"] == "5"
    assert run.data.metrics["objects"] == manifest["counts"]["objects"]
    assert "train.boxes.stable_fraction" in run.data.metrics
    artifacts = [a.path for a in mlflow.MlflowClient().list_artifacts(run.info.run_id)]
    assert "manifest.json" in artifacts


def test_killed_generation_resumes_to_identical_result(prefect_harness, tmp_path, tracking_uri):
    cfg_path = tmp_path / "tiny.yaml"
    cfg_path.write_text(yaml.safe_dump(TINY))
    killed = tmp_path / "killed"
    env = dict(os.environ, MLFLOW_TRACKING_URI=tracking_uri)
    proc = subprocess.Popen([sys.executable, "-m", "gnp.cli", "generate", str(cfg_path),
                             "--out", str(killed), "--workers", "1"], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    deadline = time.time() + 240
    while time.time() < deadline and store.read_done(killed, 0) is None:
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert store.read_done(killed, 0) is not None, "the run never finished a chunk"
    assert not (killed / store.MANIFEST).exists(), "the run finished before it was killed"
    generate_in_process(tiny(), killed, uri=tracking_uri)
    manifest = json.loads((killed / store.MANIFEST).read_text())
    assert manifest["chunks_reused"] >= 1
    fresh = generate_in_process(tiny(), tmp_path / "fresh", uri=tracking_uri)
    assert_same_dataset(killed, fresh)
