"""The paper's figures from sweep metrics: one implementation each, for flows, notebooks, reports.

Input is the step-metric table of a sweep (`gnp.evaluation.runner.aggregate` rows with the
point's params: key, belief, strategy, n_particles, pf_algorithm, replay, planner, family) and the
update-timing table (key, belief, n_particles, pf_algorithm, update_wall_s mean/std, update_cpu_s
mean/std), as `gnp.evaluation.sweep` builds them or `gnp.analysis.runs` loads them from MLflow.
Figures 4–9, the front (`fig5_front`, from `gnp.evaluation.front`'s table), the Fig. 10 demo,
training curves and the comparison of two sweeps each return a matplotlib Figure; `save_all`
writes figures 4–9 and the front as PNGs. Figures 4–9 show the sweep's own GNP points, not the
front's GNPs that replay its grasps. They stay in one module so that every figure is drawn with
the same line, band and axis helpers.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib import ticker  # noqa: E402

from gnp.atomic import open_atomic  # noqa: E402
from gnp.evaluation.front import front_label, steps_of  # noqa: E402
from gnp.evaluation.names import sweep_gnp  # noqa: E402

TARGET_SUCCESS = (0.6, 0.7, 0.8, 0.85, 0.9)
DPI = 110


def _families(m: pd.DataFrame) -> list[str]:
    return sorted(m["family"].unique())


def _gnp(m: pd.DataFrame) -> pd.DataFrame:
    """The rows of the sweep's own GNP points (`gnp.evaluation.names.sweep_gnp`)."""
    return m[sweep_gnp(m)]


def _select(m: pd.DataFrame, **where) -> pd.DataFrame:
    keep = np.ones(len(m), dtype=bool)
    for col, value in where.items():
        keep &= (m[col] == value).to_numpy()
    return m[keep].sort_values("step")


LINE_STYLES = (("-", "o"), ("--", "s"), ("-.", "^"), (":", "D"))
"""(linestyle, marker) of the 1st, 2nd … line of an axes: curves that coincide stay visible."""


def _line(ax, x, y, label: str, color=None, **kw):
    ls, marker = LINE_STYLES[len(ax.lines) % len(LINE_STYLES)]
    line, = ax.plot(x, y, ls=ls, marker=marker, ms=4, lw=1.6, label=label, color=color, **kw)
    return line


def _ap_band(ax, rows: pd.DataFrame, label: str, color=None, band: bool = True) -> None:
    if rows.empty:
        return
    line = _line(ax, rows["step"], rows["ap_median"], label, color)
    if band:
        ax.fill_between(rows["step"], rows["ap_q25"], rows["ap_q75"], alpha=0.15, color=line.get_color())


def _rate_limits(ax, min_span: float = 0.25) -> None:
    """Autoscaled limits of a rate axis, kept inside [0, 1] and at least `min_span` tall, so that
    differences are visible and a flat line does not look like noise."""
    lo, hi = ax.get_ylim()
    if hi - lo < min_span:
        mid = 0.5 * (lo + hi)
        lo, hi = mid - min_span / 2, mid + min_span / 2
    lo, hi = max(lo, -0.03), min(hi, 1.03)
    ax.set_ylim(lo, max(hi, lo + min_span))


def _finish(fig, axes, title: str, note: str | None) -> plt.Figure:
    for ax in np.atleast_1d(axes):
        ax.grid(alpha=0.3)
        if ax.get_xlabel() == "adaptation grasps":
            ax.xaxis.set_major_locator(ticker.MaxNLocator(integer=True))
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=9)
    width = int(fig.get_figwidth() * 11)  # characters of an 11 pt title per inch, about
    lines = [title] + (textwrap.wrap(note, width) if note else [])
    fig.suptitle("\n".join(lines), fontsize=11)
    return fig


def _axes(n: int, width: float = 4.5):
    fig, axes = plt.subplots(1, n, figsize=(width * n, 3.8), squeeze=False, layout="constrained")
    return fig, axes[0]


REFERENCE_LINES = (("ap_oracle", "true dynamics", ":", "k"), ("ap_force", "force alone", "-.", "0.55"))
"""(column, label, linestyle, colour) of Fig. 4's reference levels (`gnp.evaluation.reference`)."""


