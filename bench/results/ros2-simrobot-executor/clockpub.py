"""A /clock at HZ (default 100), running 60 times faster than wall time, for measure.sh."""

from __future__ import annotations

import contextlib
import sys
import time

import rclpy
from builtin_interfaces.msg import Time
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

hz = float(sys.argv[1]) if len(sys.argv) > 1 else 100.0
rclpy.init()
node = rclpy.create_node("clockpub")
pub = node.create_publisher(Clock, "/clock", QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
t0 = time.time()


def tick() -> None:
    s = 1e9 + (time.time() - t0) * 60
    pub.publish(Clock(clock=Time(sec=int(s), nanosec=int((s % 1) * 1e9))))


node.create_timer(1 / hz, tick, clock=RosClock(clock_type=ClockType.STEADY_TIME))
executor = SingleThreadedExecutor()
executor.add_node(node)
with contextlib.suppress(KeyboardInterrupt, ExternalShutdownException):
    executor.spin()
