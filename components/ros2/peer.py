"""The ROS 2 bridge as a layer peer, in the navigation layer's slot under the subtask layer.

Roles (``components/layer``; a deployment file may point any elsewhere):

- ``above`` ``data/nav/goal``: the subtask layer's goals and stops;
- ``up`` ``data/nav/pose``: the robot's pose generalized to the map
  (:mod:`.place`), with the goal's status: at once on every change, and every
  ``pose_period_s`` otherwise;
- ``operations`` ``data/op/goal`` / ``operation_results`` ``data/op/result``:
  operations done by the robot's services (:mod:`.operations`);
- ``sent``, ``heard``, ``poses`` (``data/ros2/*``): what went to ROS and came
  back, for the recording (``schemas/ros2.py``);
- ``schedule``, ``state``: the plan, drawn for RViz (:mod:`.markers`).

Its liveliness token (``alive/navigation``, by the peer's name) is what the
subtask layer hands its moves to.  The ROS side (:mod:`.node`) is imported
only when the layer starts, so reading this module's ``Config`` (the
launcher does, to check a deployment) loads no ROS.  Run by the launcher as
``python -m opportune.components.ros2.peer --config JSON`` (deploy/ros2.toml).
"""

from __future__ import annotations

import logging
import sys
import time
from typing import Any

import zenoh

from opportune.components.domain.building import find_map
from opportune.layer import Layer, Link, run_layer
from opportune.schemas.navigation import NavCommand, NavGoal
from opportune.schemas.operations import OperationCommand, OperationResult
from opportune.schemas.ros2 import (
    Ros2Call,
    Ros2CallReply,
    Ros2Cancel,
    Ros2CancelReply,
    Ros2Goal,
    Ros2GoalResult,
    Ros2GoalStatus,
    Ros2Pose,
)
from opportune.schemas.schedule import Schedule
from opportune.schemas.state import RobotState

from .config import (
    GOALS,
    HEARD,
    OPERATION_RESULTS,
    OPERATIONS,
    POSES,
    ROS_POSES,
    SCHEDULE,
    SENT,
    STATE,
    Config,
    Ros2BridgeConfig,
    ros2_missing,
)
from .core import Bridge, CancelGoal, Out, SendGoal, Up
from .goals import CANCEL_MEANING, STATUS_NAMES, GoalSeen, Heard
from .markers import plan_markers
from .operations import Operations
from .poses import find_poses
from .sources import Topic

log = logging.getLogger("opportune.ros2")
GONE_CHECK_S = 0.5  # wall seconds between two looks at whether Nav2's status topic still has a publisher
MARKERS_AT_MOST_S = 0.5  # a new plan is drawn at once, but not more often than this
RESULT_WAIT_S = 2.0  # wall seconds an aborted goal's failure waits for the action's result, which says why