def fig4_gnp_vs_pf(m: pd.DataFrame, note: str | None = None,
                   references: pd.DataFrame | None = None) -> plt.Figure:
    """Median AP (25–75 % band) per adaptation step: GNP vs the largest IBIS particle filter.

    With `references` (per-object reference APs), dotted lines mark the median AP of the
    observation model at the true dynamics (what a perfect posterior reaches) and of ranking by
    force alone (what a posterior that only shifts every grasp's logit keeps).
    """
    fams = _families(m)
    fig, axes = _axes(len(fams))
    mc = m[m["planner"] == "mc"]
    for ax, fam in zip(axes, fams, strict=True):
        _ap_band(ax, _select(_gnp(mc), family=fam, strategy="ig"), "GNP (IG)")
        pf = mc[(mc["family"] == fam) & (mc["belief"] == "pf") & (mc["pf_algorithm"] == "ibis")
                & (mc["replay"])]
        if not pf.empty:
            n = pf["n_particles"].max()
            _ap_band(ax, pf[pf["n_particles"] == n].sort_values("step"), f"PF ibis N={n} (replay)")
        ref = None if references is None else references[references["family"] == fam]
        for column, label, ls, color in REFERENCE_LINES if ref is not None and not ref.empty else ():
            ax.axhline(ref[column].median(), color=color, ls=ls, lw=1.2, label=f"{label} (median)")
        ax.set(title=fam, xlabel="adaptation grasps", ylabel="average precision")
    return _finish(fig, axes, "Fig. 4: GNP vs particle filter", note)


def fig5_pf_particles(m: pd.DataFrame, timings: pd.DataFrame, note: str | None = None) -> plt.Figure:
    """Left: PF AP per step for each particle count; right: update time vs N against the GNP."""
    fig, (left, right) = _axes(2)
    mc = m[(m["planner"] == "mc") & (m["family"] == _families(m)[0])]
    counts = sorted(mc.loc[mc["belief"] == "pf", "n_particles"].unique())
    for n in counts:  # bands of the largest N and the GNP only: more would hide each other
        rows = mc[(mc["belief"] == "pf") & (mc["n_particles"] == n) & (mc["pf_algorithm"] == "ibis")
                  & (mc["replay"])].sort_values("step")
        _ap_band(left, rows, f"PF N={n}", band=n == counts[-1])
    _ap_band(left, _select(_gnp(mc), strategy="ig"), "GNP", color="k")
    left.set(xlabel="adaptation grasps", ylabel="average precision",
             title="AP vs particles (ibis; bands: largest N, GNP)")
    for pf_algorithm, marker in (("sis", "s"), ("ibis", "o")):
        rows = timings[(timings["belief"] == "pf") & (timings["pf_algorithm"] == pf_algorithm)]
        rows = rows.groupby("n_particles", as_index=False).first().sort_values("n_particles")
        if not rows.empty:
            right.errorbar(rows["n_particles"], rows["update_cpu_mean"] * 1e3,
                           yerr=rows["update_cpu_std"] * 1e3, marker=marker, capsize=3,
                           label=f"PF {pf_algorithm} (CPU)")
    gnp = _gnp(timings)
    if not gnp.empty:
        right.axhline(gnp["update_cpu_mean"].iloc[0] * 1e3, color="k", ls="--", label="GNP (CPU)")
    right.set(xscale="log", yscale="log", xlabel="particles N", ylabel="update time per grasp (ms, CPU)",
              title="belief update time (mean ± std)")
    _plain_log_labels(right.yaxis)
    return _finish(fig, (left, right), "Fig. 5: particle filter analysis", note)


class _PlainLogFormatter(ticker.LogFormatter):
    """Log-axis labels as plain numbers (0.4, 20, 1000) instead of 4×10⁻¹."""

    def _num_to_string(self, x: float, vmin: float, vmax: float) -> str:
        return f"{x:g}"


def _plain_log_labels(axis) -> None:
    """Plain labels on a log axis; minor ticks are labelled only when it spans about a decade."""
    axis.set_major_formatter(_PlainLogFormatter())
    axis.set_minor_formatter(_PlainLogFormatter(labelOnlyBase=False, minor_thresholds=(1, 0.5)))


