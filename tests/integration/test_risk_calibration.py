"""`riskmpc experiment calibration`: its quick version end to end, checked by recounting."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from scipy import stats
from typer.testing import CliRunner

from riskmpc.cli import app
from riskmpc.experiments.calibration import DEFAULT_BAND_M, calibration_instances
from riskmpc.experiments.report import build_report


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    root = tmp_path_factory.mktemp("calibration")
    args = ["experiment", "calibration", "--quick", "--out", str(root), "--workers", "2"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    return root / "calibration"


def _clopper_pearson(k: int, n: int) -> tuple[float, float]:
    """The exact interval from the beta quantiles (not scipy's binomtest, which the code uses)."""
    low = 0.0 if k == 0 else stats.beta.ppf(0.025, k, n - k + 1)
    high = 1.0 if k == n else stats.beta.ppf(0.975, k + 1, n - k)
    return low, high


def test_every_point_is_its_runs_instances_recounted(quick):
    meta = json.loads((quick / "experiment.json").read_text())
    assert meta["command"].startswith("riskmpc experiment calibration --quick --out ")
    rows = pd.read_parquet(quick / "results.parquet")
    points = pd.read_csv(quick / "calibration.csv")
    # 2 scenarios x 2 noises x 2 alphas x 1 theta, one seed each, none failed.
    assert len(rows) == 8 and rows["error"].isna().all() and len(points) == 8
    for _, p in points.iterrows():
        noise = rows["run_id"].str.endswith(f"-{p['noise']}")
        kind = rows["scenario"].str.startswith(
            "crossing" if p["scenario"] == "crossing" else "circle"
        )
        mine = rows[noise & kind & (rows["risk.alpha"] == p["alpha"])]
        assert len(mine) == 1 == p["runs"]
        kept = pd.read_parquet(quick / "instances" / f"{mine['run_id'].iloc[0]}.parquet")
        assert (kept["slack_nominal"] < DEFAULT_BAND_M).all()
        hits = int((kept["F_plan"] > 0).sum())
        assert (
            (p["n"], p["violations"])
            == (len(kept), hits)
            == (
                mine["near_active"].iloc[0],
                mine["violations"].iloc[0],
            )
        )
        assert p["n"] > 0
        np.testing.assert_allclose(
            [p["rate_low"], p["rate_high"]], _clopper_pearson(hits, len(kept))
        )
        tail = np.sort(kept["F_plan"].to_numpy())[::-1][: max(1, int(p["alpha"] * len(kept)))]
        if float(p["alpha"] * len(kept)).is_integer():
            np.testing.assert_allclose(p["cvar_m"], tail.mean())
        assert p["cvar_low_m"] <= p["cvar_m"] <= p["cvar_high_m"]
        assert p["promise_holds"] == (p["rate"] <= p["alpha"] and p["cvar_m"] <= 0)


def test_the_kept_instances_are_the_run_s_own_measurement(quick, tmp_path):
    """One point run again by hand (riskmpc run, with its audit) gives the same instances."""
    rows = pd.read_parquet(quick / "results.parquet")
    row = rows[rows["run_id"].str.endswith("-none") & rows["scenario"].str.startswith("crossing")]
    row = row.iloc[0]
    sets = ["model.kind=double_integrator", "mpc.horizon=10", "risk.n_samples=5"]
    sets += ["sim.t_final=12.0", "mpc.time_budget_s=10.0", f"risk.alpha={row['risk.alpha']}"]
    args = ["run", "scenarios/crossing.yaml", "--out", str(tmp_path), "--no-progress"]
    args += [a for s in sets + [f"risk.theta={row['risk.theta']}"] for a in ("--set", s)]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    again = calibration_instances(tmp_path)
    again = again[again["slack_nominal"] < DEFAULT_BAND_M].reset_index(drop=True)
    kept = pd.read_parquet(quick / "instances" / f"{row['run_id']}.parquet")
    pd.testing.assert_frame_equal(kept.drop(columns="run_id"), again, check_dtype=False)


def test_smallest_theta_and_the_by_step_table_agree_with_the_points(quick):
    points = pd.read_csv(quick / "calibration.csv")
    smallest = pd.read_csv(quick / "smallest_theta.csv")
    for _, s in smallest.iterrows():
        mine = points[
            (points["scenario"] == s["scenario"])
            & (points["noise"] == s["noise"])
            & (points["alpha"] == s["alpha"])
        ]
        holding = mine[mine["rate_high"] <= s["alpha"]]["theta"]
        expected = holding.min() if len(holding) else math.nan
        assert (math.isnan(expected) and math.isnan(s["smallest_theta"])) or (
            expected == s["smallest_theta"]
        )
    steps = pd.read_csv(quick / "calibration_by_step.csv")
    totals = steps.groupby(["scenario", "noise", "alpha", "theta"])[["n", "violations"]].sum()
    merged = points.set_index(["scenario", "noise", "alpha", "theta"])[["n", "violations"]]
    pd.testing.assert_frame_equal(totals.sort_index(), merged.sort_index())


def test_report_shows_the_calibration_section_with_its_figures(quick, tmp_path):
    written = build_report([quick], tmp_path)
    text = written["markdown"].read_text()
    assert "Does alpha mean what it says?" in text and "The promise" in text
    for name in ("calibration_curves", "rate_by_step"):
        assert (tmp_path / "figures" / "calibration" / f"{name}.png").is_file()


def test_an_unknown_noise_is_refused_with_the_allowed_ones(tmp_path):
    args = ["experiment", "calibration", "--quick", "--noises", "cauchy", "--out", str(tmp_path)]
    result = CliRunner().invoke(app, args)
    assert result.exit_code != 0
    assert "noises: unknown ['cauchy']" in result.output and "student_t" in result.output


def test_the_calibrated_chain_carries_theta_from_run_to_run_beside_fixed_theta(quick):
    chain = pd.read_csv(quick / "calibrated.csv")
    # Quick: the crossing and the circle of 4, noise none, 2 runs, each fixed and calibrated.
    assert len(chain) == 8 and set(chain["noise"]) == {"none"}
    assert sorted(chain["scenario"].unique()) == ["circle", "crossing"]
    fixed = chain[chain["method"] == "fixed"]
    calibrated = chain[chain["method"] == "calibrated"]
    assert (fixed["theta_far_start"] == 1e-3).all()
    assert (calibrated[calibrated["seed"] == 0]["theta_far_start"] == 1e-3).all()
    assert not chain["collision"].any() and (chain["n"] > 0).all()
    # The second calibrated run starts from what the first one learned, not from theta.
    assert (calibrated[calibrated["seed"] == 1]["theta_far_start"] != 1e-3).all()
