"""One report of the paper's experiments: a self-contained HTML file and its Markdown twin.

The report reads only what the experiments wrote (experiment.json, the CSV tables and the PNG
figures), so it can be rebuilt at any time from finished experiment folders. Each section puts
the paper's published result (Table II's numbers; the claims of Figs. 3-8 as text) beside ours
and gives the exact command line that produced ours.
"""

from __future__ import annotations

import base64
import html
import json
import os
import shutil
from collections.abc import Iterable
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from riskmpc.atomic import atomic_write

__all__ = ["PAPER_RESULTS", "build_report", "find_experiments"]

# The paper's result per experiment: where it is, and what it says (paper Sec. IV).
PAPER_RESULTS: dict[str, tuple[str, str]] = {
    "prediction-errors": (
        "Figs. 3-4",
        "Two agents cross on a straight path (distributed, α = 0.1, θ = 0.001) without "
        "collision. The prediction errors grow with the horizon step l and are not zero-mean.",
    ),
    "alpha-theta": (
        "Fig. 5",
        "Averaged over 50 runs, the minimum inter-agent distance is larger for larger θ and "
        "smaller for larger α; it is more sensitive to θ at small α.",
    ),
    "formation6": (
        "Fig. 6",
        "Six agents (1.5 × 1.5 × 1 m prisms) in a rectangular formation reach the opposite "
        "side (α = 0.1, θ = 0.001, N_s = 10, no added noise); the paper ran this in Gazebo "
        "with RotorS' Firefly.",
    ),
    "noise": (
        "Figs. 7-8",
        "With Gaussian noise on the perceived states and predictions (α = 0.05, θ = 0.001, 50 "
        "runs each), the deterministic baselines collide more as σ grows, the decentralized "
        "one most; DR-CVaR MPC has no collision at any σ and keeps a larger average minimum "
        "distance as σ grows.",
    ),
    "timing": (
        "Table II",
        "IPOPT + MA27 through do-mpc on a Ryzen 5800H, mean ± std per solve: from 19 ± 2 ms "
        "(T = 5, N_s = 10) to 184 ± 127 ms (T = 20, N_s = 30); most cells are below the "
        "100 ms MPC step.",
    ),
}
_ORDER = list(PAPER_RESULTS)


@dataclass(frozen=True)
class _Section:
    folder: Path
    meta: dict[str, Any]
    tables: dict[str, pd.DataFrame]
    observations: list[str]
    label: str  # the folder relative to the others', unique (e.g. "physics/noise")

    @property
    def name(self) -> str:
        return str(self.meta["name"])

    @property
    def title(self) -> str:
        """The experiment's title, with its folder where that is not just its name (the same
        experiment run again elsewhere: in physics, on the NLP path, as a check)."""
        title = str(self.meta.get("title", self.name))
        return title if self.label == self.name else f"{title} [{self.label}]"

    @property
    def plant(self) -> str:
        overrides = self.meta.get("parameters", {}).get("overrides", {})
        plant = overrides.get("sim.plant", overrides.get("sim.backend"))  # its name until 2026-12
        return "MuJoCo hexacopters" if plant == "mujoco" else "the numerical simulator"

    def pngs(self) -> list[tuple[str, Path]]:
        """(figure name, PNG file) of every figure, in experiment.json's order."""
        out = []
        for name, files in self.meta.get("figures", {}).items():
            png = next((f for f in files if f.endswith(".png")), None)
            if png is not None:
                out.append((name, self.folder / png))
        return out


def find_experiments(paths: Iterable[str | Path]) -> list[Path]:
    """Experiment folders among `paths`: each path is one (it has experiment.json) or holds
    some, at any depth.

    Returns:
        The folders, in the paper's order of experiments, then by depth and path.

    Raises:
        FileNotFoundError: a path does not exist, or contains no experiment folder.
    """
    found: list[Path] = []
    for given in paths:
        path = Path(given)
        if not path.exists():
            raise FileNotFoundError(f"RESULTS: {path} does not exist")
        if (path / "experiment.json").is_file():
            found.append(path)
            continue
        children = sorted(p.parent for p in path.rglob("experiment.json"))
        if not children:
            raise FileNotFoundError(
                f"RESULTS: {path} has no experiment.json, nor any folder with one "
                "(run `riskmpc experiment NAME --out DIR` first)"
            )
        found.extend(children)
    unique = list(dict.fromkeys(p.resolve() for p in found))
    rank = {name: n for n, name in enumerate(_ORDER)}

    def key(folder: Path) -> tuple[int, int, str]:
        # Each experiment first where it lies shallowest (docs/data/noise before
        # docs/data/physics/noise), then by path.
        name = json.loads((folder / "experiment.json").read_text()).get("name", "")
        return rank.get(name, len(rank)), len(folder.parts), str(folder)

    return sorted(unique, key=key)


