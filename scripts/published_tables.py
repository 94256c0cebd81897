"""The Markdown tables of README.md and docs/ that come from docs/data, generated, not typed.

Each generated table sits between `<!-- table: NAME -->` and `<!-- end table -->` in its page.
`python scripts/published_tables.py` rewrites them from the data; `--check` only compares and
exits 1 with a diff where a page and its data disagree (tests/integration/test_docs.py runs it).
"""

from __future__ import annotations

import argparse
import difflib
import itertools
import json
import math
import re
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "docs" / "data"


def number(x: float) -> str:
    """Three significant digits, no exponent; a dash for a missing value."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "–"
    return f"{x:.0f}" if abs(x) >= 100 else f"{x:.3g}"


def _rows(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows])


def scaling(folder: str = "scaling") -> str:
    """results.md: every case of a scaling experiment, one row over its seeds."""
    df = pd.read_csv(DATA / folder / "scaling.csv")
    columns = [
        ("kind", "scenario", str),
        ("agents", "N", int),
        ("pillars", "pillars", int),
        ("setting", "setting", str),
        ("runs", "runs", int),
        ("success", "every goal, no collision", int),
        ("collisions", "collisions", int),
        ("min_robot_m", "closest robot-robot [m]", number),
        ("min_obstacle_m", "closest to a pillar [m]", number),
        ("time_to_all_goals_s", "time to all goals [s]", number),
        ("certified_min_pct", "certified, worst run [%]", number),
        ("braking_pct", "braking [%]", number),
        ("deadlocked", "deadlocked agents", int),
        ("solve_p50_ms", "solve p50 [ms]", number),
        ("solve_p99_ms", "p99 [ms]", number),
        ("solve_max_ms", "max [ms]", number),
        ("budget_overrun_max_ms", "over budget, max [ms]", number),
        ("qp_time_max_ms", "longest QP [ms]", number),
        ("over_budget_plus_qp", "periods over budget + their longest QP", number),
        ("min_altitude_m", "lowest z [m]", number),
        ("max_tilt_rad", "max tilt [rad]", number),
        ("wall_time_s", "wall [s]", number),
    ]
    # Sweeps from before the longest QP was recorded (d1b13a1) have no such columns.
    columns = [c for c in columns if c[0] in df.columns]
    rows = [[str(f(r[c])) for c, _, f in columns] for _, r in df.iterrows()]
    return _rows([h for _, h, _ in columns], rows)


def scaling_5seeds() -> str:
    """results.md: the scaling experiment's circles of 4-32 robots and 40-pillar forest, 5 seeds."""
    return scaling("scaling-5seeds")


def scaling_c64() -> str:
    """results.md: the scaling experiment's 64-robot circle, 5 seeds."""
    return scaling("scaling-c64")


def baselines() -> str:
    """results.md: every (case, method, sigma) of the baselines experiment, over its seeds."""
    df = pd.read_csv(DATA / "baselines" / "baselines.csv")
    order = {"drcvar": 0, "chance": 1, "deterministic": 2, "orca": 3}
    first = ["crossing", "formation6", "circle8", "circle16", "circle32"]
    cases = {c: k for k, c in enumerate(dict.fromkeys([*first, *sorted(df["case"])]))}
    df = df.sort_values(
        ["case", "sigma", "method"],
        key=lambda c: (
            c.map(cases) if c.name == "case" else c.map(order) if c.name == "method" else c
        ),
    )

    def collisions(r: pd.Series) -> str:
        low, high = r["collision_ci_low_pct"], r["collision_ci_high_pct"]
        return f"{int(r['collisions'])} / {int(r['runs'])} ({low:.0f}–{high:.0f} %)"

    def violations(r: pd.Series) -> str:
        if pd.isna(r.get("violation_pct")) or not r["near_active"]:
            return "–"
        low, high = r["violation_low_pct"], r["violation_high_pct"]
        return f"{r['violation_pct']:.1f} ({low:.1f}–{high:.1f}) of {int(r['near_active'])}"

    header = [
        "case", "σ [m]", "method", "collisions (95 % CI)", "every goal, safe", "closest [m]",
        "time to all goals [s]", "path ratio", "certified [%]", "braking [%]", "solve p50 [ms]",
        "P(F > 0) near-active [%] (95 % CI)",
    ]  # fmt: skip
    rows = [
        [
            r["case"],
            number(r["sigma"]),
            r["method"],
            collisions(r),
            str(int(r["success"])),
            number(r["min_point_to_shape_m"]),
            number(r["time_to_all_goals_s"]),
            number(r["path_ratio"]),
            number(r["certified_pct"]),
            number(r["braking_pct"]),
            number(r["solve_p50_ms"]),
            violations(r),
        ]  # fmt: skip
        for _, r in df.iterrows()
    ]
    return _rows(header, rows)


