# ---
# jupyter:
#   jupytext:
#     formats: ipynb,py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Analysis of a gnp experiment
#
# Loads one experiment (one config) from MLflow into pandas, redraws figures 4–9 of the paper,
# the training curves and the Fig. 10 demo, and compares two sweeps side by side. Everything comes
# from the tracking store, so this works as well against a remote `mlflow server` as against the
# local `mlflow.db` that `gnp pipeline` writes.
#
# Set the parameters below, or from the environment (how tests and headless runs do it):
#
# | variable | meaning | default |
# |---|---|---|
# | `GNP_TRACKING_URI` | MLflow store or server | `sqlite:///mlflow.db` in the repository root |
# | `GNP_EXPERIMENT` | experiment (the config's `name`) | `smoke` |
# | `GNP_SWEEP` | sweep id or run id | the newest finished sweep |
# | `GNP_COMPARE_EXPERIMENT`, `GNP_COMPARE_SWEEP` | the second sweep to compare | the previous sweep of the same experiment |
# | `GNP_OUT` | where figures and tables are written | `runs/analysis/EXPERIMENT` |
#
# Headless: `GNP_EXPERIMENT=smoke .venv/bin/jupyter execute notebooks/analysis.ipynb`.
# This notebook is paired with `notebooks/analysis.py` by jupytext: edit either, then
# `.venv/bin/jupytext --sync notebooks/analysis.py`.

# %% tags=["parameters"]
import os
from pathlib import Path

ROOT = Path.cwd().parent if Path.cwd().name == "notebooks" else Path.cwd()
tracking_uri = os.environ.get("GNP_TRACKING_URI", f"sqlite:///{ROOT / 'mlflow.db'}")
experiment = os.environ.get("GNP_EXPERIMENT", "smoke")
sweep = os.environ.get("GNP_SWEEP") or None
compare_experiment = os.environ.get("GNP_COMPARE_EXPERIMENT") or None
compare_sweep = os.environ.get("GNP_COMPARE_SWEEP") or None
out = Path(os.environ.get("GNP_OUT", ROOT / "runs" / "analysis" / experiment))

# %%
import warnings

import pandas as pd
from IPython.display import display

warnings.filterwarnings("ignore", message="IProgress not found")  # tqdm, imported by MLflow

from gnp.analysis import figures, runs, tables

# %matplotlib inline

out.mkdir(parents=True, exist_ok=True)
pd.set_option("display.precision", 3)


def show(fig, name: str) -> None:
    """Display a figure here and write it to `out` as a PNG."""
    display(fig)
    figures.save(fig, out / name)


# %% [markdown]
# ## The experiment in MLflow
#
# Its sweeps, newest first, and the one analysed here. `exp.sweep.metrics` is the tidy step-metric
# table rebuilt from the `evaluate` runs' metric histories: one row per family, point, planner and
# number of adaptation grasps (`step`), with the docs/design.md §9 metrics as columns.

# %%
display(runs.sweep_runs(experiment, tracking_uri))
exp = runs.load_experiment(experiment, tracking_uri, sweep)
s = exp.sweep
print(f"experiment {exp.name!r} (id {exp.experiment_id}) in {exp.tracking_uri}: sweep {s.sweep_id}, {s.note}")
s.metrics.head(12)

# %% [markdown]
# ## At a glance
#
# The GNP with information-gain adaptation and the Monte Carlo planner before and after the
# adaptation grasps, the largest IBIS particle filter, and the cost of one belief update.

# %%
tables.headline(s.metrics, s.timings)

# %% [markdown]
# ## Dataset and training

# %%
display(runs.dataset_summary(exp.dataset_run))
display(tables.training_summary(exp.train_runs))
show(figures.training_curves(exp.history), "training_curves.png")

# %% [markdown]
# ## Figures 4–9
#
# The same functions draw the figures of the sweep flow and of `gnp report`.

# %%
for name, fig in figures.sweep_figures(s.metrics, s.timings, s.note, s.references).items():
    show(fig, name)

# %% [markdown]
# ## Belief update timing (Fig. 5, right)

# %%
tables.timing_summary(s.timings)

# %% [markdown]
# ## The front: each belief's cost against its AP
#
# CPU ms per belief update and per information-gain choice (one thread) against the median AP and
# the paired mean AP gap to the reference filter, for the sweep's GNP, the GNPs and filters that
# replayed its grasps (`front.csv` of the sweep).

# %%
if s.front is None:
    print("this sweep has no front (it predates front.csv)")
else:
    s.front.to_csv(out / "front.csv", index=False)
    show(figures.fig5_front(s.front, s.note), figures.FRONT_FIGURE)
    display(tables.front_summary(s.front))

# %% [markdown]
# ## Fig. 10: weighted blocks (the robot demo, in simulation)

# %%
if s.demo is None:
    print("this sweep has no Fig. 10 demo (evaluation.demo is off, or there is no boxes family)")
else:
    s.demo.to_csv(out / "fig10_demo.csv", index=False)
    show(figures.fig10_demo(s.demo), "fig10_demo.png")
    display(tables.demo_table(s.demo))

# %% [markdown]
# ## Two sweeps side by side
#
# Another experiment (e.g. another dataset or model config) or another sweep of this one; by default
# the previous sweep of this experiment, when there is one. Differences are B − A at each sweep's
# last step.

# %%
previous = runs.sweep_runs(experiment, tracking_uri)
previous = previous[previous["run_id"] != s.run_id]
if compare_experiment is None and compare_sweep is None and previous.empty:
    print("nothing to compare with: set GNP_COMPARE_EXPERIMENT or GNP_COMPARE_SWEEP")
else:
    other = runs.load_sweep(compare_experiment or experiment, tracking_uri,
                            compare_sweep or (None if compare_experiment else previous["run_id"].iloc[0]))
    labels = runs.labels(s, other)
    show(figures.fig_compare(s.metrics, other.metrics, labels), "comparison.png")
    comparison = tables.compare_table(s.metrics, other.metrics, labels)
    comparison.to_csv(out / "comparison.csv")
    display(comparison)

# %%
print(f"figures and tables in {out}:", ", ".join(sorted(p.name for p in out.iterdir())))
