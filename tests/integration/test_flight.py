"""flight.mcap: written by both runtimes, Foxglove's schemas, message counts match steps.parquet."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from conftest import require  # noqa: E402

require("mcap")
require("msgspec")

from mcap.reader import make_reader  # noqa: E402

from riskmpc.cli import app  # noqa: E402

CROSSING = Path(__file__).resolve().parents[2] / "scenarios" / "crossing.yaml"
FAST = ["--set=model.kind=double_integrator", "--set=mpc.horizon=10", "--set=risk.n_samples=5"]
RUNTIMES = {
    "lockstep": [],
    "zenoh": ["--runtime", "zenoh", "--set=sim.real_time_factor=0", "--fault", "kill:a2@2.0"],
}


def _read(path: Path):
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        schemas = {c.topic: summary.schemas[c.schema_id] for c in summary.channels.values()}
        messages = [
            (channel.topic, json.loads(message.data))
            for _, channel, message in reader.iter_messages()
        ]
    return schemas, messages


@pytest.mark.parametrize("runtime", list(RUNTIMES))
def test_flight_log_channels_schemas_and_counts_match_the_step_table(runtime, tmp_path):
    args = ["run", str(CROSSING), *FAST, "--set=sim.t_final=4.0", "--no-progress"]
    result = CliRunner().invoke(app, [*args, "--out", str(tmp_path), *RUNTIMES[runtime]])
    assert result.exit_code == 0, result.output
    steps = pd.read_parquet(tmp_path / "steps.parquet")
    schemas, messages = _read(tmp_path / "flight.mcap")

    assert schemas["/tf"].name == "foxglove.FrameTransform"
    assert schemas["/scene"].name == "foxglove.SceneUpdate"
    assert {s.encoding for s in schemas.values()} == {"jsonschema"}
    counts = Counter(topic for topic, _ in messages)
    agents = sorted(steps.agent.unique())
    instants = len(steps) // len(agents)
    assert counts["/tf"] == len(steps)
    assert counts["/scene"] == instants
    for a in agents:
        rows = steps[steps.agent == a]
        stepped = int((~rows.status.isin(["final", "missing"])).sum())
        assert counts[f"/riskmpc/{a}/odom"] == len(rows)
        assert counts[f"/riskmpc/{a}/plan"] == stepped
        assert counts[f"/riskmpc/{a}/cmd"] == stepped
    if runtime == "zenoh":  # the killed agent stops planning; its robot is still drawn
        a2 = steps[steps.agent == "a2"]
        assert counts["/riskmpc/a2/plan"] < len(a2) - 1

    # Positions in the log are the step table's; each robot is a cube of its shape size.
    tf = [m for topic, m in messages if topic == "/tf" and m["child_frame_id"] == "a1"]
    a1 = steps[steps.agent == "a1"]
    assert [m["translation"]["x"] for m in tf] == pytest.approx(a1.px.tolist(), abs=1e-12)
    scene = next(m for topic, m in messages if topic == "/scene")
    cube = scene["entities"][0]["cubes"][0]
    assert cube["size"] == {"x": 2.0, "y": 2.0, "z": 100.0}
    first_plan = next(m for topic, m in messages if topic == "/riskmpc/a1/plan")
    line = scene["entities"][0]["lines"][0]["points"]
    assert [p["x"] for p in line] == pytest.approx([p[0] for p in first_plan["positions"]])
