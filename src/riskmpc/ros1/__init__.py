"""ROS 1 bridge of the Zenoh runtime (`riskmpc ros1-bridge`).

`convert` is pure NumPy/SciPy (state <-> nav_msgs/Odometry fields, plan stamps, periods) and
`env` finds an interpreter that imports rospy; neither imports ROS. `bridge` is the node itself
and needs Debian's rospy (see docs/runtime.md, "ROS 1 bridge").
"""

__all__: list[str] = []
