"""Fault injection for the Zenoh runtime, parsed from `--fault` flags.

- `drop:P` — each agent discards a share P of its neighbours' odometry and plan messages
  (its own odometry is the robot's onboard estimate and is never lost);
- `delay:80ms` (or `0.08s`) — every message reaches its receiver that much later;
- `kill:AGENT@T` — SIGKILL the agent's process when the plant reaches T seconds;
- `restart:AGENT@T` — at T, kill the agent's process if it runs and start a fresh one (new
  Agent, empty error banks).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

__all__ = ["FaultError", "Faults", "ProcessFault", "parse_faults"]

_DELAY = re.compile(r"^(\d+(?:\.\d*)?|\.\d+)(ms|s)$")
_AT = re.compile(r"^([A-Za-z0-9_\-]{1,32})@(\d+(?:\.\d*)?|\.\d+)$")


class FaultError(ValueError):
    """A `--fault` value that cannot be used."""


@dataclass(frozen=True)
class ProcessFault:
    """Kill (restart=False) or restart an agent's process at plant time `at_s` [s]."""

    agent: str
    at_s: float
    restart: bool

    def as_dict(self) -> dict[str, object]:
        return {
            "kind": "restart" if self.restart else "kill",
            "agent": self.agent,
            "at_s": self.at_s,
        }


@dataclass(frozen=True)
class Faults:
    """All faults of a run.

    Attributes:
        drop: Share of neighbour odometry/plan messages each agent discards, in [0, 1).
        delay_s: Extra delivery delay of every message [s].
        processes: Kills and restarts, in the order given.
    """

    drop: float = 0.0
    delay_s: float = 0.0
    processes: tuple[ProcessFault, ...] = field(default_factory=tuple)

    def as_dict(self) -> dict[str, object]:
        return {
            "drop": self.drop,
            "delay_s": self.delay_s,
            "processes": [p.as_dict() for p in self.processes],
        }


def parse_faults(items: list[str], agent_ids: list[str]) -> Faults:
    """Parse `kind:value` strings; FaultError names the bad item and the allowed forms."""
    drop, delay, processes = 0.0, 0.0, []
    for item in items:
        kind, sep, value = item.partition(":")
        if not sep:
            raise FaultError(
                f"--fault '{item}': expected drop:P, delay:80ms, kill:AGENT@T or restart:AGENT@T"
            )
        if kind == "drop":
            try:
                drop = float(value)
            except ValueError:
                drop = -1.0
            if not 0.0 <= drop < 1.0:
                raise FaultError(f"--fault '{item}': drop share must be a number in [0, 1)")
        elif kind == "delay":
            match = _DELAY.match(value)
            if match is None:
                raise FaultError(f"--fault '{item}': delay must look like 80ms or 0.08s")
            delay = float(match[1]) * (1e-3 if match[2] == "ms" else 1.0)
        elif kind in ("kill", "restart"):
            match = _AT.match(value)
            if match is None:
                raise FaultError(f"--fault '{item}': expected {kind}:AGENT@SECONDS, e.g. a2@3.0")
            if match[1] not in agent_ids:
                raise FaultError(f"--fault '{item}': unknown agent (agents: {agent_ids})")
            processes.append(ProcessFault(match[1], float(match[2]), kind == "restart"))
        else:
            raise FaultError(
                f"--fault '{item}': unknown kind '{kind}' (allowed: drop, delay, kill, restart)"
            )
    return Faults(drop, delay, tuple(sorted(processes, key=lambda p: p.at_s)))
