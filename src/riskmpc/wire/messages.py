"""Typed wire messages of the multi-process runtime: msgspec Structs encoded as MessagePack.

Every message names its sender, a sequence number (the control period k it belongs to) and a
plant-time stamp, plus the sender's wall clock in nanoseconds for latency measurement. A
receiver decodes into one expected type: a payload that is not valid MessagePack, has another
message's tag, a wrong field type, non-finite numbers or more bytes than the cap raises
`BadMessage` and is dropped by the caller. Nothing is ever unpickled.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from typing import Annotated, Any, TypeVar

import msgspec
import numpy as np

from riskmpc.types import FloatArray

__all__ = [
    "BadMessage",
    "Command",
    "Heartbeat",
    "Message",
    "Odometry",
    "Plan",
    "decode",
    "encode",
    "now_ns",
]

AgentName = Annotated[str, msgspec.Meta(pattern=r"^[A-Za-z0-9_\-]{1,32}$")]
Period = Annotated[int, msgspec.Meta(ge=0)]


def now_ns() -> int:
    """Wall clock [ns] stamped on every message (latency = receive - send, same host)."""
    return time.time_ns()


def _check_finite(values: Sequence[float], name: str) -> None:
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"{name} must contain only finite numbers")


def _check_rows(rows: Sequence[Sequence[float]], width: int, name: str, wrong_width: str) -> None:
    """Every row has `width` entries (else ValueError(wrong_width)), all finite (one array test)."""
    if any(len(row) != width for row in rows):
        raise ValueError(wrong_width)
    if rows and not np.isfinite(np.asarray(rows, dtype=float)).all():
        raise ValueError(f"{name} must contain only finite numbers")


class Message(msgspec.Struct, frozen=True, tag=True, forbid_unknown_fields=True):
    """Common header: sender, period k, plant time [s], wall send time [ns]."""

    agent: AgentName
    seq: Period
    stamp: float
    sent_ns: int

    def __post_init__(self) -> None:
        _check_finite([self.stamp], "stamp")


class Odometry(Message, frozen=True, tag="odom"):
    """The world's true state of one robot at period k (published at t_k).

    Attributes:
        state: Full state x in the model's layout (position 0..2, velocity 3..5), (n_x,).
        commanded: Whether the world received this agent's command for period k-1 in time.
    """

    state: tuple[float, ...]
    commanded: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 6 <= len(self.state) <= 64:
            raise ValueError("state must have 6..64 entries")
        _check_finite(self.state, "state")


class Plan(Message, frozen=True, tag="plan"):
    """An agent's shared plan computed at period k: positions z(k+l|k), l = 0..T [m]."""

    positions: tuple[tuple[float, float, float], ...]

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 1 <= len(self.positions) <= 1000:
            raise ValueError("positions must have 1..1000 rows")
        for row in self.positions:
            _check_finite(row, "positions")


class Command(Message, frozen=True, tag="cmd"):
    """The input an agent computed for period k, (n_u,), and the plan's inputs after it.

    Attributes:
        command: u(k), to apply from t_k on.
        inputs: The plan's inputs u(k), u(k+1), ... (row 0 is `command`); the world plays them
            on, one row per period, while no newer command has come (as a setpoint queue in
            offboard control). Empty: hold `command`.
        states: The plan's states x(k), x(k+1), ... (one row per row of inputs, or none).
        gains: Its feedback K_l, row l the n_u x n_x matrix flattened row-major (or none):
            the input for period k+l is inputs_l + K_l (x(t_{k+l}) - states_l).
        brake: The agent fell back to the model's braking law: the world applies that law to
            the robot's state from now until a newer command comes (`command` is its value
            at t_k).
    """

    command: tuple[float, ...]
    inputs: tuple[tuple[float, ...], ...] = ()
    states: tuple[tuple[float, ...], ...] = ()
    gains: tuple[tuple[float, ...], ...] = ()
    brake: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 1 <= len(self.command) <= 64:
            raise ValueError("command must have 1..64 entries")
        _check_finite(self.command, "command")
        if len(self.inputs) > 200:
            raise ValueError("inputs must have at most 200 rows")
        n_u = len(self.command)
        _check_rows(
            self.inputs, n_u, "inputs", "every row of inputs must have as many entries as command"
        )
        if (self.states or self.gains) and not (
            len(self.states) == len(self.gains) == len(self.inputs)
        ):
            raise ValueError("states and gains must have one row per row of inputs")
        n_x = len(self.states[0]) if self.states else 0
        if self.states and not 1 <= n_x <= 64:
            raise ValueError("every row of states must have the same 1..64 entries")
        _check_rows(
            self.states, n_x, "states", "every row of states must have the same 1..64 entries"
        )
        _check_rows(
            self.gains, n_x * n_u, "gains", "every row of gains must have n_u x n_x entries"
        )

    def input_for(
        self, period: int, state: Sequence[float] | FloatArray | None = None
    ) -> FloatArray:
        """The input this command sets for `period` >= seq, at the robot's `state` then.

        Row l = period - seq of the plan (its last row after its end), with the plan's feedback
        on the deviation from its state when the command carries gains and a state is given.
        """
        if not self.inputs:
            return np.asarray(self.command, float)
        row = min(period - self.seq, len(self.inputs) - 1)
        u = np.asarray(self.inputs[row], float)
        if self.gains and state is not None:
            K = np.asarray(self.gains[row], float).reshape(len(u), -1)
            u = u + K @ (np.asarray(state, float) - np.asarray(self.states[row], float))
        return u


class Heartbeat(Message, frozen=True, tag="heartbeat"):
    """An agent process is alive and subscribed; `incarnation` counts its restarts.

    `ready`: it has heard every other agent, so their plans and its own reach each other.
    """

    incarnation: Period = 0
    ready: bool = False


class BadMessage(ValueError):
    """A payload that is not a valid message of the expected type; `reason` classifies it."""

    def __init__(self, reason: str, detail: str) -> None:
        self.reason = reason
        super().__init__(f"{reason}: {detail}")


_ENCODER = msgspec.msgpack.Encoder()
_DECODERS: dict[type, msgspec.msgpack.Decoder[Any]] = {}
M = TypeVar("M", bound=Message)


def encode(message: Message) -> bytes:
    """MessagePack bytes of a message (its tag names its type)."""
    return _ENCODER.encode(message)


def decode(payload: bytes, kind: type[M], max_bytes: int) -> M:
    """Decode a payload as message type `kind`, validating every field.

    Raises:
        BadMessage: reason "oversized" (more than max_bytes), "malformed" (not MessagePack or
            not a valid `kind`: wrong tag, wrong field types, out-of-range values).
    """
    if len(payload) > max_bytes:
        raise BadMessage("oversized", f"{len(payload)} bytes > {max_bytes}")
    decoder: msgspec.msgpack.Decoder[M] | None = _DECODERS.get(kind)
    if decoder is None:
        decoder = _DECODERS[kind] = msgspec.msgpack.Decoder(kind)
    try:
        return decoder.decode(payload)
    except (msgspec.DecodeError, ValueError) as exc:
        raise BadMessage("malformed", str(exc)) from None
