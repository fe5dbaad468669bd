"""Every Prefect task of `flows/`, called as a plain function (`task.fn(...)`) on tiny inputs: what
it returns and what it writes, with no Prefect server and no flow. A lab that adds a task to a
flow tests it the same way.

The tasks run in the order a pipeline runs them, each on what the ones before left: chunks →
dataset run → trainings (registered) → sweep run → points, references, demo → MLflow runs → figures.
"""

from __future__ import annotations

from pathlib import Path

import mlflow
import numpy as np
import pandas as pd
import pytest

from flows.generate import label_chunk_task, track_dataset
from flows.sweep import (
    bench_front,
    demo_table,
    evaluate_point,
    figures_and_tables,
    log_points,
    merge_point,
    parent_run,
    reference_levels,
)
from flows.train import train_task
from gnp.config import Config
from gnp.evaluation import runner
from gnp.data import generate as gen
from gnp.evaluation.front import BENCH_FILE, FRONT_FILE, front_table
from gnp.evaluation.beliefs import belief_params
from gnp.evaluation.demo import run_demo
from gnp.evaluation.parity import parity_table
from gnp.evaluation.sweep import (
    PARENT_FILE,
    REPLAY_SOURCE,
    SweepStore,
    metrics_table,
    points,
    sweep_id,
    timing_table,
)
from gnp.models import registry
from gnp.models.datamodule import GraspDataModule

CONFIG = {
    "name": "tiny-tasks", "seed": 2, "objects_per_chunk": 3,
    "families": [{"name": "boxes", "train_geometries": 2, "test_geometries": 2,
                  "dynamics_per_geometry": 1}],
    "grasps": {"train_per_object": 6, "val_per_object": 3, "eval_per_object": 6, "pool_per_object": 4},
    "features": {"global_points": 16, "local_points": 8},
    "model": {"global_widths": [16], "local_widths": [16], "encoder_widths": [16],
              "decoder_widths": [16, 16]},
    "train": {"epochs": 1, "batch_size": 2, "targets": 2},
    "evaluation": {"n_steps": 2, "steps": [0, 2], "pool_size": 2, "particle_counts": [5],
                   "pf_sources": ["replay"], "pf_algorithms": ["sis"], "demo_pool": 20},
}


@pytest.fixture(scope="module")
def cfg() -> Config:
    return Config.model_validate(CONFIG)


@pytest.fixture(scope="module")
def uri(tmp_path_factory: pytest.TempPathFactory) -> str:
    return f"sqlite:///{tmp_path_factory.mktemp('tasks-mlflow') / 'mlflow.db'}"


@pytest.fixture(scope="module")
def dataset(cfg: Config, tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[dict]]:
    """The dataset made chunk by chunk with `label-chunk`."""
    root = tmp_path_factory.mktemp("tasks-data") / "tiny"
    summaries = [label_chunk_task.fn(cfg, root, i, chunk) for i, chunk in enumerate(gen.plan(cfg))]
    gen.finish(cfg, root, summaries, wall_s=1.0)
    return root, summaries


def count_runs(uri: str, stage: str) -> int:
    client = mlflow.MlflowClient(uri)
    experiment = client.get_experiment_by_name(CONFIG["name"])
    if experiment is None:
        return 0
    return len(client.search_runs([experiment.experiment_id], f"tags.`gnp.stage` = '{stage}'"))


def test_label_chunk_writes_its_chunk_once(cfg: Config, dataset: tuple[Path, list[dict]]) -> None:
    root, summaries = dataset
    assert [s["reused"] for s in summaries] == [False] * len(summaries)
    assert sum(s["objects"] + len(s["rejected"]) for s in summaries) == 4  # 2 train + 2 test objects
    assert all(s["labels"] > 0 for s in summaries)
    assert (root / "chunks" / "00000").is_dir()
    again = label_chunk_task.fn(cfg, root, 0, gen.plan(cfg)[0])
    assert again["reused"] and again["objects"] == summaries[0]["objects"]


@pytest.fixture(scope="module")
def dataset_run(cfg: Config, dataset: tuple[Path, list[dict]], uri: str) -> str:
    return track_dataset.fn(cfg, dataset[0], gen.read_manifest(dataset[0]), uri)


