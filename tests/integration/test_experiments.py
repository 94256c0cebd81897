"""`riskmpc experiment NAME --quick` for each of the paper's experiments, and `riskmpc report`.

The five quick experiments run once per session, one after the other in this process (about
100 s on 2 cores), and the tests read what they wrote.
"""

from __future__ import annotations

import base64
import html
import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from riskmpc.cli import ExperimentName, app
from riskmpc.config import load_scenario
from riskmpc.experiments.paper import EXPERIMENTS
from riskmpc.experiments.pools import LocalPool
from riskmpc.experiments.registry import experiment_names, run_experiment
from riskmpc.experiments.report import build_report
from riskmpc.experiments.tables import timing_table
from riskmpc.experiments.workspace import find_scenarios_dir
from riskmpc.plotting import save_figure
from riskmpc.plotting.sweeps import alpha_theta_figure, noise_collision_figure, timing_figure
from riskmpc.records.run_dir import load_audit

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


class _QuickRuns:
    """Runs each quick experiment at most once into one folder; returns its experiment.json.

    All of them run in this process, through the CLI, one after the other: runs must not
    depend on what ran before them in the same process (checked below).
    """

    def __init__(self, root: Path) -> None:
        self.root = root
        self._done: dict[str, dict] = {}

    def __call__(self, name: str) -> dict:
        if name not in self._done:
            args = ["experiment", name, "--quick", "--out", str(self.root), "--workers", "2"]
            result = CliRunner().invoke(app, [*args, "--scenarios", str(SCENARIOS)])
            assert result.exit_code == 0, result.output
            self._done[name] = json.loads((self.root / name / "experiment.json").read_text())
        return self._done[name]


@pytest.fixture(scope="module")
def quick(tmp_path_factory) -> _QuickRuns:
    return _QuickRuns(tmp_path_factory.mktemp("experiments"))


def _folder(quick, name: str) -> Path:
    return quick.root / name


def _table(quick, name: str, table: str) -> pd.DataFrame:
    meta = quick(name)
    return pd.read_csv(_folder(quick, name) / meta["tables"][table])


class _CountingPool:
    """A pool that records every spec it is handed, then runs them locally."""

    def __init__(self) -> None:
        self.submitted: list = []

    def map_unordered(self, specs):
        self.submitted.extend(specs)
        yield from LocalPool(workers=2).map_unordered(specs)


@pytest.mark.parametrize("name", list(EXPERIMENTS))
def test_quick_experiment_writes_its_figures_and_a_complete_experiment_json(quick, name):
    meta = quick(name)
    folder = _folder(quick, name)
    assert meta["name"] == name and meta["quick"] is True
    assert meta["command"].startswith(f"riskmpc experiment {name} --quick --out ")
    assert meta["wall_time_s"] > 0
    assert meta["versions"]["casadi"] != "not installed"
    assert meta["figures"] and meta["tables"]
    for files in meta["figures"].values():
        assert sorted(Path(f).suffix for f in files) == [".png", ".svg"]
        png = next(folder / f for f in files if f.endswith(".png"))
        assert png.read_bytes()[:8] == PNG_MAGIC
        svg = next(folder / f for f in files if f.endswith(".svg"))
        assert "<svg" in svg.read_text()[:2000]
    for file in meta["tables"].values():
        assert len(pd.read_csv(folder / file)) > 0


def test_prediction_error_table_matches_the_audit_records(quick):
    meta = quick("prediction-errors")
    assert {"trajectory", "prediction_errors"} <= set(meta["figures"])
    stats = _table(quick, "prediction-errors", "prediction_errors")
    run = _folder(quick, "prediction-errors") / "run"
    errors = np.concatenate([load_audit(run, a)["errors"].reshape(-1, 10, 3) for a in ("a1", "a2")])
    assert stats["l"].tolist() == list(range(1, 11))  # quick horizon T = 10
    norms = np.linalg.norm(errors, axis=2)
    np.testing.assert_array_equal(stats["n"], np.isfinite(norms).sum(axis=0))
    np.testing.assert_allclose(stats["mean_norm_m"], np.nanmean(norms, axis=0))
    np.testing.assert_allclose(stats["std_y_m"], np.nanstd(errors[..., 1], axis=0))
    # The paper's observation, on this run: the error grows with the look-ahead.
    assert stats["mean_norm_m"].iloc[-1] > stats["mean_norm_m"].iloc[0]