def scaling_readme() -> str:
    """README.md: the circle, by N, the two settings."""
    df = pd.read_csv(DATA / "scaling" / "scaling.csv")
    df = df[df.kind == "circle"].sort_values("agents")
    by = {s: df[df.setting == s].set_index("agents") for s in ("distributed", "decentralized")}
    ns = list(by["distributed"].index)

    def share(r) -> str:
        text = f"{int(r.success)}/{int(r.runs)}"
        return text if r.success == r.runs else f"**{text}**"

    dist, dec = by["distributed"], by["decentralized"]
    rows = [
        ["distributed: every goal, no collision"] + [share(dist.loc[n]) for n in ns],
        ["distributed: closest approach [m] (d_min = 0.3)"]
        + [f"{dist.loc[n].min_robot_m:.2g}" for n in ns],
        ["distributed: time to all goals [s]"]
        + [f"{dist.loc[n].time_to_all_goals_s:.1f}" for n in ns],
        ["distributed: per-agent solve median / p99 [ms]"]
        + [f"{dist.loc[n].solve_p50_ms:.1f} / {dist.loc[n].solve_p99_ms:.0f}" for n in ns],
        ["distributed: certified, worst run [%]"]
        + [f"{dist.loc[n].certified_min_pct:.0f}" for n in ns],
        ["decentralized: every goal, no collision"] + [share(dec.loc[n]) for n in ns],
    ]
    return _rows(["N robots (circle)"] + [str(n) for n in ns], rows)


def table_ii() -> str:
    """performance.md: the Table II grid against the paper stack, mean ± std as the paper."""
    cells = json.loads((DATA / "bench_vs_paper_stack.json").read_text())["grid"]["cells"]
    rows = []
    for c in cells:
        ours, stack = c["paths"]["riskmpc"], c["paths"]["paper-stack"]
        paper = c.get("paper_table_ii_ms", {})
        rows.append(
            [
                str(c["horizon"]),
                str(c["n_samples"]),
                f"{ours['mean_ms']:.1f} ± {ours['std_ms']:.1f}",
                f"{ours['median_ms']:.1f} / {ours['p95_ms']:.1f}",
                f"{100 * c['certified_share']:.1f} %",
                f"{stack['mean_ms']:.0f} ± {stack['std_ms']:.0f}",
                f"{stack['median_ms']:.0f} ({100 * stack['success_share']:.0f} %)",
                f"{c['speedup_vs']['paper-stack']:.1f}×",
                f"{paper['mean']} ± {paper['std']}" if paper else "–",
                c["exit_status"].replace("_", " "),
            ]
        )
    header = [
        "T",
        "N_s",
        "riskmpc mean ± std [ms]",
        "riskmpc median / p95 [ms]",
        "certified",
        "paper stack mean ± std [ms]",
        "paper stack median [ms] (solved)",
        "× (medians)",
        "paper's Table II [ms]",
        "crossing",
    ]
    return _rows(header, rows)


def timing() -> str:
    """results.md: `riskmpc experiment timing` (Table II), mean ± std beside the paper's."""
    df = pd.read_csv(DATA / "timing" / "timing.csv")
    rows = [
        [
            str(r.horizon),
            str(r.n_samples),
            f"{r.mean_ms:.2f} ± {r.std_ms:.2f}",
            f"{r.median_ms:.2f} / {r.p95_ms:.2f}",
            f"{100 * r.solved_share:.1f} %",
            str(r.n_solves),
            f"{r.paper_mean_ms:.0f} ± {r.paper_std_ms:.0f}",
            f"{r.paper_mean_ms / r.mean_ms:.0f}×",
        ]
        for r in df.itertuples()
    ]
    header = [
        "T",
        "N_s",
        "mean ± std [ms]",
        "median / p95 [ms]",
        "certified",
        "solves",
        "paper's Table II [ms]",
        "paper's mean ÷ ours",
    ]
    return _rows(header, rows)


