"""Zenoh sessions configured for safety, key names, and counted typed publish/subscribe.

Every process is a Zenoh peer that listens on one explicit endpoint (`tcp/<host>:<port>`,
loopback by default) and connects to the world's. Multicast scouting is off; gossip scouting is
on, because peers that only connect to the world hub reach each other only through gossip
(shared FACTS.md). Sessions are only ever opened as context managers: a process that exits with
a declared callback subscriber and an open session hangs (zenoh-python#434).
"""

from __future__ import annotations

import json
import socket
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

import numpy as np

from riskmpc.wire.messages import BadMessage, Message, decode, encode, now_ns

__all__ = [
    "Inbox",
    "Keys",
    "Outbox",
    "TopicStats",
    "free_ports",
    "open_session",
    "session_config",
]

M = TypeVar("M", bound=Message)
# Zenoh itself drops anything larger at the link (silently); between our cap and this one the
# message reaches us and is counted as oversized.
_TRANSPORT_CAP_FACTOR = 16


def free_ports(n: int, host: str = "127.0.0.1") -> list[int]:
    """n distinct TCP ports that were free on `host` a moment ago (the OS picks them)."""
    sockets = []
    try:
        for _ in range(n):
            s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
            s.bind((host, 0))
            sockets.append(s)
        return [s.getsockname()[1] for s in sockets]
    finally:
        for s in sockets:
            s.close()


def session_config(listen: str, connect: list[str], max_message_bytes: int) -> Any:
    """A peer-mode Zenoh config: one listen endpoint, explicit connects, no multicast.

    Args:
        listen: Endpoint this process listens on, e.g. "tcp/127.0.0.1:7447".
        connect: Endpoints to connect to (the world's, for an agent; none for the world).
        max_message_bytes: The riskmpc message cap; Zenoh's own link cap is a multiple of it.
    """
    import zenoh

    config = zenoh.Config()
    config.insert_json5("mode", json.dumps("peer"))
    config.insert_json5("listen/endpoints", json.dumps([listen]))
    config.insert_json5("connect/endpoints", json.dumps(connect))
    # A peer started before the world listens would otherwise retry only every 1..4 s; open()
    # waits for the first connection (up to 30 s) and retries fast.
    config.insert_json5("connect/timeout_ms", "30000")
    config.insert_json5("connect/exit_on_failure", "false")
    config.insert_json5(
        "connect/retry",
        json.dumps({"period_init_ms": 50, "period_max_ms": 500, "period_increase_factor": 2}),
    )
    config.insert_json5("scouting/multicast/enabled", "false")
    config.insert_json5("scouting/gossip/enabled", "true")
    config.insert_json5(
        "transport/link/rx/max_message_size", str(_TRANSPORT_CAP_FACTOR * max_message_bytes)
    )
    return config


@contextmanager
def open_session(config: Any) -> Iterator[Any]:
    """Open a Zenoh session and always close it (undeclaring its subscribers) on exit."""
    import zenoh

    # Any: zenoh's stub leaves Session.close unannotated (an untyped call under --strict).
    session: Any = zenoh.open(config)
    try:
        yield session
    finally:
        session.close()


@dataclass(frozen=True)
class Keys:
    """Key expressions of one run: riskmpc/<run>/<agent>/<topic>."""

    run: str

    def of(self, agent: str, topic: str) -> str:
        return f"riskmpc/{self.run}/{agent}/{topic}"

    def all(self, topic: str) -> str:
        return f"riskmpc/{self.run}/*/{topic}"

    def agent_of(self, key: str) -> str:
        """The agent segment of a key of this run."""
        return key.split("/")[2]


@dataclass
class TopicStats:
    """Counts of one topic in one process; latencies are receive - send wall times [ms]."""

    sent: int = 0
    received: int = 0
    dropped_fault: int = 0
    dropped_bad: dict[str, int] = field(default_factory=dict)
    latency_ms: list[float] = field(default_factory=list)

    def as_dict(self) -> dict[str, Any]:
        return {
            "sent": self.sent,
            "received": self.received,
            "dropped_fault": self.dropped_fault,
            "dropped_bad": dict(self.dropped_bad),
            "latency_ms": list(self.latency_ms),
        }


class Outbox:
    """Typed publishers of one process, one per (agent, topic), with send counts.

    `mirror(topic, message)`, if given, also publishes each message in another format (the
    ROS 2 form, `riskmpc.ros2.mirror`) and returns whether it did; those are counted under
    "ros2_<topic>".
    """

    def __init__(
        self, session: Any, keys: Keys, mirror: Callable[[str, Message], bool] | None = None
    ) -> None:
        self._session, self._keys, self._mirror = session, keys, mirror
        self._publishers: dict[str, Any] = {}
        self.stats: dict[str, TopicStats] = {}

    def put(self, topic: str, message: Message) -> None:
        key = self._keys.of(message.agent, topic)
        publisher = self._publishers.get(key)
        if publisher is None:
            publisher = self._publishers[key] = self._session.declare_publisher(key, express=True)
        publisher.put(encode(message))
        self.stats.setdefault(topic, TopicStats()).sent += 1
        if self._mirror is not None and self._mirror(topic, message):
            self.stats.setdefault(f"ros2_{topic}", TopicStats()).sent += 1


