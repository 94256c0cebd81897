"""The ROS 1 bridge node: a Zenoh peer of a run that mirrors it onto ROS 1 topics, and back.

Zenoh -> ROS, for every agent a of the scenario (key riskmpc/<run>/a/<topic>):
- `odom` -> `/riskmpc/a/odom`, nav_msgs/Odometry: frame `world`, child frame `a` (the body);
  pose from the state, twist in the body frame (`riskmpc.wire.odometry`); stamp t_k.
- `plan` -> `/riskmpc/a/plan`, nav_msgs/Path: frame `world`, one PoseStamped per row
  z(k+l|k), l = 0..T, stamped t_k + l dt, orientation identity (plans carry positions only).
- `cmd` -> `/riskmpc/a/cmd`, std_msgs/Float64MultiArray: one dimension labelled with the
  model's input names ("ax,ay,az" or "thrust,moment_x,moment_y,moment_z").

ROS -> Zenoh, for each agent named in `odom_from_ros`: `/riskmpc/a/odom_in` (nav_msgs/Odometry,
same conventions) becomes that agent's Zenoh odometry, with seq = the period k whose interval
[k dt, (k+1) dt) holds the header stamp, stamp = the header stamp, and `commanded` = whether the
bridge has seen the agent's command of period k-1. The agent process (`riskmpc agent`) then
steps on it as it would on the world's.

The Zenoh and rospy callbacks only enqueue; one thread converts and publishes everything, so
neither middleware's thread ever blocks on the other. ROS 1 has no authentication: the bridge
binds to loopback unless ROS_IP or ROS_HOSTNAME says otherwise.
"""

from __future__ import annotations

import os
import queue
import signal
import sys
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, cast

from riskmpc.config import ScenarioConfig
from riskmpc.runner import make_dynamics
from riskmpc.runtime.security import check_endpoints
from riskmpc.runtime.transport import Inbox, Keys, Outbox, open_session, session_config
from riskmpc.wire.messages import BadMessage, Command, Message, Odometry, Plan, now_ns
from riskmpc.wire.odometry import (
    OdometryFields,
    command_label,
    odometry_fields,
    period_of,
    plan_stamps,
    state_from_odometry,
)

__all__ = ["BridgeReport", "BridgeSpec", "MasterUnreachable", "run_bridge", "run_standalone"]

WORLD_FRAME = "world"
_QUEUE_SIZE = 10_000  # relayed messages waiting for the publishing thread
_ROS_QUEUE = 100  # rospy's queue per publisher and per subscriber [messages]
_MASTER_TIMEOUT_S = 10.0


class MasterUnreachable(RuntimeError):
    """No ROS master answers at the configured URI."""


@dataclass(frozen=True)
class BridgeSpec:
    """Everything the bridge needs; plain data (the scenario as a JSON-ready dict).

    Attributes:
        scenario: The run's scenario (same --set values as the world and agents).
        run: The run's name (its key prefix riskmpc/<run>/...).
        listen: Zenoh endpoint the bridge listens on.
        connect: Zenoh endpoints it connects to (the world's, or the agents' own).
        odom_from_ros: Agents whose odometry comes from /riskmpc/<agent>/odom_in.
        master_uri: ROS_MASTER_URI, e.g. http://127.0.0.1:11311.
    """

    scenario: dict[str, Any]
    run: str
    listen: str
    connect: tuple[str, ...]
    odom_from_ros: tuple[str, ...]
    master_uri: str


@dataclass
class BridgeReport:
    """The bridge's counters at exit: what it received, relayed and dropped, by topic."""

    pid: int
    zenoh: dict[str, dict[str, Any]] = field(default_factory=dict)
    ros_published: dict[str, int] = field(default_factory=dict)
    odom_in_received: int = 0
    odom_in_forwarded: int = 0
    odom_in_dropped: dict[str, int] = field(default_factory=dict)
    queue_overflows: int = 0


def _ros_environment(master_uri: str) -> None:
    """Point rospy at the master and keep its own servers on loopback unless told otherwise."""
    os.environ["ROS_MASTER_URI"] = master_uri
    if not (os.environ.get("ROS_IP") or os.environ.get("ROS_HOSTNAME")):
        os.environ["ROS_IP"] = "127.0.0.1"


def _wait_for_master(master_uri: str, stop: threading.Event) -> None:
    import rosgraph

    master = rosgraph.Master("/riskmpc_bridge", master_uri=master_uri)
    deadline = now_ns() + int(_MASTER_TIMEOUT_S * 1e9)
    while not master.is_online():
        if now_ns() > deadline or stop.wait(0.2):
            raise MasterUnreachable(
                f"no ROS master answers at {master_uri} (start one with `roscore`, or "
                "`rosmaster --core -p PORT`; set --master-uri or ROS_MASTER_URI)"
            )


def _topic(agent: str, name: str) -> str:
    import rosgraph.names

    topic = f"/riskmpc/{agent}/{name}"
    if not rosgraph.names.is_legal_name(topic):
        raise ValueError(f"agent id '{agent}' gives the ROS topic {topic}, not a legal ROS name")
    return topic


