"""The whole pipeline flow on a tiny config, checked through what it leaves in MLflow."""

from __future__ import annotations

from collections import Counter

import mlflow
import pandas as pd
import pytest

from gnp.evaluation.names import STEP_METRICS
from gnp.tracking import UI_VIEW

TINY = {
    "name": "tiny-pipeline", "seed": 1, "objects_per_chunk": 3, "runner": {"workers": 2},
    "families": [{"name": "boxes", "train_geometries": 4, "test_geometries": 2,
                  "dynamics_per_geometry": 1}],
    "grasps": {"train_per_object": 8, "val_per_object": 3, "eval_per_object": 8, "pool_per_object": 6},
    "features": {"global_points": 16, "local_points": 8},
    "model": {"global_widths": [16], "local_widths": [16], "encoder_widths": [32],
              "decoder_widths": [32, 16]},
    "train": {"epochs": 2, "batch_size": 2, "targets": 3},
    "evaluation": {"n_steps": 3, "steps": [0, 1, 3], "pool_size": 3, "particle_counts": [10],
                   "pf_sources": ["replay"], "demo_pool": 20},
}
FIGURES = {f"figures/{name}" for name in (
    "fig4_gnp_vs_pf.png", "fig5_pf_particles.png", "fig6_steps_to_success.png",
    "fig7_ig_vs_random.png", "fig8_planners.png", "fig9_pf_planning.png", "fig5_front.png")}


@pytest.fixture(scope="module")
def pipeline_run(tiny_pipeline):
    """The session's tiny pipeline (`conftest.tiny_pipeline`), its store made MLflow's default."""
    mlflow.set_tracking_uri(tiny_pipeline.tracking_uri)
    return tiny_pipeline.work, tiny_pipeline.report


def runs(stage: str):
    return mlflow.search_runs(experiment_names=["tiny-pipeline"],
                              filter_string=f"tags.`gnp.stage` = '{stage}'", output_format="list")


def test_every_stage_leaves_runs(pipeline_run):
    assert len(runs("dataset")) == 1
    assert {r.data.tags["gnp.kind"] for r in runs("train")} == {"gnp", "observation"}
    assert len(runs("sweep")) == 1
    # GNP random + IG, PF sis + ibis replaying the GNP's grasps; two planners each
    assert len(runs("evaluate")) == 4 * 2


def test_evaluate_runs_carry_spec_params_and_step_metrics(pipeline_run):
    client = mlflow.MlflowClient()
    parent = runs("sweep")[0].info.run_id
    for run in runs("evaluate"):
        assert run.data.tags["mlflow.parentRunId"] == parent
        params = run.data.params
        assert {"belief", "strategy", "n_particles", "pf_algorithm", "planner", "family"} <= set(params)
        assert not {"method", "pf_method"} & set(params), "the old names are no longer logged"
        assert params["belief"] in {"gnp", "pf"} and params["planner"] in {"mc", "ml"}
        gnp_spec = {"gnp_samples", "gnp_refine_steps", "gnp_importance_samples", "gnp_information_gain"}
        assert (gnp_spec <= set(params)) == (params["belief"] == "gnp"), "GNP runs log their belief's spec"
        assert set(STEP_METRICS) - {"minforce_regret"} <= set(run.data.metrics)
        steps = [m.step for m in client.get_metric_history(run.info.run_id, "ap_median")]
        assert steps == [0, 1, 3]
        artifacts = [a.path for a in client.list_artifacts(run.info.run_id, "per_object")]
        assert len(artifacts) == 1 and artifacts[0].endswith(".parquet")


def test_sweep_run_has_every_figure_and_table(pipeline_run):
    work, report = pipeline_run
    client = mlflow.MlflowClient()
    parent = runs("sweep")[0].info.run_id
    figures = {a.path for a in client.list_artifacts(parent, "figures")}
    assert figures == FIGURES
    top = {a.path for a in client.list_artifacts(parent)}
    assert {"step_metrics.csv", "timings.csv", "fig10_demo.csv", "references.csv", "parity.csv", "front.csv",
            "bench.json"} <= top
    front = pd.read_csv(work / report["sweep"] / "front.csv")
    assert front["belief"].tolist() == ["gnp-ig", "pf-ibis-10-replay", "pf-sis-10-replay"]
    assert (front["reference"] == "pf-ibis-10-replay").all() and (front["objects"] == 2).all()
    assert front["update_cpu_ms"].gt(0).all() and front["ap_median_3"].between(0, 1).all(), \
        "timed by bench.json; step 3, the last scored, as the sweep scored none of 2, 5, 10, 25"
    levels = client.get_run(parent).data.metrics
    assert {f"reference.boxes.{r}_median" for r in ("ap_force", "ap_prior", "ap_oracle")} <= set(levels)
    assert "reference.boxes.reachable_f20_mean" in levels
    assert all(0 <= v <= 1 for k, v in levels.items() if k.startswith("reference."))
    assert all((work / f).stat().st_size > 10_000 for f in report["figures"])


def test_train_runs_log_per_epoch_metrics_and_register_models(pipeline_run):
    client = mlflow.MlflowClient()
    for run in runs("train"):
        history = client.get_metric_history(run.info.run_id, "val/bce")
        assert len(history) == 2
    names = {m.name for m in client.search_registered_models()}
    assert {"gnp-boxes-gnp", "gnp-boxes-observation"} <= names


