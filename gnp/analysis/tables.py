"""Tables a reader compares at a glance: belief-update timings and two sweeps side by side."""

from __future__ import annotations

import pandas as pd

COMPARE_METRICS = ("ap_median", "success_f20", "success_f10", "minforce_success", "minforce_regret")


def timing_summary(timings: pd.DataFrame) -> pd.DataFrame:
    """One row per belief (GNP, PF method × N): updates timed, wall and CPU ms per update (mean ± std)."""
    rows = []
    for r in timings.sort_values(["family", "method", "pf_method", "n_particles"]).itertuples():
        pf = r.method == "pf"
        rows.append({"family": r.family, "belief": f"PF {r.pf_method}" if pf else "GNP",
                     "particles": int(r.n_particles) if pf else None, "point": r.key,
                     "updates": int(r.updates),
                     "wall ms": f"{1e3 * r.update_wall_mean:.3g} ± {1e3 * r.update_wall_std:.2g}",
                     "CPU ms": f"{1e3 * r.update_cpu_mean:.3g} ± {1e3 * r.update_cpu_std:.2g}"})
    table = pd.DataFrame(rows, columns=["family", "belief", "particles", "point", "updates", "wall ms", "CPU ms"])
    return table.astype({"particles": "Int64"})


def _last_step(m: pd.DataFrame) -> pd.DataFrame:
    last = m.sort_values("step").groupby(["family", "key", "planner"], as_index=False).last()
    return last[["family", "key", "planner", "step", *COMPARE_METRICS]]


def compare_table(a: pd.DataFrame, b: pd.DataFrame, labels: tuple[str, str]) -> pd.DataFrame:
    """Every (family, point, planner) of either sweep at its last step, with B − A differences."""
    la, lb = labels
    merged = _last_step(a).merge(_last_step(b), on=["family", "key", "planner"], how="outer",
                                 suffixes=(f" [{la}]", f" [{lb}]"))
    columns = ["family", "key", "planner", f"step [{la}]", f"step [{lb}]"]
    for name in COMPARE_METRICS:
        merged[f"Δ {name}"] = merged[f"{name} [{lb}]"] - merged[f"{name} [{la}]"]
        columns += [f"{name} [{la}]", f"{name} [{lb}]", f"Δ {name}"]
    table = merged[columns].rename(columns={"key": "point"})
    return table.sort_values(["family", "point", "planner"], ignore_index=True)