def build_report(paths: Iterable[str | Path], out_dir: str | Path) -> dict[str, Path]:
    """Write `report.html` (figures embedded as base64 PNG) and `report.md` into `out_dir`.

    The Markdown file refers to copies of the figures in `out_dir/figures/`.

    Args:
        paths: Experiment folders, or folders holding them (see `find_experiments`).
        out_dir: Folder to write.

    Returns:
        {"html": path, "markdown": path}.
    """
    folders = find_experiments(paths)
    labels = _labels(folders)
    sections = [_load(folder, label) for folder, label in zip(folders, labels, strict=True)]
    out = Path(out_dir)
    figures_dir = out / "figures"
    md_images: dict[Path, str] = {}
    for section in sections:
        for _, png in section.pngs():
            target = figures_dir / section.label / png.name
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(png, target)
            md_images[png] = target.relative_to(out).as_posix()
    stamp = datetime.now(UTC).isoformat(timespec="seconds")
    html_text = _html(sections, stamp)
    md_text = _markdown(sections, stamp, md_images)
    paths_out = {"html": out / "report.html", "markdown": out / "report.md"}
    atomic_write(paths_out["html"], lambda p: p.write_text(html_text, encoding="utf-8"))
    atomic_write(paths_out["markdown"], lambda p: p.write_text(md_text, encoding="utf-8"))
    return paths_out


def _labels(folders: list[Path]) -> list[str]:
    """Each folder relative to the deepest folder above them all (its own name if alone)."""
    if len(folders) == 1:
        return [folders[0].name]
    root = Path(os.path.commonpath([f.parent for f in folders]))
    return [f.relative_to(root).as_posix() for f in folders]


def _load(folder: Path, label: str) -> _Section:
    meta = json.loads((folder / "experiment.json").read_text())
    for field in ("name", "command", "figures", "tables"):
        if field not in meta:
            raise ValueError(f"{folder / 'experiment.json'}: missing field '{field}'")
    tables = {name: pd.read_csv(folder / file) for name, file in meta["tables"].items()}
    observe = _OBSERVERS.get(meta["name"])
    observations = observe(meta, tables) if observe else []
    return _Section(folder, meta, tables, observations, label)


def _fmt(value: Any) -> str:
    if isinstance(value, float | np.floating):
        return "–" if not np.isfinite(value) else f"{value:.4g}"
    return str(value)


def _headline(meta: dict[str, Any]) -> str:
    r = meta.get("results", {})
    if "exit_status" not in r:
        return ""
    return (
        f"The run ended with {r['exit_status']} (collision: {r['collision']}) after "
        f"{_fmt(r['duration_s'])} s; closest approach {_fmt(r['min_point_to_shape_m'])} m "
        f"point-to-shape, {_fmt(r['min_center_distance_m'])} m centre-to-centre; "
        f"fallbacks: {r['fallbacks']}; solve median {_fmt(r['solve_median_ms'])} ms."
    )


def _observe_errors(meta: dict[str, Any], tables: dict[str, pd.DataFrame]) -> list[str]:
    t = tables["prediction_errors"].dropna(subset=["mean_norm_m"])
    if t.empty:
        return ["No prediction error was recorded."]
    norm = t["mean_norm_m"].to_numpy()
    grows = int((np.diff(norm) > 0).sum())
    last = t.iloc[-1]
    comps = [c for c in ("x", "y", "z") if f"mean_{c}_m" in t]
    c = max(comps, key=lambda c: abs(last[f"mean_{c}_m"]))
    return [
        _headline(meta),
        f"Mean error norm: {_fmt(norm[0])} m at l = {int(t['l'].iloc[0])}, {_fmt(norm[-1])} m "
        f"at l = {int(last['l'])}; it grows at {grows} of {len(norm) - 1} steps.",
        f"At l = {int(last['l'])} the largest mean component is {c}: "
        f"{_fmt(last[f'mean_{c}_m'])} m (std {_fmt(last[f'std_{c}_m'])} m, "
        f"{int(last['n'])} records).",
    ]