def test_track_dataset_logs_one_run_with_its_dataset(cfg: Config, dataset, dataset_run: str,
                                                      uri: str) -> None:
    run = mlflow.MlflowClient(uri).get_run(dataset_run)
    assert run.data.tags["gnp.stage"] == "dataset" and run.data.tags["gnp.config_hash"] == cfg.hash()
    assert [d.dataset.name for d in run.inputs.dataset_inputs] == [dataset[0].name]
    assert track_dataset.fn(cfg, dataset[0], gen.read_manifest(dataset[0]), uri) == dataset_run
    assert count_runs(uri, "dataset") == 1


@pytest.fixture(scope="module")
def trained(cfg: Config, dataset, dataset_run: str, uri: str, tmp_path_factory: pytest.TempPathFactory,
            ) -> dict:
    """Both models of the family, trained by `train-model` in a folder of their own (./runs)."""
    work = tmp_path_factory.mktemp("tasks-runs")
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(work)
        return {kind: train_task.fn(cfg, dataset[0], "boxes", kind, uri)
                for kind in ("gnp", "observation")} | {"work": work}


def test_train_model_registers_a_version_with_aliases_once(cfg: Config, dataset, trained: dict,
                                                            uri: str, tmp_path: Path,
                                                            monkeypatch) -> None:
    client = mlflow.MlflowClient(uri)
    gnp = trained["gnp"]
    assert gnp.model_uri == "models:/gnp-boxes-gnp/1" and not gnp.reused
    assert set(client.get_registered_model("gnp-boxes-gnp").aliases) == {"champion", "tiny-tasks-latest"}
    version = client.get_model_version("gnp-boxes-gnp", "1")
    assert version.tags["gnp.config_hash"] == cfg.hash() and version.tags["gnp.weights_sha256"]
    run = client.get_run(gnp.run_id)
    assert run.info.status == "FINISHED"
    assert [d.dataset.name for d in run.inputs.dataset_inputs] == [dataset[0].name]
    assert "gnp.config_hash" in run.data.tags
    # a rerun finds the finished, registered training: no new version, no new run, no evaluation
    monkeypatch.chdir(trained["work"])
    again = train_task.fn(cfg, dataset[0], "boxes", "gnp", uri)
    assert again.reused and again.model_uri == gnp.model_uri and again.run_id == gnp.run_id
    assert again.evaluation == pytest.approx(gnp.evaluation)
    assert len(client.search_model_versions("name = 'gnp-boxes-gnp'")) == 1
    assert count_runs(uri, "train") == 2


@pytest.fixture(scope="module")
def models(trained: dict, uri: str) -> registry.FamilyModels:
    return registry.resolve(trained["gnp"].model_uri, uri)


def test_registry_pairs_the_gnp_with_its_observation_model(trained: dict, models, uri: str) -> None:
    assert models.family == "boxes" and models.observation == trained["observation"].model_uri
    assert registry.resolve("models:/gnp-boxes-gnp@champion", uri) == models
    gnp, observation = registry.load_pair(models, uri)
    assert registry.weights_digest(gnp) == mlflow.MlflowClient(uri).get_model_version(
        "gnp-boxes-gnp", "1").tags["gnp.weights_sha256"]
    assert sum(p.numel() for p in observation.parameters()) > 0


