"""The simulated ROS 2 robot's node: Nav2's public interfaces, over a robot that drives.

=====================================  =================================================  ==========
name (relative to its namespace)        type                                               way
=====================================  =================================================  ==========
``goal_pose``                           ``geometry_msgs/msg/PoseStamped``                  in
``navigate_to_pose/_action/status``     ``action_msgs/msg/GoalStatusArray`` (latched)      out
``navigate_to_pose/_action/cancel_goal``  ``action_msgs/srv/CancelGoal``                   serves
``amcl_pose``                           ``geometry_msgs/msg/PoseWithCovarianceStamped``    out
``odom``                                ``nav_msgs/msg/Odometry``                          out
``/clock``                              ``rosgraph_msgs/msg/Clock`` (with use_sim_time)    in
``~/abort_goal``, ``~/lose_localization``, ``~/regain_localization``  ``std_srvs/srv/Trigger``  serves
each operation's service                ``std_srvs/srv/Trigger``                           serves
=====================================  =================================================  ==========

Like AMCL, it publishes ``amcl_pose`` only when the robot moved 0.25 m or
turned 0.2 rad since the last one (a robot standing still says nothing
there); odometry goes out on every period.

Its motion follows ROS time (``/clock`` with ``use_sim_time``, so a sped-up
mission drives it sped up); it looks at the time and publishes on a steady
wall-clock timer, as a real robot's drivers publish at their own rates.

Its node spins on a single-threaded executor: rclpy's multi-threaded one
polls while its workers run, and with a 100 Hz ``/clock``, a 50 Hz tick and
the poses it took half a core and more (57 % against 11 % in ``opportune
bench ros2``); the robot stalled for a second of wall time now and then,
a minute of the mission at x60.  The operations' services, which answer only
after their duration, block a thread each; they are on a second node
(``<name>_operations``, their names resolved by the robot's node, so ``~/``
names are the robot's) with an executor of its own, idle between calls.
"""

from __future__ import annotations

import logging
import math
import threading
import uuid as uuids
from collections.abc import Mapping
from typing import Any

import rclpy
from action_msgs.msg import GoalInfo, GoalStatus, GoalStatusArray
from action_msgs.srv import CancelGoal
from geometry_msgs.msg import PoseStamped, PoseWithCovarianceStamped
from nav_msgs.msg import Odometry
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.executors import Executor, ExternalShutdownException, MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions
from std_srvs.srv import Trigger
from unique_identifier_msgs.msg import UUID

from ..node import LATCHED, ROS_ARGS, SENSOR, stop_node, to_time, uuid_hex, yaw_of
from .motion import AmclGate, Motion

log = logging.getLogger("opportune.simrobot")
TICK_S = 0.02  # wall seconds between two looks at ROS time


