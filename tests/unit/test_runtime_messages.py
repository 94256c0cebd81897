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


def _cmd(**fields):
    return {"agent": "a1", "seq": 1, "stamp": 0.1, "sent_ns": 0, **fields}


@pytest.mark.parametrize(
    ("kind", "at_cap", "over_cap", "text"),
    [
        (Odometry, _odom(state=(0.0,) * 64), _odom(state=(0.0,) * 65), "state must have 6..64"),
        (
            Plan,
            _odom(state=None, positions=((0.0, 0.0, 0.0),) * 1000),
            _odom(state=None, positions=((0.0, 0.0, 0.0),) * 1001),
            "positions must have 1..1000 rows",
        ),
        (Command, _cmd(command=(0.0,) * 64), _cmd(command=(0.0,) * 65), "command must have 1..64"),
        (
            Command,
            _cmd(command=(0.0,), inputs=((0.0,),) * 200),
            _cmd(command=(0.0,), inputs=((0.0,),) * 201),
            "inputs must have at most 200 rows",
        ),
        (
            Command,
            _cmd(command=(0.0,), inputs=((0.0,),), states=((0.0,) * 64,), gains=((0.0,) * 64,)),
            _cmd(command=(0.0,), inputs=((0.0,),), states=((0.0,) * 65,), gains=((0.0,) * 65,)),
            "every row of states must have the same 1..64 entries",
        ),
    ],
)
def test_every_size_cap_admits_its_bound_and_refuses_one_more(kind, at_cap, over_cap, text):
    def fields(d):
        return {k: v for k, v in d.items() if v is not None}

    message = kind(**fields(at_cap))
    assert decode(encode(message), kind, 10**6) == message
    with pytest.raises(ValueError, match=text):
        kind(**fields(over_cap))


def test_a_payload_of_exactly_the_byte_cap_is_read():
    payload = encode(Odometry(**_odom()))
    assert decode(payload, Odometry, len(payload)) == Odometry(**_odom())
    with pytest.raises(BadMessage, match="oversized"):
        decode(payload, Odometry, len(payload) - 1)


@pytest.mark.parametrize(
    ("kind", "fields", "name"),
    [
        ("odom", _odom(stamp=float("inf")), "stamp"),
        ("odom", _odom(state=(0.0,) * 5 + (float("nan"),)), "state"),
        ("plan", {**_odom(), "state": None, "positions": [[0.0, float("nan"), 0.0]]}, "positions"),
        ("cmd", _cmd(command=[0.0, float("-inf")]), "command"),
        ("cmd", _cmd(command=[0.0], inputs=[[float("nan")]]), "inputs"),
        (
            "cmd",
            _cmd(command=[0.0], inputs=[[0.0]], states=[[float("nan")]], gains=[[0.0]]),
            "states",
        ),
        ("cmd", _cmd(command=[0.0], inputs=[[0.0]], states=[[0.0]], gains=[[np.inf]]), "gains"),
    ],
)
def test_a_non_finite_number_is_refused_naming_its_field(kind, fields, name):
    payload = msgspec.msgpack.encode(
        {"type": kind, **{k: v for k, v in fields.items() if v is not None}}
    )
    expected = {"odom": Odometry, "plan": Plan, "cmd": Command}[kind]
    with pytest.raises(BadMessage, match=f"{name} must contain only finite numbers"):
        decode(payload, expected, CAP)


def test_ragged_planned_states_are_refused_as_such():
    payload = msgspec.msgpack.encode(
        {
            "type": "cmd",
            **_cmd(command=[0.0], inputs=[[0.0], [0.0]], states=[[0.0, 0.0], [0.0]]),
            "gains": [[0.0, 0.0], [0.0, 0.0]],
        }
    )
    with pytest.raises(BadMessage, match="every row of states must have the same 1..64 entries"):
        decode(payload, Command, CAP)


def test_a_fresh_decoder_decodes_into_the_expected_type():
    import riskmpc.wire.messages as messages

    messages._DECODERS.clear()
    got = decode(encode(Plan("a2", 4, 0.4, 9, ((0.0, 1.0, 2.0),))), Plan, CAP)
    assert type(got) is Plan and got.positions == ((0.0, 1.0, 2.0),)
    assert type(decode(encode(Plan("a2", 5, 0.5, 9, ((0.0, 1.0, 2.0),))), Plan, CAP)) is Plan


def test_fault_flags_default_to_none_and_drop_admits_zero_but_not_one():
    assert parse_faults(["kill:a2@3"], ["a1", "a2"]).drop == 0.0
    assert parse_faults(["kill:a2@3"], ["a1", "a2"]).delay_s == 0.0
    assert parse_faults(["drop:0"], ["a1"]).drop == 0.0
    with pytest.raises(FaultError, match=r"\[0, 1\)"):
        parse_faults(["drop:1"], ["a1"])


def test_faults_are_recorded_as_they_were_given():
    faults = parse_faults(["drop:0.3", "delay:80ms", "restart:a2@4.0", "kill:a1@3"], ["a1", "a2"])
    assert faults.as_dict() == {
        "drop": 0.3,
        "delay_s": 0.08,
        "processes": [
            {"kind": "kill", "agent": "a1", "at_s": 3.0},
            {"kind": "restart", "agent": "a2", "at_s": 4.0},
        ],
    }