FRONT_MARKERS = (("gnp", "", "*", "GNP (chose the grasps)"), ("gnp-one-pass", "", "D", "GNP one-pass"),
                 ("gnp-importance", "", "o", "GNP + K weighted draws"), ("pf", "sis", "s", "PF sis"),
                 ("pf", "ibis", "^", "PF ibis"))
"""(kind, pf_algorithm, marker, legend) of the front's beliefs (`gnp.evaluation.front.KINDS`)."""
FRONT_AP_STEPS = (5, 10)


def fig5_front(front: pd.DataFrame, note: str | None = None) -> plt.Figure:
    """The front (`gnp.evaluation.front`): median AP after 5 and after 10 grasps (the last step
    the front holds when it has neither) against the CPU time of one belief update, log axis, one
    labelled marker per belief; one row per family."""
    held = steps_of(front)
    steps = [s for s in FRONT_AP_STEPS if s in held] or held[-1:]
    fams = _families(front) or ["(no beliefs)"]
    fig, axes = plt.subplots(len(fams), max(len(steps), 1), figsize=(5.2 * max(len(steps), 1), 4.0 * len(fams)),
                             squeeze=False, layout="constrained")
    for row, fam in zip(axes, fams, strict=True):
        beliefs = front[front["family"] == fam]
        for ax, step in zip(row, steps, strict=False):
            column = f"ap_median_{step}"
            for kind, pf_algorithm, marker, label in FRONT_MARKERS:
                rows = beliefs[(beliefs["kind"] == kind) & (beliefs["pf_algorithm"].fillna("") == pf_algorithm)
                               & beliefs["update_cpu_ms"].notna() & beliefs[column].notna()]
                if rows.empty:
                    continue
                ax.scatter(rows["update_cpu_ms"], rows[column], marker=marker, s=110 if marker == "*" else 45,
                           label=label, zorder=3)
                for _, r in rows.iterrows():
                    ax.annotate(front_label(r), (r["update_cpu_ms"], r[column]), textcoords="offset points",
                                xytext=(4, 4), fontsize=7.5)
            if ax.collections:
                ax.set_xscale("log")
                _plain_log_labels(ax.xaxis)
            ax.set(title=f"{fam}: after {step} grasps", xlabel="CPU ms per belief update (one thread)",
                   ylabel="median average precision")
        if not steps:
            row[0].set(title=f"{fam}: no scored step")
    return _finish(fig, axes.ravel(), "Fig. 5: the front, AP against the cost of a belief update", note)


def steps_to_reach(rows: pd.DataFrame, column: str, target: float) -> float:
    """First step whose success rate reaches `target` (NaN if never)."""
    hit = rows[rows[column] >= target]
    return float(hit["step"].iloc[0]) if len(hit) else np.nan


def _ceiling(references: pd.DataFrame | None, family: str, column: str) -> float | None:
    """Mean of a success ceiling (`reachable_f*`) over a family's objects, None without one."""
    if references is None or column not in references:
        return None
    values = references.loc[references["family"] == family, column]
    return float(values.mean()) if values.notna().any() else None


