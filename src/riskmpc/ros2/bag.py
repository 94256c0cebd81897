"""`riskmpc export RUN_DIR --rosbag2 OUT`: a run directory as a rosbag2 (MCAP storage, CDR).

Topics (ROS 2 Jazzy types, `riskmpc.ros2.messages`), log times in plant nanoseconds:
- `/riskmpc/<agent>/odom` (nav_msgs/msg/Odometry), one per control instant, from steps.parquet;
- `/riskmpc/<agent>/cmd` (std_msgs/msg/Float64MultiArray), one per step the agent took;
- `/riskmpc/<agent>/plan` (nav_msgs/msg/Path), one per step, from flight.mcap (or, for a run
  without one, from the audit records; neither: no plan topics, and the report says so);
- `/tf` (tf2_msgs/msg/TFMessage): world -> every agent at each instant;
- `/riskmpc/markers` (visualization_msgs/msg/MarkerArray): the robots' boxes and the obstacles.
The bag is written beside OUT and renamed into place, so a failed export leaves nothing half
written. It is made for `ros2 bag play` and Foxglove: MCAP with ros2msg schemas, CDR messages
and RIHS01 hashes (checked by the tests; neither tool is installed here to try it).
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from riskmpc.config import ScenarioConfig
from riskmpc.dynamics import Dynamics
from riskmpc.ros2.messages import TYPES, Ros2Messages, typestore
from riskmpc.wire.messages import Command, Odometry, Plan

__all__ = ["BagReport", "export_rosbag2"]

MARKERS_TOPIC = "/riskmpc/markers"


@dataclass
class BagReport:
    """What `export_rosbag2` wrote: the bag's path, messages per topic, where plans came from."""

    path: str
    messages: dict[str, int] = field(default_factory=dict)
    plans_from: str = "none"


def _plans_from_flight(path: Path) -> Iterator[Plan]:
    import msgspec
    from mcap.reader import make_reader

    decoder = msgspec.json.Decoder(Plan)
    with open(path, "rb") as stream:
        for _, channel, message in make_reader(stream).iter_messages():
            if channel.topic.endswith("/plan"):
                yield decoder.decode(message.data)


def _plans_from_audit(run_dir: Path, agents: list[str], dt: float) -> Iterator[Plan]:
    for agent in agents:
        path = run_dir / f"audit_{agent}.npz"
        if not path.exists():
            continue
        with np.load(path) as audit:
            for t, positions in zip(audit["time"], audit["planned_positions"], strict=True):
                rows = tuple((float(p[0]), float(p[1]), float(p[2])) for p in positions)
                yield Plan(agent, round(float(t) / dt), float(t), 0, rows)


def _plans(run_dir: Path, agents: list[str], dt: float) -> tuple[list[Plan], str]:
    flight = run_dir / "flight.mcap"
    if flight.exists():
        return list(_plans_from_flight(flight)), "flight.mcap"
    plans = list(_plans_from_audit(run_dir, agents, dt))
    return plans, ("audit" if plans else "none")


def _odometry(steps: pd.DataFrame, dyn: Dynamics) -> dict[int, list[Odometry]]:
    """The odometry of every agent at each control instant k, from the step table."""
    by_step: dict[int, list[Odometry]] = {}
    states = steps[list(dyn.state_names)].to_numpy(float)
    for row, x in zip(steps.itertuples(index=False), states, strict=True):
        odom = Odometry(row.agent, int(row.step), float(row.time_s), 0, tuple(map(float, x)))
        by_step.setdefault(odom.seq, []).append(odom)
    return by_step


def _commands(steps: pd.DataFrame, dyn: Dynamics) -> list[Command]:
    taken = steps[~steps["status"].isin(["missing", "final"])]
    inputs = taken[list(dyn.input_names)].to_numpy(float)
    return [
        Command(row.agent, int(row.step), float(row.time_s), 0, tuple(map(float, u)))
        for row, u in zip(taken.itertuples(index=False), inputs, strict=True)
    ]


def export_rosbag2(run_dir: str | Path, out: str | Path) -> BagReport:
    """Write the run in `run_dir` as a rosbag2 directory `out` (MCAP storage); see the module.

    Raises:
        FileNotFoundError: `run_dir` has no summary.json or steps.parquet.
        FileExistsError: `out` exists already (rosbag2 writers never overwrite).
    """
    from rosbags.rosbag2 import StoragePlugin, Writer

    from riskmpc.runner import make_dynamics

    run_dir, out = Path(run_dir), Path(out)
    for name in ("summary.json", "steps.parquet"):
        if not (run_dir / name).exists():
            raise FileNotFoundError(f"{run_dir} has no {name}: not a run directory")
    if out.exists():
        raise FileExistsError(f"--rosbag2: {out} exists; choose a new directory")
    scenario = ScenarioConfig.model_validate(
        json.loads((run_dir / "summary.json").read_text())["scenario"]
    )
    dyn = make_dynamics(scenario.model)
    ros = Ros2Messages(scenario, dyn)
    steps = pd.read_parquet(run_dir / "steps.parquet")
    agents = [a.id for a in scenario.agents]
    plans, source = _plans(run_dir, agents, scenario.mpc.dt)
    report = BagReport(str(out), plans_from=source)
    # Written under a hidden sibling, then renamed: the bag's file keeps the name `out` gives it.
    partial = out.with_name(f".{out.name}.partial")
    shutil.rmtree(partial, ignore_errors=True)
    partial.mkdir(parents=True)
    store = typestore()
    try:
        with Writer(partial / out.name, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
            connections = {}

            def put(topic: str, kind: str, stamp: float, message: object) -> None:
                if topic not in connections:
                    connections[topic] = writer.add_connection(topic, TYPES[kind], typestore=store)
                writer.write(connections[topic], round(stamp * 1e9), ros.serialize(message))
                report.messages[topic] = report.messages.get(topic, 0) + 1

            for _, odoms in sorted(_odometry(steps, dyn).items()):
                stamp = odoms[0].stamp
                odometries = [ros.odometry(odom) for odom in odoms]
                for odom, msg in zip(odoms, odometries, strict=True):
                    put(f"/riskmpc/{odom.agent}/odom", "odom", stamp, msg)
                put("/tf", "tf", stamp, ros.tf(odometries))
                put(MARKERS_TOPIC, "markers", stamp, ros.markers(odoms))
            for command in _commands(steps, dyn):
                put(f"/riskmpc/{command.agent}/cmd", "cmd", command.stamp, ros.command(command))
            for plan in plans:
                put(f"/riskmpc/{plan.agent}/plan", "plan", plan.stamp, ros.path(plan))
        (partial / out.name).rename(out)
    finally:
        shutil.rmtree(partial, ignore_errors=True)
    return report
