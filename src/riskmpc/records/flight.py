"""Flight log: every run as `flight.mcap`, which Foxglove draws in 3D without set-up.

Channels (JSON messages with JSON schemas, times in plant nanoseconds):
- `/tf` (foxglove.FrameTransform): world -> <agent> at every control instant;
- `/scene` (foxglove.SceneUpdate): each robot's shape as a cube and its plan as a line;
- `/riskmpc/<agent>/odom`, `/plan`, `/cmd`: the runtime's own messages (the msgspec structs of
  `riskmpc.wire.messages`, JSON-encoded; schemas generated from them; in the log their
  `sent_ns` is the plant time, like the log times).

Both runtimes write it from the run's `Rollout`, so a lockstep run and a Zenoh run of the same
scenario give the same channels. Needs the `mcap` and `msgspec` packages (the runtime extra).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any, cast

import numpy as np

from riskmpc.atomic import atomic_write
from riskmpc.config import ScenarioConfig, Vector3
from riskmpc.dynamics import Dynamics
from riskmpc.runtime.result import Rollout

__all__ = ["write_flight"]

_VEC3 = {
    "type": "object",
    "properties": {k: {"type": "number"} for k in "xyz"},
    "required": list("xyz"),
}
_QUAT = {
    "type": "object",
    "properties": {k: {"type": "number"} for k in "xyzw"},
    "required": list("xyzw"),
}
_TIME = {
    "type": "object",
    "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}},
}
_COLOR = {"type": "object", "properties": {k: {"type": "number"} for k in "rgba"}}
_POSE = {"type": "object", "properties": {"position": _VEC3, "orientation": _QUAT}}
_ARRAY = {"type": "array"}

FRAME_TRANSFORM_SCHEMA = {
    "title": "foxglove.FrameTransform",
    "type": "object",
    "properties": {
        "timestamp": _TIME,
        "parent_frame_id": {"type": "string"},
        "child_frame_id": {"type": "string"},
        "translation": _VEC3,
        "rotation": _QUAT,
    },
}
_CUBE = {"type": "object", "properties": {"pose": _POSE, "size": _VEC3, "color": _COLOR}}
_LINE = {
    "type": "object",
    "properties": {
        "type": {"type": "integer", "description": "0 line strip, 1 loop, 2 list"},
        "pose": _POSE,
        "thickness": {"type": "number"},
        "scale_invariant": {"type": "boolean"},
        "points": {"type": "array", "items": _VEC3},
        "color": _COLOR,
        "colors": _ARRAY,
        "indices": _ARRAY,
    },
}
_PRIMITIVES = ("arrows", "spheres", "cylinders", "triangles", "texts", "models")
SCENE_UPDATE_SCHEMA = {
    "title": "foxglove.SceneUpdate",
    "type": "object",
    "properties": {
        "deletions": _ARRAY,
        "entities": {
            "type": "array",
            "items": {
                "type": "object",
                "properties": {
                    "timestamp": _TIME,
                    "frame_id": {"type": "string"},
                    "id": {"type": "string"},
                    "lifetime": _TIME,
                    "frame_locked": {"type": "boolean"},
                    "metadata": _ARRAY,
                    "cubes": {"type": "array", "items": _CUBE},
                    "lines": {"type": "array", "items": _LINE},
                    **{name: _ARRAY for name in _PRIMITIVES},
                },
            },
        },
    },
}
_PALETTE = [(0.12, 0.47, 0.71), (1.0, 0.5, 0.05), (0.17, 0.63, 0.17), (0.84, 0.15, 0.16)]


def _time(ns: int) -> dict[str, int]:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _vec(v: Any) -> dict[str, float]:
    return {"x": float(v[0]), "y": float(v[1]), "z": float(v[2])}


def _yaw_quaternion(yaw: float) -> dict[str, float]:
    return {"x": 0.0, "y": 0.0, "z": float(np.sin(yaw / 2)), "w": float(np.cos(yaw / 2))}


class _Log:
    """An open MCAP writer with one JSON channel per topic."""

    def __init__(self, stream: Any) -> None:
        from mcap.writer import Writer

        self.writer = Writer(stream)
        self.writer.start(profile="", library="riskmpc")
        self.channels: dict[str, int] = {}
        self.schemas: dict[str, int] = {}

    def channel(self, topic: str, schema: dict[str, Any]) -> int:
        if topic not in self.channels:
            name = schema["title"]
            if name not in self.schemas:
                data = json.dumps(schema).encode()
                self.schemas[name] = self.writer.register_schema(name, "jsonschema", data)
            self.channels[topic] = self.writer.register_channel(topic, "json", self.schemas[name])
        return self.channels[topic]

    def put(
        self, topic: str, schema: dict[str, Any], ns: int, message: Any, raw: bool = False
    ) -> None:
        data = message if raw else json.dumps(message).encode()
        channel = self.channel(topic, schema)
        self.writer.add_message(channel, log_time=ns, data=data, publish_time=ns)


def _struct_schema(kind: type) -> dict[str, Any]:
    import msgspec

    schema = msgspec.json.schema(kind)
    return {"title": f"riskmpc.{kind.__name__}", **schema}


def _scene(
    scenario: ScenarioConfig, dyn: Dynamics, states: dict[str, Any], plans: dict[str, Any], ns: int
) -> dict[str, Any]:
    entities = []
    for n, spec in enumerate(scenario.agents):
        x = states[spec.id]
        r, g, b = _PALETTE[n % len(_PALETTE)]
        pose = {"position": _vec(x[dyn.position_index]), "orientation": _yaw_quaternion(dyn.yaw(x))}
        identity = {"position": _vec((0, 0, 0)), "orientation": _yaw_quaternion(0.0)}
        plan = plans.get(spec.id)
        lines = []
        if plan is not None:
            lines.append(
                {
                    "type": 0,
                    "pose": identity,
                    "thickness": 0.05,
                    "scale_invariant": False,
                    "points": [_vec(p) for p in plan],
                    "color": {"r": r, "g": g, "b": b, "a": 1.0},
                    "colors": [],
                    "indices": [],
                }
            )
        entities.append(
            {
                "timestamp": _time(ns),
                "frame_id": "world",
                "id": spec.id,
                "lifetime": _time(0),
                "frame_locked": False,
                "metadata": [],
                "cubes": [
                    {
                        "pose": pose,
                        "size": _vec(spec.shape_size),
                        "color": {"r": r, "g": g, "b": b, "a": 0.35},
                    }
                ],
                "lines": lines,
                **{name: [] for name in _PRIMITIVES},
            }
        )
    return {"deletions": [], "entities": entities}


def write_flight(
    path: str | os.PathLike[str], scenario: ScenarioConfig, rollout: Rollout, dynamics: Dynamics
) -> Path:
    """Write `flight.mcap` of a run (atomically); returns its path.

    One `/tf` message per agent and `/scene` message per control instant; one odom message per
    agent and instant; one plan and one cmd message per step an agent took (a Zenoh run can
    have fewer steps than instants: late, dead or restarting controllers).
    """
    import msgspec

    from riskmpc.wire.messages import Command, Odometry, Plan

    schemas = {kind: _struct_schema(kind) for kind in (Odometry, Plan, Command)}
    encode = msgspec.json.encode
    steps = {a: {s.plan.step: s for s in rollout.steps.get(a, [])} for a in rollout.states}

    def write(file: Path) -> None:
        with open(file, "wb") as stream:
            log = _Log(stream)
            for k, t in enumerate(rollout.times):
                ns = round(t * 1e9)
                states = {a: np.asarray(rollout.states[a][k]) for a in rollout.states}
                plans = {}
                for a, x in states.items():
                    pos = x[dynamics.position_index]
                    transform = {
                        "timestamp": _time(ns),
                        "parent_frame_id": "world",
                        "child_frame_id": a,
                        "translation": _vec(pos),
                        "rotation": _yaw_quaternion(dynamics.yaw(x)),
                    }
                    log.put("/tf", FRAME_TRANSFORM_SCHEMA, ns, transform)
                    odom = Odometry(a, k, t, ns, tuple(map(float, x)))
                    log.put(f"/riskmpc/{a}/odom", schemas[Odometry], ns, encode(odom), raw=True)
                    step = steps[a].get(k)
                    if step is None:
                        continue
                    plans[a] = step.plan.positions
                    positions = cast(  # the rows of the (T + 1, 3) plan
                        tuple[Vector3, ...],
                        tuple(tuple(map(float, p)) for p in step.plan.positions),
                    )
                    plan = Plan(a, k, t, ns, positions)
                    log.put(f"/riskmpc/{a}/plan", schemas[Plan], ns, encode(plan), raw=True)
                    cmd = Command(a, k, t, ns, tuple(map(float, step.result.command)))
                    log.put(f"/riskmpc/{a}/cmd", schemas[Command], ns, encode(cmd), raw=True)
                log.put(
                    "/scene", SCENE_UPDATE_SCHEMA, ns, _scene(scenario, dynamics, states, plans, ns)
                )
            log.writer.finish()

    out = Path(path)
    atomic_write(out, write)
    return out
