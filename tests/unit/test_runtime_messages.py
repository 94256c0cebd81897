"""Wire messages and fault flags of the Zenoh runtime: typed, validated, never unpickled."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from conftest import require  # noqa: E402

msgspec = require("msgspec")

from riskmpc.runtime.faults import FaultError, Faults, ProcessFault, parse_faults  # noqa: E402
from riskmpc.wire.messages import (  # noqa: E402
    BadMessage,
    Command,
    Heartbeat,
    Odometry,
    Plan,
    decode,
    encode,
)

CAP = 65536


def _odom(**changes):
    fields = dict(agent="a1", seq=3, stamp=0.3, sent_ns=7, state=(1.0, 2.0, 3.0, 0.1, 0.2, 0.3))
    return {**fields, **changes}


@pytest.mark.parametrize(
    "message",
    [
        Odometry(**_odom(), commanded=True),
        Plan("a2", 4, 0.4, 9, ((0.0, 1.0, 2.0), (0.5, 1.0, 2.0))),
        Command("a1", 5, 0.5, 11, (0.1, -0.2, 0.0)),
        Command("a1", 5, 0.5, 11, (0.1, -0.2), ((0.1, -0.2), (0.3, 0.0))),
        Heartbeat("a1", 0, 0.0, 1, incarnation=2),
    ],
)
def test_every_message_round_trips_as_its_own_type(message):
    payload = encode(message)
    assert msgspec.msgpack.decode(payload)["type"] in ("odom", "plan", "cmd", "heartbeat")
    assert decode(payload, type(message), CAP) == message


def _raw(**fields):
    return msgspec.msgpack.encode({"type": "odom", **_odom(), **fields})


@pytest.mark.parametrize(
    ("payload", "reason", "text"),
    [
        (b"\xc1\x00garbage", "malformed", "malformed"),
        (encode(Command("a1", 1, 0.1, 0, (0.0,))), "malformed", "type"),  # a command on odom
        (_raw(seq=-1), "malformed", "seq"),
        (_raw(stamp="0.3"), "malformed", "stamp"),
        (_raw(state=[float("nan")] * 6), "malformed", "finite"),
        (_raw(state=[0.0] * 3), "malformed", "6..64"),
        (_raw(agent="../etc"), "malformed", "agent"),
        (_raw(extra=1), "malformed", "extra"),
        (b"\x00" * (CAP + 1), "oversized", "bytes"),
        (pickle.dumps(Odometry(**_odom())), "malformed", "malformed"),
    ],
)
def test_bad_payloads_are_rejected_with_a_reason(payload, reason, text):
    with pytest.raises(BadMessage, match=text) as info:
        decode(payload, Odometry, CAP)
    assert info.value.reason == reason


def test_fault_flags_parse_to_their_values():
    faults = parse_faults(["drop:0.3", "delay:80ms", "restart:a2@4.0", "kill:a2@3"], ["a1", "a2"])
    assert faults == Faults(
        drop=0.3,
        delay_s=0.08,
        processes=(ProcessFault("a2", 3.0, False), ProcessFault("a2", 4.0, True)),
    )
    assert parse_faults(["delay:0.5s"], ["a1"]).delay_s == 0.5


@pytest.mark.parametrize(
    ("item", "text"),
    [
        ("drop:1.5", r"\[0, 1\)"),
        ("drop:many", r"\[0, 1\)"),
        ("delay:80", "80ms"),
        ("kill:a9@3.0", "unknown agent"),
        ("kill:a2", "AGENT@SECONDS"),
        ("explode:a2@1", "allowed: drop, delay, kill, restart"),
        ("drop", "expected drop:P"),
    ],
)
def test_bad_fault_flags_name_the_item_and_the_allowed_forms(item, text):
    with pytest.raises(FaultError, match=text) as info:
        parse_faults([item], ["a1", "a2"])
    assert item in str(info.value)


def test_a_command_plays_its_planned_inputs_on_and_holds_the_last_row():
    plan = ((1.0, 0.0), (2.0, 0.5), (3.0, -0.5))
    c = Command("a1", 10, 1.0, 0, plan[0], plan)
    got = [c.input_for(k).tolist() for k in (10, 11, 12, 15)]
    assert got == [list(plan[0]), list(plan[1]), list(plan[2]), list(plan[2])]
    assert Command("a1", 10, 1.0, 0, (1.0, 0.0)).input_for(13).tolist() == [1.0, 0.0]


def test_a_command_with_gains_feeds_back_the_deviation_from_its_planned_state():
    inputs = ((1.0, 0.0), (2.0, 0.5))
    states = ((0.0, 0.0, 0.0), (1.0, 2.0, 3.0))
    K1 = np.array([[1.0, 0.0, -1.0], [0.0, 2.0, 0.0]])  # n_u x n_x
    gains = ((0.0,) * 6, tuple(K1.ravel()))
    c = Command("a1", 4, 0.4, 0, inputs[0], inputs, states, gains)
    x = np.array([1.5, 1.0, 3.5])
    expected = np.array(inputs[1]) + K1 @ (x - np.array(states[1]))  # by hand: (2.0, -1.5)
    np.testing.assert_allclose(c.input_for(5, x), expected)
    np.testing.assert_allclose(expected, [2.0, -1.5])
    np.testing.assert_allclose(c.input_for(5), inputs[1])  # no state: the feedforward


@pytest.mark.parametrize(
    ("inputs", "text"),
    [
        ([[0.0, 0.0], [0.0]], "as many entries as command"),
        ([[0.0, float("inf")]], "finite"),
        ({"inputs": [[0.0, 0.0]], "states": [[0.0]], "gains": []}, "one row per row"),
        ({"inputs": [[0.0, 0.0]], "states": [[0.0]], "gains": [[0.0]]}, "n_u x n_x"),
    ],
)
def test_a_command_with_bad_planned_inputs_is_refused(inputs, text):
    raw = {"type": "cmd", "agent": "a1", "seq": 1, "stamp": 0.1, "sent_ns": 0}
    plan = inputs if isinstance(inputs, dict) else {"inputs": inputs}
    payload = msgspec.msgpack.encode({**raw, "command": [0.0, 0.0], **plan})
    with pytest.raises(BadMessage, match=text):
        decode(payload, Command, CAP)