def performance_readme() -> str:
    """README.md: the crossing's Table II grid, riskmpc against the paper stack in one run (the
    latest bench)."""
    bench = DATA / "checks-4b06e28" / "bench_vs_paper_stack.json"
    cells = json.loads(bench.read_text())["grid"]["cells"]
    rows = []
    for c in cells:
        ours = c["paths"]["riskmpc"]
        paper = c.get("paper_table_ii_ms", {})
        rows.append(
            [
                str(c["horizon"]),
                str(c["n_samples"]),
                f"{ours['median_ms']:.1f} / {ours['p95_ms']:.1f} / {ours['max_ms']:.1f}",
                f"{100 * c['certified_share']:.1f} %",
                f"{c['speedup_vs']['paper-stack']:.1f}×",
                f"{paper['mean']} ± {paper['std']}" if paper else "–",
            ]
        )
    header = [
        "T",
        "N_s",
        "solve median / p95 / max [ms]",
        "plans certified",
        "× paper stack (do-mpc, same problems)",
        "paper's Table II (mean ± std) [ms]",
    ]
    return _rows(header, rows)


def codegen_crossing() -> str:
    """performance.md: the T = 5 crossing before and after the compiled model functions, five
    runs of each, alternating."""
    rows = []
    for label in ("before", "after"):
        runs = sorted((DATA / "codegen" / "crossing-T5").glob(f"{label}-*/summary.json"))
        summaries = [json.loads(p.read_text()) for p in runs]
        medians = [s["solve_time"]["median_ms"] for s in summaries]
        p95 = [s["solve_time"]["p95_ms"] for s in summaries]
        v = summaries[0]["versions"]
        rows.append(
            [
                f"{label} ({v['riskmpc_source'][:7]})",
                v.get("model_code", "interpreted (before the change)").split(":")[0],
                str(len(summaries)),
                f"{np.median(medians):.2f} ({min(medians):.2f}–{max(medians):.2f})",
                f"{np.median(p95):.2f}",
                f"{100 * min(s['certified_share'] for s in summaries):.1f} %",
                f"{min(s['min_point_to_shape_m'] for s in summaries):.4f}",
            ]
        )
    header = ["commit", "model functions", "runs", "solve median [ms]: median of the runs (range)",
              "p95 [ms] (median)", "certified", "closest [m]"]  # fmt: skip
    return _rows(header, rows)


def period_breakdown() -> str:
    """performance.md: the stages of a period at T = 5 / N_s = 10 (scripts/period_breakdown.py)."""
    stages = json.loads((DATA / "codegen" / "breakdown_T5.json").read_text())["stages"]
    rows = [
        [f"`{name}`", f"{s['ms_per_period']:.3f}", f"{s['calls_per_period']:.2f}"]
        for name, s in stages.items()
    ]
    return _rows(["stage (nested: includes what it calls)", "ms a period", "calls a period"], rows)


def bench_halfspace() -> str:
    """performance.md: the Table II grid at 35bb645, riskmpc against the paper stack and IPOPT."""
    cells = json.loads((DATA / "bench_halfspace.json").read_text())["grid"]["cells"]
    rows = []
    for c in cells:
        ours, stack, ipopt = (c["paths"][k] for k in ("riskmpc", "paper-stack", "ipopt"))
        paper = c.get("paper_table_ii_ms", {})
        outcome = f"{c['exit_status'].replace('_', ' ')} ({c['min_point_to_shape_m']:.2f} m)"
        rows.append(
            [
                str(c["horizon"]),
                str(c["n_samples"]),
                f"{ours['median_ms']:.1f} / {ours['p95_ms']:.1f} / {ours['max_ms']:.1f}",
                f"{100 * c['certified_share']:.1f}%".replace(".0%", "%"),
                outcome,
                f"{stack['median_ms']:.0f} ({100 * stack['success_share']:.0f}%)",
                f"{c['speedup_vs']['paper-stack']:.1f}×",
                f"{ipopt['median_ms']:.0f}",
                f"{c['speedup_vs']['ipopt']:.1f}×",
                f"{paper['mean']} ± {paper['std']}" if paper else "–",
            ]
        )
    header = [
        "T",
        "N_s",
        "halfspace median / p95 / max [ms]",
        "certified",
        "outcome (closest)",
        "paper stack median [ms] (accepted)",
        "× paper stack",
        "our IPOPT median [ms]",
        "× IPOPT",
        "paper Table II (MA27, 5800H)",
    ]
    return _rows(header, rows)


