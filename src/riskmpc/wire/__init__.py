"""What crosses a process boundary: the runtime's typed Zenoh messages (`messages`) and the
model's state as nav_msgs/Odometry fields (`odometry`), shared by the runtime and both ROS faces."""
