"""`gnp report`: one self-contained HTML page of an experiment, read without MLflow or Python.

The page shows the config, the dataset summary, training curves, figures 4–9, the GNP's paired
gap to its particle filters, the front (each belief's cost against its AP), the belief-update
timing table, the Fig. 10 demo and every MLflow
run with a link into `mlflow ui`. Figures are drawn by `gnp.analysis.figures` from what
`gnp.analysis.runs` loads, and embedded as PNG.
"""

from __future__ import annotations

import base64
import html
import io
import re
from datetime import datetime
from pathlib import Path

import matplotlib.pyplot as plt
import pandas as pd

from gnp.analysis import figures, tables
from gnp.analysis.runs import Experiment, dataset_summary, load_experiment
from gnp.atomic import open_atomic
from gnp.tracking import ui_address

DEFAULT_UI = "http://127.0.0.1:5000"
DEFAULT_OUT = Path("runs/reports")

CAPTIONS = {
    "fig4_gnp_vs_pf.png": "GNP vs particle filter: median average precision of the grasp classifier on "
                          "the test objects per adaptation grasp, 25–75 % band.",
    "fig5_pf_particles.png": "Particle filter analysis: AP for each particle count N (left) and the time of "
                             "one belief update against the GNP's (right).",
    "fig6_steps_to_success.png": "The GNP as a grasp detector: adaptation grasps needed before the most "
                                 "feasible grasp reaches a target success rate, easy (≤20 N) and hard (≤10 N); "
                                 "the dashed line is the best rate any belief can reach on these objects.",
    "fig7_ig_vs_random.png": "Information gain vs random adaptation grasps (GNP): median AP, 25–75 % band.",
    "fig8_planners.png": "Minimum-force task with the GNP: success and normalised regret (successful grasps "
                         "only), Monte Carlo vs Most Likely planner.",
    "fig9_pf_planning.png": "Minimum-force task with particle filters of each size (Monte Carlo planner).",
    "fig5_front.png": "The front: median AP after 5 and after 10 adaptation grasps against the CPU time of "
                      "one belief update (log axis), one marker per belief.",
}

SECTIONS = {"glance": "at a glance", "figures": "figures 4–9", "parity": "GNP vs filter", "front": "front",
            "fig10": "Fig. 10",
            "timings": "timings", "training": "training", "dataset": "dataset", "runs": "MLflow runs",
            "config": "config"}

STYLE = """
body { font: 15px/1.45 system-ui, -apple-system, "Segoe UI", sans-serif; color: #1d232a;
       max-width: 1180px; margin: 2em auto; padding: 0 1.2em; }
h1 { font-size: 1.7em; margin-bottom: .2em; }
h2 { font-size: 1.3em; margin-top: 2.2em; border-bottom: 1px solid #d5dae0; padding-bottom: .2em; }
h3 { font-size: 1.05em; margin: 1.4em 0 .4em; }
code { font: .92em ui-monospace, Menlo, Consolas, monospace; background: #f1f3f5; padding: 0 .25em; }
.meta { color: #4a5561; margin: .2em 0; }
nav { margin: 1em 0; } nav a { margin-right: 1.1em; }
a { color: #0b5cad; }
table { border-collapse: collapse; margin: .6em 0 1em; font-size: .9em; }
th, td { border: 1px solid #d5dae0; padding: .25em .6em; text-align: left; vertical-align: top; }
th { background: #f1f3f5; }
table.nowrap td { white-space: nowrap; }
.wide { overflow-x: auto; }
td { font-variant-numeric: tabular-nums; }
.config { columns: 3 300px; column-gap: 1.5em; }
.config table { break-inside: avoid; width: 100%; margin-top: 0; }
.config td:first-child { color: #4a5561; white-space: nowrap; }
figure { margin: 1.2em 0 2em; }
figure img { max-width: 100%; height: auto; border: 1px solid #e3e7eb; }
figcaption { color: #4a5561; margin-top: .3em; max-width: 60em; }
.note { background: #fff8e1; border-left: 4px solid #f0b400; padding: .5em .8em; }
"""