def fig6_steps_to_success(m: pd.DataFrame, note: str | None = None,
                          references: pd.DataFrame | None = None) -> plt.Figure:
    """Adaptation grasps needed to reach a grasp-success rate, easy (≤20 N) and hard (≤10 N).

    Rows are the difficulty levels, columns the families; every bar carries its value, and a
    target the strategy never reached within the evaluated steps is marked "n/r". With
    `references` that hold the success ceilings (`gnp.evaluation.reference`: the share of
    objects with a stable evaluation grasp under the limit), a dashed line marks the best rate any
    belief can reach, targets above it are marked "—", and a third row gives the hard level over
    the objects where some grasp under 10 N holds: the success rate divided by its ceiling (both
    average the same objects, and the others never succeed).
    """
    fams = _families(m)
    levels = [("success_f20", "easy ≤20 N", False), ("success_f10", "hard ≤10 N", False)]
    if any(_ceiling(references, fam, "reachable_f10") for fam in fams):
        levels.append(("success_f10", "hard ≤10 N,\nobjects with a stable ≤10 N grasp", True))
    fig, axes = plt.subplots(len(levels), len(fams), figsize=(5.0 * len(fams), 3.2 * len(levels)),
                             squeeze=False, layout="constrained")
    width = 0.38
    x = np.arange(len(TARGET_SUCCESS))
    mc = _gnp(m[m["planner"] == "mc"])
    top = max(1.0, float(m["step"].max()))
    for i, fam in enumerate(fams):
        for j, (col, level, relative) in enumerate(levels):
            ax = axes[j, i]
            ceiling = _ceiling(references, fam, col.replace("success", "reachable"))
            if relative and not ceiling:
                ax.set_axis_off()
                continue
            for k, strategy in enumerate(("random", "ig")):
                rows = _select(mc, family=fam, strategy=strategy)
                if relative:
                    rows = rows.assign(**{col: rows[col] / ceiling})
                ys = [steps_to_reach(rows, col, t) for t in TARGET_SUCCESS]
                xs = x + (k - 0.5) * width
                ax.bar(xs, np.nan_to_num(ys, nan=0), width, label=strategy, hatch="//" if k == 0 else None)
                for xi, y, t in zip(xs, ys, TARGET_SUCCESS, strict=True):
                    above = not relative and ceiling is not None and t > ceiling
                    text = "—" if np.isnan(y) and above else ("n/r" if np.isnan(y) else f"{y:.0f}")
                    ax.text(xi, (0 if np.isnan(y) else y) + 0.02 * top, text, ha="center", va="bottom", fontsize=8)
            if ceiling is not None and not relative:
                between = np.interp(ceiling, TARGET_SUCCESS, x, left=-0.5, right=len(x) - 0.5)
                ax.axvline(between, color="0.4", ls="--", lw=1.0, label=f"ceiling {ceiling:.0%} (any belief)")
            ax.set_xticks(x, [f"{t:.0%}" for t in TARGET_SUCCESS])
            ax.set_ylim(0, top * 1.15)
            ax.set(title=f"{fam}: {level}", xlabel="target grasp success rate", ylabel="adaptation grasps needed")
    return _finish(fig, [ax for ax in axes.ravel() if ax.axison],
                   "Fig. 6: adaptation grasps needed to reach a grasp success rate\n"
                   "(GNP, most feasible grasp;\nn/r: not reached; —: above the ceiling)", note)


def fig7_ig_vs_random(m: pd.DataFrame, note: str | None = None) -> plt.Figure:
    """GNP median AP per step under IG and random acquisition."""
    fams = _families(m)
    fig, axes = _axes(len(fams))
    mc = _gnp(m[m["planner"] == "mc"])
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
        _line(succ, rows["step"], rows["minforce_success"], label)
        _line(regret, rows["step"], rows["minforce_regret"], label)
    succ.set(xlabel="adaptation grasps", ylabel="task success rate", title="min-force task: success")
    _rate_limits(succ)
    regret.set(xlabel="adaptation grasps", ylabel="normalised regret (successful grasps)",
               title="min-force task: regret")
    regret.set_ylim(bottom=-0.02)
    return _finish(fig, (succ, regret), title, note)


def fig8_planners(m: pd.DataFrame, note: str | None = None) -> plt.Figure:
    """Min-force task with the GNP: Monte Carlo vs Most Likely planner."""
    gnp = _gnp(m)
    gnp = gnp[gnp["strategy"] == "ig"]
    groups = [(f"{fam} {planner.upper()}", _select(gnp, family=fam, planner=planner))
              for fam in _families(m) for planner in ("mc", "ml")]
    return _minforce(m, groups, "Fig. 8: Monte Carlo vs Most Likely (GNP)", note)


def fig9_pf_planning(m: pd.DataFrame, note: str | None = None) -> plt.Figure:
    """Min-force task (Monte Carlo planner) with particle filters of each size, first family."""
    fam = _families(m)[0]
    pf = m[(m["belief"] == "pf") & (m["planner"] == "mc") & (m["family"] == fam)
           & (m["pf_algorithm"] == "ibis") & (m["replay"])]
    groups = [(f"PF N={n}", pf[pf["n_particles"] == n]) for n in sorted(pf["n_particles"].unique())]
    groups.append(("GNP", _select(_gnp(m), family=fam, strategy="ig", planner="mc")))
    return _minforce(m, groups, f"Fig. 9: particle filters on the min-force task ({fam})", note)


