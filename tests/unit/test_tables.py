"""Sweep tables: collision shares and their exact confidence intervals."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from scipy.stats import beta

from riskmpc.experiments.tables import aggregate_runs
from riskmpc.plotting.sweeps import noise_collision_figure


def _rows(collisions: int, runs: int) -> pd.DataFrame:
    hit = np.arange(runs) < collisions
    return pd.DataFrame(
        {
            "sigma": 0.1,
            "collision": hit,
            "error": None,
            "min_point_to_shape_m": np.where(hit, 0.0, 0.4),
            "min_center_distance_m": 1.5,
            "fallbacks": 1,
        }
    )


@pytest.mark.parametrize(("k", "n"), [(0, 50), (1, 50), (7, 25), (25, 25), (3, 4)])
def test_collision_interval_is_the_clopper_pearson_interval(k, n):
    row = aggregate_runs(_rows(k, n), {"sigma": "sigma"}).iloc[0]
    # Clopper-Pearson written with beta quantiles, independent of scipy's binomtest.
    low = 0.0 if k == 0 else beta.ppf(0.025, k, n - k + 1)
    high = 1.0 if k == n else beta.ppf(0.975, k + 1, n - k)
    assert row["collision_pct"] == pytest.approx(100 * k / n)
    assert row["collision_ci_low_pct"] == pytest.approx(100 * low, abs=1e-9)
    assert row["collision_ci_high_pct"] == pytest.approx(100 * high, abs=1e-9)
    assert row["collision_ci_low_pct"] <= row["collision_pct"] <= row["collision_ci_high_pct"]


def test_no_collision_in_50_runs_bounds_the_rate_by_the_rule_of_three():
    # k = 0: the upper limit solves (1 - p)^n = 0.025, close to 3.7 / n.
    row = aggregate_runs(_rows(0, 50), {"sigma": "sigma"}).iloc[0]
    assert row["collision_ci_high_pct"] == pytest.approx(100 * (1 - 0.025 ** (1 / 50)))
    assert 7.0 < row["collision_ci_high_pct"] < 7.2


def test_collision_figure_bars_span_the_interval():
    frame = pd.concat(
        [_rows(0, 20).assign(sigma=0.0), _rows(4, 20).assign(sigma=0.3)], ignore_index=True
    )
    table = aggregate_runs(frame, {"sigma": "sigma"}).assign(method="m")
    (ax,) = noise_collision_figure(table).axes
    (container,) = ax.containers
    segments = container.lines[2][0].get_segments()
    x = container.lines[0].get_xdata()
    np.testing.assert_allclose(np.diff(x), 0.3)  # one line alone: no offset between its points
    for segment, x_k, (_, row) in zip(segments, x, table.iterrows(), strict=True):
        np.testing.assert_allclose(segment[:, 0], x_k)
        np.testing.assert_allclose(
            sorted(segment[:, 1]), [row["collision_ci_low_pct"], row["collision_ci_high_pct"]]
        )


def test_unstable_physics_runs_are_counted_apart():
    rows = _rows(1, 4).assign(exit_status=["collision", "unstable", "unstable", "goal_reached"])
    row = aggregate_runs(rows, {"sigma": "sigma"}).iloc[0]
    assert row["unstable"] == 2 and row["collisions"] == 1
    assert aggregate_runs(_rows(0, 3), {"sigma": "sigma"}).iloc[0]["unstable"] == 0
