"""The swarm benchmark generators: the circle, the forest's pillars, the YAML they write."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

from riskmpc.cli import app
from riskmpc.config import scenario_from_dict
from riskmpc.generators import circle_scenario, forest_scenario, scenario_yaml


def _points(data, key):
    return np.array([a[key] for a in data["agents"]], dtype=float)


@pytest.mark.parametrize("n", [2, 8, 16, 32, 64])
def test_the_circle_is_antipodal_with_the_spacing_and_never_under_8_m(n):
    data = circle_scenario(n)
    starts, goals = _points(data, "start"), _points(data, "goal")
    radius = max(8.0, n * 2.5 / (2 * np.pi))
    np.testing.assert_allclose(np.linalg.norm(starts[:, :2], axis=1), radius, atol=1e-3)
    np.testing.assert_allclose(goals[:, :2], -starts[:, :2], atol=1e-3)
    np.testing.assert_array_equal(starts[:, 2], 1.5)
    gaps = [np.linalg.norm(p - q) for p, q in itertools.combinations(starts, 2)]
    # Neighbouring starts are a chord apart: 2 R sin(pi / N), about the 2.5 m arc from N = 21 on.
    assert min(gaps) == pytest.approx(2 * radius * np.sin(np.pi / n), abs=1e-3)
    assert len({a["id"] for a in data["agents"]}) == n


def test_a_seeded_circle_jitters_within_its_bound_and_repeats():
    plain, jittered = circle_scenario(16), circle_scenario(16, seed=3)
    moved = _points(jittered, "start") - _points(plain, "start")
    assert 0 < np.abs(moved).max() <= 0.1 + 1e-4 and np.all(moved[:, 2] == 0)
    assert circle_scenario(16, seed=3) == jittered
    assert circle_scenario(16, seed=4) != jittered


def test_the_forest_keeps_its_pillars_apart_inside_the_field_and_off_the_robots():
    for seed in range(5):
        data = forest_scenario(16, 40, seed=seed)
        pillars = np.array([o["center"] for o in data["world"]["obstacles"]])
        assert len(pillars) == 40
        half = max(12.0, round(np.sqrt(7.2 * 40), 1)) / 2
        assert np.all(np.abs(pillars[:, :2]) <= half - 1.0 + 1e-9)
        gaps = [np.linalg.norm(p - q) for p, q in itertools.combinations(pillars[:, :2], 2)]
        assert min(gaps) >= 1.8 - 1e-9
        ends = np.vstack([_points(data, "start"), _points(data, "goal")])
        # Every start and goal lies 2 m outside the field, so clear of every pillar.
        assert np.all(np.abs(ends[:, :2]).max(axis=1) >= half + 2.0 - 1e-9)
        starts, goals = _points(data, "start"), _points(data, "goal")
        along = np.abs(goals - starts)
        assert np.all((along[:, 0] == 0) | (along[:, 1] == 0))  # two orthogonal streams
        assert sum(along[:, 0] > 0) == 8 and sum(along[:, 1] > 0) == 8


def test_a_goal_stagger_moves_every_second_lanes_goal_out_and_nothing_else():
    plain, staggered = (
        forest_scenario(16, 40, seed=2),
        forest_scenario(16, 40, seed=2, goal_stagger_m=2.0),
    )
    assert staggered["world"] == plain["world"]
    np.testing.assert_array_equal(_points(staggered, "start"), _points(plain, "start"))
    moved = _points(staggered, "goal") - _points(plain, "goal")
    # Streams of 8 (+x, then +y): lanes 1, 3, 5, 7 of each move 2 m along their own axis.
    expected = np.zeros((16, 3))
    expected[1:8:2, 0] = 2.0
    expected[9:16:2, 1] = 2.0
    np.testing.assert_allclose(moved, expected, atol=1e-9)
    goals = _points(staggered, "goal")[:8]
    lane = np.diff(_points(plain, "goal")[:8, 1]).min()
    gaps = np.linalg.norm(np.diff(goals, axis=0), axis=1)
    np.testing.assert_allclose(gaps, np.hypot(lane, 2.0), atol=1e-3)
    with pytest.raises(ValueError, match="--goal-stagger: must be in 0..20 m, got -1"):
        forest_scenario(16, 40, goal_stagger_m=-1.0)


def test_bad_counts_name_the_option_and_its_range():
    with pytest.raises(ValueError, match=r"--agents: must be in 2\.\.64, got 65"):
        circle_scenario(65)
    with pytest.raises(ValueError, match=r"--pillars: must be in 0\.\.60, got 61"):
        forest_scenario(8, 61)
    with pytest.raises(ValueError, match="--pillars: 30 pillars do not fit a 6 m field"):
        forest_scenario(8, 30, field_m=6.0)


def test_the_yaml_reads_back_as_the_same_validated_scenario(tmp_path):
    for data in (circle_scenario(8, seed=2), forest_scenario(8, 20, seed=1)):
        text = scenario_yaml(data)
        assert yaml.safe_load(text) == data
        assert scenario_from_dict(yaml.safe_load(text)) == scenario_from_dict(data)


def test_the_command_writes_a_scenario_and_refuses_an_out_of_range_count(tmp_path):
    runner = CliRunner()
    out = tmp_path / "f.yaml"
    result = runner.invoke(
        app, ["scenario", "forest", "--agents", "4", "--pillars", "5", "--out", str(out)]
    )
    assert result.exit_code == 0, result.output
    assert yaml.safe_load(out.read_text()) == forest_scenario(4, 5)
    args = ["scenario", "forest", "--agents", "4", "--pillars", "5", "--goal-stagger", "2"]
    result = runner.invoke(app, [*args, "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert yaml.safe_load(out.read_text()) == forest_scenario(4, 5, goal_stagger_m=2.0)
    result = runner.invoke(app, ["scenario", "circle", "--agents", "1"])
    assert result.exit_code == 2 and "--agents" in result.output