def _observe_alpha_theta(meta: dict[str, Any], tables: dict[str, pd.DataFrame]) -> list[str]:
    t = tables["alpha_theta"]
    d = "mean_min_point_to_shape_m"
    by_theta = [g.sort_values("theta")[d].to_numpy() for _, g in t.groupby("alpha")]
    by_alpha = [g.sort_values("alpha")[d].to_numpy() for _, g in t.groupby("theta")]
    theta_up = sum(v[-1] > v[0] for v in by_theta if len(v) > 1)
    alpha_down = sum(v[-1] < v[0] for v in by_alpha if len(v) > 1)
    return [
        f"Largest θ vs smallest θ: a larger average point-to-shape distance at {theta_up} of "
        f"{sum(len(v) > 1 for v in by_theta)} α values.",
        f"Largest α vs smallest α: a smaller average point-to-shape distance at {alpha_down} "
        f"of {sum(len(v) > 1 for v in by_alpha)} θ values.",
        f"{int(t['collisions'].sum())} collisions and {int(t['failed'].sum())} failed runs in "
        f"{int(t['runs'].sum())} runs.",
    ]


def _observe_formation(meta: dict[str, Any], tables: dict[str, pd.DataFrame]) -> list[str]:
    agents = tables["agents"]
    arrived = int(agents["time_to_goal_s"].notna().sum())
    return [_headline(meta), f"{arrived} of {len(agents)} agents reached their goal."]


def _observe_noise(meta: dict[str, Any], tables: dict[str, pd.DataFrame]) -> list[str]:
    t = tables["noise"]
    out = []
    for method, g in t.groupby("method", sort=False):
        g = g.sort_values("sigma")
        top = g.iloc[-1]
        out.append(
            f"{method}: collisions in {int(g['collisions'].sum())} of "
            f"{int(g['runs'].sum() - g['failed'].sum())} runs (at most "
            f"{_fmt(g['collision_pct'].max())} % at one σ); at σ = {_fmt(top['sigma'])} m the "
            f"average minimum distance is {_fmt(top['mean_min_point_to_shape_m'])} m "
            "point-to-shape."
        )
    return out


def _observe_timing(meta: dict[str, Any], tables: dict[str, pd.DataFrame]) -> list[str]:
    t = tables["timing"]
    paired = t[np.isfinite(t["paper_mean_ms"])]
    results = meta.get("results", {})
    path = results.get("solver_path")
    solver = f"the {path} solver path" if path else "solver path not recorded"
    out = [f"CPU: {results.get('cpu', 'unknown')}; {solver}."]
    below = int((t["median_ms"] < 100.0).sum())
    out.append(f"Median below the 100 ms step in {below} of {len(t)} cells.")
    if paired.empty:
        out.append("None of these cells is in the paper's Table II (quick grid).")
    else:
        ratio = paired["mean_ms"] / paired["paper_mean_ms"]
        out.append(
            f"Our mean ÷ the paper's mean: {ratio.min():.2g}× to {ratio.max():.2g}× over the "
            f"{len(paired)} cells of Table II (median {ratio.median():.2g}×)."
        )
    return out


def _observe_baselines(meta: dict[str, Any], tables: dict[str, pd.DataFrame]) -> list[str]:
    t = tables["baselines"]
    out = []
    for method, rows in t.groupby("method", sort=False):
        out.append(
            f"{method}: {int(rows['collisions'].sum())} of {int(rows['runs'].sum())} runs with a "
            f"collision, {int(rows['success'].sum())} reached every goal safely; closest "
            f"approach {_fmt(rows['min_point_to_shape_m'].min())} m; certified "
            f"{_fmt(rows['certified_pct'].mean())} % of agent-periods on average"
            + _violation_clause(rows)
            + "."
        )
    return out


def _violation_clause(rows: pd.DataFrame) -> str:
    """The clause on the rows' pooled out-of-sample violation rate ("" where not measured)."""
    if "near_active" not in rows or not np.nansum(rows["near_active"]):
        return ""
    n = float(np.nansum(rows["near_active"]))
    k = float(np.nansum(rows["near_active"] * rows["violation_pct"] / 100.0))
    return (
        f"; {_fmt(100.0 * k / n)} % of its {int(n)} near-active constraint instances came "
        "closer than d_min to where the neighbour really was"
    )


