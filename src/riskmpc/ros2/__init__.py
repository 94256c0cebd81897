"""ROS 2 without a ROS install: rmw_zenoh's wire conventions, ROS 2 messages, rosbag2 export.

`messages` builds the ROS 2 messages of a run (nav_msgs, std_msgs, tf2_msgs,
visualization_msgs; rosbags' ROS 2 Jazzy type store, CDR); `rmw_zenoh` publishes them on the
key expressions and liveliness tokens rmw_zenoh uses, so ROS 2 nodes on rmw_zenoh see every
robot; `bag` writes a run directory as a rosbag2 (MCAP storage). Needs the `ros2` extra.
"""
