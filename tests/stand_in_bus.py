"""A stand-in for the Zenoh sessions of a run's processes, for tests that run them in one process.

`Bus` is one session shared by every process of a run: a put reaches every matching subscriber
at once, on the putting thread, as Zenoh's callback threads would hand it over. `patch_sessions`
has `open_session` and `run_session_config` of the world and the node modules hand it out. A
thread can be muted, as a SIGKILLed process falls silent: what it publishes and what it
subscribed to are cut off.
"""

from __future__ import annotations

import threading
from collections import Counter
from contextlib import contextmanager
from types import SimpleNamespace

import pytest

from riskmpc.runtime import node as node_module
from riskmpc.runtime import world as world_module
from riskmpc.wire.messages import Odometry, decode

RUN = "r1"  # the run's name (its key prefix is riskmpc/r1)


class Bus:
    """One stand-in Zenoh session for every process of a run; counts what was put per topic."""

    def __init__(self, late_s: dict[str, float] | None = None) -> None:
        # Per topic, how long a put takes to reach the subscribers [s] (on a timer's thread).
        self.late_s = late_s or {}
        self._subscribers: list[tuple[list[str], object, threading.Thread]] = []
        self._lock = threading.Lock()
        self.muted: set[threading.Thread] = set()
        self.put_count: Counter[str] = Counter()
        self.odometry: list[Odometry] = []
        self.configs: list[tuple] = []  # run_session_config's arguments, per process

    def declare_subscriber(self, key: str, callback) -> object:
        with self._lock:
            self._subscribers.append((key.split("/"), callback, threading.current_thread()))
        return object()

    def declare_publisher(self, key: str, express: bool = True) -> SimpleNamespace:
        owner = threading.current_thread()
        return SimpleNamespace(put=lambda payload: self._put(key, payload, owner))

    def mute(self, thread: threading.Thread) -> None:
        with self._lock:
            self.muted.add(thread)

    def _put(self, key: str, payload: bytes, owner: threading.Thread) -> None:
        parts = key.split("/")
        with self._lock:
            if owner in self.muted:
                return
            self.put_count[parts[-1]] += 1
            if parts[-1] == "odom":
                self.odometry.append(decode(payload, Odometry, 1 << 20))
            subscribers = [s for s in self._subscribers if s[2] not in self.muted]
        sample = SimpleNamespace(key_expr=key, payload=SimpleNamespace(to_bytes=lambda: payload))

        def deliver() -> None:
            for pattern, callback, _ in subscribers:
                if len(pattern) == len(parts) and all(
                    p in ("*", q) for p, q in zip(pattern, parts, strict=True)
                ):
                    callback(sample)

        late = self.late_s.get(parts[-1])
        if late is None:
            deliver()
        else:
            threading.Timer(late, deliver).start()


class Pipe:
    """Stands in for a process's pipe to the launcher: keeps what was sent."""

    def __init__(self) -> None:
        self.sent: list[object] = []
        self.closed = False

    def send(self, item: object) -> None:
        self.sent.append(item)

    def close(self) -> None:
        self.closed = True


def patch_sessions(monkeypatch: pytest.MonkeyPatch, run: str = RUN, bus: Bus | None = None) -> Bus:
    """Every process of the test opens `bus` (a new one by default) as its session (no Zenoh,
    no TLS); returns it."""
    shared = Bus() if bus is None else bus

    @contextmanager
    def opened(config):
        assert config == ("session of", run)
        yield shared

    def config(*args):
        shared.configs.append(args)
        return ("session of", args[-1])

    for module in (world_module, node_module):
        monkeypatch.setattr(module, "open_session", opened)
        monkeypatch.setattr(module, "run_session_config", config)
    monkeypatch.setattr(world_module, "_World", _one_at_a_time(world_module._World))
    monkeypatch.setattr(node_module, "_Node", _one_at_a_time(node_module._Node))
    return shared


_BUILDING = threading.Lock()


def _one_at_a_time(cls: type) -> type:
    """`cls`, built by one thread at a time: the world and the agents build CasADi functions,
    and CasADi's symbolic graphs are not thread-safe (two threads building at once can crash
    the interpreter). Processes never share them; threads standing in for processes must not
    build them at once."""

    class Built(cls):  # type: ignore[misc, valid-type]
        def __init__(self, *args, **kwargs) -> None:
            with _BUILDING:
                super().__init__(*args, **kwargs)

    Built.__name__ = Built.__qualname__ = cls.__name__
    return Built
