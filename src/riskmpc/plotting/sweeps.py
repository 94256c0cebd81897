"""Figures of the paper's sweeps (Figs. 5, 7, 8) and of the timing grid (Table II), from tables.

Each function takes an aggregated table (one row per grid point, as written by
`riskmpc.experiments.paper`) and only draws it: no statistics are computed here.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

__all__ = [
    "alpha_theta_figure",
    "calibration_curves_figure",
    "noise_collision_figure",
    "noise_distance_figure",
    "radius_by_step_figure",
    "rate_by_step_figure",
    "scaling_goals_figure",
    "scaling_solve_figure",
    "timing_figure",
    "violations_by_step_figure",
]

_DISTANCES = (
    ("mean_min_point_to_shape_m", "std_min_point_to_shape_m", "min point-to-shape [m]"),
    ("mean_min_center_distance_m", "std_min_center_distance_m", "min centre-to-centre [m]"),
)
_MARKERS = ("o", "s", "^", "D", "v", "P", "X")


def _require(table: pd.DataFrame, columns: Iterable[str], name: str) -> None:
    if not isinstance(table, pd.DataFrame):
        raise ValueError(f"{name}: expected a pandas DataFrame, got {type(table).__name__}")
    missing = [c for c in columns if c not in table.columns]
    if missing:
        raise ValueError(f"{name}: missing columns {missing}; has {list(table.columns)}")
    if table.empty:
        raise ValueError(f"{name}: the table has no rows")


def _lines(
    ax: Axes,
    table: pd.DataFrame,
    x: str,
    y: str,
    group: str,
    label: str,
    err: str | tuple[str, str] | None,
    dodge: float = 0.0,
) -> None:
    """One line per value of `group`, points sorted by `x`.

    `err` names a column of +-bars, or (low, high) columns of an interval around y. `dodge`
    shifts the lines apart along x by that fraction of the x range, so that bars stay apart.
    """
    groups = table.groupby(group, sort=True)
    span = float(np.ptp(table[x].to_numpy(float))) or 1.0
    for n, (value, rows) in enumerate(groups):
        rows = rows.sort_values(x)
        shift = (n - (groups.ngroups - 1) / 2) * dodge * span
        yerr = None
        if isinstance(err, tuple) and all(c in rows for c in err):
            centre = rows[y].to_numpy(float)
            yerr = [centre - rows[err[0]].to_numpy(float), rows[err[1]].to_numpy(float) - centre]
        elif isinstance(err, str) and err in rows:
            yerr = rows[err].to_numpy(float)
        ax.errorbar(
            rows[x].to_numpy(float) + shift,
            rows[y].to_numpy(float),
            yerr=yerr,
            marker=_MARKERS[n % len(_MARKERS)],
            capsize=3 if yerr is not None else 0,
            elinewidth=0.8,
            label=label.format(value),
        )


def _distance_panels(
    table: pd.DataFrame, x: str, group: str, label: str, xlabel: str, title: str
) -> Figure:
    """Point-to-shape (left) and centre-to-centre (right) mean distance vs x, a line per group."""
    _require(table, [x, group, *(m for m, _, _ in _DISTANCES)], "table")
    fig = Figure(figsize=(9.0, 3.8), layout="constrained")
    axes = fig.subplots(1, 2, sharex=True)
    for ax, (mean, std, ylabel) in zip(axes, _DISTANCES, strict=True):
        _lines(ax, table, x, mean, group, label, std)
        ax.set_xlabel(xlabel)
        ax.set_ylabel(f"average {ylabel}")
        ax.grid(True, alpha=0.4)
        ax.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    return fig


def alpha_theta_figure(table: pd.DataFrame, title: str = "") -> Figure:
    """Average minimum distance versus alpha, one line per theta (paper Fig. 5).

    Args:
        table: One row per (alpha, theta) with columns `alpha`, `theta`,
            `mean_min_point_to_shape_m` and `mean_min_center_distance_m` [m]; optional
            `std_*` columns of the same names are drawn as +-1 std bars over seeds.
        title: Figure title.

    Returns:
        The figure: left axes point-to-shape, right axes centre-to-centre distance; line
        labels "θ = <theta>".
    """
    return _distance_panels(table, "alpha", "theta", "θ = {:g}", "CVaR level α", title)


def noise_collision_figure(table: pd.DataFrame, title: str = "") -> Figure:
    """Percentage of runs with a collision versus noise std, one line per method (Fig. 7).

    Args:
        table: One row per (method, sigma) with columns `method` (label), `sigma` [m] and
            `collision_pct` in [0, 100]; optional `collision_ci_low_pct` and
            `collision_ci_high_pct` are drawn as the interval's bars.
        title: Axes title.

    Returns:
        The figure (one axes, lines labelled by method).
    """
    _require(table, ["method", "sigma", "collision_pct"], "table")
    fig = Figure(figsize=(6.0, 4.0), layout="constrained")
    ax = fig.add_subplot()
    interval = ("collision_ci_low_pct", "collision_ci_high_pct")
    _lines(ax, table, "sigma", "collision_pct", "method", "{}", interval, dodge=0.012)
    ax.set_xlabel("noise std σ [m] (methods drawn slightly apart)")
    ax.set_ylabel("runs with a collision [%]")
    shown = [c for c in ("collision_pct", interval[1]) if c in table]
    top = min(104.0, max(10.0, 1.15 * float(np.nanmax(table[shown].to_numpy(float)))))
    # Lines at 0 % would sit on the frame; a margin keeps them visible.
    ax.set_ylim(-0.04 * top, top)
    ax.grid(True, alpha=0.4)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title)
    return fig


def noise_distance_figure(table: pd.DataFrame, title: str = "") -> Figure:
    """Average minimum distance versus noise std, one line per method (paper Fig. 8).

    Args:
        table: One row per (method, sigma) with columns `method`, `sigma` [m],
            `mean_min_point_to_shape_m` and `mean_min_center_distance_m` [m] (optional
            `std_*` columns as +-1 std bars).
        title: Figure title.

    Returns:
        The figure: left point-to-shape, right centre-to-centre.
    """
    return _distance_panels(table, "sigma", "method", "{}", "noise std σ [m]", title)


def timing_figure(table: pd.DataFrame, step_ms: float | None = 100.0, title: str = "") -> Figure:
    """Median solve time per (T, N_s) cell beside the paper's Table II (mean +- std).

    Args:
        table: One row per cell with columns `horizon`, `n_samples`, `median_ms`, `p95_ms`,
            `paper_mean_ms` and `paper_std_ms` (NaN where the paper has no such cell) [ms].
        step_ms: MPC sampling period drawn as a dashed line [ms]; None for none.
        title: Axes title.

    Returns:
        The figure: per cell, a point "riskmpc median" with a whisker up to the p95, and a
        point "paper Table II mean" with +-std whiskers where the paper reports the cell.
    """
    columns = ["horizon", "n_samples", "median_ms", "p95_ms", "paper_mean_ms", "paper_std_ms"]
    _require(table, columns, "table")
    rows = table.sort_values(["horizon", "n_samples"]).reset_index(drop=True)
    x = np.arange(len(rows), dtype=float)
    median = rows["median_ms"].to_numpy(float)
    above = np.clip(rows["p95_ms"].to_numpy(float) - median, 0.0, None)
    fig = Figure(figsize=(max(5.0, 1.0 * len(rows) + 2.5), 4.0), layout="constrained")
    ax = fig.add_subplot()
    ax.errorbar(
        x - 0.12,
        median,
        yerr=np.vstack([np.zeros_like(above), above]),
        fmt="o",
        capsize=3,
        label="riskmpc median (whisker: p95)",
    )
    paper = rows["paper_mean_ms"].to_numpy(float)
    has = np.isfinite(paper)
    if has.any():
        std = rows["paper_std_ms"].to_numpy(float)[has]
        # On a log axis a whisker must stay above zero.
        below = np.minimum(std, 0.95 * paper[has])
        ax.errorbar(
            x[has] + 0.12,
            paper[has],
            yerr=np.vstack([below, std]),
            fmt="s",
            capsize=3,
            label="paper Table II mean ± std (MA27, Ryzen 5800H)",
        )
    if step_ms is not None:
        ax.axhline(step_ms, color="black", linestyle="--", linewidth=0.8, label="MPC step")
    ax.set_xticks(
        x, [f"T={h}\nN_s={n}" for h, n in zip(rows["horizon"], rows["n_samples"], strict=True)]
    )
    # Medians and p95s span two orders of magnitude across the grid.
    ax.set_yscale("log")
    ax.set_ylabel("solve time per MPC step [ms]")
    ax.grid(True, axis="y", alpha=0.4, which="both")
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title)
    return fig


def frontier_figure(table: pd.DataFrame) -> Figure:
    """Safety against efficiency, one panel per case: the collision share (top, with its 95 %
    interval) and the closest approach (bottom) against the time until every robot arrived,
    a point per method and noise level (the marker's size grows with sigma).

    Args:
        table: `riskmpc.experiments.tables.baselines_table` rows.
    """
    need = ["case", "method", "sigma", "collision_pct", "collision_ci_low_pct"]
    _require(table, [*need, "collision_ci_high_pct", "time_to_all_goals_s"], "table")
    cases = list(dict.fromkeys(table["case"]))
    fig = Figure(figsize=(3.2 * len(cases) + 1.0, 6.0), layout="constrained")
    axes = np.array(fig.subplots(2, len(cases), squeeze=False))
    sigmas = sorted(table["sigma"].unique())
    sizes = {s: 25 + 60 * k for k, s in enumerate(sigmas)}
    colours = {m: f"C{k}" for k, m in enumerate(dict.fromkeys(table["method"]))}
    for c, case in enumerate(cases):
        rows = table[table["case"] == case]
        top, bottom = axes[0, c], axes[1, c]
        for _, r in rows.iterrows():
            x = r["time_to_all_goals_s"]
            x = x if np.isfinite(x) else np.nan
            label = f"{r['method']}, σ = {r['sigma']:g} m"
            low = r["collision_pct"] - r["collision_ci_low_pct"]
            high = r["collision_ci_high_pct"] - r["collision_pct"]
            top.errorbar(
                x, r["collision_pct"], yerr=[[low], [high]], fmt="none",
                ecolor=colours[r["method"]], alpha=0.5, lw=0.8,
            )  # fmt: skip
            top.scatter(x, r["collision_pct"], s=sizes[r["sigma"]], c=colours[r["method"]],
                        label=label)  # fmt: skip
            bottom.scatter(x, r["min_point_to_shape_m"], s=sizes[r["sigma"]],
                           c=colours[r["method"]])  # fmt: skip
        top.set_title(case)
        top.set_ylabel("runs with a collision [%]")
        bottom.set_ylabel("closest approach [m]")
        bottom.set_xlabel("time to all goals, median [s]")
        for ax in (top, bottom):
            ax.grid(True, alpha=0.3)
    axes[0, -1].legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    return fig


def scaling_solve_figure(table: pd.DataFrame, period_ms: float | None = 100.0) -> Figure:
    """Per-agent solve time against the number of robots on the circle, a line per setting.

    Args:
        table: `riskmpc.experiments.tables.scaling_table` rows; those of kind "circle" are drawn.
        period_ms: The control period [ms], drawn as a dashed line (None: not drawn).

    Returns:
        The figure: left the median over each N's runs, right the largest p99 (log y).
    """
    _require(table, ["kind", "agents", "setting", "solve_p50_ms", "solve_p99_ms"], "table")
    circle = table[table["kind"] == "circle"]
    _require(circle, ["agents"], "table (circle rows)")
    fig = Figure(figsize=(9.0, 3.8), layout="constrained")
    axes = fig.subplots(1, 2, sharex=True)
    for ax, (y, name) in zip(
        axes, (("solve_p50_ms", "median"), ("solve_p99_ms", "p99")), strict=True
    ):
        _lines(ax, circle, "agents", y, "setting", "{}", None)
        if period_ms is not None:
            ax.axhline(period_ms, color="0.4", ls="--", lw=0.8, label="control period")
        ax.set_xscale("log", base=2)
        ax.set_yscale("log")
        ax.set_xticks(sorted(circle["agents"].unique()), labels=sorted(circle["agents"].unique()))
        ax.set_xlabel("robots N (antipodal circle)")
        ax.set_ylabel(f"per-agent solve time, {name} [ms]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8)
    return fig


def scaling_goals_figure(table: pd.DataFrame) -> Figure:
    """Time until every robot is at its goal against the number of robots, a line per setting.

    Runs where some robot did not arrive are left out of the mean; each point is labelled
    with its successful runs out of all (`success`/`runs`).
    """
    _require(
        table, ["kind", "agents", "setting", "time_to_all_goals_s", "success", "runs"], "table"
    )
    circle = table[table["kind"] == "circle"]
    _require(circle, ["agents"], "table (circle rows)")
    fig = Figure(figsize=(5.5, 3.8), layout="constrained")
    ax = fig.subplots()
    _lines(ax, circle, "agents", "time_to_all_goals_s", "setting", "{}", None)
    for _, row in circle.iterrows():
        if np.isfinite(row["time_to_all_goals_s"]):
            ax.annotate(
                f"{int(row['success'])}/{int(row['runs'])}",
                (row["agents"], row["time_to_all_goals_s"]),
                textcoords="offset points",
                xytext=(4, 4),
                fontsize=7,
            )
    ax.set_xscale("log", base=2)
    ax.set_xticks(sorted(circle["agents"].unique()), labels=sorted(circle["agents"].unique()))
    ax.set_xlabel("robots N (antipodal circle)")
    ax.set_ylabel("time until every goal is reached [s]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def _panels(table: pd.DataFrame, height: float = 3.0):
    """A figure with one panel per (scenario, noise) of a calibration table, and the pairs."""
    pairs = sorted(table.groupby(["scenario", "noise"]).groups)
    cols = min(4, len(pairs))
    rows = -(-len(pairs) // cols)
    fig = Figure(figsize=(3.3 * cols, height * rows), layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows, cols, sharex=True, sharey=True, squeeze=False)).ravel()
    for ax in axes[len(pairs) :]:
        ax.set_visible(False)
    return fig, list(zip(pairs, axes, strict=False))


def calibration_curves_figure(points: pd.DataFrame) -> Figure:
    """Nominal alpha against the measured violation rate P(F > 0), with exact 95 % intervals:
    a line per theta, a panel per scenario and noise, and the diagonal (the promise: on or
    below it).

    Args:
        points: `riskmpc.experiments.risk_calibration` rows (calibration.csv).
    """
    _require(
        points, ["scenario", "noise", "alpha", "theta", "rate", "rate_low", "rate_high"], "points"
    )
    fig, panels = _panels(points)
    top = float(max(points["alpha"].max(), points["rate_high"].max(skipna=True) or 0.0))
    for (scenario, noise), ax in panels:
        rows = points[(points["scenario"] == scenario) & (points["noise"] == noise)]
        ax.plot([0, top], [0, top], color="0.5", ls="--", lw=0.8, label="rate = α")
        _lines(ax, rows, "alpha", "rate", "theta", "θ = {:g}", ("rate_low", "rate_high"), 0.01)
        _rate_panel(ax, f"{scenario}, noise: {noise}", "nominal α")
    panels[0][1].legend(fontsize=7)
    return fig


def _rate_panel(ax, title: str, xlabel: str) -> None:
    """Title, axes and grid of a panel of measured violation rates P(F > 0)."""
    ax.set_title(title, fontsize=9)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("measured P(F > 0)")
    ax.grid(True, alpha=0.3)


def rate_by_step_figure(steps: pd.DataFrame, theta: float | None = None) -> Figure:
    """The violation rate against the horizon step l, a line per alpha, a panel per scenario
    and noise, at one theta (default the grid's second smallest, else its only one); the
    dashed lines are the alphas.

    Args:
        steps: `riskmpc.experiments.risk_calibration` rows per l (calibration_by_step.csv).
    """
    _require(steps, ["scenario", "noise", "alpha", "theta", "l", "rate"], "steps")
    thetas = sorted(steps["theta"].unique())
    theta = thetas[min(1, len(thetas) - 1)] if theta is None else theta
    chosen = steps[steps["theta"] == theta]
    _require(chosen, ["rate"], f"steps at theta = {theta}")
    fig, panels = _panels(chosen)
    for (scenario, noise), ax in panels:
        rows = chosen[(chosen["scenario"] == scenario) & (chosen["noise"] == noise)]
        _lines(ax, rows, "l", "rate", "alpha", "α = {:g}", None)
        for n, alpha in enumerate(sorted(rows["alpha"].unique())):
            ax.axhline(alpha, color=f"C{n}", ls="--", lw=0.7)
        _rate_panel(ax, f"{scenario}, noise: {noise}, θ = {theta:g}", "horizon step l")
    panels[0][1].legend(fontsize=7)
    return fig


def realtime_figure(frame: pd.DataFrame, d_min: float | None = None) -> Figure:
    """Each run of the realtime experiment: its closest approach and its deadline misses,
    against the real-time factor (one dot per run; a collision is a red cross at 0)."""
    _require(
        frame,
        ["sim.real_time_factor", "min_point_to_shape_m", "deadline_misses", "collision"],
        "frame",
    )
    fig = Figure(figsize=(8.0, 3.4), layout="constrained")
    near, late = fig.subplots(1, 2)
    factors = sorted(frame["sim.real_time_factor"].unique())
    rng = np.random.default_rng(0)  # a little horizontal jitter, so that equal runs show
    for i, rtf in enumerate(factors):
        runs = frame[frame["sim.real_time_factor"] == rtf]
        x = i + rng.uniform(-0.12, 0.12, len(runs))
        hit = runs["collision"].fillna(False).astype(bool).to_numpy()
        near.scatter(x[~hit], runs["min_point_to_shape_m"][~hit], s=18, color="C0")
        near.scatter(x[hit], np.zeros(hit.sum()), s=40, marker="x", color="C3")
        late.scatter(x, runs["deadline_misses"], s=18, color="C1")
    if d_min is not None:
        near.axhline(d_min, color="0.4", linestyle="--", linewidth=1, label="d_min")
        near.legend(fontsize=8)
    for ax in (near, late):
        ax.set_xticks(range(len(factors)), labels=[f"{f:g}" for f in factors])
        ax.set_xlabel("real-time factor")
        ax.grid(True, alpha=0.3)
    near.set_ylim(bottom=0.0)
    late.set_ylim(bottom=0.0)
    near.set_ylabel("closest approach of two robots [m]")
    late.set_ylabel("deadline misses per run (all agents)")
    return fig


def violations_by_step_figure(steps: pd.DataFrame) -> Figure:
    """Each method's out-of-sample violation rate P(F > 0) against the horizon step l, with its
    exact 95 % interval, a panel per noise level, pooled over the cases; the dashed line is
    alpha (the DR-CVaR promise).

    Args:
        steps: `riskmpc.experiments.baselines` rows per (method, sigma, l) (baselines_by_step.csv).
    """
    _require(steps, ["method", "sigma", "l", "rate", "rate_low", "rate_high", "alpha"], "steps")
    table = steps.assign(scenario="all cases", noise=[f"σ = {s:g} m" for s in steps["sigma"]])
    fig, panels = _panels(table)
    for (_, noise), ax in panels:
        rows = table[table["noise"] == noise]
        _lines(ax, rows, "l", "rate", "method", "{}", ("rate_low", "rate_high"), 0.01)
        ax.axhline(float(rows["alpha"].iloc[0]), color="0.5", ls="--", lw=0.8, label="α")
        _rate_panel(ax, f"{noise}, near-active constraints", "horizon step l")
    panels[0][1].legend(fontsize=7)
    return fig


def radius_by_step_figure(table: pd.DataFrame) -> Figure:
    """The Wasserstein radius the guarantee needs against the horizon step l, beside the theta
    in force (log y).

    Args:
        table: `riskmpc.experiments.wasserstein_radius.radius_rows` rows, one per l.
    """
    columns = ["l", "iid_radius_m", "bank_radius_m", "bank_radius_median_m", "theta_m"]
    _require(table, columns, "table")
    fig = Figure(figsize=(5.5, 3.8), layout="constrained")
    ax = fig.subplots()
    l = table["l"]
    ax.plot(l, table["iid_radius_m"], "o-", ms=3, label="i.i.d. radius (median over pairs)")
    ax.plot(l, table["bank_radius_m"], "s-", ms=3, label="bank radius, 1 − β quantile")
    ax.plot(l, table["bank_radius_median_m"], "s:", ms=3, label="bank radius, median")
    ax.plot(l, table["theta_m"], "k--", lw=1.0, label="θ in force")
    ax.set_yscale("log")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel("horizon step l")
    ax.set_ylabel("Wasserstein-1 radius [m]")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    return fig
