"""Does the GNP keep up with its particle filter? A paired comparison on the same grasps.

A particle filter that replays the GNP's acquired grasps (`Point.replay`) sees exactly the grasps
and labels the GNP saw, object by object, so the two beliefs' per-object APs pair up. Medians
over a hundred test objects move by a few hundredths between runs, as much as the paper's "about
as well as" leaves room for, so each gap comes with a percentile-bootstrap 95 % interval that
resamples test objects (the pairs together):
- `median_gap`: median GNP AP − median PF AP, the difference Fig. 4 shows;
- `mean_gap`: the mean over objects of GNP AP − PF AP, the paired statistic (docs/design.md §8).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

if TYPE_CHECKING:
    from gnp.evaluation.runner import Point

PARITY_FILE = "parity.csv"
COLUMNS = ("family", "gnp", "pf", "step", "objects", "median_gap", "median_gap_lo", "median_gap_hi",
           "mean_gap", "mean_gap_lo", "mean_gap_hi")


def bootstrap_gaps(gnp_ap: np.ndarray, pf_ap: np.ndarray, n_boot: int, rng: np.random.Generator,
                   level: float = 0.95) -> dict[str, float]:
    """Median and mean gap of paired per-object APs with their percentile-bootstrap intervals."""
    n = len(gnp_ap)
    idx = rng.integers(0, n, size=(n_boot, n))
    a, b = gnp_ap[idx], pf_ap[idx]
    medians = np.median(a, axis=1) - np.median(b, axis=1)
    means = (a - b).mean(axis=1)
    tails = [(1 - level) / 2, (1 + level) / 2]
    (mlo, mhi), (alo, ahi) = np.quantile(medians, tails), np.quantile(means, tails)
    return {"median_gap": float(np.median(gnp_ap) - np.median(pf_ap)), "median_gap_lo": float(mlo),
            "median_gap_hi": float(mhi), "mean_gap": float((gnp_ap - pf_ap).mean()),
            "mean_gap_lo": float(alo), "mean_gap_hi": float(ahi)}


def parity_table(results: dict[tuple[str, Point], pd.DataFrame], source: Point, n_boot: int = 2000,
                 seed: int = 0) -> pd.DataFrame:
    """One row per (family, replaying PF point, scored step): the GNP point `source` against each
    particle filter that replayed its grasps, over the objects where both APs are defined.

    Empty (with `COLUMNS`) when the sweep has no replaying filter."""
    rng = np.random.default_rng(seed)
    rows = []
    for (family, point), pf in sorted(results.items(), key=lambda kv: (kv[0][0], kv[0][1].key)):
        if not point.replay or (family, source) not in results:
            continue
        gnp = results[(family, source)]
        pairs = gnp.merge(pf, on=["object_id", "step"], suffixes=("_gnp", "_pf"))
        pairs = pairs[pairs["scored_gnp"] & pairs["ap_gnp"].notna() & pairs["ap_pf"].notna()]
        for step, rows_ in pairs.groupby("step"):
            gaps = bootstrap_gaps(rows_["ap_gnp"].to_numpy(float), rows_["ap_pf"].to_numpy(float), n_boot, rng)
            rows.append({"family": family, "gnp": source.key, "pf": point.key, "step": int(step),
                         "objects": len(rows_), **gaps})
    return pd.DataFrame(rows, columns=list(COLUMNS))
