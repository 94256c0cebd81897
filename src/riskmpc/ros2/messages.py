"""The runtime's messages as ROS 2 messages (ROS 2 Jazzy definitions, from rosbags), and back.

Conventions (the same as the ROS 1 bridge's, docs/runtime.md):
- odometry -> nav_msgs/msg/Odometry: pose in the world frame `world`, twist in the body frame
  (child frame = the agent id), stamp t_k (plant time); see `riskmpc.wire.odometry`;
- plan -> nav_msgs/msg/Path: one PoseStamped per row z(k+l|k), stamped t_k + l dt, orientation
  identity (plans carry positions only);
- command -> std_msgs/msg/Float64MultiArray: u(k), one dimension labelled with the model's
  input names ("ax,ay,az" or "thrust,moment_x,moment_y,moment_z");
- /tf -> tf2_msgs/msg/TFMessage: world -> <agent>, the odometry's pose;
- shapes -> visualization_msgs/msg/MarkerArray: every robot's box (CUBE, namespace "robots") at
  its pose, and the static obstacles (namespace "obstacles").
CDR bytes carry the 4-byte encapsulation header (little-endian CDR), as rmw_zenoh sends them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import cache
from typing import Any

import numpy as np
import numpy.typing as npt

from riskmpc.config import ScenarioConfig
from riskmpc.dynamics import Dynamics
from riskmpc.wire.messages import Command, Odometry, Plan, now_ns
from riskmpc.wire.odometry import (
    OdometryFields,
    command_label,
    odometry_fields,
    period_of,
    plan_stamps,
    state_from_odometry,
)

__all__ = ["DISTRO", "TYPES", "WORLD_FRAME", "Ros2Messages", "typestore"]

WORLD_FRAME = "world"
DISTRO = "ros2_jazzy"  # the type definitions (and so the RIHS01 hashes) of ROS 2 Jazzy
TYPES = {
    "odom": "nav_msgs/msg/Odometry",
    "odom_in": "nav_msgs/msg/Odometry",
    "plan": "nav_msgs/msg/Path",
    "cmd": "std_msgs/msg/Float64MultiArray",
    "tf": "tf2_msgs/msg/TFMessage",
    "markers": "visualization_msgs/msg/MarkerArray",
}
_PALETTE = ((0.12, 0.47, 0.71), (1.0, 0.5, 0.05), (0.17, 0.63, 0.17), (0.84, 0.15, 0.16))


@cache
def typestore() -> Any:
    """rosbags' ROS 2 Jazzy type store: message classes, CDR (de)serialisation, RIHS01."""
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores(DISTRO))


def _time(stamp_s: float) -> Any:
    """builtin_interfaces/msg/Time of a plant time [s], to the nanosecond."""
    sec, nanosec = divmod(round(stamp_s * 1e9), 1_000_000_000)
    return typestore().types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)


def _seconds(time: Any) -> float:
    return time.sec + 1e-9 * time.nanosec


class Ros2Messages:
    """Builds the ROS 2 messages of one scenario's robots and parses odometry back.

    Args:
        scenario: The run's scenario (agents' shapes, obstacles).
        dynamics: Its model (state layout, input names).
    """

    def __init__(self, scenario: ScenarioConfig, dynamics: Dynamics) -> None:
        self.scenario, self.dynamics, self.dt = scenario, dynamics, scenario.mpc.dt
        self.label = command_label(dynamics)
        self._t = typestore().types

    def serialize(self, message: Any) -> bytes:
        """CDR bytes of a message (encapsulation header included)."""
        return bytes(typestore().serialize_cdr(message, message.__msgtype__))

    def deserialize(self, data: bytes, topic: str) -> Any:
        """The message of `topic` ("odom", "plan", ...) from CDR bytes."""
        return typestore().deserialize_cdr(data, TYPES[topic])

    def _header(self, stamp_s: float) -> Any:
        return self._t["std_msgs/msg/Header"](stamp=_time(stamp_s), frame_id=WORLD_FRAME)

    def _point(self, v: npt.ArrayLike) -> Any:
        v = np.asarray(v, dtype=float)
        return self._t["geometry_msgs/msg/Point"](x=float(v[0]), y=float(v[1]), z=float(v[2]))

    def _vector(self, v: npt.ArrayLike) -> Any:
        v = np.asarray(v, dtype=float)
        return self._t["geometry_msgs/msg/Vector3"](x=float(v[0]), y=float(v[1]), z=float(v[2]))

    def _quaternion(self, q: npt.ArrayLike) -> Any:
        x, y, z, w = map(float, np.asarray(q, dtype=float))
        return self._t["geometry_msgs/msg/Quaternion"](x=x, y=y, z=z, w=w)

    def _pose(self, position: npt.ArrayLike, orientation: npt.ArrayLike) -> Any:
        return self._t["geometry_msgs/msg/Pose"](
            position=self._point(position), orientation=self._quaternion(orientation)
        )

    def odometry(self, odom: Odometry) -> Any:
        """nav_msgs/msg/Odometry of one robot's state at period k."""
        f = odometry_fields(odom.state, self.dynamics)
        t = self._t
        covariance = np.zeros(36)
        return t["nav_msgs/msg/Odometry"](
            header=self._header(odom.stamp),
            child_frame_id=odom.agent,
            pose=t["geometry_msgs/msg/PoseWithCovariance"](
                pose=self._pose(f.position, f.orientation), covariance=covariance
            ),
            twist=t["geometry_msgs/msg/TwistWithCovariance"](
                twist=t["geometry_msgs/msg/Twist"](
                    linear=self._vector(f.linear), angular=self._vector(f.angular)
                ),
                covariance=covariance.copy(),
            ),
        )

    def path(self, plan: Plan) -> Any:
        """nav_msgs/msg/Path of a shared plan z(k+l|k), l = 0..T, stamped t_k + l dt."""
        stamps = plan_stamps(plan.stamp, self.dt, len(plan.positions))
        poses = [
            self._t["geometry_msgs/msg/PoseStamped"](
                header=self._header(float(t)), pose=self._pose(row, (0.0, 0.0, 0.0, 1.0))
            )
            for row, t in zip(plan.positions, stamps, strict=True)
        ]
        return self._t["nav_msgs/msg/Path"](header=self._header(plan.stamp), poses=poses)

    def command(self, command: Command) -> Any:
        """std_msgs/msg/Float64MultiArray of u(k), its dimension labelled with the input names."""
        t, n = self._t, len(command.command)
        dim = t["std_msgs/msg/MultiArrayDimension"](label=self.label, size=n, stride=n)
        return t["std_msgs/msg/Float64MultiArray"](
            layout=t["std_msgs/msg/MultiArrayLayout"](dim=[dim], data_offset=0),
            data=np.asarray(command.command, dtype=np.float64),
        )

    def tf(self, odometries: Sequence[Any]) -> Any:
        """tf2_msgs/msg/TFMessage: world -> <agent> for each nav_msgs/msg/Odometry (`odometry`'s
        messages: their pose, not converted again)."""
        t = self._t
        transforms = []
        for msg in odometries:
            pose = msg.pose.pose
            transforms.append(
                t["geometry_msgs/msg/TransformStamped"](
                    header=msg.header,
                    child_frame_id=msg.child_frame_id,
                    transform=t["geometry_msgs/msg/Transform"](
                        translation=self._vector(
                            (pose.position.x, pose.position.y, pose.position.z)
                        ),
                        rotation=pose.orientation,
                    ),
                )
            )
        return t["tf2_msgs/msg/TFMessage"](transforms=transforms)

    def markers(self, odoms: Sequence[Odometry]) -> Any:
        """visualization_msgs/msg/MarkerArray: each robot's box at its pose, and the obstacles."""
        shapes = {a.id: a.shape_size for a in self.scenario.agents}
        stamp = odoms[0].stamp if odoms else 0.0
        markers = []
        for n, odom in enumerate(odoms):
            f = odometry_fields(odom.state, self.dynamics)
            color = (*_PALETTE[n % len(_PALETTE)], 0.35)
            pose = self._pose(f.position, f.orientation)
            markers.append(self._cube("robots", n, odom.stamp, pose, shapes[odom.agent], color))
        for n, box in enumerate(self.scenario.world.obstacles):
            yaw = (0.0, 0.0, math.sin(box.yaw / 2), math.cos(box.yaw / 2))
            pose = self._pose(box.center, yaw)
            markers.append(self._cube("obstacles", n, stamp, pose, box.size, (0.5, 0.5, 0.5, 0.8)))
        return self._t["visualization_msgs/msg/MarkerArray"](markers=markers)

    def _cube(
        self,
        namespace: str,
        index: int,
        stamp_s: float,
        pose: Any,
        size: Sequence[float],
        rgba: Sequence[float],
    ) -> Any:
        t = self._t
        marker = t["visualization_msgs/msg/Marker"]
        r, g, b, a = map(float, rgba)
        empty = np.zeros(0, dtype=np.uint8)
        return marker(
            header=self._header(stamp_s),
            ns=namespace,
            id=index,
            type=marker.CUBE,
            action=marker.ADD,
            pose=pose,
            scale=self._vector(size),
            color=t["std_msgs/msg/ColorRGBA"](r=r, g=g, b=b, a=a),
            lifetime=t["builtin_interfaces/msg/Duration"](sec=0, nanosec=0),
            frame_locked=False,
            points=[],
            colors=[],
            texture_resource="",
            texture=t["sensor_msgs/msg/CompressedImage"](
                header=self._header(stamp_s), format="", data=empty
            ),
            uv_coordinates=[],
            text="",
            mesh_resource="",
            mesh_file=t["visualization_msgs/msg/MeshFile"](filename="", data=empty.copy()),
            mesh_use_embedded_materials=False,
        )

    def period(self, stamp_s: float) -> int:
        """The period k with k dt <= stamp < (k+1) dt (ValueError before 0 or not finite)."""
        return period_of(stamp_s, self.dt)

    def odometry_in(
        self, msg: Any, agent: str, previous_yaw: float | None, commanded: bool
    ) -> Odometry:
        """The runtime odometry of a nav_msgs/msg/Odometry from ROS 2 (the inverse of `odometry`).

        seq is the period k with k dt <= stamp < (k+1) dt.

        Raises:
            ValueError: A stamp before 0 or a pose/twist the model cannot take.
        """
        pose, twist = msg.pose.pose, msg.twist.twist
        fields = OdometryFields(
            position=np.array([pose.position.x, pose.position.y, pose.position.z]),
            orientation=np.array(
                [pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w]
            ),
            linear=np.array([twist.linear.x, twist.linear.y, twist.linear.z]),
            angular=np.array([twist.angular.x, twist.angular.y, twist.angular.z]),
        )
        stamp = _seconds(msg.header.stamp)
        k = self.period(stamp)
        state = state_from_odometry(fields, self.dynamics, previous_yaw)
        return Odometry(agent, k, stamp, now_ns(), tuple(map(float, state)), commanded)