def test_a_rerun_of_a_finished_pipeline_adds_nothing(tiny_pipeline):
    """The same config again, in the same folder and store: no simulation, training, evaluation
    or registration — the registry's version counts and the run counts stay, no chunk or sweep
    point is rewritten — and it returns the same results."""
    from flows.pipeline import pipeline

    t = tiny_pipeline
    client = mlflow.MlflowClient(t.tracking_uri)
    experiment = client.get_experiment_by_name("tiny-pipeline").experiment_id

    def state():
        versions = {m.name: len(client.search_model_versions(f"name = '{m.name}'"))
                    for m in client.search_registered_models()}
        runs = Counter((r.data.tags["gnp.stage"], r.info.status)
                       for r in client.search_runs([experiment], max_results=10_000))
        files = {p: p.stat().st_mtime_ns for folder in ("data", "runs") for p in (t.work / folder).rglob("*")
                 if p.is_file()}
        return versions, runs, files

    before = state()
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(t.work)
        report = pipeline(t.config, tracking_uri=t.tracking_uri)
    after = state()
    assert after[0] == before[0] and set(before[0].values()) == {1}  # one version per model
    assert after[1] == before[1] and all(status == "FINISHED" for _, status in after[1])
    assert after[2] == before[2]  # nothing in data/ or runs/ written again
    assert report == t.report


def test_gnp_evaluate_finds_the_pipelines_trainings(tiny_pipeline, tmp_path, monkeypatch):
    """`gnp evaluate` leaves the particle filters out of its sweep only: on a copy of the tiny
    pipeline's folder and store it adds one sweep of the GNP points and no training run or model
    version (a config changed before training would not find its finished trainings)."""
    import shutil

    import yaml

    from gnp.cli import main

    t = tiny_pipeline
    work = tmp_path / "work"
    shutil.copytree(t.work, work)
    path = work / "tiny.yaml"
    path.write_text(yaml.safe_dump(t.config.model_dump(mode="json")))
    uri = f"sqlite:///{work / 'mlflow.db'}"
    client = mlflow.MlflowClient(uri)
    experiment = client.get_experiment_by_name("tiny-pipeline").experiment_id

    def state() -> tuple[dict, dict]:
        versions = {m.name: len(client.search_model_versions(f"name = '{m.name}'"))
                    for m in client.search_registered_models()}
        found = client.search_runs([experiment], max_results=10_000)
        stages = Counter(r.data.tags["gnp.stage"] for r in found)
        return versions, stages

    before = state()
    monkeypatch.chdir(work)
    assert main(["evaluate", str(path), "--dataset", str(work / t.report["dataset"]),
                 "--tracking-uri", uri]) == 0
    after = state()
    assert after[0] == before[0]
    # GNP random + IG, two planners each
    assert after[1] - before[1] == Counter({"sweep": 1, "evaluate": 2 * 2})


def test_experiment_opens_on_runs_and_versions_name_their_runs(pipeline_run):
    """The experiment is tagged as model training, and the links gnp writes open MLflow 3.18's UI
    in its Model training view (`UI_VIEW`: without it a fresh browser opens the GenAI pages);
    each registered version's description links its training run and the sweep that evaluated it."""
    client = mlflow.MlflowClient()
    experiment = client.get_experiment_by_name("tiny-pipeline")
    assert experiment.tags["mlflow.experimentKind"] == "custom_model_development"
    sweep = runs("sweep")[0]
    for name in ("gnp-boxes-gnp", "gnp-boxes-observation"):
        (version,) = client.search_model_versions(f"name = '{name}'")
        trained = client.get_run(version.run_id)
        assert trained.data.tags["gnp.stage"] == "train"
        assert (f"[{trained.info.run_name}](#/experiments/{experiment.experiment_id}/runs/{version.run_id}"
                in version.description)
        assert f"[sweep-{sweep.data.tags['gnp.sweep_id']}](#/experiments/{experiment.experiment_id}/runs/" \
               f"{sweep.info.run_id}{UI_VIEW})" in version.description


def test_bench_family_scores_each_gaussian_family_on_the_sweeps_grasps(pipeline_run, capsys, monkeypatch):
    """`gnp bench family` replays the sweep GNP's IG grasps with IBIS and reports, per step, the
    particles' median AP and each family's paired gap with an interval that holds it."""
    import json

    from gnp.cli import main
    from gnp.evaluation.posterior_family import FAMILIES

    work, report = pipeline_run
    monkeypatch.chdir(work)
    assert main(["bench", "family", "--dataset", report["dataset"], "--models", report["models"]["boxes"],
                 "--sweep", report["sweep"], "--family", "boxes", "--objects", "3", "--particles", "50",
                 "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["objects"] >= 1 and result["particles"] == 50 and result["steps"]
    for row in result["steps"].values():
        assert 0 < row["particles_median_ap"] <= 1
        for name in FAMILIES:
            gap = row[name]
            assert gap["mean_gap_lo"] <= gap["mean_gap"] <= gap["mean_gap_hi"]
            assert -1 <= gap["mean_gap"] <= 1
