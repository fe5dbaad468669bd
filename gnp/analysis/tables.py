"""Tables a reader compares at a glance: belief-update timings, the front and two sweeps side by side."""

from __future__ import annotations

import re

import pandas as pd

from gnp.evaluation.front import front_label, steps_of
from gnp.evaluation.names import sweep_gnp

COMPARE_METRICS = ("ap_median", "success_f20", "success_f10", "minforce_success", "minforce_regret")


def _ms(seconds: float) -> str:
    """Milliseconds to three significant digits, never in scientific notation."""
    ms = 1e3 * seconds
    return f"{ms:.0f}" if abs(ms) >= 100 else f"{ms:.3g}"


def timing_summary(timings: pd.DataFrame) -> pd.DataFrame:
    """One row per belief (GNP, PF algorithm × N): updates timed, wall and CPU ms per update (mean ± std)."""
    rows = []
    for r in timings.sort_values(["family", "belief", "pf_algorithm", "n_particles"]).itertuples():
        pf = r.belief == "pf"
        rows.append({"family": r.family, "belief": f"PF {r.pf_algorithm}" if pf else "GNP",
                     "particles": str(int(r.n_particles)) if pf else "", "point": r.key,
                     "updates": int(r.updates),
                     "wall ms": f"{_ms(r.update_wall_mean)} ± {_ms(r.update_wall_std)}",
                     "CPU ms": f"{_ms(r.update_cpu_mean)} ± {_ms(r.update_cpu_std)}"})
    return pd.DataFrame(rows, columns=["family", "belief", "particles", "point", "updates", "wall ms", "CPU ms"])


def _last_step(m: pd.DataFrame) -> pd.DataFrame:
    last = m.sort_values("step").groupby(["family", "key", "planner"], as_index=False).last()
    return last[["family", "key", "planner", "step", *COMPARE_METRICS]]


def compare_table(a: pd.DataFrame, b: pd.DataFrame, labels: tuple[str, str]) -> pd.DataFrame:
    """Every (family, point, planner) of either sweep at its last step: each metric for A, B and B − A.

    Indexed by (family, point, planner); columns are (metric, A / B / Δ).
    """
    la, lb = labels
    keys = ["family", "key", "planner"]
    merged = _last_step(a).merge(_last_step(b), on=keys, how="outer", suffixes=(" a", " b"))
    columns = {("last step", la): merged["step a"], ("last step", lb): merged["step b"]}
    for name in COMPARE_METRICS:
        columns |= {(name, la): merged[f"{name} a"], (name, lb): merged[f"{name} b"],
                    (name, "Δ"): merged[f"{name} b"] - merged[f"{name} a"]}
    table = pd.DataFrame(columns)
    table.index = pd.MultiIndex.from_frame(merged[keys].rename(columns={"key": "point"}))
    return table.sort_index()


def parity_summary(parity: pd.DataFrame) -> pd.DataFrame:
    """The GNP's gap to each replaying filter (`gnp.evaluation.parity`) as a reader scans it: one
    row per (family, filter, step), each gap with its bootstrap 95 % interval."""

    def gap(r, name: str) -> str:
        return f"{r[name]:+.3f} [{r[name + '_lo']:+.3f}, {r[name + '_hi']:+.3f}]"

    rows = [{"family": r["family"], "GNP": r["gnp"], "filter (replay)": r["pf"], "step": int(r["step"]),
             "objects": int(r["objects"]), "median GNP − median PF": gap(r, "median_gap"),
             "mean of GNP − PF per object": gap(r, "mean_gap")}
            for _, r in parity.sort_values(["family", "pf", "step"]).iterrows()]
    return pd.DataFrame(rows, columns=["family", "GNP", "filter (replay)", "step", "objects",
                                       "median GNP − median PF", "mean of GNP − PF per object"])


def front_summary(front: pd.DataFrame) -> pd.DataFrame:
    """The front (`gnp.evaluation.front`) as a reader scans it: one row per (family, belief), its
    CPU ms per update and per IG choice, median AP and paired mean gap to the reference filter
    (with its bootstrap 95 % interval) at each step the front holds."""
    steps = steps_of(front)

    def gap(r, step: int) -> str:
        name = f"mean_gap_{step}"
        return "" if pd.isna(r[name]) else f"{r[name]:+.3f} [{r[name + '_lo']:+.3f}, {r[name + '_hi']:+.3f}]"

    def ms(value: float) -> str:
        return "" if pd.isna(value) else _ms(value / 1e3)

    rows = []
    for _, r in front.iterrows():
        row = {"family": r["family"], "belief": front_label(r), "point": r["belief"],
               "update CPU ms": ms(r["update_cpu_ms"]), "IG CPU ms": ms(r["ig_cpu_ms"])}
        for step in steps:
            row[f"AP @{step}"] = r[f"ap_median_{step}"]
            row[f"gap @{step}"] = gap(r, step)
        rows.append(row | {"reference": r["reference"], "objects": int(r["objects"])})
    return pd.DataFrame(rows, columns=["family", "belief", "point", "update CPU ms", "IG CPU ms",
                                       *(f"{what} @{s}" for s in steps for what in ("AP", "gap")),
                                       "reference", "objects"])


