"""The bridge's ROS 2 side: one rclpy node, its executor on a thread of its own.

Every import of rclpy and of the ROS message packages is here (and in the
simulated robot, :mod:`.simrobot`), so nothing else of Opportune loads ROS.
ROS callbacks run on the executor's thread; each turns the message into plain
values and hands them to the layer's main loop (a typed ``Inbox`` each, ``Posts``), which decides
(:mod:`.core`) and calls back here to publish or ask.

The interfaces, each with its package (docs/ros2.md):

=====================================  =========================================  ==========
name (relative to the namespace)        type                                       way
=====================================  =========================================  ==========
``goal_pose``                           ``geometry_msgs/msg/PoseStamped``          out
``navigate_to_pose`` (if nav2_msgs)     ``nav2_msgs/action/NavigateToPose``        out
``navigate_to_pose/_action/status``     ``action_msgs/msg/GoalStatusArray``        in
``navigate_to_pose/_action/cancel_goal``  ``action_msgs/srv/CancelGoal``           out
``amcl_pose``                           ``geometry_msgs/msg/PoseWithCovarianceStamped``  in
``odom``                                ``nav_msgs/msg/Odometry``                  in
``/clock`` (simulation)                 ``rosgraph_msgs/msg/Clock``                out
``opportune/plan``                      ``visualization_msgs/msg/MarkerArray``     out
an operation's service                  ``std_srvs/srv/Trigger``                   out
=====================================  =========================================  ==========
"""

from __future__ import annotations

import logging
import math
import os
import threading
import time
import uuid as uuids
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import rclpy
from action_msgs.msg import GoalStatusArray
from action_msgs.srv import CancelGoal
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock as ClockMsg
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray

from opportune.layer import Inbox

from .goals import GoalSeen
from .markers import MarkerSpec
from .sources import Topic

log = logging.getLogger("opportune.ros2")



@dataclass(frozen=True)
class Posts:
    """Where the ROS side hands the bridge's main loop what it heard, each typed by the
    handler that takes it (``Link.inbox``); the executor thread only posts."""

    statuses: Inbox[list[GoalSeen]]  # Nav2's goal statuses
    pose: Inbox[tuple[float, float, float, Topic, float, str]]  # x, y, yaw, source, stamp, frame
    cancel_reply: Inbox[tuple[str, int | None, list[str]]]  # uuid, return code (None: no answer), canceling
    call_reply: Inbox[tuple[str, str, bool, str]]  # op id, service, success, message
    rejected: Inbox[str]  # a goal's uuid, refused by the action server
    warning: Inbox[str]
    outcome: Inbox[tuple[str, int, str]]  # uuid, status, what the action's result said
    failed: Inbox[str]  # the executor stopped

# Nav2's action status and AMCL's pose are latched (transient local, reliable, depth 1):
# a late subscriber gets the last one.  Odometry is a sensor stream (best effort).
LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     history=HistoryPolicy.KEEP_LAST)  # fmt: skip
SENSOR = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE,
                    history=HistoryPolicy.KEEP_LAST)  # fmt: skip
COMMANDS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE,
                      history=HistoryPolicy.KEEP_LAST)  # fmt: skip
# rcl's own log files (~/.ros/log) are not written: the process's log is its stderr, which the
# launcher keeps beside the recording; and rclpy's signal handlers stay off (the peer's own stop them)
ROS_ARGS = ["--ros-args", "--disable-external-lib-logs"]


def dds_environment(domain_id: int | None, discovery_range: str | None) -> tuple[int, str]:
    """Set the DDS domain and discovery range before rclpy starts (rmw reads them then):
    the config's, else the environment's, else domain 0 and LOCALHOST, so DDS stays on this host."""
    domain = domain_id if domain_id is not None else int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)
    reach = discovery_range or os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE") or "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = reach
    return domain, reach


def to_time(seconds: float) -> Time:
    sec = math.floor(seconds)
    return Time(sec=int(sec), nanosec=int(round((seconds - sec) * 1e9)) % 1_000_000_000)


