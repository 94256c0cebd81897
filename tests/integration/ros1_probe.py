"""A ROS 1 node for the bridge tests; runs under the ROS interpreter (.venv-ros), not pytest's.

    ros1_probe.py listen AGENT[,AGENT...]
        Subscribes to /riskmpc/<agent>/{odom,plan,cmd}; prints "connected" once every topic has
        a publisher connected, then records until a line "stop" (or EOF) on stdin and prints
        the records as one JSON line.
    ros1_probe.py drive AGENT DT PERIODS STATE_JSON
        As listen, and also publishes nav_msgs/Odometry on /riskmpc/<agent>/odom_in: period k
        is stamped k DT and its pose and twist are STATE_JSON's "position", "orientation",
        "linear", "angular" lists of rows (row k mod their count). It publishes about every
        50 ms of wall time until a plan and a command have come back for PERIODS distinct
        periods (or 60 s), then prints the records.

Both exit with code 3 if nothing connects in 60 s.
"""

from __future__ import annotations

import json
import sys
import threading
import time

import rospy
from nav_msgs.msg import Odometry, Path
from std_msgs.msg import Float64MultiArray

TIMEOUT_S = 60.0


def _xyz(v):
    return [v.x, v.y, v.z]


def _xyzw(q):
    return [q.x, q.y, q.z, q.w]


class Recorder:
    def __init__(self, agents):
        self.records = {a: {"odom": [], "plan": [], "cmd": []} for a in agents}
        self.lock = threading.Lock()
        self.last_s = time.monotonic()
        self.subscribers = []
        for a in agents:
            for topic, kind in (("odom", Odometry), ("plan", Path), ("cmd", Float64MultiArray)):
                callback = getattr(self, f"_{topic}")
                self.subscribers.append(
                    rospy.Subscriber(
                        f"/riskmpc/{a}/{topic}", kind, callback, callback_args=a, queue_size=1000
                    )
                )

    def _add(self, agent, topic, record):
        with self.lock:
            self.records[agent][topic].append(record)
            self.last_s = time.monotonic()

    def _odom(self, msg, agent):
        pose, twist = msg.pose.pose, msg.twist.twist
        record = {
            "stamp": msg.header.stamp.to_sec(),
            "frame": msg.header.frame_id,
            "child": msg.child_frame_id,
            "position": _xyz(pose.position),
            "orientation": _xyzw(pose.orientation),
            "linear": _xyz(twist.linear),
            "angular": _xyz(twist.angular),
        }
        self._add(agent, "odom", record)

    def _plan(self, msg, agent):
        record = {
            "stamp": msg.header.stamp.to_sec(),
            "frame": msg.header.frame_id,
            "stamps": [p.header.stamp.to_sec() for p in msg.poses],
            "frames": sorted({p.header.frame_id for p in msg.poses}),
            "positions": [_xyz(p.pose.position) for p in msg.poses],
            "orientations": [_xyzw(p.pose.orientation) for p in msg.poses],
        }
        self._add(agent, "plan", record)

    def _cmd(self, msg, agent):
        dims = [{"label": d.label, "size": d.size, "stride": d.stride} for d in msg.layout.dim]
        self._add(agent, "cmd", {"dims": dims, "data": list(msg.data)})

    def connected(self, extra=()):
        return all(s.get_num_connections() > 0 for s in [*self.subscribers, *extra])

    def dump(self):
        with self.lock:
            print(json.dumps(self.records), flush=True)


def _wait_connected(recorder, extra=()):
    deadline = time.monotonic() + TIMEOUT_S
    while not recorder.connected(extra):
        if time.monotonic() > deadline or rospy.is_shutdown():
            print("nothing connected", file=sys.stderr, flush=True)
            sys.exit(3)
        time.sleep(0.05)
    print("connected", flush=True)


def listen(agents):
    recorder = Recorder(agents)
    _wait_connected(recorder)
    sys.stdin.readline()  # "stop" or EOF
    # Let what the bridge has already sent arrive: until 1 s without a message (at most 20 s).
    deadline = time.monotonic() + 20.0
    while time.monotonic() - recorder.last_s < 1.0 and time.monotonic() < deadline:
        time.sleep(0.05)
    recorder.dump()


def drive(agent, dt, periods, rows):
    recorder = Recorder([agent])
    publisher = rospy.Publisher(f"/riskmpc/{agent}/odom_in", Odometry, queue_size=100)
    _wait_connected(recorder, [publisher])
    deadline = time.monotonic() + TIMEOUT_S
    n_rows, k = len(rows["position"]), 0
    published = []
    while time.monotonic() < deadline and not rospy.is_shutdown():
        with recorder.lock:
            mine = recorder.records[agent]
            planned = {round(p["stamp"] / dt) for p in mine["plan"]}
            commands = len(mine["cmd"])
        if len(planned) >= periods and commands >= periods:
            break
        msg = Odometry()
        msg.header.stamp = rospy.Time.from_sec(k * dt)
        msg.header.frame_id = "world"
        msg.child_frame_id = agent
        row = {name: values[k % n_rows] for name, values in rows.items()}
        pose, twist = msg.pose.pose, msg.twist.twist
        pose.position.x, pose.position.y, pose.position.z = row["position"]
        o = pose.orientation
        o.x, o.y, o.z, o.w = row["orientation"]
        twist.linear.x, twist.linear.y, twist.linear.z = row["linear"]
        twist.angular.x, twist.angular.y, twist.angular.z = row["angular"]
        publisher.publish(msg)
        published.append({"k": k, "stamp": msg.header.stamp.to_sec(), **row})
        k += 1
        time.sleep(0.05)
    time.sleep(0.5)
    with recorder.lock:
        recorder.records["published"] = published
    recorder.dump()


def main():
    rospy.init_node("riskmpc_probe", anonymous=True, disable_signals=True)
    mode = sys.argv[1]
    if mode == "listen":
        listen(sys.argv[2].split(","))
    else:
        drive(sys.argv[2], float(sys.argv[3]), int(sys.argv[4]), json.loads(sys.argv[5]))
    rospy.signal_shutdown("probe done")


if __name__ == "__main__":
    main()
