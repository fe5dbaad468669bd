"""The paper's figures 4–9 from sweep metrics: one implementation each, for flows and notebooks.

Input is the step-metric table of a sweep (`gnp.evaluation.runner.aggregate` rows with the
point's params: key, method, strategy, n_particles, pf_method, replay, planner, family) and the
update-timing table (key, method, n_particles, pf_method, update_wall_s mean/std, update_cpu_s
mean/std). Each function returns a matplotlib Figure; `save_all` writes them as PNGs.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

TARGET_SUCCESS = (0.6, 0.7, 0.8, 0.85, 0.9)


def _families(m: pd.DataFrame) -> list[str]:
    return sorted(m["family"].unique())


def _select(m: pd.DataFrame, **where) -> pd.DataFrame:
    keep = np.ones(len(m), dtype=bool)
    for col, value in where.items():
        keep &= (m[col] == value).to_numpy()
    return m[keep].sort_values("step")


def _ap_band(ax, rows: pd.DataFrame, label: str, color=None) -> None:
    if rows.empty:
        return
    line, = ax.plot(rows["step"], rows["ap_median"], marker="o", ms=3, label=label, color=color)
    ax.fill_between(rows["step"], rows["ap_q25"], rows["ap_q75"], alpha=0.2, color=line.get_color())


def _finish(fig, axes, title: str, note: str | None) -> plt.Figure:
    for ax in np.atleast_1d(axes):
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.suptitle(title + (f"\n{note}" if note else ""), fontsize=10)
    return fig


def _axes(n: int, width: float = 4.5):
    fig, axes = plt.subplots(1, n, figsize=(width * n, 3.8), squeeze=False, layout="constrained")
    return fig, axes[0]


def fig4_gnp_vs_pf(m: pd.DataFrame, note: str | None = None) -> plt.Figure:
    """Median AP (25–75 % band) per adaptation step: GNP vs the largest IBIS particle filter."""
    fams = _families(m)
    fig, axes = _axes(len(fams))
    mc = m[m["planner"] == "mc"]
    for ax, fam in zip(axes, fams, strict=True):
        _ap_band(ax, _select(mc, family=fam, method="gnp", strategy="ig"), "GNP (IG)")
        pf = mc[(mc["family"] == fam) & (mc["method"] == "pf") & (mc["pf_method"] == "ibis")
                & (mc["replay"])]
        if not pf.empty:
            n = pf["n_particles"].max()
            _ap_band(ax, pf[pf["n_particles"] == n].sort_values("step"), f"PF ibis N={n} (replay)")
        ax.set(title=fam, xlabel="adaptation grasps", ylabel="average precision")
    return _finish(fig, axes, "Fig. 4: GNP vs particle filter", note)


def fig5_pf_particles(m: pd.DataFrame, timings: pd.DataFrame, note: str | None = None) -> plt.Figure:
    """Left: PF AP per step for each particle count; right: update time vs N against the GNP."""
    fig, (left, right) = _axes(2)
    mc = m[(m["planner"] == "mc") & (m["family"] == _families(m)[0])]
    for n in sorted(mc.loc[mc["method"] == "pf", "n_particles"].unique()):
        rows = mc[(mc["method"] == "pf") & (mc["n_particles"] == n) & (mc["pf_method"] == "ibis")
                  & (mc["replay"])].sort_values("step")
        _ap_band(left, rows, f"PF N={n}")
    _ap_band(left, _select(mc, method="gnp", strategy="ig"), "GNP", color="k")
    left.set(xlabel="adaptation grasps", ylabel="average precision", title="AP vs particles (ibis)")
    for pf_method, marker in (("sis", "s"), ("ibis", "o")):
        rows = timings[(timings["method"] == "pf") & (timings["pf_method"] == pf_method)]
        rows = rows.groupby("n_particles", as_index=False).first().sort_values("n_particles")
        if not rows.empty:
            right.errorbar(rows["n_particles"], rows["update_cpu_mean"] * 1e3,
                           yerr=rows["update_cpu_std"] * 1e3, marker=marker, capsize=3,
                           label=f"PF {pf_method} (CPU)")
    gnp = timings[timings["method"] == "gnp"]
    if not gnp.empty:
        right.axhline(gnp["update_cpu_mean"].iloc[0] * 1e3, color="k", ls="--", label="GNP (CPU)")
    right.set(xscale="log", yscale="log", xlabel="particles N", ylabel="update time (ms)",
              title="belief update time")
    return _finish(fig, (left, right), "Fig. 5: particle filter analysis", note)


def steps_to_reach(rows: pd.DataFrame, column: str, target: float) -> float:
    """First step whose success rate reaches `target` (NaN if never)."""
    hit = rows[rows[column] >= target]
    return float(hit["step"].iloc[0]) if len(hit) else np.nan


def fig6_steps_to_success(m: pd.DataFrame, note: str | None = None) -> plt.Figure:
    """Adaptation grasps needed to reach a grasp-success rate, easy (≤20 N) and hard (≤10 N).

    Rows are the two difficulty levels, columns the families; every bar carries its value, and
    a target the strategy never reached within the evaluated steps is marked "n/r".
    """
    fams = _families(m)
    fig, axes = plt.subplots(2, len(fams), figsize=(5.0 * len(fams), 6.4), squeeze=False,
                             layout="constrained")
    width = 0.38
    x = np.arange(len(TARGET_SUCCESS))
    mc = m[(m["planner"] == "mc") & (m["method"] == "gnp")]
    top = max(1.0, float(m["step"].max()))
    for i, fam in enumerate(fams):
        for j, (col, level) in enumerate((("success_f20", "easy ≤20 N"), ("success_f10", "hard ≤10 N"))):
            ax = axes[j, i]
            for k, strategy in enumerate(("random", "ig")):
                ys = [steps_to_reach(_select(mc, family=fam, strategy=strategy), col, t) for t in TARGET_SUCCESS]
                xs = x + (k - 0.5) * width
                ax.bar(xs, np.nan_to_num(ys, nan=0), width, label=strategy, hatch="//" if k == 0 else None)
                for xi, y in zip(xs, ys, strict=True):
                    ax.text(xi, (0 if np.isnan(y) else y) + 0.02 * top, "n/r" if np.isnan(y) else f"{y:.0f}",
                            ha="center", va="bottom", fontsize=7)
            ax.set_xticks(x, [f"{t:.0%}" for t in TARGET_SUCCESS])
            ax.set_ylim(0, top * 1.15)
            ax.set(title=f"{fam}: {level}", xlabel="target grasp success rate", ylabel="adaptation grasps needed")
    return _finish(fig, axes.ravel(), "Fig. 6: adaptation grasps needed to reach a success rate (GNP, n/r: not reached)", note)


def fig7_ig_vs_random(m: pd.DataFrame, note: str | None = None) -> plt.Figure:
    """GNP median AP per step under IG and random acquisition."""
    fams = _families(m)
    fig, axes = _axes(len(fams))
    mc = m[(m["planner"] == "mc") & (m["method"] == "gnp")]
    for ax, fam in zip(axes, fams, strict=True):
        for strategy in ("ig", "random"):
            _ap_band(ax, _select(mc, family=fam, strategy=strategy), strategy)
        ax.set(title=fam, xlabel="adaptation grasps", ylabel="average precision")
    return _finish(fig, axes, "Fig. 7: information gain vs random (GNP)", note)


def _minforce(m: pd.DataFrame, groups: list[tuple[str, pd.DataFrame]], title: str,
              note: str | None) -> plt.Figure:
    fig, (succ, regret) = _axes(2)
    for label, rows in groups:
        rows = rows.sort_values("step")
        succ.plot(rows["step"], rows["minforce_success"], marker="o", ms=3, label=label)
        regret.plot(rows["step"], rows["minforce_regret"], marker="o", ms=3, label=label)
    succ.set(xlabel="adaptation grasps", ylabel="task success", title="min-force task: success")
    regret.set(xlabel="adaptation grasps", ylabel="normalised regret (successes)", title="regret")
    return _finish(fig, (succ, regret), title, note)


def fig8_planners(m: pd.DataFrame, note: str | None = None) -> plt.Figure:
    """Min-force task with the GNP: Monte Carlo vs Most Likely planner."""
    gnp = m[(m["method"] == "gnp") & (m["strategy"] == "ig")]
    groups = [(f"{fam} {planner.upper()}", _select(gnp, family=fam, planner=planner))
              for fam in _families(m) for planner in ("mc", "ml")]
    return _minforce(m, groups, "Fig. 8: Monte Carlo vs Most Likely (GNP)", note)


def fig9_pf_planning(m: pd.DataFrame, note: str | None = None) -> plt.Figure:
    """Min-force task (Monte Carlo planner) with particle filters of each size, first family."""
    fam = _families(m)[0]
    pf = m[(m["method"] == "pf") & (m["planner"] == "mc") & (m["family"] == fam)
           & (m["pf_method"] == "ibis") & (m["replay"])]
    groups = [(f"PF N={n}", pf[pf["n_particles"] == n]) for n in sorted(pf["n_particles"].unique())]
    groups.append(("GNP", _select(m, family=fam, method="gnp", strategy="ig", planner="mc")))
    return _minforce(m, groups, f"Fig. 9: particle filters on the min-force task ({fam})", note)


def save_all(metrics: pd.DataFrame, timings: pd.DataFrame, out: Path, note: str | None = None) -> list[Path]:
    """Write figures 4–9 as PNGs into `out`; returns their paths."""
    out.mkdir(parents=True, exist_ok=True)
    figures = {
        "fig4_gnp_vs_pf.png": fig4_gnp_vs_pf(metrics, note),
        "fig5_pf_particles.png": fig5_pf_particles(metrics, timings, note),
        "fig6_steps_to_success.png": fig6_steps_to_success(metrics, note),
        "fig7_ig_vs_random.png": fig7_ig_vs_random(metrics, note),
        "fig8_planners.png": fig8_planners(metrics, note),
        "fig9_pf_planning.png": fig9_pf_planning(metrics, note),
    }
    paths = []
    for name, fig in figures.items():
        path = out / name
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths
