"""ROS 2 over rmw_zenoh without ROS 2: type hashes, key expressions, tokens, attachments, CDR.

The references are quoted from outside this project, each with its source, so that a wrong
convention fails here rather than silently on a ROS 2 system:
- ros2/rmw_zenoh docs/design.md (commit 2feea92b2e423b74ae2a4c0171c56ac851db45af, the
  design document of the 0.2.x release line) for key expressions, tokens and attachments;
- for the RIHS01 hashes other than String's: the golden values of CARLA's ROS 2 type-hash test
  (LibCarla, `TypeHash.GoldenValuesMatchCanonicalPackages`), extracted from the REP 2011 type
  descriptions that ROS 2 Jazzy installs (osrf/ros:jazzy-desktop,
  /opt/ros/jazzy/share/<pkg>/msg/<Type>.json); Odometry, Path, Twist and PoseStamped agree with
  the rosidl-generated Jazzy headers vendored in micro-ROS/micro_ros_arduino
  (`<pkg>/msg/detail/<name>__struct.h`, `..._TYPE_HASH = {1, {0x.., ...}}`).
"""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

from conftest import require

require("rosbags")
xxhash = require("xxhash")

from riskmpc.config import load_scenario  # noqa: E402
from riskmpc.dynamics import DoubleIntegrator, Quadrotor  # noqa: E402
from riskmpc.ros2.messages import Ros2Messages, typestore  # noqa: E402
from riskmpc.ros2.rmw_zenoh import (  # noqa: E402
    DEFAULT_QOS,
    Attachment,
    check_name,
    dds_type_name,
    domain_id,
    entity_token,
    gid_of,
    node_token,
    qos_token,
    topic_key,
    type_hash,
)
from riskmpc.wire.messages import Command, Odometry, Plan  # noqa: E402
from riskmpc.wire.odometry import odometry_fields, state_from_odometry  # noqa: E402

CROSSING = Path(__file__).resolve().parents[2] / "scenarios" / "crossing.yaml"
STRING = "std_msgs/msg/String"
STRING_HASH = "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"


@pytest.mark.parametrize(
    ("ros_type", "expected"),
    [
        # rmw_zenoh docs/design.md, the /chatter example.
        (STRING, STRING_HASH),
        # ROS 2 Jazzy's installed type descriptions (see the module docstring).
        (
            "nav_msgs/msg/Odometry",
            "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0",
        ),
        (
            "nav_msgs/msg/Path",
            "RIHS01_1957a5bb3cee5da65c4e52e52b65a93df227efce4c20f8458b36e73066ca334b",
        ),
        (
            "tf2_msgs/msg/TFMessage",
            "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087",
        ),
        (
            "geometry_msgs/msg/Twist",
            "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a",
        ),
        (
            "geometry_msgs/msg/PoseStamped",
            "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8",
        ),
        (
            "geometry_msgs/msg/TransformStamped",
            "RIHS01_0a241f87d04668d94099cbb5ba11691d5ad32c2f29682e4eb5653424bd275206",
        ),
        (
            "std_msgs/msg/Header",
            "RIHS01_f49fb3ae2cf070f793645ff749683ac6b06203e41c891e17701b1cb597ce6a01",
        ),
        (
            "builtin_interfaces/msg/Time",
            "RIHS01_b106235e25a4c5ed35098aa0a61a3ee9c9b18d197f398b0e4206cea9acf9c197",
        ),
    ],
)
def test_type_hashes_computed_from_the_descriptions_equal_ros2s_own(ros_type, expected):
    assert type_hash(ros_type) == expected


def test_the_topic_key_expression_is_rmw_zenohs():
    # design.md: "0/chatter/std_msgs::msg::dds_::String_/RIHS01_df66...1a18"
    assert (
        topic_key(0, "/chatter", STRING) == f"0/chatter/std_msgs::msg::dds_::String_/{STRING_HASH}"
    )
    # design.md, a namespaced talker: "0/robot1/chatter/..."; one trailing slash is stripped too.
    assert topic_key(0, "/robot1/chatter/", STRING).startswith("0/robot1/chatter/std_msgs::")
    assert topic_key(7, "/riskmpc/a1/odom", "nav_msgs/msg/Odometry").startswith(
        "7/riskmpc/a1/odom/nav_msgs::msg::dds_::Odometry_/RIHS01_3cc97dc7"
    )
    assert dds_type_name("tf2_msgs/msg/TFMessage") == "tf2_msgs::msg::dds_::TFMessage_"


def test_liveliness_tokens_are_those_of_the_design_document():
    zid = "aac3178e146ba6f1fc6e6a4085e77f21"
    # design.md, verbatim: the listener node and its subscription.
    assert node_token(2, zid, 0, "/", "listener") == f"@ros2_lv/2/{zid}/0/0/NN/%/%/listener"
    expected = (
        f"@ros2_lv/2/{zid}/0/10/MS/%/%/listener/%chatter/std_msgs::msg::dds_::String_/"
        f"{STRING_HASH}/::,10:,:,:,,"
    )
    assert entity_token(2, zid, 0, 10, "MS", "/", "listener", "/chatter", STRING) == expected
    # design.md, the talker's publisher, depth 7.
    talker = "8b20917502ee955ac4476e0266340d5c"
    expected = (
        f"@ros2_lv/2/{talker}/0/10/MP/%/%/talker/%chatter/std_msgs::msg::dds_::String_/"
        f"{STRING_HASH}/::,7:,:,:,,"
    )
    got = entity_token(2, talker, 0, 10, "MP", "/", "talker", "/chatter", STRING, qos_token(7))
    assert got == expected
    # Names with slashes are mangled to %: namespace /riskmpc, topic /riskmpc/a1/odom.
    token = entity_token(0, zid, 0, 1, "MP", "/riskmpc", "a1", "/riskmpc/a1/odom", STRING)
    assert "/MP/%/%riskmpc/a1/%riskmpc%a1%odom/std_msgs::" in token
    with pytest.raises(ValueError, match="MP .* or MS"):
        entity_token(0, zid, 0, 1, "SS", "/", "n", "/t", STRING)


def test_qos_fields_are_empty_where_they_equal_rmw_zenohs_defaults():
    # rmw_zenoh liveliness_utils.cpp qos_to_keyexpr; enum values from rmw/types.h.
    assert DEFAULT_QOS == "::,10:,:,:,,"
    assert qos_token(10, best_effort=True) == "2::,10:,:,:,,"
    assert qos_token(10, transient_local=True) == ":1:,10:,:,:,,"
    with pytest.raises(ValueError, match="depth"):
        qos_token(0)


def test_the_attachment_is_seq_time_and_gid_little_endian_behind_its_length():
    gid = bytes(range(16))
    data = Attachment(5, 1_700_000_000_123_456_789, gid).encode()
    # design.md: 8 bytes int64 LE sequence number, 8 bytes int64 LE timestamp [ns],
    # 1 byte GID length (16), 16 bytes GID.
    expected = (5).to_bytes(8, "little") + (1_700_000_000_123_456_789).to_bytes(8, "little")
    assert data == expected + b"\x10" + gid
    assert Attachment.decode(data) == Attachment(5, 1_700_000_000_123_456_789, gid)
    with pytest.raises(ValueError, match="33 bytes"):
        Attachment.decode(data[:-1])
    with pytest.raises(ValueError, match="GID length 15"):
        Attachment.decode(data[:16] + b"\x0f" + gid)
    with pytest.raises(ValueError, match="16 bytes"):
        Attachment(1, 0, b"short").encode()


def test_the_gid_is_the_xxh3_128_of_the_token_low_half_first():
    token = "@ros2_lv/0/abc/0/1/MP/%/%riskmpc/a1/%riskmpc%a1%odom/x/y/::,10:,:,:,,"
    # xxhash's canonical digest is big-endian (high 64 bits first); rmw_zenoh copies low64 then
    # high64 in host (little-endian) order: the canonical bytes reversed.
    assert gid_of(token) == xxhash.xxh3_128_digest(token.encode())[::-1]
    assert gid_of(token) != gid_of(token + "x")


def test_domain_ids_and_names_are_checked_with_clear_errors():
    assert domain_id({}) == 0
    assert domain_id({"ROS_DOMAIN_ID": " 42 "}) == 42
    for bad in ("-1", "233", "two"):
        with pytest.raises(ValueError, match="ROS_DOMAIN_ID must be an integer in 0..232"):
            domain_id({"ROS_DOMAIN_ID": bad})
    assert check_name("/riskmpc/a1/odom", "topic") == "/riskmpc/a1/odom"
    for bad in ("a-1", "1a", "a b"):
        with pytest.raises(ValueError, match="not a legal ROS 2 name"):
            check_name(bad, "agent id")


def test_cdr_carries_the_little_endian_encapsulation_header():
    ros = typestore()
    msg = ros.types[STRING](data="hi")
    # CDR by hand: header 00 01 00 00, uint32 length incl. the NUL, the bytes, the NUL.
    expected = b"\x00\x01\x00\x00" + struct.pack("<I", 3) + b"hi\x00"
    assert bytes(ros.serialize_cdr(msg, STRING)) == expected


@pytest.fixture
def quad_messages():
    scenario = load_scenario(CROSSING)
    return Ros2Messages(scenario, Quadrotor())


def test_odometry_survives_the_wire_and_converts_back(quad_messages):
    ros = quad_messages
    x = np.array([1.5, -2.25, 3.0, 0.4, -0.3, 0.2, 0.1, -0.2, 0.7, 0.01, -0.02, 0.03])
    odom = Odometry("a1", 7, 0.7, 0, tuple(x))
    decoded = ros.deserialize(ros.serialize(ros.odometry(odom)), "odom")
    p = decoded.pose.pose.position
    assert (p.x, p.y, p.z) == (1.5, -2.25, 3.0)  # to the last bit
    assert decoded.header.frame_id == "world" and decoded.child_frame_id == "a1"
    assert (decoded.header.stamp.sec, decoded.header.stamp.nanosec) == (0, 700_000_000)
    back = ros.odometry_in(decoded, "a1", previous_yaw=0.7, commanded=True)
    assert back.seq == 7 and back.commanded
    np.testing.assert_allclose(back.state, x, atol=1e-12)


def test_a_point_mass_odometry_is_bit_exact_and_plans_and_commands_too():
    scenario = load_scenario(CROSSING, {"model.kind": "double_integrator"})
    ros = Ros2Messages(scenario, DoubleIntegrator())
    x = (0.1, 0.2, 0.3, -1.0 / 3.0, 2.0 / 7.0, 1e-17)
    decoded = ros.deserialize(ros.serialize(ros.odometry(Odometry("a2", 3, 0.3, 0, x))), "odom")
    pose, twist = decoded.pose.pose, decoded.twist.twist
    got = (pose.position.x, pose.position.y, pose.position.z)
    got += (twist.linear.x, twist.linear.y, twist.linear.z)
    assert got == x
    rows = ((0.0, 1.0, 2.0), (0.1, 1.1, 2.1 + 1e-15), (np.pi, np.e, -0.0))
    path = ros.deserialize(ros.serialize(ros.path(Plan("a2", 3, 0.3, 0, rows))), "plan")
    assert [(q.pose.position.x, q.pose.position.y, q.pose.position.z) for q in path.poses] == list(
        rows
    )
    stamps = [q.header.stamp.sec * 10**9 + q.header.stamp.nanosec for q in path.poses]
    assert stamps == [300_000_000, 400_000_000, 500_000_000]
    cmd = ros.deserialize(
        ros.serialize(ros.command(Command("a2", 3, 0.3, 0, (0.5, -1 / 3, 9.81)))), "cmd"
    )
    assert cmd.data.tolist() == [0.5, -1 / 3, 9.81]
    assert [(d.label, d.size, d.stride) for d in cmd.layout.dim] == [("ax,ay,az", 3, 3)]
    tf = ros.tf([ros.odometry(Odometry("a2", 3, 0.3, 0, x))]).transforms[0]
    assert (tf.header.frame_id, tf.child_frame_id) == ("world", "a2")
    assert (tf.transform.translation.x, tf.transform.rotation.w) == (0.1, 1.0)
    assert tuple(state_from_odometry(odometry_fields(x, ros.dynamics), ros.dynamics)) == x
