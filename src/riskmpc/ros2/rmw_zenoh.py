"""rmw_zenoh's wire conventions, so that a riskmpc process is a ROS 2 node on the Zenoh network.

What ROS 2 nodes running `RMW_IMPLEMENTATION=rmw_zenoh_cpp` expect (rmw_zenoh 0.2.5, the
Jazzy release line: docs/design.md and rmw_zenoh_cpp/src/detail/{liveliness_utils,
attachment_helpers}.cpp, see README "ROS 2"):
- a topic's data key expression: `<domain_id>/<topic without its leading slash>/<DDS type
  name>/<RIHS01 type hash>`, e.g. `0/chatter/std_msgs::msg::dds_::String_/RIHS01_df66...`;
- liveliness tokens for discovery, one per node (NN) and one per publisher (MP) or
  subscription (MS): `@ros2_lv/<domain>/<zid>/<node id>/<entity id>/<kind>/<enclave>/
  <namespace>/<node name>[/<topic>/<type>/<hash>/<qos>]`, with every `/` inside a name written
  `%` (an empty namespace or enclave is just `%`);
- the QoS in a token: fields equal to rmw_zenoh's defaults are left empty, so reliable, volatile,
  keep-last 10 is `::,10:,:,:,,`;
- payloads in CDR with the 4-byte encapsulation header, and an attachment on every sample:
  sequence number (int64, from 1) and source time [ns since the epoch] (int64), both
  little-endian, then the 16-byte publisher GID behind its LEB128 length (one byte, 16);
  subscribers drop samples without one;
- the GID: XXH3-128 of the entity's liveliness token, low 64 bits then high 64 bits.
Type hashes are computed from the type descriptions (REP 2011) by rosbags.
"""

from __future__ import annotations

import os
import re
import struct
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from riskmpc.ros2.messages import typestore

__all__ = [
    "DEFAULT_QOS",
    "qos_token",
    "RMW_ZENOH_VERSION",
    "Attachment",
    "Ros2Node",
    "domain_id",
    "dds_type_name",
    "entity_token",
    "gid_of",
    "node_token",
    "topic_key",
    "type_hash",
]

RMW_ZENOH_VERSION = "0.2.5"
_GID_BYTES = 16
_ATTACHMENT = struct.Struct("<qqB")
# A ROS 2 name token: letters, digits and underscores, not starting with a digit.
_NAME_TOKEN = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_MAX_DOMAIN_ID = 232


def qos_token(depth: int = 10, best_effort: bool = False, transient_local: bool = False) -> str:
    """rmw_zenoh's QoS field of a token (`qos_to_keyexpr`): reliability:durability:history,depth:
    deadline:lifespan:liveliness, each left empty where it equals rmw_zenoh's default (reliable,
    volatile, keep-last; infinite deadline, lifespan and lease; automatic liveliness)."""
    if depth < 1:
        raise ValueError(f"depth must be >= 1, got {depth}")
    reliability = "2" if best_effort else ""  # RMW_QOS_POLICY_RELIABILITY_BEST_EFFORT
    durability = "1" if transient_local else ""  # RMW_QOS_POLICY_DURABILITY_TRANSIENT_LOCAL
    return f"{reliability}:{durability}:,{depth}:,:,:,,"


DEFAULT_QOS = qos_token(10)  # what riskmpc's publishers offer: reliable, volatile, keep-last 10


def domain_id(environ: dict[str, str] | None = None) -> int:
    """The ROS 2 domain id from ROS_DOMAIN_ID (0 when unset), as rmw_zenoh reads it.

    Raises:
        ValueError: ROS_DOMAIN_ID is not an integer in 0..232.
    """
    raw = (os.environ if environ is None else environ).get("ROS_DOMAIN_ID", "").strip()
    if not raw:
        return 0
    if not raw.isdigit() or int(raw) > _MAX_DOMAIN_ID:
        raise ValueError(f"ROS_DOMAIN_ID must be an integer in 0..{_MAX_DOMAIN_ID}, got {raw!r}")
    return int(raw)


