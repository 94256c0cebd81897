"""Scenario files: the shipped ones load; every bad value fails with its field named."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from riskmpc.cli import app
from riskmpc.config import ScenarioError, load_scenario, solver_path
from riskmpc.types import LambdaSharing, Mode, Setting

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


def _write(tmp_path: Path, data) -> Path:
    path = tmp_path / "s.yaml"
    path.write_text(data if isinstance(data, str) else yaml.safe_dump(data))
    return path


def _base() -> dict:
    return yaml.safe_load((SCENARIOS / "crossing.yaml").read_text())


@pytest.mark.parametrize("name", ["crossing.yaml", "formation6.yaml"])
def test_shipped_scenarios_load(name):
    scenario = load_scenario(SCENARIOS / name)
    assert scenario.risk.mode is Mode.DRCVAR
    assert len(scenario.agents) >= 2


def test_crossing_matches_the_papers_experiment_one():
    s = load_scenario(SCENARIOS / "crossing.yaml")
    assert (s.risk.alpha, s.risk.theta, s.risk.n_samples) == (0.1, 0.001, 10)
    assert (s.mpc.horizon, s.mpc.dt, s.sim.plant_dt) == (20, 0.1, 0.001)
    assert s.prediction.setting is Setting.DISTRIBUTED
    assert s.model.kind == "quadrotor"
    assert all(a.shape_size[:2] == (2.0, 2.0) for a in s.agents)


@pytest.mark.parametrize(
    ("override", "field", "hint"),
    [
        ({"risk.alpha": 1.5}, "risk.alpha", "less than 1"),
        ({"risk.alpha": 0.0}, "risk.alpha", "greater than 0"),
        ({"risk.theta": -0.1}, "risk.theta", "greater than or equal to 0"),
        ({"risk.n_samples": 0}, "risk.n_samples", "greater than or equal to 1"),
        ({"mpc.horizon": 0}, "mpc.horizon", "greater than or equal to 1"),
        ({"risk.mode": "robust"}, "risk.mode", "'drcvar', 'deterministic', 'chance' or 'orca'"),
        (
            {"prediction.setting": "central"},
            "prediction.setting",
            "'distributed' or 'decentralized'",
        ),
        ({"risk.lambda_sharing": "some"}, "risk.lambda_sharing", "'shared' or 'per_sample'"),
        ({"solver.linear_solver": "pardiso"}, "solver.linear_solver", "'mumps'"),
        ({"risk.bogus": 1}, "risk.bogus", "allowed here: mode, alpha, theta"),
        ({"sim.plant_dt": 0.003}, "plant_dt", "divide"),
        ({"model.kind": "car"}, "model.kind", "'quadrotor' or 'double_integrator'"),
        ({"risk.theta": float("inf")}, "risk.theta", "finite number"),
        ({"risk.d_min": float("nan")}, "risk.d_min", "finite number"),
        ({"mpc.time_budget_s": float("inf")}, "mpc.time_budget_s", "finite number"),
        (
            {"solver.nlp_solver": "halfspace", "risk.lambda_sharing": "per_sample"},
            "solver.nlp_solver",
            "use ipopt or fatrop",
        ),
    ],
)
def test_bad_values_name_the_field_and_the_allowed_values(tmp_path, override, field, hint):
    path = _write(tmp_path, _base())
    with pytest.raises(ScenarioError) as info:
        load_scenario(path, override)
    text = str(info.value)
    assert field in text
    assert hint in text


def test_a_start_inside_another_robots_shape_is_rejected(tmp_path):
    data = _base()
    data["agents"][1]["start"] = [-5.5, 0.0, 1.0]  # within a1's 2 m box around (-6, -0.2)
    with pytest.raises(ScenarioError, match="lies inside the shape of"):
        load_scenario(_write(tmp_path, data))


def test_duplicate_ids_are_rejected(tmp_path):
    data = _base()
    data["agents"][1]["id"] = "a1"
    with pytest.raises(ScenarioError, match="unique"):
        load_scenario(_write(tmp_path, data))


@pytest.mark.parametrize(
    ("text", "hint"),
    [("agents: [1, 2", "not valid YAML"), ("- just\n- a list\n", "mapping"), ("{}", "agents")],
)
def test_malformed_files_fail_cleanly(tmp_path, text, hint):
    with pytest.raises(ScenarioError, match=hint):
        load_scenario(_write(tmp_path, text))


def test_infinite_values_in_a_file_are_rejected(tmp_path):
    data = _base()
    path = _write(tmp_path, data)
    path.write_text(path.read_text() + "risk:\n  theta: .inf\n")
    with pytest.raises(ScenarioError, match="risk.theta: Input should be a finite number"):
        load_scenario(path)


def test_a_file_that_is_not_utf8_fails_with_one_line_and_exit_code_2(tmp_path):
    path = tmp_path / "binary.yaml"
    path.write_bytes(b"name: x\n\xff\xfe\x00agents: []\n")
    with pytest.raises(ScenarioError, match="not UTF-8 text"):
        load_scenario(path)
    result = CliRunner().invoke(app, ["run", str(path), "--out", str(tmp_path / "r")])
    assert result.exit_code == 2
    assert "not UTF-8 text" in result.output and "Traceback" not in result.output
    assert not (tmp_path / "r").exists()


def test_a_file_over_the_size_cap_is_refused_before_it_is_read(tmp_path, monkeypatch):
    """A valid scenario padded with comments past 1 MiB is refused, naming its size, the cap
    and how to raise it; the cap comes from the environment when set there."""
    path = _write(tmp_path, _base())
    load_scenario(path)
    path.write_text(path.read_text() + "#" * (1 << 20) + "\n")
    size = path.stat().st_size
    with pytest.raises(ScenarioError, match=f"has {size} bytes, over the cap of 1048576"):
        load_scenario(path)
    result = CliRunner().invoke(app, ["run", str(path), "--out", str(tmp_path / "r")])
    assert result.exit_code == 2 and "RISKMPC_MAX_SCENARIO_BYTES" in result.output
    assert not (tmp_path / "r").exists()
    monkeypatch.setenv("RISKMPC_MAX_SCENARIO_BYTES", str(size))
    assert load_scenario(path).agents
    monkeypatch.setenv("RISKMPC_MAX_SCENARIO_BYTES", "lots")
    with pytest.raises(ScenarioError, match="RISKMPC_MAX_SCENARIO_BYTES:\n  - must be a positive"):
        load_scenario(path)


def test_auto_picks_the_exact_fast_path_and_the_nlp_for_the_other_variants(tmp_path):
    path = _write(tmp_path, _base())
    assert solver_path(load_scenario(path)) == "halfspace"
    assert solver_path(load_scenario(path, {"risk.mode": "deterministic"})) == "halfspace"
    assert solver_path(load_scenario(path, {"risk.lambda_sharing": "per_sample"})) == "ipopt"
    assert solver_path(load_scenario(path, {"solver.nlp_solver": "fatrop"})) == "fatrop"


def test_missing_file_fails_cleanly(tmp_path):
    with pytest.raises(ScenarioError, match="cannot read"):
        load_scenario(tmp_path / "nope.yaml")


def test_overrides_reach_the_settings(tmp_path):
    s = load_scenario(
        _write(tmp_path, _base()),
        {
            "risk.alpha": 0.05,
            "risk.lambda_sharing": "per_sample",
            "prediction.setting": "decentralized",
        },
    )
    assert s.risk.alpha == 0.05
    assert s.risk.lambda_sharing is LambdaSharing.PER_SAMPLE
    assert s.prediction.setting is Setting.DECENTRALIZED


def test_settings_are_immutable():
    s = load_scenario(SCENARIOS / "crossing.yaml")
    with pytest.raises(ValueError):
        s.risk.alpha = 0.5  # type: ignore[misc]


def test_cli_reports_bad_values_without_a_traceback(tmp_path):
    result = CliRunner().invoke(
        app, ["run", str(_write(tmp_path, _base())), "--alpha", "2", "--out", str(tmp_path / "r")]
    )
    assert result.exit_code == 2
    assert "risk.alpha" in result.output
    assert "Traceback" not in result.output
    assert not (tmp_path / "r").exists()


def test_sim_backend_the_old_name_of_sim_plant_still_loads(tmp_path):
    """Scenarios and run records written before the rename load; an override by the old name
    replaces the file's setting; a file that gives both names is refused, naming them."""
    old = _base()
    old.setdefault("sim", {})["backend"] = "mujoco"
    assert load_scenario(_write(tmp_path, old)).sim.plant == "mujoco"
    path = _write(tmp_path, old)
    assert load_scenario(path, {"sim.backend": "numerical"}).sim.plant == "numerical"
    assert load_scenario(path, {"sim.plant": "numerical"}).sim.plant == "numerical"
    old["sim"]["plant"] = "numerical"
    with pytest.raises(ScenarioError, match=r"sim: backend is the old name of plant"):
        load_scenario(_write(tmp_path, old))
    assert "backend" not in load_scenario(SCENARIOS / "crossing.yaml").model_dump()["sim"]