def test_alpha_theta_table_has_one_row_per_grid_point_and_the_sweep_resumes(quick):
    table = _table(quick, "alpha-theta", "alpha_theta")
    assert sorted(zip(table["alpha"], table["theta"], strict=True)) == [
        (0.05, 0.001),
        (0.05, 0.01),
        (0.3, 0.001),
        (0.3, 0.01),
    ]
    assert (table["runs"] == 2).all()
    rows = pd.read_parquet(_folder(quick, "alpha-theta") / "results.parquet")
    assert len(rows) == 8 and set(rows["seed"]) == {0, 1}
    assert (rows["noise.observation_std"] == 0.05).all()
    by_point = rows.groupby(["risk.alpha", "risk.theta"])
    np.testing.assert_array_equal(table["collisions"], by_point["collision"].sum().to_numpy())
    np.testing.assert_allclose(
        table["collision_pct"], 100 * by_point["collision"].mean().to_numpy(), rtol=1e-12
    )
    first = by_point["min_point_to_shape_m"].mean()
    np.testing.assert_allclose(table["mean_min_point_to_shape_m"], first.to_numpy())

    parts = _folder(quick, "alpha-theta") / "results.parquet.parts"
    stamps = {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in parts.iterdir()}
    command = quick("alpha-theta")["command"]
    counting = _CountingPool()
    again = EXPERIMENTS["alpha-theta"](
        quick.root,
        pool=counting,
        quick=True,
        scenarios_dir=SCENARIOS,
        command=command,
        progress=False,
    )
    assert again["results"]["runs"] == 8 and again["command"] == command
    assert counting.submitted == []  # nothing executed again
    assert {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in parts.iterdir()} == stamps


def test_fewer_seeds_are_a_prefix_of_the_sweep_and_run_nothing_new(quick, tmp_path):
    quick("alpha-theta")
    shutil.copytree(_folder(quick, "alpha-theta"), tmp_path / "alpha-theta")
    parts = tmp_path / "alpha-theta" / "results.parquet.parts"
    before = sorted(p.name for p in parts.iterdir())
    meta = EXPERIMENTS["alpha-theta"](
        tmp_path, quick=True, scenarios_dir=SCENARIOS, progress=False, seeds=1
    )
    assert meta["results"]["runs"] == 4 and meta["parameters"]["seeds"] == 1
    assert sorted(p.name for p in parts.iterdir()) == before
    table = pd.read_csv(tmp_path / "alpha-theta" / "alpha_theta.csv")
    rows = pd.read_parquet(_folder(quick, "alpha-theta") / "results.parquet")
    seed0 = rows[rows["seed"] == 0].sort_values(["risk.alpha", "risk.theta"])
    assert (table["runs"] == 1).all()
    np.testing.assert_array_equal(
        table["mean_min_point_to_shape_m"], seed0["min_point_to_shape_m"].to_numpy()
    )


def test_seeds_option_is_only_for_the_sweeps(tmp_path):
    result = CliRunner().invoke(
        app, ["experiment", "timing", "--seeds", "3", "--out", str(tmp_path)]
    )
    assert result.exit_code == 2
    assert "--seeds: only for the sweeps" in result.output


def test_formation6_after_a_crossing_in_this_process_matches_a_fresh_interpreter(quick, tmp_path):
    """Runs do not depend on earlier runs in the same process (README): a quick formation6 run
    here after the quick crossing (and whatever else the tests ran before, in any order) equals
    one run alone, to 1e-12 in every number."""
    quick("prediction-errors")
    args = ["experiment", "formation6", "--quick", "--scenarios", str(SCENARIOS)]
    result = CliRunner().invoke(app, [*args, "--out", str(tmp_path / "here")])
    assert result.exit_code == 0, result.output
    here = pd.read_parquet(tmp_path / "here" / "formation6" / "run" / "steps.parquet")
    assert set(here["agent"]) == {f"a{i}" for i in range(1, 7)}
    command = [sys.executable, "-m", "riskmpc.cli", *args, "--out", str(tmp_path / "alone")]
    alone = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert alone.returncode == 0, alone.stdout + alone.stderr
    fresh = pd.read_parquet(tmp_path / "alone" / "formation6" / "run" / "steps.parquet")
    wall_clock = ["solve_time_s", "qp_time_max_s"]
    pd.testing.assert_frame_equal(
        here.drop(columns=wall_clock),
        fresh.drop(columns=wall_clock),
        check_exact=False,
        rtol=0,
        atol=1e-12,
    )


def test_formation6_writes_the_3d_figure_and_one_row_per_agent(quick):
    meta = quick("formation6")
    assert "trajectory_3d" in meta["figures"]
    agents = _table(quick, "formation6", "agents")
    assert agents["agent"].tolist() == [f"a{i}" for i in range(1, 7)]
    # Nobody flies shorter than the straight line to its goal, and every one arrived.
    specs = {a.id: a for a in load_scenario(SCENARIOS / "formation6.yaml").agents}
    straight = [np.linalg.norm(np.subtract(specs[a].goal, specs[a].start)) for a in agents["agent"]]
    assert (agents["path_length_m"].to_numpy() >= np.array(straight) - 0.3).all()
    assert agents["time_to_goal_s"].notna().all()


