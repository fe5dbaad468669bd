"""Analysis on the tiny pipeline's MLflow store: loaders, the notebook run headless, `gnp report`."""

from __future__ import annotations

import base64
import re
from pathlib import Path

import mlflow
import nbformat
import pandas as pd
import pytest
from nbclient import NotebookClient

from gnp.analysis import runs
from gnp.analysis.figures import FRONT_FIGURE, SWEEP_FIGURES
from gnp.analysis.report import write_report
from gnp.cli import main
from gnp.evaluation.names import STEP_METRICS
from gnp.tracking import UI_VIEW

NOTEBOOK = Path(__file__).resolve().parents[1] / "notebooks" / "analysis.ipynb"
COMPARE = "tiny-compare"
PNG = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def two_sweeps(tiny_pipeline):
    """The tiny pipeline plus a second sweep, in experiment `tiny-compare`, of the same models with
    a smaller candidate pool: the GNP with information gain and the Monte Carlo planner only, no
    demo (a sweep without particle filters, as `gnp evaluate` runs)."""
    from flows.sweep import sweep
    from gnp.models import registry

    t = tiny_pipeline
    ev = t.config.evaluation.model_copy(update={"pool_size": 2, "strategies": ("ig",), "planners": ("mc",),
                                                "particle_counts": (), "demo": False})
    cfg = t.config.model_copy(update={"name": COMPARE, "evaluation": ev})
    models = {fam: registry.resolve(uri, t.tracking_uri) for fam, uri in t.report["models"].items()}
    with pytest.MonkeyPatch.context() as mp:
        mp.chdir(t.work)
        sweep(cfg, t.work / t.report["dataset"], models, out=t.work / "runs" / "compare-sweep", workers=1,
              tracking_uri=t.tracking_uri)
    return t


def test_step_metrics_from_mlflow_match_the_flow_table(two_sweeps):
    t = two_sweeps
    s = runs.load_sweep(t.config.name, t.tracking_uri)
    assert s.run_id == t.report["sweep_run_id"]
    flow = pd.read_csv(t.work / t.report["sweep"] / "step_metrics.csv")
    keys = ["family", "key", "planner", "step"]
    merged = flow.merge(s.metrics, on=keys, suffixes=("_flow", "_mlflow"), validate="one_to_one")
    assert len(merged) == len(flow) == len(s.metrics)
    for name in STEP_METRICS:
        pd.testing.assert_series_equal(merged[f"{name}_flow"], merged[f"{name}_mlflow"], check_names=False)
    for name in ("belief", "strategy", "n_particles", "replay"):
        assert (merged[f"{name}_flow"] == merged[f"{name}_mlflow"]).all(), name
    assert not {"method", "pf_method"} & (set(flow) | set(s.metrics) | set(s.points) | set(s.timings))
    assert set(s.timings["key"]) == set(flow["key"])
    assert list(s.demo["block"]) == ["block 1", "block 2"]
    assert s.n_objects == 2


def test_step_metrics_read_evaluate_runs_logged_under_the_old_names():
    """A sweep logged before the rename (params `method`, `pf_method`) reads under the current names."""
    from types import SimpleNamespace as NS

    def run(run_id, **params):
        base = {"family": "boxes", "strategy": "ig", "planner": "mc", "replay": "True"}
        return NS(info=NS(run_id=run_id), data=NS(params=base | params, tags={}, metrics={"ap_median": 0.5}))

    old = [run("a", point="pf-sis-10-replay", method="pf", n_particles="10", pf_method="sis"),
           run("b", point="gnp-ig", method="gnp", n_particles="0", pf_method=""),
           run("c", point="gnp-random", belief="gnp", n_particles="0", pf_algorithm="")]  # a new one beside
    history = NS(get_metric_history=lambda run_id, name: [NS(step=3, value=0.5)])
    table = runs.step_metrics(history, old)
    assert not {"method", "pf_method"} & set(table)
    assert table[["key", "belief", "pf_algorithm"]].values.tolist() == [
        ["gnp-ig", "gnp", ""], ["gnp-random", "gnp", ""], ["pf-sis-10-replay", "pf", "sis"]]


