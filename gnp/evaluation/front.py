"""The front of a sweep: what each belief costs against how well it predicts (docs/design.md §8).

One row per (family, belief): the sweep's GNP (`gnp-ig`, the belief that chose the grasps), the
front's GNPs that replay its grasps (`gnp-isK-replay`: the encoder's one-pass posterior, alone or
with K importance-weighted draws) and every particle filter that replays them. Each has
- the CPU milliseconds of one belief update and of one information-gain choice among 20
  candidates, from `bench.json` (`gnp.bench.inference.run_on_sweep`: one thread, on the sweep's
  models and first test objects, while nothing else of the sweep runs);
- its median AP after 2, 5, 10 (and 25) grasps, the steps of `FRONT_STEPS` the sweep scored;
- the mean over objects of its AP − the reference filter's, with a percentile-bootstrap 95 %
  interval (`gnp.evaluation.parity.bootstrap_gaps`). Every one of these beliefs saw the same
  grasps and labels, object by object, so all pair up with the one reference: the replaying
  IBIS filter of the most particles (`pf-ibis-10000-replay` in a full sweep), else the replaying
  filter of the most particles; the column `reference` names it.

Free of torch and the models, like `gnp.evaluation.parity`, so that `gnp.analysis` reads it.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING

import numpy as np
import pandas as pd

from gnp.evaluation.parity import bootstrap_gaps

if TYPE_CHECKING:
    from gnp.config import EvaluationConfig
    from gnp.evaluation.runner import Point

FRONT_FILE = "front.csv"
BENCH_FILE = "bench.json"
"""The sweep's timing of the front's beliefs: `gnp.bench.inference.run` results by family."""
FRONT_STEPS = (2, 5, 10, 25)
KINDS = ("gnp", "gnp-one-pass", "gnp-importance", "pf")
"""The sweep's GNP; the replaying one-pass GNP; the replaying GNP with K weighted draws; a PF."""
HEAD = ("family", "belief", "kind", "importance_samples", "n_particles", "pf_algorithm",
        "update_cpu_ms", "ig_cpu_ms")
TAIL = ("reference", "objects")


def step_columns(step: int) -> tuple[str, ...]:
    """The front's columns at one step: median AP and the paired mean gap with its bounds."""
    return (f"ap_median_{step}", f"mean_gap_{step}", f"mean_gap_{step}_lo", f"mean_gap_{step}_hi")


def steps_of(front: pd.DataFrame) -> list[int]:
    """The steps a front table holds, from its columns."""
    return sorted(int(c.removeprefix("ap_median_")) for c in front.columns if c.startswith("ap_median_"))


def front_label(row: pd.Series) -> str:
    """A belief of the front in a few characters (figure markers, tables): GNP (with its K),
    one-pass, K=512, ibis 10000."""
    if row["kind"] == "pf":
        return f"{row['pf_algorithm']} {int(row['n_particles'])}"
    k = int(row["importance_samples"])
    return {"gnp": "GNP" + (f" K={k}" if k else ""), "gnp-one-pass": "one-pass"}.get(row["kind"], f"K={k}")


def front_steps(results: dict[tuple[str, Point], pd.DataFrame]) -> list[int]:
    """The steps of `FRONT_STEPS` the sweep scored; its last scored step when it scored none."""
    scored = {int(s) for r in results.values() for s in r.loc[r["scored"].astype(bool), "step"]}
    return [s for s in FRONT_STEPS if s in scored] or sorted(scored)[-1:]


def reference_point(points: Iterable[Point]) -> Point | None:
    """The filter the front pairs every belief with: the replaying IBIS filter of the most
    particles, else the replaying filter of the most particles; None without one."""
    replaying = [p for p in points if p.belief == "pf" and p.replay]
    ibis = [p for p in replaying if p.pf_algorithm == "ibis"]
    return max(ibis or replaying, key=lambda p: p.n_particles, default=None)


