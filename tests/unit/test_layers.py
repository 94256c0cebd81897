"""The package's layering (scripts/layer_map.py): every import between rooms points down, and
no import cycle exists."""

from __future__ import annotations

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("layer_map", ROOT / "scripts" / "layer_map.py")
assert _spec is not None and _spec.loader is not None
layer_map = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(layer_map)


def test_every_import_between_rooms_points_down_and_none_closes_a_cycle():
    graph = layer_map.room_graph()
    assert {"sim", "agent", "runtime", "control", "solvers", "records", "cli"} <= set(graph)
    assert layer_map.problems(graph) == []


def test_the_plants_import_neither_the_agent_nor_the_controllers():
    graph = layer_map.room_graph()
    assert not graph["sim"] & {"agent", "control", "runner", "runtime"}
    assert "sim" in graph["runtime"] and "agent" in graph["runtime"]


def test_the_check_reports_an_arrow_up_a_cycle_and_a_room_in_no_layer():
    found = layer_map.problems({"sim": {"agent"}, "agent": {"sim"}, "newroom": set()})
    assert "sim -> agent: an arrow up (agent)" in found
    assert any(line.startswith("an import cycle:") for line in found)
    assert "newroom: in no layer of LAYERS" in found
    assert layer_map.problems({"agent": {"sim"}, "sim": set()}) == []


def test_an_import_under_type_checking_counts(tmp_path, monkeypatch):
    package = tmp_path / "riskmpc"
    (package / "sim").mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "agent.py").write_text("")
    (package / "sim" / "__init__.py").write_text("")
    (package / "sim" / "plant.py").write_text(
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from riskmpc.agent import A\n"
    )
    monkeypatch.setattr(layer_map, "PACKAGE", package)
    assert layer_map.room_graph() == {"agent": set(), "sim": {"agent"}}


def test_the_reduced_graph_keeps_only_arrows_no_longer_path_implies():
    graph = {"cli": {"runtime", "sim"}, "runtime": {"sim"}, "sim": set()}
    assert layer_map.reduced(graph) == {"cli": {"runtime"}, "runtime": {"sim"}, "sim": set()}