def seconds_of(stamp: Any) -> float:
    return float(stamp.sec) + float(stamp.nanosec) * 1e-9


def yaw_of(q: Any) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def uuid_hex(raw: Any) -> str:
    return bytes(bytearray(int(b) for b in raw)).hex()


def stamped(x: float, y: float, yaw: float, frame: str, ros_s: float) -> PoseStamped:
    msg = PoseStamped()
    msg.header.frame_id = frame
    msg.header.stamp = to_time(ros_s)
    msg.pose.position.x, msg.pose.position.y = float(x), float(y)
    msg.pose.orientation.z, msg.pose.orientation.w = math.sin(yaw / 2.0), math.cos(yaw / 2.0)
    return msg


class RosSide:
    """The bridge's node and its executor thread."""

    def __init__(self, *, name: str, namespace: str, domain_id: int, config: Any, posts: Posts,
                 ros_time: Callable[[], float]) -> None:  # fmt: skip
        self.posts = posts
        self.ros_time = ros_time
        self.context = rclpy.Context()
        rclpy.init(args=ROS_ARGS, context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(name, namespace=namespace or "/", context=self.context)
        self.config = config
        node = self.node
        warn = SubscriptionEventCallbacks(incompatible_qos=lambda e: self._qos_warning("subscription", e))
        self.action: Any = None
        self.action_type: Any = None
        if config.goal_via in ("auto", "action"):
            self.action_type = _navigate_to_pose()
            if self.action_type is None and config.goal_via == "action":
                raise RuntimeError("goal_via = 'action' needs nav2_msgs, which does not import here")
        if self.action_type is not None:
            from rclpy.action import ActionClient

            self.action = ActionClient(node, self.action_type, config.action)
        self.goal_pub = node.create_publisher(PoseStamped, config.goal_topic, COMMANDS)
        node.create_subscription(GoalStatusArray, config.status_topic, self._on_status, LATCHED,
                                 event_callbacks=warn)  # fmt: skip
        self.cancel_client: Any = node.create_client(CancelGoal, config.cancel_service)
        if config.pose_source in ("auto", "amcl_pose"):
            node.create_subscription(PoseWithCovarianceStamped, config.amcl_topic, self._on_amcl, LATCHED,
                                     event_callbacks=warn)  # fmt: skip
        # odometry always: where AMCL gives the position, odometry's steady stream still says the
        # robot is there (AMCL is silent while it stands still; .sources)
        node.create_subscription(Odometry, config.odom_topic, self._on_odom, SENSOR, event_callbacks=warn)
        self.markers_pub = node.create_publisher(MarkerArray, config.markers_topic, LATCHED)
        self.clock_pub = None
        if config.publish_clock:
            self.clock_pub = node.create_publisher(
                ClockMsg, config.clock_topic, QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT),
                event_callbacks=PublisherEventCallbacks(incompatible_qos=lambda e: self._qos_warning("clock", e)),
            )
            node.create_timer(1.0 / config.clock_hz, self._tick_clock, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.triggers: dict[str, Any] = {}
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(node)
        self.thread = threading.Thread(target=self._spin, name="ros2-executor", daemon=True)
        self.thread.start()

    # -- the executor's thread ---------------------------------------------------------
    def _spin(self) -> None:
        try:
            self.executor.spin()
        except ExternalShutdownException:
            pass
        except Exception:  # a callback that raised: said, and the bridge goes on without ROS
            if not self.context.ok():
                return  # stopping: the context went while the executor waited
            log.exception("the ROS 2 executor stopped")
            self.posts.failed.post("the ROS 2 executor stopped (see the log)")

    def _qos_warning(self, what: str, event: Any) -> None:
        self.posts.warning.post(f"incompatible QoS on a {what} (policy {event.last_policy_kind}): "
                                 "nothing is received there; see docs/ros2.md")  # fmt: skip

    def _on_status(self, msg: GoalStatusArray) -> None:
        seen = [GoalSeen(uuid_hex(s.goal_info.goal_id.uuid), int(s.status), seconds_of(s.goal_info.stamp))
                for s in msg.status_list]  # fmt: skip
        self.posts.statuses.post(seen)

    def _on_amcl(self, msg: PoseWithCovarianceStamped) -> None:
        p = msg.pose.pose
        self.posts.pose.post((p.position.x, p.position.y, yaw_of(p.orientation), "amcl",
                               seconds_of(msg.header.stamp), msg.header.frame_id))  # fmt: skip

    def _on_odom(self, msg: Odometry) -> None:
        # every one, also once AMCL gives the position: the core (.sources) takes it as a sign of life then
        p = msg.pose.pose
        self.posts.pose.post((p.position.x, p.position.y, yaw_of(p.orientation), "odom",
                               seconds_of(msg.header.stamp), msg.header.frame_id))  # fmt: skip

    def _tick_clock(self) -> None:
        if self.clock_pub is not None:
            self.clock_pub.publish(ClockMsg(clock=to_time(self.ros_time())))

    # -- what the main loop asks -----------------------------------------------------------
    def send_goal(self, x: float, y: float, yaw: float, frame: str, ros_s: float) -> tuple[str | None, str]:
        """Send Nav2 a goal: (its UUID when known at once, where it went)."""
        msg = stamped(x, y, yaw, frame, ros_s)
        if self.action is not None:
            from unique_identifier_msgs.msg import UUID

            goal = self.action_type.Goal()
            goal.pose = msg
            chosen = uuids.uuid4().bytes
            future = self.action.send_goal_async(goal, goal_uuid=UUID(uuid=list(chosen)))
            future.add_done_callback(lambda f: self._goal_answered(f, chosen.hex()))
            return chosen.hex(), self.config.action
        self.goal_pub.publish(msg)
        return None, self.config.goal_topic

    def _goal_answered(self, future: Any, uuid: str) -> None:
        handle = future.result()
        if handle is None or not handle.accepted:
            self.posts.rejected.post(uuid)
            return
        handle.get_result_async().add_done_callback(lambda f: self._goal_result(f, uuid))

    def _goal_result(self, future: Any, uuid: str) -> None:
        """The action's result: Nav2's own word on how the goal ended (Kilted's NavigateToPose result
        has error_code and error_msg; older ones are empty)."""
        answer = future.result()
        if answer is None:
            return
        result = answer.result
        code, message = getattr(result, "error_code", None), str(getattr(result, "error_msg", "") or "")
        said = [f"error_code {code}" if code is not None else "", message.strip()]
        self.posts.outcome.post((uuid, int(answer.status), ": ".join(x for x in said if x)))

    def wait_for_nav2(self, timeout_s: float) -> list[str]:
        """Wait (at most ``timeout_s``) until DDS has matched Nav2's interfaces; what is still missing.

        A goal published before its subscriber is matched is lost (the topic is volatile),
        so the bridge says it is ready once the robot is seen, or the wait is over."""
        deadline = time.monotonic() + timeout_s
        while True:
            missing = []
            if self.action is not None:
                if not self.action.server_is_ready():
                    missing.append(f"the {self.resolve(self.config.action)} action server")
            elif self.goal_listeners() == 0:
                missing.append(f"a subscriber to {self.resolve(self.config.goal_topic)}")
            if self.status_publishers() == 0:
                missing.append(f"a publisher of {self.resolve(self.config.status_topic)}")
            if not self.cancel_client.service_is_ready():
                missing.append(f"the {self.resolve(self.config.cancel_service)} service")
            if not missing or time.monotonic() >= deadline:
                return missing
            time.sleep(0.05)

    def amcl_publishers(self) -> int:
        """Publishers of amcl_pose on the graph (0 where the bridge does not listen to it)."""
        if self.config.pose_source == "odom":
            return 0
        return int(self.node.count_publishers(self.node.resolve_topic_name(self.config.amcl_topic)))

    def goal_listeners(self) -> int:
        return int(self.goal_pub.get_subscription_count())

    def status_publishers(self) -> int:
        return int(self.node.count_publishers(self.node.resolve_topic_name(self.config.status_topic)))

    def cancel(self, uuid: str) -> bool:
        """Ask Nav2 to cancel goal ``uuid``; False when no cancel service is there."""
        if not self.cancel_client.service_is_ready():
            self.posts.cancel_reply.post((uuid, None, []))
            return False
        request = CancelGoal.Request()
        request.goal_info.goal_id.uuid = list(bytes.fromhex(uuid))
        future = self.cancel_client.call_async(request)
        future.add_done_callback(lambda f: self._cancelled(f, uuid))
        return True

    def _cancelled(self, future: Any, uuid: str) -> None:
        reply = future.result()
        if reply is None:
            self.posts.cancel_reply.post((uuid, None, []))
            return
        canceling = [uuid_hex(g.goal_id.uuid) for g in reply.goals_canceling]
        self.posts.cancel_reply.post((uuid, int(reply.return_code), canceling))

    def call_trigger(self, op_id: str, service: str) -> bool:
        """Call an operation's Trigger service; False when nobody serves it."""
        client = self.triggers.get(service)
        if client is None:
            client = self.triggers[service] = self.node.create_client(Trigger, service)
        if not client.service_is_ready():
            return False
        future = client.call_async(Trigger.Request())
        future.add_done_callback(lambda f: self._triggered(f, op_id, service))
        return True

    def _triggered(self, future: Any, op_id: str, service: str) -> None:
        reply = future.result()
        if reply is None:
            self.posts.call_reply.post((op_id, service, False, "the service gave no answer"))
        else:
            self.posts.call_reply.post((op_id, service, bool(reply.success), str(reply.message)))

    def publish_markers(self, specs: list[MarkerSpec], frame: str, ros_s: float) -> None:
        array = MarkerArray()
        delete = Marker()
        delete.action = Marker.DELETEALL  # what the last plan drew and this one does not goes
        array.markers.append(delete)
        for spec in specs:
            array.markers.append(_marker(spec, frame, ros_s))
        self.markers_pub.publish(array)

    def resolve(self, name: str) -> str:
        return str(self.node.resolve_topic_name(name))

    def close(self) -> None:
        stop_node(self.executor, self.node, self.context, self.thread)


def stop_node(executor: Any, node: Any, context: Any, thread: threading.Thread) -> None:
    """An executor's node stopped and its context shut down, its spinning thread joined first
    (a context shut down under a thread still waiting makes rcl raise in it)."""
    try:
        executor.shutdown(timeout_sec=5.0)
        thread.join(timeout=5.0)
        node.destroy_node()
    finally:
        if context.ok():
            rclpy.shutdown(context=context)


def _navigate_to_pose() -> Any:
    """Nav2's NavigateToPose action type, where nav2_msgs imports (it has no wheel)."""
    try:
        from nav2_msgs.action import NavigateToPose
    except ImportError:
        return None
    return NavigateToPose


_KINDS = {"sphere": Marker.SPHERE, "text": Marker.TEXT_VIEW_FACING, "line": Marker.LINE_STRIP,
          "arrow": Marker.ARROW, "cylinder": Marker.CYLINDER}  # fmt: skip


def _marker(spec: MarkerSpec, frame: str, ros_s: float) -> Marker:
    from geometry_msgs.msg import Point

    m = Marker()
    m.header.frame_id = frame
    m.header.stamp = to_time(ros_s)
    m.ns, m.id, m.type, m.action = spec.ns, spec.id, _KINDS[spec.kind], Marker.ADD
    m.pose.position.x, m.pose.position.y, m.pose.position.z = spec.x, spec.y, spec.z
    m.pose.orientation.w = 1.0
    m.scale.x, m.scale.y, m.scale.z = spec.scale
    m.color.r, m.color.g, m.color.b, m.color.a = spec.color
    m.text = spec.text
    m.points = [Point(x=px, y=py, z=pz) for px, py, pz in spec.points]
    return m
