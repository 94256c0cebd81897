"""ROS 1 bridge of the Zenoh runtime (`riskmpc ros1-bridge`).

`env` finds an interpreter that imports rospy, without importing ROS; the state <->
nav_msgs/Odometry conversion it shares with the ROS 2 face is `riskmpc.wire.odometry`.
`bridge` is the node itself and needs Debian's rospy (see docs/runtime.md, "ROS 1 bridge").
"""

__all__: list[str] = []