def projections() -> str:
    """performance.md: the exact check's projections on the corpus."""
    methods = json.loads((DATA / "bench_projections.json").read_text())["projections"]["methods"]
    names = {
        "daqp": "DAQP, as the controller uses it",
        "clarabel": "Clarabel",
        "halfspace-bound": "the half-space bound alone (no QP)",
    }
    rows = [
        [
            names[key],
            str(m["failures"]),
            str(m["unsound"]),
            f"{m['p50_us']:.0f} / {m['p99_us']:.0f} / {m['max_us']:.0f}",
            f"{m['shortfall_p99_m']:.2g} / {m['shortfall_max_m']:.3g}",
        ]
        for key, m in methods.items()
    ]
    header = [
        "method",
        "failures",
        "unsound",
        "p50 / p99 / max [µs]",
        "falls short of the distance, p99 / max [m]",
    ]
    return _rows(header, rows)


def _calibration_grid(value: Callable[[pd.Series], str], theta: float | None) -> str:
    """Rows scenario x noise, a column per alpha, from the calibration experiment."""
    points = pd.read_csv(DATA / "calibration" / "calibration.csv")
    if theta is not None:
        points = points[np.isclose(points["theta"], theta)]
    alphas = sorted(points["alpha"].unique())
    rows = []
    for (scenario, noise), group in points.groupby(["scenario", "noise"], sort=True):
        by_alpha = {row["alpha"]: row for _, row in group.iterrows()}
        rows.append([scenario, noise] + [value(by_alpha[a]) for a in alphas])
    return _rows(["scenario", "noise"] + [f"α = {a:g}" for a in alphas], rows)


def calibration_rates() -> str:
    """results.md: the measured P(F > 0) at the default theta, with its interval."""

    def cell(p: pd.Series) -> str:
        text = f"{p['rate']:.3f} [{p['rate_low']:.3f}, {p['rate_high']:.3f}]"
        return text if p["rate"] <= p["alpha"] else f"**{text}**"

    return _calibration_grid(cell, 1e-3)


def calibration_theta() -> str:
    """results.md: the smallest theta of the grid at which the rate's interval is below alpha."""
    smallest = pd.read_csv(DATA / "calibration" / "smallest_theta.csv")
    alphas = sorted(smallest["alpha"].unique())
    rows = []
    for (scenario, noise), group in smallest.groupby(["scenario", "noise"], sort=True):
        by_alpha = group.set_index("alpha")["smallest_theta"]
        rows.append(
            [scenario, noise]
            + [
                "none in the grid" if math.isnan(by_alpha[a]) else f"{by_alpha[a]:g}"
                for a in alphas
            ]
        )
    return _rows(["scenario", "noise"] + [f"α = {a:g}" for a in alphas], rows)


def calibration_shift() -> str:
    """results.md: the shift of sigma during the run against the Gaussian, at alpha = 0.1."""
    points = pd.read_csv(DATA / "calibration" / "calibration.csv")
    steps = pd.read_csv(DATA / "calibration" / "calibration_by_step.csv")
    keys = ["scenario", "noise", "theta"]
    far = steps[np.isclose(steps["alpha"], 0.1) & (steps["l"] > 10)].groupby(keys)
    far_rate = far["violations"].sum() / far["n"].sum()
    chosen = points[
        np.isclose(points["alpha"], 0.1)
        & points["theta"].isin([1e-3, 1e-2])
        & points["noise"].isin(["gaussian", "shift"])
    ]
    rows = [
        [
            p["scenario"],
            p["noise"],
            f"{p['theta']:g}",
            str(p["n"]),
            f"{p['rate']:.3f} [{p['rate_low']:.3f}, {p['rate_high']:.3f}]",
            f"{far_rate[(p['scenario'], p['noise'], p['theta'])]:.3f}",
            f"{p['cvar_m']:+.3f}".replace("-", "−"),
            f"{p['min_distance_m']:.2f}",
        ]
        for _, p in chosen.sort_values(["scenario", "theta", "noise"]).iterrows()
    ]
    header = [
        "scenario",
        "noise",
        "θ [m]",
        "near-active",
        "P̂(F > 0) [95 %]",
        "l = 11–20",
        "empirical CVaR_α(F) [m]",
        "closest [m]",
    ]
    return _rows(header, rows)