def kind(point: Point, source: Point) -> str:
    """The point's kind (`KINDS`), `source` being the sweep's GNP that chose the grasps."""
    if point.belief == "pf":
        return "pf"
    if point == source:
        return "gnp"
    return "gnp-importance" if point.importance_samples else "gnp-one-pass"


def _timing(bench: dict, point: Point, source: Point) -> dict | None:
    """The point's entry of one family's `bench.json` (`gnp.bench.inference.run`), if timed."""
    if point == source:
        return bench.get("gnp_sweep")
    if point.belief == "gnp":
        k = point.importance_samples
        return bench.get("gnp") if k == 0 else bench.get("gnp_importance_weighted_ig", {}).get(str(k))
    return bench.get("pf", {}).get(point.pf_algorithm, {}).get(str(point.n_particles))


def _scored(records: pd.DataFrame) -> pd.DataFrame:
    return records[records["scored"].astype(bool) & records["ap"].notna()]


def front_table(results: dict[tuple[str, Point], pd.DataFrame], bench: dict[str, dict] | None,
                source: Point, evaluation: EvaluationConfig, n_boot: int = 2000,
                seed: int = 0) -> pd.DataFrame:
    """The front of a sweep (module docstring) from its per-object records by (family, point),
    its `bench.json` by family (None: no timings) and `source`, the GNP point whose grasps the
    others replayed; `evaluation` is the sweep's section (its GNP's K). Rows in the order of
    `KINDS`, then K or (algorithm, N); a family without `source` has none."""
    steps = front_steps(results)
    rng = np.random.default_rng(seed)
    rows = []
    for family in sorted({fam for fam, _ in results}):
        if (family, source) not in results:
            continue
        front = [source] + [p for fam, p in results if fam == family and p.replay]
        front.sort(key=lambda p: (KINDS.index(kind(p, source)), p.importance_samples or 0,
                                  p.pf_algorithm, p.n_particles))
        reference = reference_point(front)
        ref = None if reference is None else _scored(results[(family, reference)])
        for point in front:
            records = _scored(results[(family, point)])
            timing = _timing((bench or {}).get(family, {}), point, source)
            pf = point.belief == "pf"
            k = evaluation.gnp_importance_samples if point == source else point.importance_samples
            row = {"family": family, "belief": point.key, "kind": kind(point, source),
                   "importance_samples": None if pf else k, "n_particles": point.n_particles if pf else None,
                   "pf_algorithm": point.pf_algorithm if pf else "",
                   "update_cpu_ms": np.nan if timing is None else 1e3 * timing["update"]["cpu_mean"],
                   "ig_cpu_ms": np.nan if timing is None else 1e3 * timing["ig"]["cpu_mean"]}
            for step in steps:
                ap, gap, lo, hi = step_columns(step)
                at = records[records["step"] == step]
                row[ap] = at["ap"].median() if len(at) else np.nan
                pairs = None if ref is None else at.merge(ref[ref["step"] == step], on="object_id",
                                                          suffixes=("", "_reference"))
                if pairs is None or pairs.empty:
                    row |= {gap: np.nan, lo: np.nan, hi: np.nan}
                    continue
                gaps = bootstrap_gaps(pairs["ap"].to_numpy(float), pairs["ap_reference"].to_numpy(float),
                                      n_boot, rng)
                row |= {gap: gaps["mean_gap"], lo: gaps["mean_gap_lo"], hi: gaps["mean_gap_hi"]}
            first = records[records["step"] == steps[0]] if steps else records.iloc[:0]
            row |= {"reference": "" if reference is None else reference.key,
                    "objects": first["object_id"].nunique()}
            rows.append(row)
    columns = [*HEAD, *(c for s in steps for c in step_columns(s)), *TAIL]
    table = pd.DataFrame(rows, columns=columns)
    return table.astype({"importance_samples": "Int64", "n_particles": "Int64", "objects": "int64"})