def _fraction(count: str) -> float:
    """ "8/20" -> 0.4."""
    k, n = str(count).split("/")
    return int(k) / int(n)


def fig10_demo(demo: pd.DataFrame, note: str | None = None) -> plt.Figure:
    """Fig. 10 in simulation: success over the test trials per block (and label protocol, where the
    demo ran several), before and after adaptation, with the particle filter's and the pick at the
    true dynamics (the ceiling) where the demo has them, next to the paper's robot results."""
    adapted = next(c for c in demo.columns if c.startswith("success_at") and c.endswith("_gnp")
                   and c != "success_at0_gnp")
    n_adapt = adapted.removeprefix("success_at").removesuffix("_gnp")
    bars = (("success_at0_geometry", "@0 geometry only", None), ("success_at0_gnp", "@0 GNP", None),
            (adapted, f"@{n_adapt} GNP (IG)", None),
            *((c, f"@{n_adapt} IBIS {c.rsplit('ibis', 1)[1]} (IG)", "xx") for c in demo.columns
              if c.startswith(f"success_at{n_adapt}_ibis")),
            ("success_true_dynamics", "true dynamics (ceiling)", ".."),
            ("paper_at0", "paper robot @0", "//"), ("paper_at10", "paper robot @10", "//"))
    bars = tuple(b for b in bars if b[0] in demo.columns)  # sweeps before the ceiling have none
    fig, (ax,) = _axes(1, width=max(6.5, 2.6 * len(demo)))
    x = np.arange(len(demo))
    width = 0.8 / len(bars)
    for k, (col, label, hatch) in enumerate(bars):
        ys = [_fraction(v) for v in demo[col]]
        xs = x + (k - (len(bars) - 1) / 2) * width
        ax.bar(xs, ys, width, label=label, hatch=hatch, alpha=0.55 if hatch else 1.0)
        for xi, y, v in zip(xs, ys, demo[col], strict=True):
            ax.text(xi, y + 0.02, str(v), ha="center", va="bottom", fontsize=7.5)
    protocols = "protocol" in demo.columns and demo["protocol"].nunique() > 1
    ax.set_xticks(x, [f"{r.block}\n{r.mass_g} g, CoM {r.com_cm} cm"
                      + (f"\nlabels: {r.protocol}" if protocols else "") for r in demo.itertuples()])
    ax.set(ylabel="grasp success rate (5 N grasps)", ylim=(0, 1.4))
    ax.legend(fontsize=8, ncols=4 if len(demo) > 2 else 3, loc="upper center")
    return _finish(fig, [], "Fig. 10: weighted blocks, success before and after adaptation", note)


TRAIN_PANELS = (
    ("training loss", (("gnp", "train/loss", "GNP loss (BCE + KL)"), ("gnp", "train/bce", "GNP BCE"),
                       ("gnp", "train/kl", "GNP KL"), ("observation", "train/bce", "observation model BCE"))),
    ("validation BCE", (("gnp", "val/bce", "GNP"), ("observation", "val/bce", "observation model"))),
    ("validation AP", (("gnp", "val/ap", "GNP"), ("gnp", "val/ap_prior", "GNP, z = 0 (prior)"),
                       ("observation", "val/ap", "observation model (true dynamics)"))),
)


def training_curves(history: pd.DataFrame, note: str | None = None) -> plt.Figure:
    """Per-epoch training loss, validation BCE and AP of the GNP and the observation model,
    one row per family (`gnp.analysis.runs.training_history` rows)."""
    fams = sorted(history["family"].unique()) or ["(no training runs)"]
    fig, axes = plt.subplots(len(fams), len(TRAIN_PANELS), figsize=(4.5 * len(TRAIN_PANELS), 3.6 * len(fams)),
                             squeeze=False, layout="constrained")
    for row, fam in zip(axes, fams, strict=True):
        for ax, (title, series) in zip(row, TRAIN_PANELS, strict=True):
            for kind, metric, label in series:
                rows = history[(history["family"] == fam) & (history["kind"] == kind)
                               & (history["metric"] == metric)].sort_values("epoch")
                if not rows.empty:
                    _line(ax, rows["epoch"] + 1, rows["value"], label)
            ax.set(title=f"{fam}: {title}", xlabel="epoch")
            ax.xaxis.set_major_locator(ticker.MaxNLocator(integer=True))
    return _finish(fig, axes.ravel(), "Training: GNP and particle-filter observation model", note)


