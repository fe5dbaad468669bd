"""The names sweep results are read by (docs/design.md §9): a sweep point (`Point`, whose key
names its files and runs), the step metrics, the params of `evaluate` runs and the columns of the
sweep tables, with the older names that sweeps already in MLflow and on disk carry.

Free of torch and the models, so that `gnp.analysis` reads results, and a rerun finds a finished
sweep (`gnp.evaluation.sweep`), without loading either.
"""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from gnp.config import STRATEGIES

BELIEFS = ("gnp", "pf")
"""The two kinds of belief a point evaluates: the GNP's amortized posterior, a particle filter."""


@dataclass(frozen=True)
class Point:
    """One sweep point: a belief (`BELIEFS`), its acquisition strategy and, for a particle
    filter, its particle count, algorithm (sis, ibis) and whether it replays the GNP's grasps.

    A GNP that replays them is a belief of the front (`gnp.evaluation.front`): the encoder's
    one-pass posterior with `importance_samples` = K weighted draws (0: none,
    `gnp.evaluation.beliefs.front_options`); `importance_samples` is None for every other point,
    whose GNP is the one the config's `evaluation` section sets."""

    belief: str
    strategy: str
    n_particles: int = 0
    pf_algorithm: str = "ibis"
    replay: bool = False
    importance_samples: int | None = None

    def __post_init__(self) -> None:
        if self.belief not in BELIEFS:
            raise ValueError(f"belief must be one of {BELIEFS}, got {self.belief!r}")
        if self.strategy not in STRATEGIES:
            raise ValueError(f"strategy must be one of {STRATEGIES}, got {self.strategy!r}")
        if self.belief == "pf" and self.n_particles < 1:
            raise ValueError("a particle filter needs n_particles >= 1")
        front = self.belief == "gnp" and self.replay
        if front != (self.importance_samples is not None):
            raise ValueError("a GNP replaying the sweep's grasps needs importance_samples (0 for the "
                             "one-pass GNP), and only it takes them")
        if front and (self.importance_samples < 0 or self.strategy != "ig"):
            raise ValueError(f"a replaying GNP replays IG grasps with importance_samples >= 0, got "
                             f"{self.strategy!r}, {self.importance_samples}")

    @property
    def key(self) -> str:
        """`gnp-STRATEGY`, `gnp-isK-replay` or `pf-ALGORITHM-N-SOURCE` (docs/design.md §9): the
        name of the point's files in the sweep folder and of its `evaluate` runs, so what a
        resumed sweep reuses."""
        if self.belief == "gnp":
            return f"gnp-is{self.importance_samples}-replay" if self.replay else f"gnp-{self.strategy}"
        source = "replay" if self.replay else self.strategy
        return f"pf-{self.pf_algorithm}-{self.n_particles}-{source}"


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
