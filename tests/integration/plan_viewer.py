"""A plan viewer, as RViz would be: a ROS 2 node of its own process that waits for the
robot's plan (a latched MarkerArray on /opportune/plan) and prints what it was drawn with.

Run by tests/integration/test_ros2.py as ``python plan_viewer.py TIMEOUT_S``, in the test's
DDS domain (ROS_DOMAIN_ID and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST from the environment).
It prints one JSON line, the markers of the first array that holds a route, and exits 0; or
exits 1 when none came within TIMEOUT_S.

Why a process and not a node in pytest's own: CPython before 3.14 ends a thread that asks for
the GIL while the interpreter finalizes with pthread_exit, whose forced unwind glibc turns into
an abort of the whole process ("FATAL: exception not rethrown", exit 134) when C++ or Rust code
on that thread's stack catches it. That happened once at the end of a one-process run, after
every test had passed; which thread did it is not known, but an rclpy node brings Fast DDS's C++
threads into the process (and they stay after rclpy.shutdown), and pytest's process does not
need them."""

from __future__ import annotations

import json
import sys
import time


def main(timeout_s: float) -> int:
    import rclpy
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from visualization_msgs.msg import Marker, MarkerArray

    kinds = {Marker.SPHERE: "sphere", Marker.TEXT_VIEW_FACING: "text", Marker.LINE_STRIP: "line_strip"}
    rclpy.init()
    try:
        node = rclpy.create_node("plan_viewer")
        got: list[MarkerArray] = []
        qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
        node.create_subscription(MarkerArray, "/opportune/plan", got.append, qos)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.1)
            drawn = [a for a in got if any(m.ns == "route" for m in a.markers)]
            if drawn:
                markers = [{"ns": m.ns, "type": kinds.get(m.type, str(m.type)), "text": m.text,
                            "frame_id": m.header.frame_id} for m in drawn[-1].markers]  # fmt: skip
                print(json.dumps(markers), flush=True)
                node.destroy_node()
                return 0
        node.destroy_node()
        return 1
    finally:
        rclpy.shutdown()


if __name__ == "__main__":
    sys.exit(main(float(sys.argv[1])))