def _png(fig: plt.Figure) -> str:
    """`fig` as a data: URI (and closed)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=figures.DPI)
    plt.close(fig)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def _figure(fig: plt.Figure, name: str, caption: str) -> str:
    return (f'<figure id="{name}"><img alt="{html.escape(name)}" src="{_png(fig)}">'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>")


def _table(df: pd.DataFrame, index: bool = False, float_format: str = "{:.3f}", escape: bool = True,
           nowrap: bool = True) -> str:
    if df.empty:
        return "<p><em>none</em></p>"
    table = df.to_html(index=index, na_rep="–", border=0, escape=escape, float_format=float_format.format,
                       justify="left", classes="nowrap" if nowrap else None)
    return f'<div class="wide">{table}</div>'


def _a(url: str, text: str) -> str:
    return f'<a href="{html.escape(url)}">{html.escape(text)}</a>'


def _config(cfg: dict[str, str]) -> str:
    sections: dict[str, list[tuple[str, str]]] = {}
    for key, value in cfg.items():
        section, _, rest = key.partition(".")
        sections.setdefault(section if rest else "experiment", []).append((rest or key, value))
    parts = []
    for section, items in sections.items():
        rows = "".join(f"<tr><td>{html.escape(k)}</td><td><code>{html.escape(v)}</code></td></tr>" for k, v in items)
        parts.append(f"<table><tr><th colspan=2>{html.escape(section)}</th></tr>{rows}</table>")
    return f'<div class="config">{"".join(parts)}</div>'


def render(exp: Experiment, ui: str = DEFAULT_UI) -> str:
    """The report page of a loaded experiment, as one HTML string."""
    s = exp.sweep

    def link(run_id: str | None, text: str) -> str:
        return _a(ui_address(ui, exp.experiment_id, run_id), text)

    meta = (f'<p class="meta">{link(None, f"MLflow experiment {exp.experiment_id}")} in '
            f"<code>{html.escape(exp.tracking_uri)}</code> · sweep <code>{html.escape(s.sweep_id)}</code> "
            f"({link(s.run_id, 'run ' + s.run_id[:8])}, {html.escape(s.run.info.status.lower())}) · "
            f"{html.escape(s.note)} · generated {datetime.now():%Y-%m-%d %H:%M}</p>")
    parts = [f"<h1>gnp report: <code>{html.escape(exp.name)}</code></h1>", meta,
             "<nav>" + "".join(f'<a href="#{k}">{v}</a>' for k, v in SECTIONS.items()) + "</nav>"]

    parts.append('<h2 id="glance">At a glance</h2>')
    parts.append("<p>GNP with information-gain adaptation and the Monte Carlo planner: median AP before "
                 "and after the adaptation grasps, grasp success of the most feasible grasp under 20 N and "
                 "10 N, min-force task success; the largest IBIS particle filter; one belief update.</p>")
    parts.append(_table(tables.headline(s.metrics, s.timings), index=True, float_format="{:.3g}"))

    parts.append('<h2 id="figures">Figures 4–9</h2>')
    for name, fig in figures.sweep_figures(s.metrics, s.timings, s.note, s.references).items():
        parts.append(_figure(fig, name.removesuffix(".png"), CAPTIONS[name]))

    parts.append('<h2 id="parity">GNP vs its particle filter, object by object</h2>')
    if s.parity is None or s.parity.empty:
        parts.append("<p><em>no filter replayed the GNP's grasps in this sweep (or the sweep predates "
                     "this table)</em></p>")
    else:
        parts.append("<p>Each filter replayed the GNP's information-gain grasps, so their APs pair up per "
                     "test object. AP gap (GNP − filter) at each step, with a bootstrap 95 % interval over "
                     "test objects: the difference of the medians (Fig. 4) and the mean of the per-object "
                     "differences.</p>")
        parts.append(_table(tables.parity_summary(s.parity)))

    parts.append('<h2 id="front">The front: what each belief costs against how well it predicts</h2>')
    if s.front is None or s.front.empty:
        parts.append("<p><em>this sweep has no front (it predates it, or has no GNP with information "
                     "gain)</em></p>")
    else:
        parts.append("<p>CPU time of one belief update and of one information-gain choice among 20 "
                     "candidates (one thread, the sweep's models and first test objects), against the median "
                     "AP and the mean per-object AP gap to the reference filter, with a bootstrap 95 % "
                     "interval. The GNPs other than the sweep's own and the filters replayed its grasps, so "
                     "all pair up object by object.</p>")
        parts.append(_figure(figures.fig5_front(s.front, s.note), "fig5_front", CAPTIONS[figures.FRONT_FIGURE]))
        parts.append(_table(tables.front_summary(s.front)))

    parts.append('<h2 id="fig10">Fig. 10: weighted blocks (the robot demo, in simulation)</h2>')
    if s.demo is None:
        parts.append("<p><em>no demo in this sweep (evaluation.demo is off, or no boxes family)</em></p>")
    else:
        parts.append(_figure(figures.fig10_demo(s.demo), "fig10_demo",
                             "Success over the test trials with 5 N grasps: a geometry-only antipodal choice "
                             "and the GNP before adaptation (@0), the GNP after information-gain adaptation "
                             "grasps, and the paper's real-robot results."))
        parts.append(_table(tables.demo_table(s.demo)))

    parts.append('<h2 id="timings">Belief update timing</h2>')
    parts.append("<p>Time of one belief update after a grasp, mean ± std over every update of the sweep.</p>")
    parts.append(_table(tables.timing_summary(s.timings)))

    models = {k.removeprefix("gnp.models."): v for k, v in s.run.data.tags.items()
              if k.startswith("gnp.models.")}
    if models:  # the registered versions the sweep evaluated (`gnp.models.registry`)
        items = []
        for family, label in sorted(models.items()):
            versions = [v.rsplit("/", 1) for v in label.split(",") if "/" in v]
            items.append(f"<li>{html.escape(family)}: " + " + ".join(
                _a(f"{ui.rstrip('/')}/#/models/{name}/versions/{version}", f"models:/{name}/{version}")
                for name, version in versions) + "</li>")
        parts.append("<p>Models evaluated, from the MLflow registry:</p><ul>" + "".join(items) + "</ul>")
    parts.append('<h2 id="training">Training</h2>')
    if exp.train_runs:
        parts.append(_figure(figures.training_curves(exp.history), "training_curves",
                             "Per-epoch training loss, validation BCE and validation AP of the GNP "
                             "and the particle-filter observation model."))
        summary = tables.training_summary(exp.train_runs)
        summary.insert(0, "run", [link(r.info.run_id, r.info.run_name or r.info.run_id) for r in exp.train_runs])
        parts.append(_table(summary, escape=False, nowrap=False))
    else:
        parts.append("<p><em>no training runs in this experiment (the sweep used models trained "
                     "elsewhere)</em></p>")

    parts.append('<h2 id="dataset">Dataset</h2>')
    if exp.dataset_run is None:
        parts.append("<p><em>no dataset run in this experiment</em></p>")
    else:
        d = exp.dataset_run
        parts.append(f"<p>{link(d.info.run_id, d.info.run_name or d.info.run_id)} · "
                     f"<code>{html.escape(d.data.tags.get('gnp.dataset_path', ''))}</code> · "
                     f"{int(d.data.metrics.get('rejected', 0))} objects rejected</p>")
        summary = dataset_summary(d).rename(columns={"stable_fraction": "stable fraction"})
        parts.append(_table(summary))

    parts.append('<h2 id="runs">MLflow evaluate runs</h2>')
    points = tables.point_summary(s.metrics, s.points)
    points.insert(0, "run", [link(r, n) for r, n in zip(points["run_id"], points["run_name"], strict=True)])
    parts.append(_table(points.drop(columns=["run_id", "run_name"]), escape=False))
    parts.append(f'<p class="note">Links open <code>mlflow ui</code> on its default address {html.escape(ui)}: '
                 f"start it with <code>mlflow ui --backend-store-uri {html.escape(exp.tracking_uri)}</code>.</p>")

    parts.append('<h2 id="config">Config</h2>')
    parts.append(_config(exp.config) if exp.config else "<p><em>no config logged</em></p>")

    title = f"gnp report: {html.escape(exp.name)}"
    return (f'<!doctype html><html lang="en"><head><meta charset="utf-8"><title>{title}</title>'
            f"<style>{STYLE}</style></head><body>{''.join(parts)}</body></html>\n")


def write_report(experiment: str, out: Path = DEFAULT_OUT, tracking_uri: str | None = None,
                 sweep: str | None = None, ui: str = DEFAULT_UI) -> Path:
    """Load `experiment` from MLflow and write `out/EXPERIMENT-report.html`; returns its path.

    Raises `gnp.analysis.runs.AnalysisError` when the experiment or its sweep does not exist.
    """
    page = render(load_experiment(experiment, tracking_uri, sweep), ui)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{re.sub(r'[^A-Za-z0-9_.-]+', '_', experiment)}-report.html"
    with open_atomic(path, "wb") as f:
        f.write(page.encode("utf-8"))
    return path