def calibration_chain() -> str:
    """results.md: the calibrated radius carried from run to run, against fixed theta."""
    chain = pd.read_csv(DATA / "calibration" / "calibrated.csv")
    rows = []
    for (scenario, noise, seed), group in chain.groupby(["scenario", "noise", "seed"], sort=True):
        by = {r["method"]: r for _, r in group.iterrows()}
        fixed, cal = by["fixed"], by["calibrated"]
        rows.append(
            [
                scenario,
                noise,
                str(int(seed) + 1),
                f"{cal['theta_far_start']:.3f}",
                f"{fixed['rate']:.3f} / {cal['rate']:.3f}",
                f"{fixed['rate_far']:.3f} / {cal['rate_far']:.3f}",
                f"{fixed['cvar_m']:+.3f} / {cal['cvar_m']:+.3f}",
                f"{fixed['min_distance_m']:.2f} / {cal['min_distance_m']:.2f}",
                f"{fixed['time_to_goal_s']:.1f} / {cal['time_to_goal_s']:.1f}",
            ]
        )
    header = [
        "scenario",
        "noise",
        "run",
        "θ_l started from, mean over l > T/2 [m]",
        "P(F > 0), fixed / calibrated",
        "l > T/2",
        "CVaR_α(F) [m]",
        "closest [m]",
        "time to goals [s]",
    ]
    return _rows(header, rows)


def _mean_std(row: pd.Series, digits: int = 3, std: bool = True) -> str:
    mean = f"{row['mean_min_point_to_shape_m']:.{digits}f}"
    return f"{mean} ({row['std_min_point_to_shape_m']:.{digits}f})" if std else mean


def alpha_theta() -> str:
    """results.md, experiment 2: mean (std) of the closest approach per alpha and theta."""
    table = pd.read_csv(DATA / "alpha-theta" / "alpha_theta.csv")
    thetas = sorted(table["theta"].unique())
    rows = []
    for alpha, group in table.groupby("alpha", sort=True):
        by = {r["theta"]: r for _, r in group.iterrows()}
        rows.append([f"{alpha:g}"] + [_mean_std(by[t]) for t in thetas])
    return _rows(["α"] + [f"θ = {t:g}" for t in thetas], rows)


_METHODS = (
    "deterministic decentralized",
    "deterministic distributed",
    "DR-CVaR decentralized",
    "DR-CVaR distributed",
)


def _noise(folder: str, cell: Callable[[pd.Series], str]) -> str:
    table = pd.read_csv(DATA / folder / "noise.csv")
    sigmas = sorted(table["sigma"].unique())
    rows = []
    for method in _METHODS:
        by = {r["sigma"]: r for _, r in table[table["method"] == method].iterrows()}
        rows.append([method] + [cell(by[s]) for s in sigmas])
    return _rows(["method"] + [f"σ = {s:g}" if s == 0 else f"{s:g}" for s in sigmas], rows)


def noise_distance() -> str:
    """results.md, experiment 4: mean (std) of the closest approach (no std at sigma = 0, where
    the seeds barely differ)."""
    return _noise("noise", lambda r: _mean_std(r, std=r["sigma"] > 0))


def noise_fallbacks() -> str:
    """results.md, experiment 4: fallback periods per run."""
    return _noise("noise", lambda r: f"{r['mean_fallbacks']:.2f}")


def physics_noise() -> str:
    """results.md, the noise experiment on MuJoCo against its numerical twin."""
    mujoco = pd.read_csv(DATA / "physics" / "noise" / "noise.csv")
    twin = pd.read_csv(DATA / "physics-numerical" / "noise" / "noise.csv")
    sigmas = sorted(mujoco["sigma"].unique())
    rows = []
    for method in _METHODS:
        a = {r["sigma"]: r for _, r in mujoco[mujoco["method"] == method].iterrows()}
        b = {r["sigma"]: r for _, r in twin[twin["method"] == method].iterrows()}
        rows.append(
            [method]
            + [f"{_mean_std(a[s], std=s > 0)} / {_mean_std(b[s], std=s > 0)}" for s in sigmas]
        )
    return _rows(["method"] + [f"σ = {s:g}" for s in sigmas], rows)