def test_noise_table_has_one_row_per_method_and_sigma_with_collision_percentages(quick):
    table = _table(quick, "noise", "noise")
    methods = {
        "deterministic distributed",
        "deterministic decentralized",
        "DR-CVaR distributed",
        "DR-CVaR decentralized",
    }
    assert set(table["method"]) == methods
    assert len(table) == 8
    assert sorted(set(table["sigma"])) == [0.0, 0.3]
    assert table.groupby("method").size().eq(2).all()
    assert (table["runs"] == 2).all()
    rows = pd.read_parquet(_folder(quick, "noise") / "results.parquet")
    assert (rows["noise.observation_std"] == rows["noise.prediction_std"]).all()
    counted = rows.groupby(["risk.mode", "prediction.setting", "noise.observation_std"])[
        "collision"
    ].sum()
    for _, row in table.iterrows():
        key = (row["mode"], row["setting"], row["sigma"])
        assert row["collisions"] == counted[key]
        assert row["collision_pct"] == pytest.approx(100 * row["collisions"] / row["runs"])


def test_timing_table_has_one_row_per_cell(quick):
    table = _table(quick, "timing", "timing")
    assert list(zip(table["horizon"], table["n_samples"], strict=True)) == [(5, 3), (5, 5)]
    assert table["paper_mean_ms"].isna().all()  # Table II has no N_s = 3 or 5
    bench = json.loads((_folder(quick, "timing") / "bench.json").read_text())
    assert [c["n_samples"] for c in bench["cells"]] == [3, 5]
    for row, cell in zip(table.itertuples(), bench["cells"], strict=True):
        ours = cell["paths"]["riskmpc"]
        assert (row.median_ms, row.p95_ms, row.n_solves) == pytest.approx(
            (ours["median_ms"], ours["p95_ms"], ours["n_solves"]), rel=1e-12
        )
        assert row.solved_share == ours["success_share"]


