"""The names sweep results are read by (docs/design.md §9): the step metrics, the params of
`evaluate` runs and the columns of the sweep tables, with the older names that sweeps already in
MLflow and on disk carry.

Free of torch and the models, so that `gnp.analysis` reads results without loading either.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import pandas as pd

if TYPE_CHECKING:
    from gnp.evaluation.runner import Point

STEP_METRICS = ("ap_median", "ap_q25", "ap_q75", "success_f20", "success_f15", "success_f10",
                "minforce_success", "minforce_regret")
"""What `gnp.evaluation.runner.aggregate` gives per step, point and planner: the metrics of the
`evaluate` runs and columns of `step_metrics.csv`."""

RENAMED = {"belief": "method", "pf_algorithm": "pf_method"}
"""Current name → the name sweeps used before it, for a point's belief (gnp, pf) and its
particle-filter algorithm (sis, ibis). Sweeps write both; readers take either (`current_names`)."""


def point_params(family: str, point: Point, planner: str) -> dict[str, str]:
    """The params of one `evaluate` run; `pf_algorithm` (and `pf_method`) is empty for the GNP,
    and a GNP of the front that replays the sweep's grasps adds its `importance_samples`."""
    pf_algorithm = point.pf_algorithm if point.belief == "pf" else ""
    front = {} if point.importance_samples is None else {"importance_samples": str(point.importance_samples)}
    return {"method": point.belief, "strategy": point.strategy, "n_particles": str(point.n_particles),
            "pf_method": pf_algorithm, "replay": str(point.replay), "planner": planner,
            "family": family, "point": point.key, "belief": point.belief, "pf_algorithm": pf_algorithm,
            **front}


def sweep_gnp(table: pd.DataFrame) -> pd.Series:
    """Rows of `table` (step metrics or timings) of the sweep's own GNP points (`gnp-STRATEGY`),
    not of the front's GNPs that replay its grasps (`gnp-isK-replay`), which figures 4–9 leave out."""
    gnp = table["belief"] == "gnp"
    return gnp & ~table["key"].astype(str).str.endswith("-replay") if "key" in table else gnp


def current_names(table: pd.DataFrame) -> pd.DataFrame:
    """A copy of `table` (evaluate-run params, step metrics or timings) with every current
    column of `RENAMED`, taken from the old one in rows that a sweep from before the rename left
    without it."""
    table = table.copy()
    for new, old in RENAMED.items():
        if old in table:
            table[new] = table[old] if new not in table else table[new].fillna(table[old])
    return table