def _observe_scaling(meta: dict[str, Any], tables: dict[str, pd.DataFrame]) -> list[str]:
    t = tables["scaling"]
    runs, done = int(t["runs"].sum()), int(t["success"].sum())
    out = [
        f"{done} of {runs} runs reached every goal with no collision and no error; "
        f"{int(t['collisions'].sum())} with a collision, {int(t['errors'].sum())} ended in an "
        "error.",
        f"Certified agent-periods: {_fmt(t['certified_min_pct'].min())} % in the worst run; "
        f"closest approach of two robots {_fmt(t['min_robot_m'].min())} m point-to-shape.",
    ]
    circle = t[t["kind"] == "circle"]
    for setting, rows in circle.groupby("setting"):
        rows = rows.sort_values("agents")
        small, large = rows.iloc[0], rows.iloc[-1]
        out.append(
            f"{setting}: per-agent solve median {_fmt(small['solve_p50_ms'])} ms at N = "
            f"{int(small['agents'])}, {_fmt(large['solve_p50_ms'])} ms at N = "
            f"{int(large['agents'])} ({_fmt(large['solve_p50_ms'] / small['solve_p50_ms'])}×)."
        )
    return out


def _observe_calibration(meta: dict[str, Any], tables: dict[str, pd.DataFrame]) -> list[str]:
    t = tables["calibration"]
    measured = t[t["n"] > 0]
    holds = measured[measured["promise_holds"].astype(bool)]
    out = [
        f"The promise (P(F > 0) <= alpha and CVaR_alpha(F) <= 0 over the near-active "
        f"instances) holds at {len(holds)} of {len(measured)} points with instances; "
        f"{int(t['collisions'].sum())} of {int(t['runs'].sum())} runs collided."
    ]
    for (scenario, noise), rows in measured.groupby(["scenario", "noise"]):
        worst = rows.loc[(rows["rate"] - rows["alpha"]).idxmax()]
        out.append(
            f"{scenario}, noise {noise}: the largest excess is at alpha = {_fmt(worst['alpha'])}, "
            f"theta = {_fmt(worst['theta'])}: measured {_fmt(worst['rate'])} "
            f"[{_fmt(worst['rate_low'])}, {_fmt(worst['rate_high'])}], CVaR "
            f"{_fmt(worst['cvar_m'])} m."
        )
    return out


def _observe_realtime(meta: dict[str, Any], tables: dict[str, pd.DataFrame]) -> list[str]:
    out = []
    for _, row in tables["realtime"].iterrows():
        out.append(
            f"rtf {_fmt(row['rtf'])}: {int(row['success'])} of {int(row['runs'])} runs reached "
            f"every goal with no collision ({int(row['collisions'])} collided); closest "
            f"approach {_fmt(row['min_robot_m'])} m (median {_fmt(row['min_robot_median_m'])} "
            f"m); lowest altitude {_fmt(row['min_altitude_m'])} m; at most "
            f"{_fmt(row['deadline_misses_per_agent_max'])} deadline misses per agent."
        )
    return out


_OBSERVERS = {
    "prediction-errors": _observe_errors,
    "alpha-theta": _observe_alpha_theta,
    "formation6": _observe_formation,
    "noise": _observe_noise,
    "timing": _observe_timing,
    "scaling": _observe_scaling,
    "calibration": _observe_calibration,
    "realtime": _observe_realtime,
    "baselines": _observe_baselines,
}


def _timing_display(t: pd.DataFrame) -> pd.DataFrame:
    def pm(mean: float, std: float) -> str:
        # Three significant digits: the paper's 19 ± 2 as it printed them, and ours of 2 ms too.
        return "–" if not np.isfinite(mean) else f"{mean:.3g} ± {std:.2g}"

    return pd.DataFrame(
        {
            "T": t["horizon"],
            "N_s": t["n_samples"],
            "ours median [ms]": t["median_ms"].map(_fmt),
            "ours p95 [ms]": t["p95_ms"].map(_fmt),
            "ours mean ± std [ms]": [
                pm(m, s) for m, s in zip(t["mean_ms"], t["std_ms"], strict=True)
            ],
            "solved": t["solved_share"].map(lambda v: f"{100 * v:.0f} %"),
            "paper Table II [ms]": [
                pm(m, s) for m, s in zip(t["paper_mean_ms"], t["paper_std_ms"], strict=True)
            ],
        }
    )


def _display(section: _Section) -> list[tuple[str, pd.DataFrame]]:
    out = []
    for name, frame in section.tables.items():
        shown = _timing_display(frame) if section.name == "timing" else frame
        out.append((name, shown.map(_fmt)))
    return out


def _summary_line(meta: dict[str, Any]) -> str:
    v = meta.get("versions", {})
    return (
        f"wall time {_fmt(float(meta.get('wall_time_s', float('nan'))))} s, finished "
        f"{meta.get('finished_at', '?')}; riskmpc {v.get('riskmpc', '?')}, casadi "
        f"{v.get('casadi', '?')}, Python {v.get('python', '?')}, CPU {v.get('cpu', '?')}"
    )