def realtime() -> str:
    """runtime.md: the realtime experiment, one row per real-time factor."""
    df = pd.read_csv(DATA / "realtime" / "realtime.csv")
    columns = [
        ("rtf", "rtf", number),
        ("runs", "runs", int),
        ("success", "every goal, no collision", int),
        ("collisions", "collisions", int),
        ("min_robot_m", "closest [m]", number),
        ("min_robot_median_m", "closest, median run [m]", number),
        ("min_altitude_m", "lowest z [m]", number),
        ("below_floor", "runs under the floor bound", int),
        ("time_to_all_goals_s", "time to all goals, median [s]", number),
        ("certified_min_pct", "certified, worst run [%]", number),
        ("deadline_misses_per_agent_max", "misses of one agent, max", int),
        ("deadline_misses_median", "misses per run, median", number),
        ("world_max_lag_s", "world behind the clock, max [s]", number),
        ("latency_p99_ms", "latency p99, max [ms]", number),
        ("solve_p50_ms", "solve p50 [ms]", number),
    ]
    rows = [[str(f(r[c])) for c, _, f in columns] for _, r in df.iterrows()]
    return _rows([h for _, h, _ in columns], rows)


def budget() -> str:
    """results.md: the 16-robot decentralized circle before and after the hard budget's stage
    costs, two alternating runs each (docs/data/budget/<side>-<i>/summary.json)."""
    rows = []
    for side, i in itertools.product(("before", "after"), (1, 2)):
        s = json.loads((DATA / "budget" / f"{side}-{i}" / "summary.json").read_text())
        solve = s["solve_time"]
        rows.append(
            [
                f"{s['versions']['riskmpc_source'][:7]}, run {i}",
                number(s["budget_overrun_max_ms"]),
                str(s["over_budget_plus_qp"]),
                number(s["qp_time_max_ms"]),
                f"{number(solve['median_ms'])} / {number(solve['p99_ms'])} / "
                f"{number(solve['max_ms'])}",
                str(s["time_budget_cuts"]),
                f"{100 * s['certified_share']:.1f}",
                number(s["min_point_to_shape_m"]),
                "yes" if s["collision"] else "no",
            ]
        )
    header = [
        "commit, run",
        "over budget, max [ms]",
        "periods over budget + their longest QP",
        "longest QP [ms]",
        "solve p50 / p99 / max [ms]",
        "budget cuts",
        "certified [%]",
        "closest [m]",
        "collision",
    ]
    return _rows(header, rows)


LQR_VARIANTS = {
    "before": "as shipped",
    "after": "w_T on the diagonal",
    "gentle": "as shipped, gentle pass",
    "gentle_after": "w_T on the diagonal, gentle pass",
}


def lqr_seeds() -> str:
    """results.md: the 32-robot circle per seed, budget and variant of the LQR's terminal weight
    and the gentle pass (docs/data/lqr-seeds/summaries/<budget>/c32-s<seed>-<variant>.json, the
    runs' summary.json)."""
    rows = []
    folder = DATA / "lqr-seeds" / "summaries"
    for budget, label in (("10s", "10 s"), ("80ms", "80 ms (default)")):
        found = [p.stem.removeprefix("c32-s").split("-", 1) for p in folder.glob(f"{budget}/*")]
        order = list(LQR_VARIANTS)
        for seed, variant in sorted(found, key=lambda sv: (int(sv[0]), order.index(sv[1]))):
            path = folder / budget / f"c32-s{seed}-{variant}.json"
            s = json.loads(path.read_text())
            agents = s["agents"].values()
            gentle = sum(
                n for a in agents for name, n in a["solver_statuses"].items() if "gentle" in name
            )
            stuck = max(a["deadlock_s"] for a in agents)
            rows.append(
                [
                    label,
                    seed,
                    LQR_VARIANTS[variant],
                    s["exit_status"],
                    "yes" if s["collision"] else "no",
                    number(s["min_point_to_shape_m"]),
                    f"{100 * s['certified_share']:.1f}",
                    number(s["time_to_all_goals_s"]),
                    number(stuck),
                    str(gentle),
                    str(s["time_budget_cuts"]),
                    number(s["min_altitude_m"]),
                    number(s["max_tilt_rad"]),
                ]
            )
    header = [
        "budget",
        "seed",
        "LQR terminal weight",
        "exit",
        "collision",
        "closest [m]",
        "certified [%]",
        "time to all goals [s]",
        "most time stalled [s]",
        "gentle plans",
        "budget cuts",
        "lowest z [m]",
        "max tilt [rad]",
    ]
    return _rows(header, rows)


SOFT_ROW_VARIANTS = {
    "soft": "DAQP's soft rows (shipped)",
    "slack": "explicit slacks, exact (b6ede91)",
}


