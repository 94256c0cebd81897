"""The ROS 2 face of a runtime process: what it publishes over Zenoh, also as ROS 2 topics.

With `runtime.ros2` on, the world is the ROS 2 node /riskmpc/world, publishing
`/riskmpc/<agent>/odom` (nav_msgs/msg/Odometry) and `/tf` (tf2_msgs/msg/TFMessage), and every
agent is the node /riskmpc/<agent>, publishing `/riskmpc/<agent>/plan` (nav_msgs/msg/Path) and
`/riskmpc/<agent>/cmd` (std_msgs/msg/Float64MultiArray), in rmw_zenoh's format on the run's own
Zenoh session: no bridge process. `ros2 topic echo` on rmw_zenoh sees them once its router or
peer reaches the run's endpoint. An agent started with `odom_from_ros2` also subscribes to
`/riskmpc/<agent>/odom_in` and steps on it as on the world's odometry.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

from riskmpc.config import ScenarioConfig
from riskmpc.dynamics import Dynamics
from riskmpc.ros2.messages import TYPES, Ros2Messages
from riskmpc.ros2.rmw_zenoh import Attachment, Ros2Node
from riskmpc.wire.messages import Command, Message, Odometry, Plan, now_ns

__all__ = ["NAMESPACE", "WORLD_NODE", "Ros2Mirror", "check_ros2", "mirror_for", "ros2_record"]

NAMESPACE = "/riskmpc"
WORLD_NODE = "world"


class Ros2Mirror:
    """Publishes a process's odometry, plans and commands as ROS 2 messages (see the module).

    Args:
        session: The process's open Zenoh session.
        scenario: The run's scenario.
        dynamics: Its model.
        node_name: "world", or the agent id.
    """

    def __init__(
        self, session: Any, scenario: ScenarioConfig, dynamics: Dynamics, node_name: str
    ) -> None:
        self.node = Ros2Node(session, node_name, NAMESPACE)
        self.messages = Ros2Messages(scenario, dynamics)
        self.odom_in: dict[str, int] = {"received": 0, "forwarded": 0}
        self._lock = threading.Lock()

    def _put(self, topic: str, kind: str, message: Any) -> None:
        data = self.messages.serialize(message)
        self.node.publisher(topic, TYPES[kind]).put(data, now_ns())

    def publish(self, topic: str, message: Message) -> bool:
        """Publish the ROS 2 form of a runtime message; False for topics ROS 2 does not get."""
        base = f"{NAMESPACE}/{message.agent}"
        ros = self.messages
        if isinstance(message, Odometry) and topic == "odom":
            odometry = ros.odometry(message)
            self._put(f"{base}/odom", "odom", odometry)
            self._put("/tf", "tf", ros.tf([odometry]))
        elif isinstance(message, Plan) and topic == "plan":
            self._put(f"{base}/plan", "plan", ros.path(message))
        elif isinstance(message, Command) and topic == "cmd":
            self._put(f"{base}/cmd", "cmd", ros.command(message))
        else:
            return False
        return True

    def take_odometry(
        self, agent: str, commanded: Callable[[int], bool], forward: Callable[[Odometry], None]
    ) -> None:
        """Subscribe to /riskmpc/<agent>/odom_in and `forward` each as the agent's odometry.

        `commanded(k)`: whether the agent's command of period k-1 went out. Samples without an
        attachment (rmw_zenoh drops them too), undecodable ones and bad stamps or values are
        counted by reason in `odom_in`, never raised into Zenoh's thread.
        """
        yaw: dict[str, float] = {}

        def on_sample(data: bytes, attachment: Attachment | None) -> None:
            with self._lock:
                self.odom_in["received"] += 1
                if attachment is None:
                    self._count("no_attachment")
                    return
                try:
                    msg = self.messages.deserialize(data, "odom_in")
                except Exception:  # rosbags raises assorted errors on bad CDR
                    self._count("malformed")
                    return
                try:
                    stamp = msg.header.stamp.sec + 1e-9 * msg.header.stamp.nanosec
                    k = self.messages.period(stamp)
                    odom = self.messages.odometry_in(msg, agent, yaw.get(agent), commanded(k))
                except ValueError:
                    self._count("bad_value")
                    return
                yaw[agent] = self.messages.dynamics.yaw(odom.state)
                self.odom_in["forwarded"] += 1
            forward(odom)

        self.node.subscribe(f"{NAMESPACE}/{agent}/odom_in", TYPES["odom_in"], on_sample)

    def _count(self, reason: str) -> None:
        self.odom_in[reason] = self.odom_in.get(reason, 0) + 1


def check_ros2(scenario: ScenarioConfig) -> None:
    """Before a run with `runtime.ros2`: the extra is installed, the names and domain are legal.

    Raises:
        ImportError: rosbags or xxhash missing (the ros2 extra).
        ValueError: An agent id that is not a legal ROS 2 name, or a bad ROS_DOMAIN_ID.
    """
    from riskmpc.ros2.rmw_zenoh import check_name, domain_id

    try:
        import rosbags  # noqa: F401
        import xxhash  # noqa: F401
    except ImportError as exc:
        raise ImportError(
            f"runtime.ros2 needs its extra: pip install 'riskmpc[ros2]' ({exc})"
        ) from None
    domain_id()
    for agent in scenario.agents:
        check_name(agent.id, "agent id")
        if agent.id == WORLD_NODE:
            raise ValueError(f"agent id {agent.id!r}: with runtime.ros2 the world's node has it")


def mirror_for(
    session: Any, scenario: ScenarioConfig, dynamics: Dynamics, node_name: str
) -> Ros2Mirror | None:
    """The process's ROS 2 mirror when `runtime.ros2` is on, else None."""
    return Ros2Mirror(session, scenario, dynamics, node_name) if scenario.runtime.ros2 else None


def ros2_record(scenario: ScenarioConfig) -> dict[str, Any] | None:
    """The summary's `runtime.ros2`: conventions, distro, domain and nodes (None when off)."""
    if not scenario.runtime.ros2:
        return None
    from importlib import metadata

    from riskmpc.ros2.messages import DISTRO
    from riskmpc.ros2.rmw_zenoh import RMW_ZENOH_VERSION, domain_id

    nodes = [f"{NAMESPACE}/{WORLD_NODE}", *(f"{NAMESPACE}/{a.id}" for a in scenario.agents)]
    return {
        "rmw_zenoh": RMW_ZENOH_VERSION,
        "types": DISTRO,
        "domain_id": domain_id(),
        "nodes": nodes,
        "rosbags": metadata.version("rosbags"),
    }