COMPARE_PANELS = (("ap_median", "average precision (median)"), ("success_f20", "grasp success ≤20 N"),
                  ("success_f10", "grasp success ≤10 N"), ("minforce_success", "min-force task success"))


def fig_compare(a: pd.DataFrame, b: pd.DataFrame, labels: tuple[str, str], point: str = "gnp-ig",
                planner: str = "mc", note: str | None = None) -> plt.Figure:
    """Two sweeps side by side: one point's AP (25–75 % band), grasp success and min-force
    success per adaptation step, one colour per sweep and one line style per family."""
    fig, axes = _axes(len(COMPARE_PANELS), width=4.0)
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for (m, label), color in zip(((a, labels[0]), (b, labels[1])), colors, strict=False):
        rows = m[(m["key"] == point) & (m["planner"] == planner)]
        for fam in _families(rows):
            r = rows[rows["family"] == fam].sort_values("step")
            for ax, (col, _) in zip(axes, COMPARE_PANELS, strict=True):
                line = _line(ax, r["step"], r[col], f"{label}: {fam}", color)
                if col == "ap_median":
                    ax.fill_between(r["step"], r["ap_q25"], r["ap_q75"], alpha=0.12, color=line.get_color())
    for ax, (col, title) in zip(axes, COMPARE_PANELS, strict=True):
        ax.set(title=title, xlabel="adaptation grasps")
        if col != "ap_median":
            _rate_limits(ax)
    _finish(fig, axes, f"Comparison of two sweeps: {point}, {planner.upper()} planner", note)
    for ax in axes[1:]:  # the same lines in every panel: one legend is enough
        if ax.get_legend() is not None:
            ax.get_legend().remove()
    return fig


SWEEP_FIGURES = ("fig4_gnp_vs_pf.png", "fig5_pf_particles.png", "fig6_steps_to_success.png",
                 "fig7_ig_vs_random.png", "fig8_planners.png", "fig9_pf_planning.png")
FRONT_FIGURE = "fig5_front.png"


def sweep_figures(metrics: pd.DataFrame, timings: pd.DataFrame, note: str | None = None,
                  references: pd.DataFrame | None = None,
                  front: pd.DataFrame | None = None) -> dict[str, plt.Figure]:
    """Figures 4–9 by file name (`SWEEP_FIGURES`), and with `front` the front (`FRONT_FIGURE`);
    `references` adds Fig. 4's reference lines and Fig. 6's success ceilings."""
    figures = (fig4_gnp_vs_pf(metrics, note, references), fig5_pf_particles(metrics, timings, note),
               fig6_steps_to_success(metrics, note, references), fig7_ig_vs_random(metrics, note),
               fig8_planners(metrics, note), fig9_pf_planning(metrics, note))
    out = dict(zip(SWEEP_FIGURES, figures, strict=True))
    return out if front is None else out | {FRONT_FIGURE: fig5_front(front, note)}


def save(fig: plt.Figure, path: Path) -> Path:
    """Write `fig` atomically (format from the file suffix, PNG by default) and close it."""
    path.parent.mkdir(parents=True, exist_ok=True)
    with open_atomic(path, "wb") as f:
        fig.savefig(f, format=path.suffix.lstrip(".") or None, dpi=DPI)
    plt.close(fig)
    return path


def save_all(metrics: pd.DataFrame, timings: pd.DataFrame, out: Path, note: str | None = None,
             references: pd.DataFrame | None = None, front: pd.DataFrame | None = None) -> list[Path]:
    """Write figures 4–9 (and with `front` the front's) as PNGs into `out`; returns their paths."""
    figures = sweep_figures(metrics, timings, note, references, front)
    return [save(fig, Path(out) / name) for name, fig in figures.items()]