def braking_soft_rows() -> str:
    """performance.md: the braking QP's soft rows, DAQP's against explicit slacks, per budget,
    case and seed (docs/data/braking-soft-rows/summaries/<budget>/<case>-s<seed>-<variant>.json,
    the runs' summary.json)."""
    rows = []
    order = list(SOFT_ROW_VARIANTS)
    for budget, label in (("10s", "10 s"), ("80ms", "80 ms (default)")):
        folder = DATA / "braking-soft-rows" / "summaries" / budget
        found = sorted(p.stem.rsplit("-", 1) for p in folder.glob("*.json"))
        for case_seed, variant in sorted(found, key=lambda cv: (cv[0], order.index(cv[1]))):
            case, seed = case_seed.rsplit("-s", 1)
            s = json.loads((folder / f"{case_seed}-{variant}.json").read_text())
            rows.append(
                [
                    label,
                    case,
                    seed,
                    SOFT_ROW_VARIANTS[variant],
                    "yes" if s["collision"] else "no",
                    number(s["time_to_all_goals_s"]),
                    number(s["min_point_to_shape_m"]),
                    f"{100 * s['certified_share']:.1f}",
                    str(s["fallbacks"]),
                    str(s["failures"].get("brake_qp_unsafe", 0)),
                    str(s["time_budget_cuts"]),
                    number(s["budget_overrun_max_ms"]),
                ]
            )
    header = [
        "budget",
        "case",
        "seed",
        "braking QP's soft rows",
        "collision",
        "time to all goals [s]",
        "closest [m]",
        "certified [%]",
        "fallback periods",
        "braking QPs whose plan failed its checks",
        "budget cuts",
        "over budget, max [ms]",
    ]
    return _rows(header, rows)


FEWER_CALLS = DATA / "checks-4b06e28"
FEWER_CALLS_COMMITS = {
    "a8360aa": "a8360aa (before)",
    "4b06e28": "4b06e28 (after)",
    "393ce89": "393ce89 (after, with the stage costs' fall)",
    "1acda6a": "1acda6a (the code of 393ce89)",
}


def fewer_calls_timing() -> str:
    """performance.md: a period before and after the fewer NumPy calls (checks-4b06e28): the
    crossing's least time a period (scripts/period_time.py) and one agent against J neighbours
    (`riskmpc bench --neighbours`), the commits alternating."""
    old, new = "a8360aa", "4b06e28"  # the timing pairs

    def pairs(folder: str) -> list[tuple[int, dict, dict]]:
        found = sorted((FEWER_CALLS / folder).glob(f"{old}_*.json"))
        return [
            (
                int(p.stem.rsplit("_", 1)[1]),
                json.loads(p.read_text()),
                json.loads((p.parent / p.name.replace(old, new)).read_text()),
            )
            for p in found
        ]

    rows = []
    for i, before, after in pairs("period_time"):
        a, b = before["least_median_ms"], after["least_median_ms"]
        T, n_s = before["horizon"], before["n_samples"]
        measure = f"crossing, T = {T}, N_s = {n_s}: least time a period, median"
        rows.append([measure, str(i), number(a), number(b), f"{b / a:.2f}"])
    for i, before, after in pairs("bench_neighbours"):
        for ra, rb in zip(
            before["neighbour_scaling"]["rows"], after["neighbour_scaling"]["rows"], strict=True
        ):
            n = ra["neighbours"]
            measure = f"one agent against {n} neighbour{'s' * (n != 1)}, T = 20: median a period"
            rows.append([measure, str(i), number(ra["median_ms"]), number(rb["median_ms"]),
                         f"{rb['median_ms'] / ra['median_ms']:.2f}"])  # fmt: skip
    header = ["measure", "invocation", f"{old} [ms]", f"{new} [ms]", "after / before"]
    return _rows(header, rows)