class SimRobotNode:
    """The node, its motion and its executor thread."""

    def __init__(self, *, motion: Motion, domain_id: int, namespace: str, config: Any,
                 operations: Mapping[str, Any]) -> None:  # fmt: skip
        self.motion = motion
        self.config = config
        self.lock = threading.Lock()  # the motion is touched from the executor's thread only; kept safe anyway
        self.context = rclpy.Context()
        rclpy.init(args=ROS_ARGS, context=self.context, domain_id=domain_id,
                   signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node(config.node_name, namespace=namespace or "/", context=self.context,
                                      parameter_overrides=[Parameter("use_sim_time", value=config.use_sim_time)])  # fmt: skip
        node = self.node
        node.create_subscription(PoseStamped, config.goal_topic, self._on_goal, 10)
        self.status_pub = node.create_publisher(GoalStatusArray, config.status_topic, LATCHED)
        node.create_service(CancelGoal, config.cancel_service, self._on_cancel)
        self.amcl_pub = node.create_publisher(PoseWithCovarianceStamped, config.amcl_topic, LATCHED)
        self.amcl = AmclGate(config.amcl_update_m, config.amcl_update_rad)  # amcl_pose only when AMCL would update
        self.odom_pub = node.create_publisher(Odometry, config.odom_topic, SENSOR) if config.publish_odom else None
        node.create_service(Trigger, "~/abort_goal", self._on_abort)
        node.create_service(Trigger, "~/lose_localization", self._on_lose)
        node.create_service(Trigger, "~/regain_localization", self._on_regain)
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        node.create_timer(TICK_S, self._tick, clock=steady)
        node.create_timer(config.pose_period_s, self._publish_pose, clock=steady)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(node)
        self.thread = threading.Thread(target=self._spin, args=(self.executor,), name="simrobot-executor", daemon=True)
        # the operations, each blocking a thread of its own for its duration (the robot goes on meanwhile)
        self.operations_node: Any = None
        self.operations_executor: Executor | None = None
        self.operations_thread: threading.Thread | None = None
        if operations:
            self.operations_node = rclpy.create_node(f"{config.node_name}_operations", namespace=namespace or "/",
                                                     context=self.context)  # fmt: skip
            for service, behaviour in operations.items():
                self.operations_node.create_service(Trigger, node.resolve_service_name(service),
                                                    self._operation(service, behaviour),
                                                    callback_group=ReentrantCallbackGroup())  # fmt: skip
            self.operations_executor = MultiThreadedExecutor(num_threads=len(operations), context=self.context)
            self.operations_executor.add_node(self.operations_node)
            self.operations_thread = threading.Thread(target=self._spin, args=(self.operations_executor,),
                                                      name="simrobot-operations", daemon=True)  # fmt: skip
            self.operations_thread.start()
        self.thread.start()

    def ros_s(self) -> float:
        return float(self.node.get_clock().now().nanoseconds) * 1e-9

    def _spin(self, executor: Executor) -> None:
        try:
            executor.spin()
        except ExternalShutdownException:
            pass
        except Exception:  # the context went while a thread of the executor waited: stopping anyway
            if self.context.ok():
                raise

    # -- Nav2's interfaces ------------------------------------------------------------
    def _on_goal(self, msg: PoseStamped) -> None:
        p = msg.pose
        uuid = uuids.uuid4().hex
        with self.lock:
            self.motion.take(uuid, p.position.x, p.position.y, yaw_of(p.orientation), self.ros_s())
        log.info("goal %s: to (%.2f, %.2f)", uuid[:8], p.position.x, p.position.y)
        self._publish_status()

    def _on_cancel(self, request: CancelGoal.Request, response: CancelGoal.Response) -> CancelGoal.Response:
        asked = uuid_hex(request.goal_info.goal_id.uuid)
        with self.lock:
            hit = self.motion.cancel(asked, self.ros_s())
        log.info("cancel_goal %s: %s", asked[:8], ", ".join(u[:8] for u in hit) or "nothing to cancel")
        if hit:
            response.return_code = CancelGoal.Response.ERROR_NONE
        elif asked in self.motion.goals:  # it ended already
            response.return_code = CancelGoal.Response.ERROR_GOAL_TERMINATED
        else:
            response.return_code = CancelGoal.Response.ERROR_UNKNOWN_GOAL_ID
        response.goals_canceling = [GoalInfo(goal_id=UUID(uuid=list(bytes.fromhex(u)))) for u in hit]
        self._publish_status()
        return response

    def _on_abort(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        with self.lock:
            aborted = self.motion.abort(self.ros_s())
        response.success, response.message = aborted is not None, f"aborted {aborted}" if aborted else "no goal"
        self._publish_status()
        return response

    def _on_lose(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        with self.lock:
            self.motion.lose()
        response.success, response.message = True, "no pose is published any more"
        return response

    def _on_regain(self, request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        with self.lock:
            self.motion.regain()
        response.success, response.message = True, "poses again"
        return response

    def _operation(self, service: str, behaviour: Any) -> Any:
        def serve(request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
            # on a thread of the operations' executor (a reentrant group): the robot goes on meanwhile;
            # the wait is on the robot's node's clock, ROS time (its /clock under use_sim_time)
            log.info("operation %s: %.0f s, then %s", service, behaviour.duration_s,
                     "success" if behaviour.succeed else "failure")  # fmt: skip
            if behaviour.duration_s > 0:
                self.node.get_clock().sleep_for(Duration(seconds=behaviour.duration_s), context=self.context)
            response.success, response.message = behaviour.succeed, behaviour.message
            return response

        return serve

    # -- time and what it publishes ------------------------------------------------------
    def _tick(self) -> None:
        with self.lock:
            self.motion.advance(self.ros_s())
            changed, self.motion.changed = self.motion.changed, False
        if changed:
            self._publish_pose()  # where it ended up, before saying it did
            self._publish_status()

    def _publish_status(self) -> None:
        with self.lock:
            statuses = self.motion.statuses()
        array = GoalStatusArray()
        for uuid, status, stamp_s in statuses:
            info = GoalInfo(goal_id=UUID(uuid=list(bytes.fromhex(uuid))), stamp=to_time(stamp_s))
            array.status_list.append(GoalStatus(goal_info=info, status=status))
        self.status_pub.publish(array)

    def _publish_pose(self) -> None:
        with self.lock:
            pose = self.motion.pose()
            wheels = (self.motion.x, self.motion.y, self.motion.yaw)
        if pose is None and not self.config.odom_when_lost:
            return  # lost: says nothing, as a robot whose localization failed
        now = self.ros_s()
        if now == 0.0:
            return  # on use_sim_time with no /clock yet: no time to stamp a pose with
        x, y, yaw = wheels
        stamp = to_time(now)
        if pose is not None and self.amcl.due(x, y, yaw):
            msg = PoseWithCovarianceStamped()
            msg.header.frame_id, msg.header.stamp = self.config.frame, stamp
            _set_pose(msg.pose.pose, x, y, yaw)
            self.amcl_pub.publish(msg)
        if self.odom_pub is not None:
            odom = Odometry()
            odom.header.frame_id, odom.header.stamp, odom.child_frame_id = "odom", stamp, "base_footprint"
            _set_pose(odom.pose.pose, x, y, yaw)
            self.odom_pub.publish(odom)

    def close(self) -> None:
        if self.operations_executor is not None and self.operations_thread is not None:
            self.operations_executor.shutdown(timeout_sec=5.0)
            self.operations_thread.join(timeout=5.0)
            self.operations_node.destroy_node()
        stop_node(self.executor, self.node, self.context, self.thread)


def _set_pose(pose: Any, x: float, y: float, yaw: float) -> None:
    pose.position.x, pose.position.y = float(x), float(y)
    pose.orientation.z, pose.orientation.w = math.sin(yaw / 2.0), math.cos(yaw / 2.0)

