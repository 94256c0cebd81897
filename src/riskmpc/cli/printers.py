"""The tables and lines the commands print (rich), one function per kind of result."""

from __future__ import annotations

import json
from typing import Any

from rich.table import Table

from riskmpc.cli.common import console


def print_summary(name: str, summary: dict[str, Any]) -> None:
    """A run's per-agent table and its collision, distance and altitude lines."""
    table = Table(title=f"{name}: {summary['exit_status']}", show_header=True)
    for column in ("agent", "time to goal [s]", "path [m]", "solve median / p95 [ms]", "fallbacks"):
        table.add_column(column)
    for agent_id, a in summary["agents"].items():
        goal = a["time_to_goal_s"]
        st = a["solve_time"]
        table.add_row(
            agent_id,
            "-" if goal is None else f"{goal:.1f}",
            f"{a['path_length_m']:.2f}",
            f"{st['median_ms']:.1f} / {st['p95_ms']:.1f}",
            str(a["fallbacks"]),
        )
    console.print(table)
    console.print(
        f"collision: {summary['collision']}   "
        f"min point-to-shape: {summary['min_point_to_shape_m']:.3f} m   "
        f"min centre-to-centre: {summary['min_center_distance_m']:.3f} m   "
        f"wall time: {summary['wall_time_s']:.1f} s"
    )
    plant = summary.get("plant") or {}
    lowest = plant.get("min_altitude_plant_m")
    console.print(
        f"min altitude: {summary['min_altitude_m']:.3f} m (control instants)"
        + ("" if lowest is None else f", {lowest:.3f} m (every plant step)")
    )
    if "contacts" in plant:
        c = plant["contacts"]
        console.print(
            f"physics contacts [1 ms steps]: robot-robot {c['robot_robot_steps']}, "
            f"robot-floor {c['robot_ground_steps']}, robot-obstacle {c['robot_obstacle_steps']}"
        )
    if plant.get("instability"):
        console.print(f"[red]physics unstable: {plant['instability']}[/red]")