def fewer_calls_runs() -> str:
    """performance.md: whole runs before and after the fewer NumPy calls, one at a time
    (checks-4b06e28: runs-<budget>/<case>-<commit>/summary.json, and for runs kept without their
    steps summaries-<budget>/<case>-<commit>.json)."""
    rows = []
    order = list(FEWER_CALLS_COMMITS)
    for budget, label in (("10s", "10 s"), ("default", "80 ms (default)")):
        found = {p.parent.name: p for p in (FEWER_CALLS / f"runs-{budget}").glob("*/summary.json")}
        found |= {p.stem: p for p in (FEWER_CALLS / f"summaries-{budget}").glob("*.json")}
        for name in sorted(
            found, key=lambda n: (n.rsplit("-", 1)[0], order.index(n.rsplit("-", 1)[1]))
        ):
            case, commit = name.rsplit("-", 1)
            s = json.loads(found[name].read_text())
            rows.append(
                [
                    label,
                    case,
                    FEWER_CALLS_COMMITS[commit],
                    s["exit_status"],
                    "yes" if s["collision"] else "no",
                    number(s["time_to_all_goals_s"]),
                    number(s["min_point_to_shape_m"]),
                    f"{100 * s['certified_share']:.1f}",
                    number(s["solve_time"]["median_ms"]),
                    number(s["solve_time"]["p99_ms"]),
                    str(s["time_budget_cuts"]),
                    number(s["wall_time_s"]),
                ]
            )
    header = [
        "budget",
        "case",
        "commit",
        "outcome",
        "collision",
        "time to all goals [s]",
        "closest [m]",
        "certified [%]",
        "solve median [ms]",
        "p99 [ms]",
        "budget cuts",
        "wall [s]",
    ]
    return _rows(header, rows)


TABLES: dict[str, tuple[str, Callable[[], str]]] = {
    "alpha-theta": ("docs/results.md", alpha_theta),
    "noise-distance": ("docs/results.md", noise_distance),
    "noise-fallbacks": ("docs/results.md", noise_fallbacks),
    "physics-noise": ("docs/results.md", physics_noise),
    "calibration-chain": ("docs/results.md", calibration_chain),
    "calibration-rates": ("docs/results.md", calibration_rates),
    "calibration-theta": ("docs/results.md", calibration_theta),
    "calibration-shift": ("docs/results.md", calibration_shift),
    "scaling": ("docs/results.md", scaling),
    "scaling-5seeds": ("docs/results.md", scaling_5seeds),
    "scaling-c64": ("docs/results.md", scaling_c64),
    "budget": ("docs/results.md", budget),
    "lqr-seeds": ("docs/results.md", lqr_seeds),
    "braking-soft-rows": ("docs/performance.md", braking_soft_rows),
    "fewer-calls-timing": ("docs/performance.md", fewer_calls_timing),
    "fewer-calls-runs": ("docs/performance.md", fewer_calls_runs),
    "baselines": ("docs/results.md", baselines),
    "timing": ("docs/results.md", timing),
    "scaling-readme": ("README.md", scaling_readme),
    "performance-readme": ("README.md", performance_readme),
    "table-ii": ("docs/performance.md", table_ii),
    "bench-halfspace": ("docs/performance.md", bench_halfspace),
    "codegen-crossing": ("docs/performance.md", codegen_crossing),
    "period-breakdown": ("docs/performance.md", period_breakdown),
    "projections": ("docs/performance.md", projections),
    "realtime": ("docs/runtime.md", realtime),
}
# A block's body may be empty (a new table): the newlines are outside the groups.
_BLOCK = re.compile(r"(<!-- table: ([\w-]+) -->)\n(.*?)\n?(<!-- end table -->)", re.S)


def render(page: str) -> str:
    """The page with every generated table rewritten from the data."""
    path = ROOT / page

    def fill(match: re.Match) -> str:
        name = match.group(2)
        if name not in TABLES or TABLES[name][0] != page:
            raise SystemExit(f"{page}: unknown table {name!r} (known: {sorted(TABLES)})")
        return f"{match.group(1)}\n{TABLES[name][1]()}\n{match.group(4)}"

    return _BLOCK.sub(fill, path.read_text())


def main(argv: list[str] | None = None) -> int:
    """The command line (see the module docstring); the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare only; exit 1 on a diff")
    check = parser.parse_args(argv).check
    pages = sorted({page for page, _ in TABLES.values()})
    status = 0
    for page in pages:
        old, new = (ROOT / page).read_text(), render(page)
        names = [n for n, (p, _) in TABLES.items() if p == page]
        missing = [n for n in names if f"<!-- table: {n} -->" not in old]
        if missing:
            print(f"{page}: no block for {missing}", file=sys.stderr)
            status = 1
            continue  # a block that swallowed another's end: never write that page
        if old != new:
            if check:
                sys.stdout.writelines(
                    difflib.unified_diff(
                        old.splitlines(True), new.splitlines(True), page, f"{page} from docs/data"
                    )
                )
                status = 1
            else:
                (ROOT / page).write_text(new)
                print(f"rewrote {page}")
    return status


if __name__ == "__main__":
    raise SystemExit(main())