def check_name(name: str, what: str) -> str:
    """`name` if every `/`-separated part is a legal ROS 2 name token, else ValueError."""
    parts = name.strip("/").split("/")
    if not all(_NAME_TOKEN.match(part) for part in parts):
        raise ValueError(
            f"{what} {name!r} is not a legal ROS 2 name: every part must be letters, digits and "
            "underscores, not starting with a digit (rename the agent, e.g. a1 instead of a-1)"
        )
    return name


def dds_type_name(ros_type: str) -> str:
    """DDS type name of a ROS 2 type: nav_msgs/msg/Odometry -> nav_msgs::msg::dds_::Odometry_."""
    package, kind, name = ros_type.split("/")
    return f"{package}::{kind}::dds_::{name}_"


def type_hash(ros_type: str) -> str:
    """RIHS01 hash of the type (REP 2011), from its type description."""
    return str(typestore().hash_rihs01(ros_type))


def _strip_slashes(name: str) -> str:
    """rmw_zenoh's strip_slashes: one leading and one trailing slash removed."""
    start = 1 if name.startswith("/") else 0
    end = len(name) - 1 if len(name) > start and name.endswith("/") else len(name)
    return name[start:end]


def _mangle(name: str) -> str:
    return name.replace("/", "%") if name else "%"


def topic_key(domain: int, topic: str, ros_type: str) -> str:
    """Data key expression of a topic: <domain>/<topic>/<DDS type>/<RIHS01 hash>."""
    return f"{domain}/{_strip_slashes(topic)}/{dds_type_name(ros_type)}/{type_hash(ros_type)}"


def node_token(
    domain: int, zid: str, node_id: int, namespace: str, name: str, enclave: str = "/"
) -> str:
    """Liveliness token of a node (kind NN): its own id in both id fields."""
    base = f"@ros2_lv/{domain}/{zid}/{node_id}/{node_id}/NN"
    return f"{base}/{_mangle(enclave)}/{_mangle(namespace)}/{name}"


def entity_token(
    domain: int,
    zid: str,
    node_id: int,
    entity_id: int,
    kind: str,
    namespace: str,
    node_name: str,
    topic: str,
    ros_type: str,
    qos: str = DEFAULT_QOS,
    enclave: str = "/",
) -> str:
    """Liveliness token of a publisher (kind MP) or subscription (MS) of `node_name`."""
    if kind not in ("MP", "MS"):
        raise ValueError(f"kind must be MP (publisher) or MS (subscription), got {kind!r}")
    base = f"@ros2_lv/{domain}/{zid}/{node_id}/{entity_id}/{kind}"
    node = f"{_mangle(enclave)}/{_mangle(namespace)}/{node_name}"
    entity = f"{_mangle(topic)}/{dds_type_name(ros_type)}/{type_hash(ros_type)}/{qos}"
    return f"{base}/{node}/{entity}"


def gid_of(token: str) -> bytes:
    """The 16-byte GID rmw_zenoh derives from an entity's token: XXH3-128, low half first."""
    import xxhash

    return xxhash.xxh3_128_intdigest(token.encode()).to_bytes(_GID_BYTES, "little")