@dataclass(frozen=True)
class _Received(Generic[M]):
    message: M
    visible_ns: int  # wall time from which the receiver may use it (injected delay)


class Inbox(Generic[M]):
    """The latest messages of one topic from every agent, decoded, validated and counted.

    Bad payloads (oversized, malformed, wrong type, key/sender mismatch) are dropped and
    counted by reason, never raised into Zenoh's thread. `drop` and `delay_s` inject faults:
    drops only for the senders `droppable` accepts, delays for every sender.

    Args:
        session: The open Zenoh session.
        keys: The run's keys.
        topic: "odom", "plan", "cmd" or "heartbeat".
        kind: The message type expected on the topic.
        max_bytes: Payload cap.
        drop: Probability of discarding a message, with the generator `rng`.
        delay_s: Wall time a message is held before the receiver sees it [s].
        droppable: Which senders' messages may be dropped (default: all).
        check: Raises BadMessage for a well-formed message this receiver cannot use (e.g.
            a command of the wrong length).
        keep: Messages kept per sender.
        listener: Called with every accepted message on Zenoh's thread, after it is stored
            (e.g. to relay it); must return at once and not raise.
    """

    def __init__(
        self,
        session: Any,
        keys: Keys,
        topic: str,
        kind: type[M],
        max_bytes: int,
        drop: float = 0.0,
        delay_s: float = 0.0,
        rng: np.random.Generator | None = None,
        droppable: Callable[[str], bool] = lambda agent: True,
        check: Callable[[M], None] = lambda message: None,
        keep: int = 16,
        listener: Callable[[M], None] = lambda message: None,
    ) -> None:
        self.topic, self.kind, self.max_bytes = topic, kind, max_bytes
        self._keys, self._keep = keys, keep
        self._drop, self._delay_ns = drop, int(delay_s * 1e9)
        self._rng = rng if rng is not None else np.random.default_rng(0)
        self._droppable, self._check, self._listener = droppable, check, listener
        self._by_agent: dict[str, deque[_Received[M]]] = {}
        self._dropped_seq: dict[str, int] = {}
        self._changed = threading.Condition()
        self.stats = TopicStats()
        self._subscriber = session.declare_subscriber(keys.all(topic), self._on_sample)

    def _on_sample(self, sample: Any) -> None:
        payload = sample.payload.to_bytes()
        received_ns = now_ns()
        with self._changed:
            try:
                message = decode(payload, self.kind, self.max_bytes)
                if message.agent != self._keys.agent_of(str(sample.key_expr)):
                    raise BadMessage("sender_mismatch", f"{message.agent} on {sample.key_expr}")
                self._check(message)
            except BadMessage as exc:
                self.stats.dropped_bad[exc.reason] = self.stats.dropped_bad.get(exc.reason, 0) + 1
                return
            lost = self._drop > 0 and self._droppable(message.agent)
            if lost and self._rng.random() < self._drop:
                self.stats.dropped_fault += 1
                seen = self._dropped_seq.get(message.agent, -1)
                self._dropped_seq[message.agent] = max(seen, message.seq)
                self._changed.notify_all()
                return
            self.stats.received += 1
            self.stats.latency_ms.append(1e-6 * (received_ns - message.sent_ns))
            queue = self._by_agent.setdefault(message.agent, deque(maxlen=self._keep))
            queue.append(_Received(message, received_ns + self._delay_ns))
            self._changed.notify_all()
            self._listener(message)

    def latest(self, agent: str, max_seq: int | None = None) -> M | None:
        """The newest visible message from `agent` (highest seq, at most max_seq), or None."""
        found = self.latest_arrival(agent, max_seq)
        return None if found is None else found[0]

    def latest_arrival(self, agent: str, max_seq: int | None = None) -> tuple[M, int] | None:
        """`latest` with the wall time [ns] from which it was visible to the receiver."""
        now = now_ns()
        with self._changed:
            visible = [
                (r.message, r.visible_ns)
                for r in self._by_agent.get(agent, ())
                if r.visible_ns <= now and (max_seq is None or r.message.seq <= max_seq)
            ]
        # Of equal sequence numbers the later arrival wins (max keeps the first it meets).
        return max(reversed(visible), key=lambda pair: pair[0].seq, default=None)

    def seen(self, agent: str) -> int:
        """Highest seq from `agent` that is visible or was dropped by a fault (-1: none)."""
        latest = self.latest(agent)
        with self._changed:
            dropped = self._dropped_seq.get(agent, -1)
        return max(dropped, -1 if latest is None else latest.seq)

    def wait(self, ready: Callable[[], bool], timeout_s: float) -> bool:
        """Block until `ready()` (re-checked on every arrival and every 10 ms) or timeout."""
        deadline = time.monotonic() + timeout_s
        while not ready():
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return False
            with self._changed:
                self._changed.wait(min(remaining, 0.01))
        return True