def test_a_models_weights_load_from_the_store_named_not_the_global_one(
        models, uri: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A `models:/` download resolved through MLflow's global registry URI found no such model
    when the store named by `tracking_uri` was another (a sweep run from another folder)."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("MLFLOW_TRACKING_URI", raising=False)
    monkeypatch.delenv("MLFLOW_REGISTRY_URI", raising=False)
    previous = mlflow.get_tracking_uri()
    mlflow.set_tracking_uri(f"sqlite:///{tmp_path / 'other.db'}")
    try:
        monkeypatch.setattr(registry, "_LOADED", {})
        gnp, observation = registry.load_pair(models, uri)
    finally:
        mlflow.set_tracking_uri(previous)
    assert registry.weights_digest(gnp) == mlflow.MlflowClient(uri).get_model_version(
        "gnp-boxes-gnp", "1").tags["gnp.weights_sha256"]
    assert sum(p.numel() for p in observation.parameters()) > 0


@pytest.fixture(scope="module")
def sweep_root(cfg: Config, models, tmp_path_factory: pytest.TempPathFactory) -> Path:
    return tmp_path_factory.mktemp("tasks-sweep") / f"sweep-{sweep_id(cfg, {'boxes': models})}"


@pytest.fixture(scope="module")
def parent(cfg: Config, sweep_root: Path, dataset, models, uri: str) -> str:
    return parent_run.fn(cfg, sweep_root, sweep_id(cfg, {"boxes": models}), dataset[0],
                         {"boxes": models}, uri)


def test_sweep_run_is_made_once_and_links_its_inputs(cfg: Config, sweep_root: Path, dataset, models,
                                                     parent: str, uri: str) -> None:
    sid = sweep_id(cfg, {"boxes": models})
    assert parent_run.fn(cfg, sweep_root, sid, dataset[0], {"boxes": models}, uri) == parent
    assert (sweep_root / PARENT_FILE).read_text() == parent
    run = mlflow.MlflowClient(uri).get_run(parent)
    assert run.data.tags["gnp.models.boxes"] == "gnp-boxes-gnp/1,gnp-boxes-observation/1"
    assert [d.dataset.name for d in run.inputs.dataset_inputs] == [dataset[0].name]
    assert {m.model_id for m in run.inputs.model_inputs} == {models.gnp_model_id, models.observation_model_id}
    assert (run.data.params["gnp_samples"], run.data.params["gnp_refine_steps"],
            run.data.params["gnp_importance_samples"]) == ("32", "0", "0")


@pytest.fixture(scope="module")
def evaluated(cfg: Config, dataset, sweep_root: Path, models, uri: str) -> list[str]:
    return [evaluate_point.fn(cfg, dataset[0], sweep_root, "boxes", m, models, uri) for m in points(cfg)]


def test_evaluate_point_saves_records_and_its_own_times(cfg: Config, evaluated: list[str], sweep_root: Path,
                                                        dataset, models, uri: str) -> None:
    store = SweepStore(sweep_root)
    assert evaluated == [m.key for m in points(cfg)]
    records, acquired = store.load("boxes", REPLAY_SOURCE)
    assert {0, 2} <= set(records["step"]) and records["object_id"].nunique() == 2
    assert set(acquired) == set(records["object_id"])
    start, end = store.times("boxes", REPLAY_SOURCE)
    assert 0 < start <= end
    replaying = next(p for p in points(cfg) if p.replay)
    assert store.load("boxes", replaying)[1] == acquired, "the PF is given the GNP's grasps, in order"
    before = store.path("boxes", REPLAY_SOURCE).stat().st_mtime_ns
    assert evaluate_point.fn(cfg, dataset[0], sweep_root, "boxes", REPLAY_SOURCE, models, uri) == "gnp-ig"
    assert store.path("boxes", REPLAY_SOURCE).stat().st_mtime_ns == before  # done: not rerun


def test_a_point_in_object_shards_merges_into_its_unsharded_records(cfg: Config, evaluated, sweep_root: Path,
                                                                    dataset, models, uri: str,
                                                                    tmp_path: Path) -> None:
    whole = SweepStore(sweep_root).load("boxes", REPLAY_SOURCE)
    store = SweepStore(tmp_path)
    for k in (1, 0):
        assert evaluate_point.fn(cfg, dataset[0], tmp_path, "boxes", REPLAY_SOURCE, models, uri, (k, 2)) == "gnp-ig"
        assert store.done("boxes", REPLAY_SOURCE, (k, 2)) and not store.done("boxes", REPLAY_SOURCE)
    first = store.load("boxes", REPLAY_SOURCE, (0, 2))[0]
    assert first["object_id"].unique().tolist() == [whole[0]["object_id"].iloc[0]]
    spans = [store.times("boxes", REPLAY_SOURCE, (k, 2)) for k in (0, 1)]
    assert merge_point.fn(tmp_path, "boxes", REPLAY_SOURCE, 2) == "gnp-ig"
    merged = store.load("boxes", REPLAY_SOURCE)
    clocks = ["update_wall_s", "update_cpu_s"]
    pd.testing.assert_frame_equal(merged[0].drop(columns=clocks), whole[0].drop(columns=clocks))
    assert list(merged[1].items()) == list(whole[1].items()), "same grasps, objects in test-set order"
    assert store.times("boxes", REPLAY_SOURCE) == (spans[1][0], spans[0][1])
    assert not list((tmp_path / "points").glob("*shard*")), "shards removed once merged"
    assert store.done("boxes", REPLAY_SOURCE, (0, 2)), "a whole point has every shard done"
    with pytest.raises(FileNotFoundError, match=r"gnp-ig lacks shards \[1\] of 3"):
        other = SweepStore(tmp_path / "other")
        evaluate_point.fn(cfg, dataset[0], tmp_path / "other", "boxes", REPLAY_SOURCE, models, uri, (0, 3))
        evaluate_point.fn(cfg, dataset[0], tmp_path / "other", "boxes", REPLAY_SOURCE, models, uri, (2, 3))
        other.merge("boxes", REPLAY_SOURCE, 3)


def test_importance_weighted_gnp_points_read_the_latent_as_the_training_dynamics(
        cfg: Config, dataset, models, tmp_path: Path, uri: str) -> None:
    """`evaluation.gnp_importance_samples`: the GNP's weights take each object's prior box in the
    latent's standardised coordinates, from the training objects' θ (as its training did)."""
    assert runner.latent_stats(cfg, dataset[0], "boxes") is None, "no weights asked for"
    weighted = cfg.model_copy(update={"evaluation": cfg.evaluation.model_copy(
        update={"gnp_importance_samples": 64})})
    data = GraspDataModule(dataset[0], cfg.train, "boxes", seed=cfg.seed)
    data.setup()
    mean, std = runner.latent_stats(weighted, dataset[0], "boxes")
    assert (mean.tolist(), std.tolist()) == data.dynamics_stats()
    raw = weighted.model_copy(update={"train": cfg.train.model_copy(update={"dynamics_standardise": False})})
    assert [t.tolist() for t in runner.latent_stats(raw, dataset[0], "boxes")] == [[0.0] * 5, [1.0] * 5]
    elbo = weighted.model_copy(update={"train": cfg.train.model_copy(update={"dynamics_weight": 0.0})})
    assert runner.latent_stats(elbo, dataset[0], "boxes") is None, "a latent that is not θ: N(0, I)"
    assert evaluate_point.fn(weighted, dataset[0], tmp_path, "boxes", REPLAY_SOURCE, models, uri) == "gnp-ig"
    records, acquired = SweepStore(tmp_path).load("boxes", REPLAY_SOURCE)
    assert {0, 2} <= set(records["step"]) and records["ap"].dropna().between(0, 1).all()
    mutual = weighted.model_copy(update={"evaluation": weighted.evaluation.model_copy(
        update={"gnp_information_gain": "weighted"})})
    evaluate_point.fn(mutual, dataset[0], tmp_path / "mutual", "boxes", REPLAY_SOURCE, models, uri)
    records_mi, acquired_mi = SweepStore(tmp_path / "mutual").load("boxes", REPLAY_SOURCE)
    assert records_mi["ap"].dropna().between(0, 1).all()
    assert acquired_mi.keys() == acquired.keys() and acquired_mi != acquired, \
        "IG over the weighted draws picks its own grasps"


@pytest.fixture(scope="module")
def front_cfg(cfg: Config) -> Config:
    """The tiny config with a front: the GNP with 8 importance-weighted draws replaying its grasps."""
    return cfg.model_copy(update={"evaluation": cfg.evaluation.model_copy(
        update={"front_importance_samples": (8,)})})


def test_a_gnp_of_the_front_replays_exactly_the_grasps_the_gnp_acquired(
        front_cfg: Config, evaluated, sweep_root: Path, dataset, models, uri: str, tmp_path: Path) -> None:
    front = [p for p in points(front_cfg) if p.belief == "gnp" and p.replay]
    assert [p.key for p in front] == ["gnp-is8-replay"], "the sweep's GNP is one-pass: no gnp-is0-replay"
    store = SweepStore(tmp_path)
    store.save("boxes", REPLAY_SOURCE, *SweepStore(sweep_root).load("boxes", REPLAY_SOURCE))
    assert evaluate_point.fn(front_cfg, dataset[0], tmp_path, "boxes", front[0], models, uri) == "gnp-is8-replay"
    records, replayed = store.load("boxes", front[0])
    assert replayed == store.load("boxes", REPLAY_SOURCE)[1], "the same grasps, in the same order"
    assert {0, 2} <= set(records["step"]) and records["ap"].dropna().between(0, 1).all()


def test_the_fronts_beliefs_are_timed_once_into_bench_json(front_cfg: Config, dataset, models, uri: str,
                                                           tmp_path: Path) -> None:
    bench = bench_front.fn(front_cfg, dataset[0], tmp_path, {"boxes": models}, uri)
    timed = bench["boxes"]
    assert {"gnp", "gnp_sweep", "gnp_importance_weighted_ig", "pf", "config"} == set(timed)
    assert set(timed["gnp_importance_weighted_ig"]) == {"8"} and set(timed["pf"]) == {"sis"}
    assert set(timed["pf"]["sis"]) == {"5"} and timed["pf"]["sis"]["5"]["update"]["cpu_mean"] > 0
    assert (timed["config"]["threads"], timed["config"]["n_objects"], timed["config"]["pool_size"]) == (1, 2, 20)
    path = tmp_path / BENCH_FILE
    before = path.stat().st_mtime_ns
    assert bench_front.fn(front_cfg, dataset[0], tmp_path, {"boxes": models}, uri) == bench
    assert path.stat().st_mtime_ns == before, "kept: a rerun does not time again"


def test_reference_ap_is_kept_in_the_sweep_folder(cfg: Config, dataset, sweep_root: Path, models,
                                                  uri: str) -> None:
    table = reference_levels.fn(cfg, dataset[0], sweep_root, "boxes", models, uri)
    assert set(table["family"]) <= {"boxes"} and (sweep_root / "references-boxes.csv").is_file()
    assert {"object_id", "ap_force", "ap_prior", "ap_oracle"} <= set(table.columns)
    pd.testing.assert_frame_equal(reference_levels.fn(cfg, dataset[0], sweep_root, "boxes", models, uri),
                                  pd.read_csv(sweep_root / "references-boxes.csv"))


def test_fig10_demo_simulates_once(cfg: Config, sweep_root: Path, models, uri: str) -> None:
    table = demo_table.fn(cfg, sweep_root, models, uri)
    assert list(table["block"]) == ["block 1", "block 2"]
    counts = table.filter(like="success_").map(lambda v: int(str(v).split("/")[0]))
    assert {"success_true_dynamics", "success_any_stable"} <= set(counts.columns)
    # no pick succeeds in a trial whose candidates all slip: every count is under that ceiling
    assert bool(counts.le(counts["success_any_stable"], axis=0).all().all())
    for key, value in belief_params(cfg.evaluation, None).items():  # the sweep's GNP belief
        assert list(table[key].astype(str)) == [value, value], key
    path = sweep_root / "fig10_demo.csv"
    before = path.stat().st_mtime_ns
    pd.testing.assert_frame_equal(demo_table.fn(cfg, sweep_root, models, uri), pd.read_csv(path))
    assert path.stat().st_mtime_ns == before


def test_fig10_demo_runs_the_configs_belief(cfg: Config, models, uri: str) -> None:
    other = cfg.model_copy(update={"evaluation": cfg.evaluation.model_copy(update={
        "gnp_samples": 7, "gnp_importance_samples": 16, "gnp_information_gain": "linearised"})})
    gnp, _ = registry.load_pair(models, uri)
    table = run_demo(other, gnp, n_adapt=2, n_trials=2, n_pool=other.evaluation.demo_pool,
                     trial_pool=3, seed=other.seed)
    spec = belief_params(other.evaluation, None)
    assert spec["gnp_samples"] == "7" and spec["gnp_information_gain"] == "linearised"
    assert "success_true_dynamics" not in table and "success_any_stable" in table  # no observation model
    for key, value in spec.items():
        assert list(table[key].astype(str)) == [value, value], key


def test_fig10_demo_labels_the_blocks_under_the_protocol_asked(cfg: Config, models, uri: str) -> None:
    gnp, observation = registry.load_pair(models, uri)
    table = run_demo(cfg, gnp, observation, n_adapt=2, n_trials=2, n_pool=4, trial_pool=3, seed=cfg.seed,
                     protocol="authors")
    assert list(table["protocol"]) == ["authors", "authors"]
    counts = table.filter(like="success_").map(lambda v: int(str(v).split("/")[0]))
    assert {"success_at2_gnp", "success_at2_ibis1000", "success_true_dynamics"} <= set(counts.columns)
    assert bool(counts.le(counts["success_any_stable"], axis=0).all().all())
    assert set(table["stable_fraction_5N"] * 8) <= set(range(9))  # 8 labelled grasps per block


def test_gnp_demo_writes_the_table_and_figure_of_a_registered_gnp(cfg: Config, models, uri: str,
                                                                   tmp_path: Path) -> None:
    import yaml

    from gnp.cli import main

    path = tmp_path / "tiny.yaml"
    path.write_text(yaml.safe_dump(CONFIG))
    out = tmp_path / "fig10"
    assert main(["demo", str(path), "--model", models.gnp, "--protocol", "gnp", "--out", str(out),
                 "--tracking-uri", uri]) == 0
    table = pd.read_csv(out / "fig10_demo.csv")
    assert list(table["block"]) == ["block 1", "block 2"] and set(table["protocol"]) == {"gnp"}
    assert (out / "fig10_demo.png").stat().st_size > 0
    assert main(["demo", str(path), "--model", models.observation, "--tracking-uri", uri]) == 2  # not a GNP


def test_log_points_makes_timed_child_runs_once(cfg: Config, evaluated, sweep_root: Path, parent: str,
                                                dataset, models, uri: str) -> None:
    store = SweepStore(sweep_root)
    results = {("boxes", m): store.load("boxes", m)[0] for m in points(cfg)}
    metrics = metrics_table(results, cfg.evaluation.planners)
    made = log_points.fn(cfg, sweep_root, parent, dataset[0], {"boxes": models}, metrics, uri)
    assert len(made) == len(points(cfg)) * len(cfg.evaluation.planners)
    client = mlflow.MlflowClient(uri)
    for run_id in made:
        run = client.get_run(run_id)
        assert run.data.tags["mlflow.parentRunId"] == parent and run.info.status == "FINISHED"
        start, end = store.times(run.data.params["family"], next(
            m for m in points(cfg) if m.key == run.data.params["point"]))
        assert (run.info.start_time, run.info.end_time) == (round(start * 1000), round(end * 1000))
        assert [d.dataset.name for d in run.inputs.dataset_inputs] == [dataset[0].name]
        gnp = run.data.params["belief"] == "gnp"
        assert not {"method", "pf_method"} & set(run.data.params), "only the current names are logged"
        assert run.data.tags["gnp.model"] == (models.gnp if gnp else models.observation)
        assert [m.model_id for m in run.inputs.model_inputs] == [
            models.gnp_model_id if gnp else models.observation_model_id]
    assert log_points.fn(cfg, sweep_root, parent, dataset[0], {"boxes": models}, metrics, uri) == []


def test_sweep_figures_are_written_and_logged(cfg: Config, evaluated, sweep_root: Path, parent: str,
                                              dataset, models, uri: str) -> None:
    store = SweepStore(sweep_root)
    results = {("boxes", m): store.load("boxes", m)[0] for m in points(cfg)}
    references = reference_levels.fn(cfg, dataset[0], sweep_root, "boxes", models, uri)
    demo = demo_table.fn(cfg, sweep_root, models, uri)
    metrics = metrics_table(results, cfg.evaluation.planners)
    parity = parity_table(results, REPLAY_SOURCE, n_boot=50)
    front = front_table(results, None, REPLAY_SOURCE, cfg.evaluation, n_boot=50)
    figures = figures_and_tables.fn(sweep_root, parent, metrics, timing_table(results), references, parity,
                                    front, demo, "tiny", uri)
    assert len(figures) == 7 and all(Path(f).stat().st_size > 1000 for f in figures)
    assert pd.read_csv(sweep_root / FRONT_FILE)["belief"].tolist() == ["gnp-ig", "pf-sis-5-replay"]
    written = pd.read_csv(sweep_root / "step_metrics.csv")
    assert written[["family", "key", "planner", "step"]].equals(metrics[["family", "key", "planner", "step"]])
    for name in ("ap_median", "success_f20", "minforce_success"):
        assert np.allclose(written[name], metrics[name], equal_nan=True), name
    client = mlflow.MlflowClient(uri)
    assert {a.path for a in client.list_artifacts(parent, "figures")} == {
        f"figures/{Path(f).name}" for f in figures}
    assert {"step_metrics.csv", "timings.csv", "references.csv", "parity.csv", "front.csv",
            "fig10_demo.csv"} <= {a.path for a in client.list_artifacts(parent)}
    replayed = parity[parity["pf"] == "pf-sis-5-replay"].set_index("step")["median_gap"]
    assert not replayed.empty
    logged = client.get_metric_history(parent, "parity.boxes.pf-sis-5-replay.median_gap")
    assert {m.step: m.value for m in logged} == pytest.approx(replayed.to_dict())
