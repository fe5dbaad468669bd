"""The sweep's figures and tables (docs/design.md §9): written to the sweep folder and logged to its
`sweep` parent run (`gnp.evaluation.mlflow_runs`), with the reference levels and the GNP's paired
gap to its filters as metrics.

It draws with `gnp.analysis.figures`, so it is analysis, above the evaluation whose tables it
logs (docs/design.md §12); `flows/sweep.py` runs it as a Prefect task.
"""

from __future__ import annotations

from pathlib import Path

import mlflow
import pandas as pd
from mlflow.entities import Metric

from gnp import tracking
from gnp.analysis.figures import save_all
from gnp.evaluation.front import BENCH_FILE, FRONT_FILE
from gnp.evaluation.mlflow_runs import log_in_batches
from gnp.evaluation.parity import COLUMNS as PARITY_COLUMNS
from gnp.evaluation.parity import PARITY_FILE
from gnp.evaluation.reference import summary as reference_summary
from gnp.evaluation.sweep import DEMO_FILE, SweepStore


def parity_metrics(parity: pd.DataFrame) -> list[Metric]:
    """The parity table (`gnp.evaluation.parity`) as step metrics of the parent run:
    `parity.FAMILY.PF_POINT.median_gap` (and `_lo`, `_hi`, `mean_gap…`) at each scored step."""
    values = [c for c in PARITY_COLUMNS if c.startswith(("median_gap", "mean_gap"))]
    return [Metric(f"parity.{r['family']}.{r['pf']}.{name}", float(r[name]), 0, int(r["step"]))
            for _, r in parity.iterrows() for name in values]


def figures_and_tables(sweep_root: Path, parent: str, metrics: pd.DataFrame, timings: pd.DataFrame,
                       references: pd.DataFrame, parity: pd.DataFrame, front: pd.DataFrame,
                       demo: pd.DataFrame | None, note: str, tracking_uri: str | None = None) -> list[str]:
    """Figures 4–9, the front's figure and the sweep's tables (`front.csv` and the `bench.json`
    it was timed by among them), written to the sweep folder and logged to `parent` (with the
    reference levels and the GNP's gap to its filters as metrics); returns the figures' paths."""
    client = mlflow.MlflowClient(tracking.tracking_uri(tracking_uri))
    store = SweepStore(sweep_root)
    summary = [Metric(f"reference.{k}", v, 0, 0) for k, v in reference_summary(references).items()]
    summary += parity_metrics(parity)
    log_in_batches(client, parent, summary)
    client.log_artifact(parent, str(store.write_table("references.csv", references)))
    client.log_artifact(parent, str(store.write_table(PARITY_FILE, parity)))
    client.log_artifact(parent, str(store.write_table(FRONT_FILE, front)))
    if (bench := Path(sweep_root) / BENCH_FILE).is_file():
        client.log_artifact(parent, str(bench))
    figures = save_all(metrics, timings, Path(sweep_root) / "figures", note, references, front)
    for path in figures:
        client.log_artifact(parent, str(path), "figures")
    client.log_artifact(parent, str(store.write_table("step_metrics.csv", metrics)))
    client.log_artifact(parent, str(store.write_table("timings.csv", timings)))
    if demo is not None:
        client.log_artifact(parent, str(Path(sweep_root) / DEMO_FILE))
    return [str(p) for p in figures]