class Ros2Bridge(Layer):
    Config = Ros2BridgeConfig

    def __init__(self, link: Link, config: Ros2BridgeConfig) -> None:
        super().__init__(link, config)
        from .node import Posts, RosSide, dds_environment  # the ROS side: loaded only to run

        building = find_map(config.map)
        self.table = find_poses(config.poses, building)
        speed = config.speed
        self.core = Bridge(self.table, config.robot, route=config.route, lost_after_s=config.lost_after_s * speed,
                           pose_source=config.pose_source, amcl_moved_m=config.amcl_moved_m,
                           accept_after_s=config.accept_after_s * speed, resends=config.resends,
                           confirm_after_s=config.confirm_after_s * speed,
                           status_topic=config.status_topic, goal_topic=config.goal_topic)  # fmt: skip
        # ROS time runs at the mission clock's speed when the bridge publishes it: two computers' clocks
        # (or /clock reaching the robot late) may differ by two wall seconds, so many ROS seconds
        self.core.book.slack_s = 2.0 * (speed if config.publish_clock else 1.0)
        self.ops = Operations(config.operations, config.operation_timeout_s)
        self.up = link.upward(POSES, config.pose_period_s)
        self.schedule: Schedule | None = None
        self.state: RobotState | None = None
        self.markers_due = True
        self.markers_at = 0.0
        self.recorded_pose_at = 0.0
        self.gone_check_at = 0.0
        self.nav2_seen = False
        self.frames_warned: set[tuple[str, str]] = set()
        domain, reach = dds_environment(config.domain_id, config.discovery_range)
        self.ros = RosSide(name=f"opportune_{config.name}", namespace=config.namespace, domain_id=domain,
                           config=config, posts=Posts(
                               statuses=link.inbox(self.on_statuses), pose=link.inbox(self.on_ros_pose),
                               cancel_reply=link.inbox(self.on_cancel_reply), call_reply=link.inbox(self.on_call_reply),
                               rejected=link.inbox(self.on_rejected), warning=link.inbox(self.on_warning),
                               outcome=link.inbox(self.on_outcome), failed=link.inbox(self.on_ros_failed)),
                           ros_time=self.ros_now)  # fmt: skip
        # through the action, an aborted goal's result says why: the failure waits a little for it
        self.core.results, self.core.result_wait_s = self.ros.action is not None, RESULT_WAIT_S * speed
        via = config.action if self.ros.action is not None else f"{self.ros.resolve(config.goal_topic)} (no nav2_msgs here)"
        log.info("ROS 2 domain %d, discovery %s, namespace %s: goals via %s, statuses on %s, poses from %s, "
                 "%s; %d operations as services", domain, reach, config.namespace or "/", via,
                 self.ros.resolve(config.status_topic), _pose_sources(config, self.ros),
                 "mission clock on /clock" if config.publish_clock else "ROS time is wall time",
                 len(config.operations))  # fmt: skip
        missing = self.ros.wait_for_nav2(config.wait_for_nav2_s)
        self.core.sources.amcl_present = self.ros.amcl_publishers() > 0
        if missing:
            log.warning("Nav2 not seen on ROS domain %d after %.0f s (missing: %s): ready all the same; a goal sent "
                        "before it is there is sent again, then fails", domain, config.wait_for_nav2_s,
                        ", ".join(missing))  # fmt: skip
        else:
            goals = self.ros.resolve(config.action if self.ros.action is not None else config.goal_topic)
            log.info("Nav2 seen: %s, %s, %s", goals, self.ros.resolve(config.status_topic),
                     self.ros.resolve(config.cancel_service))  # fmt: skip
        link.receive(GOALS, self.on_command)
        link.receive(OPERATIONS, self.on_operation)
        link.receive(SCHEDULE, self.on_schedule)
        link.receive(STATE, self.on_state)

    def ros_now(self) -> float:
        """ROS time: the mission clock's (its epoch plus mission time) when the bridge publishes
        /clock, else wall time."""
        clock = self.link.rt.clock
        if self.config.publish_clock and clock is not None:
            return clock.epoch + self.link.now()
        return time.time()

    # -- from the layer above ------------------------------------------------------------
    def on_command(self, cmd: NavCommand, sample: zenoh.Sample) -> None:
        if isinstance(cmd, NavGoal):
            log.info("goal %s: %s -> %s (avoid %d paths)", cmd.goal_id, cmd.start, cmd.to, len(cmd.avoid))
        else:
            log.info("stop %s", cmd.goal_id)
        self._do(self.core.command(cmd, self.link.now(), self.ros_now()))

    def on_operation(self, cmd: OperationCommand, sample: zenoh.Sample) -> None:
        now = self.link.now()
        for out in self.ops.command(cmd, now):
            if isinstance(out, OperationResult):
                self._result(out)
                continue
            log.info("operation %s: %s, calling %s", out.op_id, out.operation, out.service)
            self.link.publish(SENT, Ros2Call(t_s=now, op_id=out.op_id, operation=out.operation, to=out.service))
            if not self.ros.call_trigger(out.op_id, out.service):
                for result in self.ops.unavailable(out.op_id, out.service, now):
                    self._result(result)

    def on_schedule(self, schedule: Schedule, sample: zenoh.Sample) -> None:
        self.schedule, self.markers_due = schedule, True

    def on_state(self, state: RobotState, sample: zenoh.Sample) -> None:
        before = self.state
        self.state = state
        if before is None or (before.location, before.running) != (state.location, state.running):
            self.markers_due = True

    # -- from ROS ------------------------------------------------------------------
    def on_statuses(self, seen: list[GoalSeen]) -> None:
        self.nav2_seen = True
        self._do(self.core.on_statuses(seen, self.link.now(), self.ros_now()))

    def on_ros_pose(self, item: tuple[float, float, float, Topic, float, str]) -> None:
        x, y, yaw, topic, stamp_s, frame = item
        now = self.link.now()
        if not self.core.sources.positions(topic):
            self.core.on_pose(x, y, yaw, now, topic=topic, stamp_s=stamp_s)  # odometry while AMCL gives the position: a sign of life
            return
        source = self.config.amcl_topic if topic == "amcl" else self.config.odom_topic
        if frame and frame != self.table.frame and (source, frame) not in self.frames_warned:
            self.frames_warned.add((source, frame))
            log.warning("poses on %s are in frame %r, the pose table's in %r: they are taken as they are, so "
                        "the robot's places are only as right as %s is to %s", source, frame, self.table.frame,
                        frame, self.table.frame)  # fmt: skip
        self._do(self.core.on_pose(x, y, yaw, now, self.ros_now(), topic=topic, stamp_s=stamp_s))
        wall = time.monotonic()
        place = self.core.place
        if place is not None and wall - self.recorded_pose_at >= self.config.record_pose_period_s:
            self.recorded_pose_at = wall
            self.link.publish(ROS_POSES, Ros2Pose(t_s=now, x=_clip(x), y=_clip(y), yaw=_clip(yaw, 10.0),
                                                frame=frame or self.table.frame, source=source, ros_s=max(0.0, stamp_s),
                                                from_location=place.from_location, to_location=place.to_location,
                                                fraction=place.fraction))  # fmt: skip

    def on_cancel_reply(self, item: tuple[str, int | None, list[str]]) -> None:
        uuid, code, canceling = item
        meaning = "NO_ANSWER" if code is None else CANCEL_MEANING.get(code, "OTHER")
        if code not in (0, 3):
            log.warning("cancel_goal of %s: %s (the robot may still be moving to the old goal)", uuid[:8], meaning)
        self.link.publish(HEARD, Ros2CancelReply(t_s=self.link.now(), uuid=uuid, return_code=code or 0,
                                                   meaning=meaning, canceling=canceling[:1000]))  # type: ignore[arg-type]  # fmt: skip

    def on_call_reply(self, item: tuple[str, str, bool, str]) -> None:
        op_id, service, success, message = item
        now = self.link.now()
        self.link.publish(HEARD, Ros2CallReply(t_s=now, op_id=op_id, to=service, success=success,
                                                 message=message[:2000]))  # fmt: skip
        for result in self.ops.answered(op_id, success, message, now):
            self._result(result)

    def on_outcome(self, item: tuple[str, int, str]) -> None:
        uuid, status, said = item
        name = STATUS_NAMES.get(status, "OTHER")
        log.info("result of %s: %s %s", uuid[:8], name, said)
        self.link.publish(HEARD, Ros2GoalResult(t_s=self.link.now(), uuid=uuid, status=name, said=said[:2000]))  # type: ignore[arg-type]
        self._do(self.core.outcome(uuid, said, self.link.now()))

    def on_rejected(self, uuid: str) -> None:
        self._do(self.core.rejected(uuid, self.link.now()))

    def on_warning(self, text: str) -> None:
        log.warning("%s", text)

    def on_ros_failed(self, text: str) -> None:
        log.error("%s", text)
        self._do(self.core.nav2_gone(self.link.now(), text))

    # -- time --------------------------------------------------------------------------
    def tick(self, now: float) -> None:
        self._do(self.core.tick(now, self.ros_now()))
        for result in self.ops.tick(now):
            self._result(result)
        wall = time.monotonic()
        if wall - self.gone_check_at >= GONE_CHECK_S:
            self.gone_check_at = wall
            self._look_at_the_graph(now)
        since = wall - self.markers_at
        if (self.markers_due and since >= MARKERS_AT_MOST_S) or since >= self.config.markers_period_s:
            self.markers_due, self.markers_at = False, wall
            self.ros.publish_markers(plan_markers(self.table, self.schedule, self.state), self.table.frame,
                                     self.ros_now())  # fmt: skip
        standing = self.core.pose_now(now)
        if standing is not None:
            self.up.offer(standing)  # the period's: a layer attached later hears it soon

    def _look_at_the_graph(self, now: float) -> None:
        """Whether AMCL is there (then odometry is no position: .sources), and whether Nav2 went away mid-move."""
        self.core.sources.amcl_present = self.ros.amcl_publishers() > 0
        if self.core.move is not None and self.nav2_seen and self.ros.status_publishers() == 0:
            self.nav2_seen = False
            topic = self.ros.resolve(self.config.status_topic)
            self._do(self.core.nav2_gone(now, f"Nav2 went away during the move: {topic} has no publisher "
                                              "any more (its navigator stopped, or the robot's computer)"))  # fmt: skip

    def close(self) -> None:
        self.ros.close()

    # -- doing what the core says ------------------------------------------------------------
    def _do(self, outs: list[Out]) -> None:
        now = self.link.now()
        for out in outs:
            if isinstance(out, SendGoal):
                self._send(out, now)
            elif isinstance(out, CancelGoal):
                log.info("cancel_goal %s (goal %s, %s)", out.uuid[:8], out.goal_id, out.why)
                self.ros.cancel(out.uuid)
                self.link.publish(SENT, Ros2Cancel(t_s=now, goal_id=out.goal_id, send=out.send, uuid=out.uuid,
                                                     why=out.why[:2000], to=self.ros.resolve(self.config.cancel_service)))  # fmt: skip
            elif isinstance(out, Up):
                if out.changed and out.pose.status in ("arrived", "failed", "stopped"):
                    log.info("%s %s at %s %s", out.pose.goal_id, out.pose.status, out.pose.from_location,
                             out.pose.detail)  # fmt: skip
                self.up.offer(out.pose, out.changed)
            elif isinstance(out, Heard):
                self._heard(out, now)

    def _send(self, out: SendGoal, now: float) -> None:
        ros_s = self.ros_now()
        uuid, to = self.ros.send_goal(out.pose.x, out.pose.y, out.pose.yaw, out.frame, ros_s)
        if uuid is not None:
            self.core.book.known_as(out.send, uuid)
        elif self.ros.goal_listeners() == 0:
            log.warning("nobody subscribes to %s yet: is Nav2 on ROS domain %s?", self.ros.resolve(to),
                        self.ros.context.get_domain_id())  # fmt: skip
        log.info("goal %s step %d: %s at (%.2f, %.2f) via %s", out.goal_id, out.send, out.location, out.pose.x,
                 out.pose.y, to)  # fmt: skip
        self.link.publish(SENT, Ros2Goal(t_s=now, goal_id=out.goal_id, send=out.send, location=out.location,
                                           x=out.pose.x, y=out.pose.y, yaw=out.pose.yaw, frame=out.frame,
                                           to=self.ros.resolve(to), ros_s=max(0.0, ros_s)))  # fmt: skip

    def _heard(self, heard: Heard, now: float) -> None:
        name = STATUS_NAMES.get(heard.status, "OTHER")
        goal_id = self.core.goal.goal_id if heard.send is not None and self.core.goal is not None else None
        self.link.publish(HEARD, Ros2GoalStatus(t_s=now, uuid=heard.uuid, status=name, code=max(-128, min(127, heard.status)),  # type: ignore[arg-type]
                                                  send=heard.send, goal_id=goal_id))  # fmt: skip

    def _result(self, result: OperationResult) -> None:
        log.info("operation %s %s %s", result.op_id, result.outcome, result.detail)
        self.link.publish(OPERATION_RESULTS, result)


def _pose_sources(config: Ros2BridgeConfig, ros: Any) -> str:
    amcl, odom = ros.resolve(config.amcl_topic), ros.resolve(config.odom_topic)
    return {"auto": f"{amcl}, else {odom}", "amcl_pose": amcl, "odom": odom}[config.pose_source]


def _clip(value: float, bound: float = 1e6) -> float:
    return max(-bound, min(bound, value))


def main(argv: list[str] | None = None) -> int:
    return run_layer(argv, Ros2Bridge, "ros2")


unavailable = ros2_missing  # the launcher asks it before starting anything: the ros2 extra is needed

__all__ = ["Config", "Ros2Bridge", "main", "unavailable"]

if __name__ == "__main__":
    sys.exit(main())