class _Bridge:
    """Both directions of one bridge: the callbacks enqueue, `relay` converts and publishes."""

    def __init__(self, spec: BridgeSpec, session: Any) -> None:
        self.scenario = scenario = ScenarioConfig.model_validate(spec.scenario)
        self.dynamics = dyn = make_dynamics(scenario.model)
        self.dt = scenario.mpc.dt
        self.ids = [a.id for a in scenario.agents]
        self.report = BridgeReport(os.getpid())
        self.pending: queue.Queue[tuple[str, str, Any]] = queue.Queue(_QUEUE_SIZE)
        self._overflow_lock = threading.Lock()  # Zenoh's and rospy's threads both count
        self.commands_seen: dict[str, int] = {}  # newest command period per agent
        self.yaw: dict[str, float] = {}  # psi of the last odometry forwarded from ROS [rad]
        keys, cap = Keys(spec.run), scenario.runtime.max_message_bytes
        self.out = Outbox(session, keys)

        def known(message: Message) -> None:
            if message.agent not in self.ids:
                raise BadMessage("unknown_agent", f"{message.agent} is not in the scenario")

        def odom_check(message: Odometry) -> None:
            known(message)
            if len(message.state) != dyn.n_x:
                raise BadMessage("wrong_shape", f"{len(message.state)} states, model has {dyn.n_x}")

        def cmd_check(message: Command) -> None:
            known(message)
            if len(message.command) != dyn.n_u:
                raise BadMessage("wrong_shape", f"{len(message.command)} inputs, has {dyn.n_u}")

        def relay(topic: str) -> Any:
            return lambda message: self._enqueue(topic, message.agent, message)

        self.inboxes: dict[str, Inbox[Any]] = {
            "odom": Inbox(session, keys, "odom", Odometry, cap, check=odom_check, keep=1,
                          listener=relay("odom")),
            "plan": Inbox(session, keys, "plan", Plan, cap, check=known, keep=1,
                          listener=relay("plan")),
            "cmd": Inbox(session, keys, "cmd", Command, cap, check=cmd_check, keep=1,
                         listener=relay("cmd")),
        }  # fmt: skip
        self.publishers: dict[tuple[str, str], Any] = {}
        self.subscribers: list[Any] = []

    def _enqueue(self, kind: str, agent: str, item: Any) -> None:
        try:
            self.pending.put_nowait((kind, agent, item))
        except queue.Full:
            with self._overflow_lock:
                self.report.queue_overflows += 1

    def advertise(self, odom_from_ros: tuple[str, ...]) -> None:
        """Declare the ROS publishers of every agent and the odom_in subscribers."""
        import rospy
        from nav_msgs.msg import Odometry as RosOdometry
        from nav_msgs.msg import Path
        from std_msgs.msg import Float64MultiArray

        types = {"odom": RosOdometry, "plan": Path, "cmd": Float64MultiArray}
        for agent in self.ids:
            for topic, kind in types.items():
                self.publishers[agent, topic] = rospy.Publisher(
                    _topic(agent, topic), kind, queue_size=_ROS_QUEUE
                )
        for agent in odom_from_ros:
            callback = lambda msg, a=agent: self._enqueue("odom_in", a, msg)  # noqa: E731
            topic = _topic(agent, "odom_in")
            subscriber = rospy.Subscriber(topic, RosOdometry, callback, queue_size=_ROS_QUEUE)
            self.subscribers.append(subscriber)

    def relay(self, stop: threading.Event) -> None:
        """Convert and publish queued messages until `stop` is set or rospy shuts down."""
        import rospy

        while not stop.is_set() and not rospy.is_shutdown():
            try:
                kind, agent, item = self.pending.get(timeout=0.1)
            except queue.Empty:
                continue
            if kind == "odom_in":
                self._forward_odometry(agent, item)
                continue
            if kind == "cmd":
                seen = self.commands_seen.get(agent, -1)
                self.commands_seen[agent] = max(seen, item.seq)
            # cast: the three converters take different message types; `kind` picks its own
            convert = cast(
                Callable[[Any], Any],
                {"odom": self._odometry, "plan": self._path, "cmd": self._command}[kind],
            )
            self.publishers[agent, kind].publish(convert(item))
            self.report.ros_published[kind] = self.report.ros_published.get(kind, 0) + 1

    def _odometry(self, odom: Odometry) -> Any:
        import rospy
        from nav_msgs.msg import Odometry as RosOdometry

        f = odometry_fields(odom.state, self.dynamics)
        msg = RosOdometry()
        msg.header.stamp = rospy.Time.from_sec(odom.stamp)
        msg.header.frame_id = WORLD_FRAME
        msg.child_frame_id = odom.agent
        pose, twist = msg.pose.pose, msg.twist.twist
        pose.position.x, pose.position.y, pose.position.z = map(float, f.position)
        o = pose.orientation
        o.x, o.y, o.z, o.w = map(float, f.orientation)
        twist.linear.x, twist.linear.y, twist.linear.z = map(float, f.linear)
        twist.angular.x, twist.angular.y, twist.angular.z = map(float, f.angular)
        return msg

    def _path(self, plan: Plan) -> Any:
        import rospy
        from geometry_msgs.msg import PoseStamped
        from nav_msgs.msg import Path

        msg = Path()
        msg.header.stamp = rospy.Time.from_sec(plan.stamp)
        msg.header.frame_id = WORLD_FRAME
        stamps = plan_stamps(plan.stamp, self.dt, len(plan.positions))
        for row, t in zip(plan.positions, stamps, strict=True):
            pose = PoseStamped()
            pose.header.stamp = rospy.Time.from_sec(float(t))
            pose.header.frame_id = WORLD_FRAME
            pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = row
            pose.pose.orientation.w = 1.0
            msg.poses.append(pose)
        return msg

    def _command(self, command: Command) -> Any:
        from std_msgs.msg import Float64MultiArray, MultiArrayDimension

        msg = Float64MultiArray()
        n = len(command.command)
        label = command_label(self.dynamics)
        msg.layout.dim = [MultiArrayDimension(label=label, size=n, stride=n)]
        msg.data = list(command.command)
        return msg

    def _forward_odometry(self, agent: str, msg: Any) -> None:
        """Relay one /riskmpc/<agent>/odom_in message as the agent's Zenoh odometry, or count it."""
        self.report.odom_in_received += 1
        pose, twist = msg.pose.pose, msg.twist.twist
        fields = OdometryFields(
            position=[pose.position.x, pose.position.y, pose.position.z],
            orientation=[pose.orientation.x, pose.orientation.y, pose.orientation.z,
                         pose.orientation.w],
            linear=[twist.linear.x, twist.linear.y, twist.linear.z],
            angular=[twist.angular.x, twist.angular.y, twist.angular.z],
        )  # fmt: skip
        stamp = msg.header.stamp.to_sec()
        try:
            k = period_of(stamp, self.dt)
        except ValueError:
            self._drop("bad_stamp")
            return
        try:
            state = state_from_odometry(fields, self.dynamics, self.yaw.get(agent))
        except ValueError:
            self._drop("bad_value")
            return
        self.yaw[agent] = self.dynamics.yaw(state)
        commanded = self.commands_seen.get(agent) == k - 1
        odom = Odometry(agent, k, stamp, now_ns(), tuple(map(float, state)), commanded)
        self.out.put("odom", odom)
        self.report.odom_in_forwarded += 1

    def _drop(self, reason: str) -> None:
        self.report.odom_in_dropped[reason] = self.report.odom_in_dropped.get(reason, 0) + 1

    def close_report(self) -> BridgeReport:
        self.report.zenoh = {t: inbox.stats.as_dict() for t, inbox in self.inboxes.items()}
        for topic, stats in self.out.stats.items():
            self.report.zenoh.setdefault(topic, stats.as_dict())["sent"] = stats.sent
        return self.report