_CSS = """body{font-family:system-ui,sans-serif;max-width:1100px;margin:2em auto;padding:0 1em}
table{border-collapse:collapse;font-size:0.85em;margin:0.5em 0}
td,th{border:1px solid #ccc;padding:2px 6px;text-align:right}
pre{background:#f4f4f4;padding:0.6em;overflow-x:auto}img{max-width:100%}
.paper{border-left:4px solid #888;padding-left:0.8em;color:#333}.quick{color:#a40}"""


def _html(sections: list[_Section], stamp: str) -> str:
    e = html.escape
    parts = [
        "<!DOCTYPE html>",
        '<html lang="en"><head><meta charset="utf-8">',
        "<title>riskmpc: the paper's experiments</title>",
        f"<style>{_CSS}</style></head><body>",
        "<h1>riskmpc: the paper's experiments</h1>",
        f"<p>Generated {e(stamp)} from {len(sections)} experiment folders.</p>",
        _missing_html(sections),
    ]
    for s in sections:
        where, claim = PAPER_RESULTS.get(s.name, ("", ""))
        parts.append(f'<section id="{e(s.label)}"><h2>{e(s.title)}</h2>')
        if s.meta.get("quick"):
            parts.append('<p class="quick">Quick version: not the paper\'s settings.</p>')
        if claim:
            parts.append(f'<p class="paper"><b>Paper ({e(where)}):</b> {e(claim)}</p>')
        items = "".join(f"<li>{e(o)}</li>" for o in s.observations if o)
        parts.append(f"<p><b>Ours:</b></p><ul>{items}</ul>")
        parts.append(f"<p>Command:</p><pre><code>{e(s.meta['command'])}</code></pre>")
        parts.append(f"<p>Plant: {e(s.plant)}.</p>")
        parts.append(f"<p><small>{e(_summary_line(s.meta))}</small></p>")
        for name, png in s.pngs():
            data = base64.b64encode(png.read_bytes()).decode("ascii")
            parts.append(
                f'<figure><img data-figure="{e(s.label)}/{e(name)}" alt="{e(name)}" '
                f'src="data:image/png;base64,{data}"><figcaption>{e(name)}</figcaption></figure>'
            )
        for name, table in _display(s):
            parts.append(f"<h3>{e(name)}</h3>")
            parts.append(table.to_html(index=False, border=0, escape=True))
        parts.append("</section>")
    parts.append("</body></html>")
    return "\n".join(parts)


def _missing_html(sections: list[_Section]) -> str:
    missing = [n for n in _ORDER if n not in {s.name for s in sections}]
    if not missing:
        return ""
    return f"<p>Not in these results: {html.escape(', '.join(missing))}.</p>"


def _md_table(frame: pd.DataFrame) -> str:
    def cell(v: Any) -> str:
        return str(v).replace("|", "\\|").replace("\n", " ")

    lines = [
        "| " + " | ".join(cell(c) for c in frame.columns) + " |",
        "|" + "---|" * len(frame.columns),
    ]
    lines += ["| " + " | ".join(cell(v) for v in row) + " |" for row in frame.to_numpy()]
    return "\n".join(lines)


def _markdown(sections: list[_Section], stamp: str, images: dict[Path, str]) -> str:
    parts = [
        "# riskmpc: the paper's experiments",
        "",
        f"Generated {stamp} from {len(sections)} experiment folders.",
    ]
    missing = [n for n in _ORDER if n not in {s.name for s in sections}]
    if missing:
        parts += ["", f"Not in these results: {', '.join(missing)}."]
    for s in sections:
        where, claim = PAPER_RESULTS.get(s.name, ("", ""))
        parts += ["", f"## {s.title}", ""]
        if s.meta.get("quick"):
            parts += ["*Quick version: not the paper's settings.*", ""]
        if claim:
            parts += [f"> **Paper ({where}):** {claim}", ""]
        parts += ["**Ours:**", ""] + [f"- {o}" for o in s.observations if o]
        parts += ["", "Command:", "", "```bash", s.meta["command"], "```", ""]
        parts += [f"Plant: {s.plant}.", "", f"<small>{_summary_line(s.meta)}</small>", ""]
        for name, png in s.pngs():
            parts += [f"![{name}]({images[png]})", ""]
        for name, table in _display(s):
            parts += [f"### {name}", "", _md_table(table), ""]
    return "\n".join(parts).rstrip() + "\n"
