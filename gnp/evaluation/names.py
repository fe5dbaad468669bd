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

OLD_NAMES = {"method": "belief", "pf_method": "pf_algorithm"}
"""The names sweeps from before the rename used → the current ones, for a point's belief (gnp, pf)
and its particle-filter algorithm (sis, ibis). New sweeps write only the current names; whatever
reads old sweeps' params or tables takes them through `current_names`."""


def point_params(family: str, point: Point, planner: str) -> dict[str, str]:
    """The params of one `evaluate` run; `pf_algorithm` is empty for the GNP, and a GNP of the
    front that replays the sweep's grasps adds its `importance_samples`."""
    pf_algorithm = point.pf_algorithm if point.belief == "pf" else ""
    front = {} if point.importance_samples is None else {"importance_samples": str(point.importance_samples)}
    return {"belief": point.belief, "strategy": point.strategy, "n_particles": str(point.n_particles),
            "pf_algorithm": pf_algorithm, "replay": str(point.replay), "planner": planner,
            "family": family, "point": point.key, **front}


def sweep_gnp(table: pd.DataFrame) -> pd.Series:
    """Rows of `table` (step metrics or timings) of the sweep's own GNP points (`gnp-STRATEGY`),
    not of the front's GNPs that replay its grasps (`gnp-isK-replay`), which figures 4–9 leave out."""
    gnp = table["belief"] == "gnp"
    return gnp & ~table["key"].astype(str).str.endswith("-replay") if "key" in table else gnp


def current_names(table: pd.DataFrame) -> pd.DataFrame:
    """A copy of `table` (evaluate-run params, step metrics or timings, as logged by any sweep)
    under the current names only: each old column of `OLD_NAMES` fills its current one in rows
    that lack it (a sweep from before the rename, or one that wrote both) and is dropped."""
    table = table.copy()
    for old, new in OLD_NAMES.items():
        if old in table:
            table[new] = table[old] if new not in table else table[new].fillna(table[old])
    return table.drop(columns=[old for old in OLD_NAMES if old in table])