def run_bridge(spec: BridgeSpec, stop: threading.Event) -> BridgeReport:
    """Run the bridge until `stop` is set (or rospy shuts down); its counters at exit.

    Raises:
        MasterUnreachable: No ROS master at `spec.master_uri`.
        ValueError: An agent or option the bridge cannot serve (e.g. an illegal ROS name).
    """
    _ros_environment(spec.master_uri)
    import rospy

    scenario = ScenarioConfig.model_validate(spec.scenario)
    unknown = [a for a in spec.odom_from_ros if a not in [s.id for s in scenario.agents]]
    if unknown:
        raise ValueError(f"--odom-from-ros: unknown agents {unknown}")
    if scenario.runtime.tls_dir:
        raise ValueError(
            "ros1-bridge: runtime.tls_dir is not supported by the bridge yet (the run's ACL "
            "has no identity for it); run the bridge in a run without TLS"
        )
    check_endpoints(spec.listen, spec.connect, scenario.runtime)
    _wait_for_master(spec.master_uri, stop)
    config = session_config(spec.listen, list(spec.connect), scenario.runtime.max_message_bytes)
    with open_session(config) as session:
        bridge = _Bridge(spec, session)
        name = "riskmpc_bridge_" + spec.run.replace("-", "_")
        rospy.init_node(name, anonymous=False, disable_signals=True)
        try:
            bridge.advertise(spec.odom_from_ros)
            print(f"ros1-bridge: run {spec.run}, master {spec.master_uri}: ready", file=sys.stderr)
            bridge.relay(stop)
        finally:
            for subscriber in bridge.subscribers:
                subscriber.unregister()
            for publisher in bridge.publishers.values():
                publisher.unregister()
            rospy.signal_shutdown("riskmpc ros1-bridge stopped")
        return bridge.close_report()


def run_standalone(spec: BridgeSpec) -> BridgeReport:
    """`riskmpc ros1-bridge`: run until SIGTERM or Ctrl-C."""
    stop = threading.Event()
    previous = {s: signal.signal(s, lambda *_: stop.set()) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        return run_bridge(spec, stop)
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