def test_experiment_has_training_history_and_dataset(two_sweeps):
    t = two_sweeps
    exp = runs.load_experiment(t.config.name, t.tracking_uri)
    assert {(r.data.tags["gnp.family"], r.data.tags["gnp.kind"]) for r in exp.train_runs} == {
        ("boxes", "gnp"), ("boxes", "observation")}
    epochs = exp.history.groupby(["kind", "metric"])["epoch"].apply(list)
    assert epochs[("gnp", "val/bce")] == [0, 1] and epochs[("observation", "train/loss")] == [0, 1]
    summary = runs.dataset_summary(exp.dataset_run).set_index("split")
    assert summary.loc["all", "objects"] == 6 and summary.loc["test.boxes", "objects"] == 2
    assert exp.config["name"] == t.config.name and not any("/" in k for k in exp.config)


def test_notebook_runs_headless_and_writes_every_figure(two_sweeps, tmp_path, monkeypatch):
    t = two_sweeps
    out = tmp_path / "analysis"
    for key, value in {"GNP_TRACKING_URI": t.tracking_uri, "GNP_EXPERIMENT": t.config.name,
                       "GNP_COMPARE_EXPERIMENT": COMPARE, "GNP_OUT": str(out)}.items():
        monkeypatch.setenv(key, value)
    nb = nbformat.read(NOTEBOOK, as_version=4)
    assert all(not c.get("outputs") for c in nb.cells if c.cell_type == "code"), "commit it stripped"
    NotebookClient(nb, timeout=300, kernel_name="python3",
                   resources={"metadata": {"path": str(tmp_path)}}).execute()
    expected = {*SWEEP_FIGURES, FRONT_FIGURE, "training_curves.png", "fig10_demo.png", "comparison.png"}
    written = {p.name for p in out.iterdir()}
    assert expected | {"fig10_demo.csv", "comparison.csv", "front.csv"} <= written
    for name in expected:
        assert (out / name).read_bytes()[:8] == PNG and (out / name).stat().st_size > 10_000, name
    shown = sum("image/png" in o.get("data", {}) for c in nb.cells for o in c.get("outputs", []))
    assert shown == len(expected)
    comparison = pd.read_csv(out / "comparison.csv", header=[0, 1], index_col=[0, 1, 2])
    assert ("ap_median", "Δ") in comparison.columns and len(comparison) == 8  # every point of either


def _images(page: str) -> dict[str, bytes]:
    found = re.findall(r'<figure id="([\w]+)"><img alt="[^"]*" src="data:image/png;base64,([^"]+)"', page)
    return {name: base64.b64decode(data) for name, data in found}


def test_report_has_every_figure_table_and_run_link(two_sweeps, tmp_path):
    t = two_sweeps
    path = write_report(t.config.name, tmp_path, t.tracking_uri)
    assert path == tmp_path / f"{t.config.name}-report.html"
    page = path.read_text()
    images = _images(page)
    assert set(images) == {n.removesuffix(".png") for n in (*SWEEP_FIGURES, FRONT_FIGURE)} | {
        "training_curves", "fig10_demo"}
    assert all(data.startswith(PNG) and len(data) > 10_000 for data in images.values())
    assert "<script" not in page and 'src="http' not in page  # self-contained
    for text in ("Belief update timing", "PF ibis", "paper robot @10", "18/20", "objects_per_chunk",
                 "train.boxes", "validation AP (t context grasps)", "GNP AP @3", "mlflow ui --backend-store-uri",
                 "GNP vs its particle filter", "mean of GNP − PF per object", "The front", "IG CPU ms",
                 "pf-ibis-10-replay"):
        assert text in page, text
    parity = pd.read_csv(t.work / t.report["sweep"] / "parity.csv")
    assert not parity.empty and set(parity["gnp"]) == {"gnp-ig"}
    for r in parity.itertuples():
        assert f"{r.mean_gap:+.3f} [{r.mean_gap_lo:+.3f}, {r.mean_gap_hi:+.3f}]" in page
    client = mlflow.MlflowClient(t.tracking_uri)
    exp_id = client.get_experiment_by_name(t.config.name).experiment_id
    run_ids = [r.info.run_id for r in client.search_runs([exp_id])]
    assert len(run_ids) == 1 + 2 + 1 + 8  # dataset, train ×2, sweep, evaluate ×8
    for run_id in run_ids:
        assert f'href="http://127.0.0.1:5000/#/experiments/{exp_id}/runs/{run_id}{UI_VIEW}"' in page