def print_counters(report: dict[str, Any], topics: dict[str, Any]) -> None:
    """A process's counters as JSON, each topic's latencies cut down to their median."""
    for topic in topics.values():
        latency = topic.pop("latency_ms")
        topic["latency_p50_ms"] = sorted(latency)[len(latency) // 2] if latency else None
    console.print_json(json.dumps(report))


def print_sweep(name: str, frame: Any, axes: list[str]) -> None:
    """A sweep's results, one row per grid point (means over seeds)."""
    failed = int(frame["error"].notna().sum())
    table = Table(title=f"{name}: {len(frame)} runs, {failed} failed")
    for column in (
        *axes,
        "runs",
        "failed",
        "collisions",
        "min point-to-shape [m]",
        "solve p95 [ms]",
    ):
        table.add_column(column)
    groups = frame.groupby(axes, sort=False, dropna=False) if axes else [((), frame)]
    for values, g in groups:
        values = values if isinstance(values, tuple) else (values,)
        table.add_row(
            *(str(v) for v in values),
            str(len(g)),
            str(int(g["error"].notna().sum())),
            str(int((g["collision"] == True).sum())),  # noqa: E712  (None on failed runs)
            f"{g['min_point_to_shape_m'].min():.3f}",
            f"{g['solve_time_p95_ms'].median():.1f}",
        )
    console.print(table)


def print_projections(found: dict[str, Any]) -> None:
    """The exact check's projection benchmark: failures and time per call."""
    table = Table(
        title=f"Exact check: {found['cases']} projections ({found['recorded']} recorded, "
        f"{found['generated']} generated; {found['outside']} outside K)"
    )
    for column in ("method", "failures", "unsound", "p50 µs", "p99 µs", "max µs", "short p99 m"):
        table.add_column(column)
    for name, m in found["methods"].items():
        table.add_row(
            name,
            str(m["failures"]),
            str(m["unsound"]),
            f"{m['p50_us']:.0f}",
            f"{m['p99_us']:.0f}",
            f"{m['max_us']:.0f}",
            f"{m['shortfall_p99_m']:.2g}",
        )
    console.print(table)


def print_grid(grid: dict[str, Any], paths: list[str]) -> None:
    """The solve-time grid beside paper Table II, per solver path."""
    table = Table(title="Solve time per MPC step [ms]")
    for column in (
        "T",
        "N_s",
        "path",
        "median",
        "p95",
        "max",
        "accepted",
        "certified",
        "outcome",
        "x riskmpc",
        "paper",
    ):
        table.add_column(column)
    for cell in grid["cells"]:
        paper = cell.get("paper_table_ii_ms")
        for name in paths:
            st = cell["paths"][name]
            ratio = cell["speedup_vs"].get(name)
            ours = name == "riskmpc"
            table.add_row(
                str(cell["horizon"]),
                str(cell["n_samples"]),
                name if not ours else f"riskmpc ({cell['solver_path']})",
                f"{st['median_ms']:.1f}",
                f"{st['p95_ms']:.1f}",
                f"{st['max_ms']:.1f}",
                f"{st['success_share']:.0%}",
                f"{cell['certified_share']:.0%}" if ours else "",
                cell["exit_status"] if ours else "",
                "-" if ratio is None else f"{ratio:.2f}",
                f"{paper['mean']}±{paper['std']}" if paper and ours else "",
            )
    console.print(table)
    console.print(
        "x riskmpc: that path's median over riskmpc's on the same problems (> 1: riskmpc is "
        "faster). paper: Table II, IPOPT+MA27 via do-mpc on a Ryzen 5800H (mean ± std)."
    )


def print_scaling(scaling: dict[str, Any]) -> None:
    """Solve time per agent against the number of neighbours."""
    table = Table(title="Solve time per agent vs neighbours (T, N_s of the scenario)")
    for column in ("neighbours", "path", "constrained", "median", "p95", "max", "certified"):
        table.add_column(column)
    for row in scaling["rows"]:
        table.add_row(
            str(row["neighbours"]),
            row["path"],
            f"{row['mean_constrained']:.1f}",
            f"{row['median_ms']:.1f}",
            f"{row['p95_ms']:.1f}",
            f"{row['max_ms']:.1f}",
            f"{row['certified_share']:.0%}",
        )
    console.print(table)


def print_calibration(per_step: Any, overall: Any, band: float) -> None:
    """`riskmpc calibrate`'s table: per step l, then over all steps."""
    table = Table(
        title=f"Out-of-sample violations of the near-active constraints (slack < {band} m)"
    )
    for column in (
        "l",
        "n",
        "P(F>0)",
        "95 % interval",
        "CVaR_α(F) [m]",
        "P(F>0) realised",
        "holds",
    ):
        table.add_column(column)
    for _, r in per_step.iterrows():
        table.add_row(
            str(int(r["l"])),
            str(int(r["n"])),
            f"{r['rate']:.3f}",
            f"[{r['rate_low']:.3f}, {r['rate_high']:.3f}]",
            f"{r['cvar_plan_m']:+.3f}",
            f"{r['rate_real']:.3f}",
            "yes" if r["promise_holds"] else "no",
        )
    console.print(table)
    console.print(
        f"all steps: {int(overall['n'])} near-active instances, P(F>0) = {overall['rate']:.3f} "
        f"[{overall['rate_low']:.3f}, {overall['rate_high']:.3f}] against alpha = "
        f"{overall['alpha']:g}; CVaR_alpha(F) = {overall['cvar_plan_m']:+.3f} m (promise: <= 0)"
    )


def print_radius(table: Any, beta: float) -> None:
    """`riskmpc calibrate --radius`'s table: per step l, the radius needed and theta."""
    out = Table(title=f"Wasserstein radius the guarantee needs, confidence {1 - beta:g} [m]")
    for column in ("l", "pairs", "i.i.d.", "bank", "bank, median", "θ in force"):
        out.add_column(column)
    for _, r in table.iterrows():
        out.add_row(
            str(int(r["l"])),
            str(int(r["pairs"])),
            f"{r['iid_radius_m']:.4f}",
            f"{r['bank_radius_m']:.4f}",
            f"{r['bank_radius_median_m']:.4f}",
            f"{r['theta_m']:.4g}",
        )
    console.print(out)