@dataclass(frozen=True)
class Attachment:
    """The attachment of one sample: sequence number, source time [ns], publisher GID."""

    sequence_number: int
    source_timestamp_ns: int
    gid: bytes

    def encode(self) -> bytes:
        if len(self.gid) != _GID_BYTES:
            raise ValueError(f"gid must have {_GID_BYTES} bytes, got {len(self.gid)}")
        head = _ATTACHMENT.pack(self.sequence_number, self.source_timestamp_ns, _GID_BYTES)
        return head + self.gid

    @classmethod
    def decode(cls, data: bytes) -> Attachment:
        """Raises ValueError for anything but 8 + 8 + 1 + 16 bytes with a GID length of 16."""
        if len(data) != _ATTACHMENT.size + _GID_BYTES:
            raise ValueError(
                f"an attachment has {_ATTACHMENT.size + _GID_BYTES} bytes, not {len(data)}"
            )
        seq, stamp, length = _ATTACHMENT.unpack_from(data)
        if length != _GID_BYTES:
            raise ValueError(f"attachment GID length {length}, expected {_GID_BYTES}")
        return cls(seq, stamp, bytes(data[_ATTACHMENT.size :]))


class Ros2Publisher:
    """One ROS 2 publisher: a Zenoh publisher on the topic's key and its liveliness token."""

    def __init__(self, session: Any, key: str, token: str) -> None:
        self.key, self.token, self.gid = key, token, gid_of(token)
        self._publisher = session.declare_publisher(key, express=True)
        self._token = session.liveliness().declare_token(token)
        self._sequence = 0
        self._lock = threading.Lock()
        self.sent = 0

    def put(self, cdr: bytes, source_timestamp_ns: int) -> None:
        with self._lock:
            self._sequence += 1
            attachment = Attachment(self._sequence, source_timestamp_ns, self.gid).encode()
            self._publisher.put(cdr, attachment=attachment)
            self.sent += 1


class Ros2Node:
    """A ROS 2 node over rmw_zenoh inside a riskmpc process: its token, publishers, subscribers.

    Args:
        session: The process's open Zenoh session (its zid names the node's "context").
        name: Node name (a legal ROS 2 name token), e.g. the agent id or "world".
        namespace: Node namespace, e.g. "/riskmpc".
        domain: ROS 2 domain id (default: ROS_DOMAIN_ID).
    """

    def __init__(self, session: Any, name: str, namespace: str, domain: int | None = None):
        self.session, self.name = session, check_name(name, "ROS 2 node name")
        self.namespace = check_name(namespace, "ROS 2 namespace")
        self.domain = domain_id() if domain is None else domain
        self.zid = str(session.info.zid())
        self.node_id = 0
        self._next_entity = 1
        self.token = node_token(self.domain, self.zid, self.node_id, self.namespace, self.name)
        self._tokens = [session.liveliness().declare_token(self.token)]
        self.publishers: dict[str, Ros2Publisher] = {}
        self._subscribers: list[Any] = []

    def _entity(self, kind: str, topic: str, ros_type: str) -> str:
        check_name(topic, "ROS 2 topic")
        entity, self._next_entity = self._next_entity, self._next_entity + 1
        return entity_token(
            self.domain, self.zid, self.node_id, entity, kind, self.namespace, self.name,
            topic, ros_type,
        )  # fmt: skip

    def publisher(self, topic: str, ros_type: str) -> Ros2Publisher:
        """The node's publisher of `topic` (declared, with its token, on first use)."""
        if topic not in self.publishers:
            token = self._entity("MP", topic, ros_type)
            key = topic_key(self.domain, topic, ros_type)
            self.publishers[topic] = Ros2Publisher(self.session, key, token)
        return self.publishers[topic]

    def subscribe(
        self, topic: str, ros_type: str, callback: Callable[[bytes, Attachment | None], None]
    ) -> None:
        """Subscribe to `topic`: `callback(cdr, attachment)` on Zenoh's thread for each sample."""
        token = self._entity("MS", topic, ros_type)
        self._tokens.append(self.session.liveliness().declare_token(token))

        def on_sample(sample: Any) -> None:
            raw = sample.attachment
            try:
                attachment = None if raw is None else Attachment.decode(raw.to_bytes())
            except ValueError:
                attachment = None
            callback(sample.payload.to_bytes(), attachment)

        key = topic_key(self.domain, topic, ros_type)
        self._subscribers.append(self.session.declare_subscriber(key, on_sample))
