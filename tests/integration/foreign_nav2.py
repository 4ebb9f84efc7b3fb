"""A Nav2 robot written by someone else: a small rclpy program that knows nothing of Opportune.

It imports nothing from ``opportune`` and speaks only Nav2's public interfaces,
under its ROS namespace (all names below are relative to it):

- goals on ``goal_pose`` (``geometry_msgs/msg/PoseStamped``, frame ``map``:
  a goal in another frame is aborted), as Nav2's bt_navigator takes them;
- with ``--action`` (where ``nav2_msgs`` imports), the ``navigate_to_pose``
  action server (``nav2_msgs/action/NavigateToPose``) too: rclpy's action
  server then publishes the status and serves ``cancel_goal`` itself, and a
  goal on ``goal_pose`` is handed to it, as the bt_navigator does;
- else ``navigate_to_pose/_action/status`` (``action_msgs/msg/GoalStatusArray``,
  reliable, transient local, depth 1) and ``navigate_to_pose/_action/cancel_goal``
  (``action_msgs/srv/CancelGoal``: one goal by UUID, or all with a zero UUID
  and stamp) made by hand; a new goal preempts the one under way (ABORTED);
- ``amcl_pose`` (``geometry_msgs/msg/PoseWithCovarianceStamped``, frame
  ``map``, reliable, transient local) as AMCL publishes it: once at start,
  then only after the robot moved 0.25 m or turned 0.2 rad;
- ``odom`` (``nav_msgs/msg/Odometry``) at 20 Hz, in frame ``odom``, whose
  origin is where the robot started (so odometry is not a map position).

It drives in a straight line at ``--speed-mps`` on wall time; ``--abort-near
X Y`` aborts goals to that point after one second.  It says on stdout what it
takes and what it is asked to cancel (``goal <uuid> ...``, ``cancel_goal <uuid>
...``), and "robot up" once its interfaces exist.  SIGINT or SIGTERM stops it.

    python foreign_nav2.py --namespace /robot7 --start -30 0 [--action]
"""

from __future__ import annotations

import argparse
import contextlib
import math
import signal
import sys
import threading
import time
import uuid as uuids
from typing import Any

import rclpy
from action_msgs.msg import GoalInfo, GoalStatus, GoalStatusArray
from action_msgs.srv import CancelGoal
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from unique_identifier_msgs.msg import UUID

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
ACTIVE = (GoalStatus.STATUS_ACCEPTED, GoalStatus.STATUS_EXECUTING, GoalStatus.STATUS_CANCELING)


def say(text: str) -> None:
    print(text, flush=True)


def stamp_of(t: float) -> Time:
    return Time(sec=int(t), nanosec=int((t - int(t)) * 1e9))


def heading(q: Any) -> float:
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


class Goal:
    def __init__(self, uuid: bytes, x: float, y: float, frame: str) -> None:
        self.uuid, self.x, self.y, self.frame = uuid, x, y, frame
        self.status = GoalStatus.STATUS_EXECUTING
        self.accepted = time.time()
        self.handle: Any = None  # the action's goal handle, through the action


