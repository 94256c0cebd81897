"""Property-based tests of the message decoders: hostile bytes never get past `decode` except
as a valid message, and never raise anything but `BadMessage`."""

from __future__ import annotations

import math

import pytest

from conftest import require

require("hypothesis")
msgspec = require("msgspec")
from hypothesis import given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from riskmpc.wire.messages import (  # noqa: E402
    BadMessage,
    Command,
    Heartbeat,
    Odometry,
    Plan,
    decode,
)

KINDS = (Odometry, Plan, Command, Heartbeat)
CAP = 65536
_numbers = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**63), max_value=2**64 - 1),
    st.booleans(),
    st.none(),
    st.text(max_size=4),
)
_values = st.recursive(_numbers, lambda inner: st.lists(inner, max_size=8), max_leaves=60)
_FIELDS = (
    "agent",
    "seq",
    "stamp",
    "sent_ns",
    "state",
    "commanded",
    "positions",
    "command",
    "inputs",
    "states",
    "gains",
    "brake",
    "incarnation",
    "ready",
)


def _finite(value) -> bool:
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, tuple | list):
        return all(_finite(v) for v in value)
    return True


def _check(payload: bytes) -> None:
    for kind in KINDS:
        try:
            message = decode(payload, kind, CAP)
        except BadMessage as exc:
            assert exc.reason in ("oversized", "malformed")
            continue
        assert isinstance(message, kind)
        assert all(_finite(getattr(message, f)) for f in message.__struct_fields__)


@settings(max_examples=200, deadline=None)
@given(st.binary(max_size=512))
def test_random_bytes_decode_to_a_valid_message_or_a_bad_message(payload):
    _check(payload)


@settings(max_examples=300, deadline=None)
@given(
    st.sampled_from(["odom", "plan", "cmd", "heartbeat", "other"]),
    st.dictionaries(st.sampled_from(_FIELDS), _values, max_size=10),
)
def test_messagepack_of_the_wrong_shape_is_a_bad_message(tag, fields):
    _check(msgspec.msgpack.encode({"type": tag, **fields}))


@settings(max_examples=300, deadline=None)
@given(
    st.lists(
        st.tuples(*(st.floats(allow_nan=True, allow_infinity=True),) * 3), min_size=1, max_size=30
    )
)
def test_a_plan_with_any_non_finite_entry_is_refused(rows):
    payload = msgspec.msgpack.encode(
        {"type": "plan", "agent": "a1", "seq": 1, "stamp": 0.0, "sent_ns": 0, "positions": rows}
    )
    if all(math.isfinite(v) for row in rows for v in row):
        assert decode(payload, Plan, CAP).positions == tuple(tuple(r) for r in rows)
    else:
        with pytest.raises(BadMessage, match="finite"):
            decode(payload, Plan, CAP)


def test_a_payload_over_the_cap_is_refused_before_decoding():
    with pytest.raises(BadMessage) as caught:
        decode(b"\x00" * (CAP + 1), Odometry, CAP)
    assert caught.value.reason == "oversized"