def test_cli_report_of_an_experiment_trained_elsewhere(two_sweeps, tmp_path, capsys):
    assert main(["report", COMPARE, "--out", str(tmp_path), "--tracking-uri", two_sweeps.tracking_uri]) == 0
    path = tmp_path / f"{COMPARE}-report.html"
    assert f"file://{path}" in capsys.readouterr().out
    page = path.read_text()
    assert "no training runs in this experiment" in page and "no demo in this sweep" in page
    assert "no filter replayed the GNP" in page
    assert len(_images(page)) == len(SWEEP_FIGURES) + 1  # figures 4-9 and the front, without filters


def test_cli_report_names_a_missing_experiment(two_sweeps, tmp_path, capsys):
    t = two_sweeps
    assert main(["report", "no-such-experiment", "--out", str(tmp_path), "--tracking-uri", t.tracking_uri]) == 2
    err = capsys.readouterr().err
    assert "experiment 'no-such-experiment' not found" in err and f"'{t.config.name}'" in err
    assert not list(tmp_path.iterdir())


def test_report_of_an_experiment_without_sweep_says_so(two_sweeps, tmp_path):
    client = mlflow.MlflowClient(two_sweeps.tracking_uri)
    client.create_experiment("no-sweep-yet", artifact_location=str(tmp_path / "artifacts"))
    with pytest.raises(runs.AnalysisError, match="experiment 'no-sweep-yet' has no sweep run"):
        write_report("no-sweep-yet", tmp_path, two_sweeps.tracking_uri)


def test_fig6_marks_targets_no_belief_can_reach():
    import matplotlib.pyplot as plt

    from gnp.analysis.figures import fig6_steps_to_success

    easy_rates, hard_rates = {0: 0.5, 5: 0.75, 10: 0.95}, {0: 0.3, 5: 0.5, 10: 0.65}
    metrics = pd.DataFrame([{"family": "boxes", "planner": "mc", "belief": "gnp", "strategy": s, "step": t,
                             "success_f20": easy_rates[t], "success_f10": hard_rates[t]}
                            for s in ("random", "ig") for t in easy_rates])
    references = pd.DataFrame({"family": "boxes", "object_id": ["a", "b", "c", "d", "e"],
                               "reachable_f20": [1.0] * 5, "reachable_f10": [1.0, 1.0, 1.0, 0.0, float("nan")]})
    fig = fig6_steps_to_success(metrics, None, references)
    easy, hard, relative = fig.axes
    texts = [[t.get_text() for t in ax.texts] for ax in (easy, hard, relative)]
    # targets 60, 70, 80, 85, 90 %; at ≤10 N three of the four objects with a grasp under it can hold
    assert texts[0] == ["5", "5", "10", "10", "10"] * 2
    assert texts[1] == ["10", "n/r", "—", "—", "—"] * 2, "above the 75 % ceiling: '—', below it: 'n/r'"
    assert [line.get_label() for line in hard.lines] == ["ceiling 75% (any belief)"]
    # over the three objects that can hold: 0.40, 0.67, 0.87 at 0, 5, 10 grasps
    assert texts[2] == ["5", "10", "10", "10", "n/r"] * 2 and not relative.lines
    plt.close(fig)
    without = fig6_steps_to_success(metrics, None, None)
    assert len(without.axes) == 2 and not any(ax.lines for ax in without.axes)
    plt.close(without)