def training_summary(runs: list) -> pd.DataFrame:
    """One row per `train` run: epochs, best validation BCE, the held-out AP it was evaluated at
    and, for the GNP, the latent probe (`gnp.evaluation.probe`) on the test objects."""
    rows = []
    for run in runs:
        m, kind = run.data.metrics, run.data.tags.get("gnp.kind", "")
        if kind == "gnp":
            sizes = sorted(int(k.rsplit("_", 1)[1]) for k in m if k.startswith("eval/ap_ctx_"))
            ap = ", ".join([f"t={k}: {m[f'eval/ap_ctx_{k}']:.3f}" for k in sizes]
                           + ([f"z=0: {m['eval/ap_z0']:.3f}"] if "eval/ap_z0" in m else []))
            probe_sizes = sorted(int(k.rsplit("_", 1)[1]) for k in m if k.startswith("probe/com_r2_ctx_"))
            probe = ", ".join(
                f"k={k}: CoM R² {m[f'probe/com_r2_ctx_{k}']:.2f}, AP own {m[f'probe/ap_own_ctx_{k}']:.3f}"
                f" / other {m[f'probe/ap_other_ctx_{k}']:.3f}" for k in probe_sizes)
        else:
            ap = f"true dynamics: {m['eval/ap_dynamics']:.3f}" if "eval/ap_dynamics" in m else ""
            probe = ""
        rows.append({"family": run.data.tags.get("gnp.family", ""),
                     "model": "GNP" if kind == "gnp" else "observation model",
                     "epochs": int(m["epoch"]) + 1 if "epoch" in m else None,
                     "best val BCE": m.get("best/val_bce"), "val AP": m.get("val/ap"),
                     "validation AP (t context grasps)": ap,
                     "latent probe, test objects (k grasps)": probe})
    return pd.DataFrame(rows, columns=["family", "model", "epochs", "best val BCE", "val AP",
                                       "validation AP (t context grasps)",
                                       "latent probe, test objects (k grasps)"]).astype({"epochs": "Int64"})


METRIC_NAMES = {"ap_median": "AP median", "success_f20": "success ≤20 N", "success_f10": "success ≤10 N",
                "minforce_success": "min-force success", "minforce_regret": "min-force regret"}


def point_summary(metrics: pd.DataFrame, points: pd.DataFrame) -> pd.DataFrame:
    """One row per `evaluate` run (point × planner) with its metrics at the last adaptation step."""
    last = _last_step(metrics).rename(columns={"key": "point"})
    table = points[["run_id", "run_name", "family", "point", "planner", "belief", "strategy",
                    "n_particles"]].merge(last, on=["family", "point", "planner"], how="left")
    table["N"] = [n if b == "pf" else "" for b, n in zip(table["belief"], table["n_particles"], strict=True)]
    table = table.rename(columns={"step": "last step", **METRIC_NAMES})
    return table[["run_id", "run_name", "family", "belief", "strategy", "N", "planner", "last step",
                  *METRIC_NAMES.values()]]


def demo_table(demo: pd.DataFrame) -> pd.DataFrame:
    """The Fig. 10 table with readable headers."""
    names = {"block": "block", "mass_g": "mass (g)", "dims_cm": "sides (cm)", "com_cm": "CoM (cm)",
             "stable_fraction_5N": "stable at 5 N", "success_at0_geometry": "@0 geometry only",
             "success_at0_gnp": "@0 GNP", "paper_at0": "paper robot @0", "paper_at10": "paper robot @10",
             "success_true_dynamics": "true dynamics (ceiling)", "success_any_stable": "any stable candidate"}
    return demo.rename(columns=lambda c: names.get(c, re.sub(r"^success_at(\d+)_(gnp|ibis)(\d*)$", _adapted, c)))


def _adapted(m: re.Match) -> str:
    """"success_at10_gnp" -> "@10 GNP (IG)", "success_at10_ibis1000" -> "@10 IBIS 1000 (IG)"."""
    return f"@{m[1]} {m[2].upper()}{' ' + m[3] if m[3] else ''} (IG)"


def headline(metrics: pd.DataFrame, timings: pd.DataFrame) -> pd.DataFrame:
    """The sweep in one column per family: GNP (IG, Monte Carlo) before and after adaptation, the
    largest IBIS particle filter, and what one belief update costs each (rows: the quantities)."""
    rows = []
    mc = metrics[metrics["planner"] == "mc"]
    for fam in sorted(mc["family"].unique()):
        gnp = mc[(mc["family"] == fam) & (mc["key"] == "gnp-ig")].sort_values("step")
        pf = mc[(mc["family"] == fam) & (mc["belief"] == "pf") & (mc["pf_algorithm"] == "ibis")]
        row = {"family": fam}
        if not gnp.empty:
            first, last = gnp.iloc[0], gnp.iloc[-1]
            t = int(last["step"])
            row |= {f"GNP AP @{int(first['step'])}": first["ap_median"], f"GNP AP @{t}": last["ap_median"],
                    f"success ≤20 N @{t}": last["success_f20"], f"success ≤10 N @{t}": last["success_f10"],
                    f"min-force success @{t}": last["minforce_success"]}
        if not pf.empty:
            n = int(pf["n_particles"].max())
            last = pf[pf["n_particles"] == n].sort_values("step").iloc[-1]
            row[f"PF ibis N={n} AP @{int(last['step'])}"] = last["ap_median"]
        tf = timings[timings["family"] == fam]
        g = tf[sweep_gnp(tf)]
        if not g.empty:
            row["GNP update (CPU ms)"] = 1e3 * g["update_cpu_mean"].mean()
        p = tf[(tf["belief"] == "pf") & (tf["pf_algorithm"] == "ibis")]
        if not p.empty:
            n = int(p["n_particles"].max())
            row[f"PF ibis N={n} update (CPU ms)"] = 1e3 * p.loc[p["n_particles"] == n, "update_cpu_mean"].mean()
        rows.append(row)
    table = pd.DataFrame(rows).set_index("family").T
    table.columns.name = table.index.name = None
    return table
