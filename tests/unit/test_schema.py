"""`riskmpc schema`: the scenario JSON Schema, checked by an independent validator (jsonschema)."""

from __future__ import annotations

import copy
import json
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from conftest import require
from riskmpc.cli import app
from riskmpc.config import ScenarioError, scenario_from_dict, scenario_json_schema

jsonschema = require("jsonschema")

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"
SHIPPED = sorted(SCENARIOS.glob("*.yaml"))


def _errors(data) -> list[str]:
    validator = jsonschema.Draft202012Validator(scenario_json_schema())
    return [e.message for e in validator.iter_errors(data)]


def test_the_committed_schema_is_the_settings_schema():
    committed = json.loads((SCENARIOS / "scenario.schema.json").read_text())
    assert committed == scenario_json_schema(), (
        "scenarios/scenario.schema.json is stale: run "
        "riskmpc schema --out scenarios/scenario.schema.json"
    )
    jsonschema.Draft202012Validator.check_schema(committed)


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_every_shipped_scenario_points_editors_at_the_schema_and_meets_it(path):
    first = path.read_text().splitlines()[0]
    assert first == "# yaml-language-server: $schema=scenario.schema.json"
    assert _errors(yaml.safe_load(path.read_text())) == []


@pytest.mark.parametrize(
    ("field", "value"),
    [
        (("risk", "alpha"), 2.0),
        (("mpc", "horizon"), 0),
        (("risk", "mode"), "cvar"),
        (("sim", "t_finall"), 3.0),
    ],
)
def test_the_schema_refuses_what_the_settings_refuse(field, value):
    data = copy.deepcopy(yaml.safe_load((SCENARIOS / "crossing.yaml").read_text()))
    data.setdefault(field[0], {})[field[1]] = value
    assert _errors(data), f"the schema accepts {field} = {value!r}"
    with pytest.raises(ScenarioError):
        scenario_from_dict(data)


def test_the_command_prints_the_schema():
    result = CliRunner().invoke(app, ["schema"])
    assert result.exit_code == 0
    assert json.loads(result.output) == scenario_json_schema()