class Robot:
    def __init__(self, args: argparse.Namespace) -> None:
        self.args = args
        self.lock = threading.RLock()
        self.x, self.y, self.yaw = args.start[0], args.start[1], 0.0
        self.origin = (self.x, self.y)
        self.goals: dict[bytes, Goal] = {}
        self.current: Goal | None = None
        self.amcl_at: tuple[float, float, float] | None = None
        rclpy.init(args=["--ros-args", "--disable-external-lib-logs"], signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("foreign_nav2", namespace=args.namespace)
        node = self.node
        group = ReentrantCallbackGroup()
        node.create_subscription(PoseStamped, "goal_pose", self.on_goal_pose, 10, callback_group=group)
        self.amcl_pub = node.create_publisher(PoseWithCovarianceStamped, "amcl_pose", LATCHED)
        self.odom_pub = node.create_publisher(Odometry, "odom", 10)
        self.action_server: Any = None
        if args.action:
            self.serve_action(group)
        else:
            self.status_pub = node.create_publisher(GoalStatusArray, "navigate_to_pose/_action/status", LATCHED)
            node.create_service(CancelGoal, "navigate_to_pose/_action/cancel_goal", self.on_cancel,
                                callback_group=group)  # fmt: skip
        node.create_timer(0.05, self.step, callback_group=group)
        self.executor = MultiThreadedExecutor(num_threads=4)
        self.executor.add_node(node)
        self.publish_amcl(force=True)  # AMCL's initial pose

    # -- goals on goal_pose, statuses and cancels by hand -------------------------------------------
    def on_goal_pose(self, msg: PoseStamped) -> None:
        p = msg.pose.position
        if self.action_server is not None:  # as the bt_navigator: the topic's goal goes to the action
            self.send_to_own_action(msg)
            return
        goal = Goal(uuids.uuid4().bytes, p.x, p.y, msg.header.frame_id)
        with self.lock:
            if self.current is not None and self.current.status in ACTIVE:
                self.current.status = GoalStatus.STATUS_ABORTED  # preempted
            self.goals[goal.uuid] = goal
            self.current = goal
        say(f"goal {goal.uuid.hex()} to ({p.x:.2f}, {p.y:.2f}) in {msg.header.frame_id}")
        self.publish_status()

    def on_cancel(self, request: CancelGoal.Request, response: CancelGoal.Response) -> CancelGoal.Response:
        asked = bytes(request.goal_info.goal_id.uuid)
        everything = asked == bytes(16) and request.goal_info.stamp.sec == 0 and request.goal_info.stamp.nanosec == 0
        with self.lock:
            hit = [g for g in self.goals.values() if g.status in ACTIVE and (everything or g.uuid == asked)]
            for g in hit:
                g.status = GoalStatus.STATUS_CANCELED
            if hit:
                response.return_code = CancelGoal.Response.ERROR_NONE
            elif asked in self.goals:
                response.return_code = CancelGoal.Response.ERROR_GOAL_TERMINATED
            else:
                response.return_code = CancelGoal.Response.ERROR_UNKNOWN_GOAL_ID
        response.goals_canceling = [GoalInfo(goal_id=UUID(uuid=list(g.uuid))) for g in hit]
        say(f"cancel_goal {asked.hex()}: {len(hit)} canceling")
        self.publish_status()
        return response

    def publish_status(self) -> None:
        array = GoalStatusArray()
        with self.lock:
            for g in self.goals.values():
                info = GoalInfo(goal_id=UUID(uuid=list(g.uuid)), stamp=stamp_of(g.accepted))
                array.status_list.append(GoalStatus(goal_info=info, status=g.status))
        self.status_pub.publish(array)

    # -- the NavigateToPose action, where nav2_msgs imports -----------------------------------
    def serve_action(self, group: ReentrantCallbackGroup) -> None:
        from nav2_msgs.action import NavigateToPose
        from rclpy.action import ActionClient, ActionServer, CancelResponse, GoalResponse

        self.action_type = NavigateToPose

        def accept(request: Any) -> Any:
            return GoalResponse.ACCEPT

        def cancel(handle: Any) -> Any:
            say(f"cancel_goal {bytes(handle.goal_id.uuid).hex()}: 1 canceling")
            return CancelResponse.ACCEPT

        self.action_server = ActionServer(self.node, NavigateToPose, "navigate_to_pose", self.execute,
                                          goal_callback=accept, cancel_callback=cancel,
                                          handle_accepted_callback=self.accepted, callback_group=group)  # fmt: skip
        self.own_client: Any = ActionClient(self.node, NavigateToPose, "navigate_to_pose", callback_group=group)

    def send_to_own_action(self, msg: PoseStamped) -> None:
        goal = self.action_type.Goal()
        goal.pose = msg
        self.own_client.send_goal_async(goal)

    def accepted(self, handle: Any) -> None:
        p = handle.request.pose
        goal = Goal(bytes(handle.goal_id.uuid), p.pose.position.x, p.pose.position.y, p.header.frame_id)
        goal.handle = handle
        with self.lock:
            if self.current is not None and self.current.status in ACTIVE:
                self.current.status = GoalStatus.STATUS_ABORTED  # preempted: its execute ends it so
            self.goals[goal.uuid] = goal
            self.current = goal
        say(f"goal {goal.uuid.hex()} to ({goal.x:.2f}, {goal.y:.2f}) in {goal.frame} (action)")
        handle.execute()

    def execute(self, handle: Any) -> Any:
        goal = self.goals[bytes(handle.goal_id.uuid)]
        while True:
            with self.lock:
                status = goal.status
            if handle.is_cancel_requested:
                with self.lock:
                    goal.status = GoalStatus.STATUS_CANCELED
                handle.canceled()
                break
            if status == GoalStatus.STATUS_SUCCEEDED:
                handle.succeed()
                break
            if status == GoalStatus.STATUS_ABORTED:
                handle.abort()
                break
            time.sleep(0.02)
        result = self.action_type.Result()
        if goal.status == GoalStatus.STATUS_ABORTED:
            result.error_code, result.error_msg = 9000, f"no way to ({goal.x:.2f}, {goal.y:.2f})"
        return result

    # -- driving, and the poses ------------------------------------------------------------
    def step(self) -> None:
        changed = False
        with self.lock:
            goal = self.current
            if goal is not None and goal.status == GoalStatus.STATUS_EXECUTING:
                if goal.frame != "map" or self.aborts(goal):
                    goal.status, changed = GoalStatus.STATUS_ABORTED, True
                else:
                    gap = math.dist((self.x, self.y), (goal.x, goal.y))
                    reach = self.args.speed_mps * 0.05
                    if gap <= reach:
                        self.x, self.y = goal.x, goal.y
                        goal.status, changed = GoalStatus.STATUS_SUCCEEDED, True
                    else:
                        self.yaw = math.atan2(goal.y - self.y, goal.x - self.x)
                        self.x += (goal.x - self.x) / gap * reach
                        self.y += (goal.y - self.y) / gap * reach
        self.publish_odom()
        self.publish_amcl()
        if changed:
            self.publish_amcl(force=True)  # where it ended up, before saying so
            if self.action_server is None:
                self.publish_status()

    def aborts(self, goal: Goal) -> bool:
        """A goal to --abort-near is aborted after a second, as Nav2 gives up on an unreachable pose."""
        near = self.args.abort_near
        return near is not None and math.dist((goal.x, goal.y), near) < 0.5 and time.time() - goal.accepted > 1.0

    def publish_odom(self) -> None:
        msg = Odometry()
        msg.header.frame_id, msg.child_frame_id = "odom", "base_footprint"
        msg.header.stamp = self.node.get_clock().now().to_msg()
        with self.lock:
            x, y, yaw = self.x - self.origin[0], self.y - self.origin[1], self.yaw
        msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
        msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
        self.odom_pub.publish(msg)

    def publish_amcl(self, force: bool = False) -> None:
        with self.lock:
            x, y, yaw = self.x, self.y, self.yaw
        last = self.amcl_at
        if not force and last is not None and math.dist(last[:2], (x, y)) < 0.25 \
                and abs(math.remainder(yaw - last[2], math.tau)) < 0.2:  # fmt: skip
            return  # AMCL's filter has not updated: nothing published
        self.amcl_at = (x, y, yaw)
        msg = PoseWithCovarianceStamped()
        msg.header.frame_id = "map"
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.pose.pose.position.x, msg.pose.pose.position.y = x, y
        msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = math.sin(yaw / 2), math.cos(yaw / 2)
        self.amcl_pub.publish(msg)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--namespace", default="/")
    parser.add_argument("--start", nargs=2, type=float, default=(0.0, 0.0), metavar=("X", "Y"))
    parser.add_argument("--speed-mps", type=float, default=2.0)
    parser.add_argument("--abort-near", nargs=2, type=float, default=None, metavar=("X", "Y"))
    parser.add_argument("--action", action="store_true", help="serve nav2_msgs' NavigateToPose action")
    args = parser.parse_args()
    robot = Robot(args)
    heard: list[int] = []  # the handler only appends: an Event.set there could wait on the lock wait() holds
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, _frame: heard.append(signum))
    spinner = threading.Thread(target=robot.executor.spin, daemon=True)
    spinner.start()
    say(f"robot up in {robot.node.get_namespace()}: {'action' if args.action else 'goal_pose'}")
    while not heard:
        time.sleep(0.05)
    with contextlib.suppress(ExternalShutdownException):
        robot.executor.shutdown(timeout_sec=5)
    robot.node.destroy_node()
    rclpy.try_shutdown()
    say("robot down")
    return 0


if __name__ == "__main__":
    sys.exit(main())
