"""The out-of-sample calibration measurement, against independent computations."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from riskmpc.config import load_scenario
from riskmpc.experiments.calibration import (
    calibration_instances,
    calibration_table,
    empirical_cvar,
)
from riskmpc.geometry import box, point_distance
from riskmpc.records.metrics import summarize
from riskmpc.records.run_dir import load_audit, save_run
from riskmpc.runtime.lockstep import run_scenario

CROSSING = Path(__file__).resolve().parents[2] / "scenarios" / "crossing.yaml"


def test_empirical_cvar_is_the_rockafellar_uryasev_minimum():
    """CVaR_alpha(F) = min_t t + E[(F - t)+] / alpha, the minimum taken at one of the values."""
    rng = np.random.default_rng(0)
    for n, alpha in ((10, 0.1), (10, 0.25), (37, 0.05), (5, 1.0), (1, 0.3)):
        losses = rng.normal(size=n)
        ru = min(t + np.maximum(losses - t, 0).mean() / alpha for t in losses)
        assert empirical_cvar(losses, alpha) == pytest.approx(ru, abs=1e-12)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    scenario = load_scenario(
        CROSSING,
        {
            "model.kind": "double_integrator",
            "mpc.horizon": 10,
            "risk.n_samples": 5,
            "mpc.time_budget_s": 10.0,
            "noise.observation_std": 0.05,
        },
    )
    result = run_scenario(scenario)
    out = tmp_path_factory.mktemp("calibration")
    save_run(out, scenario, result.rollout, result.controllers, summarize(result.rollout))
    return out, scenario


def test_each_loss_is_d_min_minus_the_distance_to_where_the_neighbour_really_was(run):
    out, scenario = run
    instances = calibration_instances(out)
    steps = pd.read_parquet(out / "steps.parquet").set_index(["agent", "step"])
    audit = load_audit(out, "a1")
    assert set(instances["k"][instances["agent"] == "a1"]) <= set(
        np.flatnonzero(audit["certified"])
    )
    assert instances["l"].between(1, 10).all()
    size = np.asarray(scenario.agents[1].shape_size, float)
    rows = instances[instances["agent"] == "a1"].sample(25, random_state=1)
    for _, r in rows.iterrows():
        k, l = int(r["k"]), int(r["l"])
        real = steps.loc[("a2", k + l), ["px", "py", "pz"]].to_numpy(float)
        mine = steps.loc[("a1", k + l), ["px", "py", "pz"]].to_numpy(float)
        shape = box(size, real)  # the neighbour's box where it really was (yaw 0 here)
        plan = audit["planned_positions"][k, l]
        # An independent distance: the QP projection onto the polytope (Clarabel).
        assert r["F_plan"] == pytest.approx(
            scenario.risk.d_min - point_distance(plan, shape), abs=1e-7
        )
        assert r["F_real"] == pytest.approx(
            scenario.risk.d_min - point_distance(mine, shape), abs=1e-7
        )
        predicted = audit["predicted_positions"][k, 0, l - 1]
        nominal = point_distance(plan, box(size, predicted)) - scenario.risk.d_min
        assert r["slack_nominal"] == pytest.approx(nominal, abs=1e-7)


def test_the_table_counts_only_near_active_instances_with_exact_intervals():
    instances = pd.DataFrame(
        {
            "l": [1] * 4 + [2] * 4,
            "alpha": 0.25,
            "F_plan": [0.1, -0.2, -0.3, 0.05, -0.1, -0.1, -0.1, 0.2],
            "F_real": [-0.1] * 8,
            "slack_nominal": [0.0, 0.1, 0.2, 0.3, 0.1, 0.2, 0.3, 0.9],  # the last one is far
        }
    )
    table = calibration_table(instances, band=0.5)
    one, two = table.iloc[0], table.iloc[1]
    assert (one["n"], one["violations"], two["n"], two["violations"]) == (4, 2, 3, 0)
    assert one["rate"] == 0.5 and not one["promise_holds"]
    assert one["cvar_plan_m"] == pytest.approx(0.1)  # the worst quarter of four values
    assert two["rate"] == 0 and two["cvar_plan_m"] == pytest.approx(-0.1) and two["promise_holds"]
    # Clopper-Pearson for 0 of 3: [0, 1 - 0.025^(1/3)].
    assert two["rate_low"] == 0 and two["rate_high"] == pytest.approx(1 - 0.025 ** (1 / 3))
    overall = calibration_table(instances, band=0.5, by_step=False).iloc[0]
    assert (overall["n"], overall["violations"]) == (7, 2)