def test_report_embeds_every_figure_and_every_command_line(quick, tmp_path):
    for name in EXPERIMENTS:
        quick(name)
    metas = [json.loads((quick.root / n / "experiment.json").read_text()) for n in EXPERIMENTS]
    result = CliRunner().invoke(app, ["report", str(quick.root), "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    page = (tmp_path / "report.html").read_text()
    markdown = (tmp_path / "report.md").read_text()
    figure = r'data-figure="([^"]+)"[^>]*src="data:image/png;base64,([^"]+)"'
    embedded = dict(re.findall(figure, page))
    for meta in metas:
        for name in meta["figures"]:
            key = f"{meta['name']}/{name}"
            assert base64.b64decode(embedded.pop(key))[:8] == PNG_MAGIC, key
        assert html.escape(meta["command"]) in page
        assert meta["command"] in markdown
    assert not embedded  # nothing embedded that no experiment declared
    images = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", markdown)
    assert len(images) == sum(len(m["figures"]) for m in metas)
    assert all((tmp_path / image).read_bytes()[:8] == PNG_MAGIC for image in images)
    for claim in ("Fig. 5", "Figs. 7-8", "Table II"):
        assert claim in page and claim in markdown


def test_report_puts_table_ii_numbers_beside_ours(tmp_path):
    cells = []
    cases = (((20, 10), {"mean": 41, "std": 12}, 65.0, 9.0), ((5, 3), None, 2.049, 0.406))
    for (horizon, n_samples), paper, mean, std in cases:
        stats = {"median_ms": 60.0, "p95_ms": 90.0, "mean_ms": mean, "std_ms": std}
        stats |= {"median_iterations": 18.0, "success_share": 1.0, "n_solves": 120}
        cell = {"horizon": horizon, "n_samples": n_samples, "paths": {"riskmpc": stats}}
        if paper:
            cell["paper_table_ii_ms"] = paper
        cells.append(cell)
    table = timing_table({"cells": cells})
    assert table["paper_mean_ms"].tolist()[0] == 41 and np.isnan(table["paper_mean_ms"][1])
    folder = tmp_path / "timing"
    folder.mkdir()
    table.to_csv(folder / "timing.csv", index=False)
    save_figure(timing_figure(table), folder / "timing")
    meta = {
        "name": "timing",
        "command": "riskmpc experiment timing --out x",
        "figures": {"timing": ["timing.png", "timing.svg"]},
        "tables": {"timing": "timing.csv"},
        "results": {"cpu": "test", "solver_path": "halfspace"},
    }
    (folder / "experiment.json").write_text(json.dumps(meta))
    written = build_report([folder], tmp_path / "report")
    page = written["html"].read_text()
    assert "<td>41 ± 12</td>" in page and "<td>65 ± 9</td>" in page
    assert "<td>2.05 ± 0.41</td>" in page  # milliseconds keep their digits
    assert "CPU: test; the halfspace solver path." in page
    assert "| 41 ± 12 |" in written["markdown"].read_text()
    assert "Not in these results: prediction-errors, alpha-theta, formation6, noise." in page


def test_unknown_experiment_exits_2_and_lists_the_names(tmp_path):
    result = CliRunner().invoke(app, ["experiment", "fig9", "--quick"])
    assert result.exit_code == 2
    for name in EXPERIMENTS:
        assert name in result.output
    # The swarm, calibration, real-time and baselines experiments, not the paper's.
    others = {"scaling", "calibration", "realtime", "baselines"}
    assert all(name in result.output for name in others)
    assert {e.value for e in ExperimentName} == set(EXPERIMENTS) | others
    # What the command line offers is what the registry runs, the paper's first.
    names = experiment_names()
    assert (
        names[: len(EXPERIMENTS)] == tuple(EXPERIMENTS) and set(names) == set(EXPERIMENTS) | others
    )
    with pytest.raises(ValueError, match="'fig9' is none of prediction-errors, alpha-theta"):
        run_experiment("fig9", tmp_path, True, None)


def test_report_without_experiments_exits_2_naming_the_argument(tmp_path):
    result = CliRunner().invoke(app, ["report", str(tmp_path), "--out", str(tmp_path / "r")])
    assert result.exit_code == 2
    assert "RESULTS" in result.output and "experiment.json" in result.output


def test_scenarios_dir_must_be_a_folder(tmp_path):
    with pytest.raises(FileNotFoundError, match="scenarios_dir"):
        find_scenarios_dir(tmp_path / "missing")
    assert (find_scenarios_dir() / "crossing.yaml").is_file()


def _series(ax) -> dict:
    """Label -> data line of each errorbar series (the label sits on the container)."""
    return {c.get_label(): c.lines[0] for c in ax.containers}


def test_sweep_figures_draw_one_line_per_group_with_the_table_values(quick):
    table = _table(quick, "alpha-theta", "alpha_theta")
    left, right = alpha_theta_figure(table).axes[:2]
    lines = _series(left)
    assert set(lines) == {"θ = 0.001", "θ = 0.01"} == set(_series(right))
    for theta, rows in table.groupby("theta"):
        rows = rows.sort_values("alpha")
        np.testing.assert_allclose(lines[f"θ = {theta:g}"].get_xdata(), rows["alpha"])
        np.testing.assert_allclose(
            lines[f"θ = {theta:g}"].get_ydata(), rows["mean_min_point_to_shape_m"]
        )

    noise = _table(quick, "noise", "noise")
    (ax,) = noise_collision_figure(noise).axes
    lines = _series(ax)
    assert set(lines) == set(noise["method"])
    for method, rows in noise.groupby("method"):
        np.testing.assert_allclose(
            lines[method].get_ydata(), rows.sort_values("sigma")["collision_pct"]
        )


def test_sweep_figures_name_the_missing_column():
    with pytest.raises(ValueError, match=r"missing columns \['collision_pct'\]"):
        noise_collision_figure(pd.DataFrame({"method": ["a"], "sigma": [0.0]}))
    with pytest.raises(ValueError, match="no rows"):
        alpha_theta_figure(
            pd.DataFrame(
                columns=[
                    "alpha",
                    "theta",
                    "mean_min_point_to_shape_m",
                    "mean_min_center_distance_m",
                ]
            )
        )


def test_experiment_settings_and_sigmas_reach_every_run(tmp_path):
    args = ["experiment", "noise", "--quick", "--seeds", "1", "--sigmas", "0.1"]
    args += ["--set", "sim.t_final=3", "--out", str(tmp_path), "--scenarios", str(SCENARIOS)]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    meta = json.loads((tmp_path / "noise" / "experiment.json").read_text())
    assert meta["parameters"]["sigmas"] == [0.1]
    assert "--set sim.t_final=3" in meta["command"] and "--sigmas 0.1" in meta["command"]
    rows = pd.read_parquet(tmp_path / "noise" / "results.parquet")
    # Four methods at one sigma and one seed; the quick crossing needs about 7 s to arrive.
    assert len(rows) == 4 and set(rows["noise.observation_std"]) == {0.1}
    assert (rows["exit_status"] == "time_limit").all()
    assert rows["duration_s"].max() <= 3.0 + 1e-9


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["timing", "--set", "sim.plant=mujoco"], "--set: not for timing"),
        (["alpha-theta", "--sigmas", "0.1"], "--sigmas: only for noise"),
        (["noise", "--sigmas", "0.1,-1"], "--sigmas"),
    ],
)
def test_experiment_options_refused_where_they_do_not_apply(tmp_path, args, message):
    result = CliRunner().invoke(app, ["experiment", *args, "--out", str(tmp_path)])
    assert result.exit_code == 2
    assert message in result.output
