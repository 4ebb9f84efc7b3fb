"""What the ROS 2 bridge sent to a ROS 2 robot and heard from it, recorded as it happened.

The bridge (``components/ros2``) publishes these on channels of their own
(``data/ros2/*``, rows of :mod:`.topics`) so that a deployment's recording
holds what the real robot did beside what Opportune decided: every goal and
cancel sent to Nav2 and every operation's service called
(:data:`Ros2Sent`), every goal status, result and reply heard (:data:`Ros2Heard`), and
the robot's poses (:class:`Ros2Pose`, at most ``record_pose_period_s`` apart).
Poses are in metres and radians in the pose table's frame; ``ros_s`` is ROS
time (wall time on a real robot, the mission clock's ``/clock`` in simulation).
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from .common import SOME, Name, Text, Wire
from .navigation import Fraction, MissionTime

Metres = Annotated[float, msgspec.Meta(ge=-1e6, le=1e6)]
Radians = Annotated[float, msgspec.Meta(ge=-10, le=10)]
RosTime = Annotated[float, msgspec.Meta(ge=0)]
Uuid = Annotated[str, msgspec.Meta(pattern=r"^[0-9a-f]{32}$(?!\n)")]  # a ROS action goal id, 16 bytes as hex
RosName = Annotated[str, msgspec.Meta(min_length=1, max_length=256)]  # a topic or service name


class Ros2Goal(Wire, frozen=True, kw_only=True, tag="goal"):
    """A goal sent to Nav2: ``location``'s pose, one step of Opportune's goal ``goal_id``."""

    t_s: MissionTime
    goal_id: Name  # Opportune's navigation goal (a NavGoal's)
    send: Annotated[int, msgspec.Meta(ge=1)]  # the bridge's count of goals sent
    location: Name
    x: Metres
    y: Metres
    yaw: Radians
    frame: RosName
    to: RosName  # the topic (/goal_pose) or action (navigate_to_pose) it went to
    ros_s: RosTime = 0.0


class Ros2Cancel(Wire, frozen=True, kw_only=True, tag="cancel"):
    """A cancel_goal request sent to Nav2 for the goal ``uuid``."""

    t_s: MissionTime
    goal_id: Name
    send: Annotated[int, msgspec.Meta(ge=0)]
    uuid: Uuid
    why: Text = ""
    to: RosName


class Ros2Call(Wire, frozen=True, kw_only=True, tag="call"):
    """An operation's service called (``std_srvs/srv/Trigger``)."""

    t_s: MissionTime
    op_id: Name
    operation: Name  # the subtask type (PickUp)
    to: RosName


Ros2Sent = Ros2Goal | Ros2Cancel | Ros2Call


class Ros2GoalStatus(Wire, frozen=True, kw_only=True, tag="goal_status"):
    """A goal's status as Nav2's action status topic said it (``action_msgs/msg/GoalStatus``)."""

    t_s: MissionTime
    uuid: Uuid
    status: Literal["UNKNOWN", "ACCEPTED", "EXECUTING", "CANCELING", "SUCCEEDED", "CANCELED", "ABORTED", "OTHER"]
    code: Annotated[int, msgspec.Meta(ge=-128, le=127)]
    send: Annotated[int, msgspec.Meta(ge=1)] | None = None  # ours: which send; None: a goal Opportune did not send
    goal_id: Name | None = None


class Ros2CancelReply(Wire, frozen=True, kw_only=True, tag="cancel_reply"):
    """Nav2's answer to a cancel_goal (``action_msgs/srv/CancelGoal``)."""

    t_s: MissionTime
    uuid: Uuid
    return_code: Annotated[int, msgspec.Meta(ge=-128, le=127)]
    meaning: Literal["ERROR_NONE", "ERROR_REJECTED", "ERROR_UNKNOWN_GOAL_ID", "ERROR_GOAL_TERMINATED", "OTHER",
                     "NO_ANSWER"]  # fmt: skip
    canceling: Annotated[list[Uuid], SOME] = []


class Ros2CallReply(Wire, frozen=True, kw_only=True, tag="call_reply"):
    """An operation's service's answer (or none: ``success`` false, and why)."""

    t_s: MissionTime
    op_id: Name
    to: RosName
    success: bool
    message: Text = ""


class Ros2GoalResult(Wire, frozen=True, kw_only=True, tag="goal_result"):
    """A goal's result through the NavigateToPose action: how it ended, in Nav2's own words
    (Kilted's result: ``error_code`` and ``error_msg``; empty from an older nav2_msgs)."""

    t_s: MissionTime
    uuid: Uuid
    status: Literal["UNKNOWN", "ACCEPTED", "EXECUTING", "CANCELING", "SUCCEEDED", "CANCELED", "ABORTED", "OTHER"]
    said: Text = ""  # "error_code 104: no valid path found"


Ros2Heard = Ros2GoalStatus | Ros2CancelReply | Ros2CallReply | Ros2GoalResult


class Ros2Pose(Wire, frozen=True, kw_only=True):
    """A pose of the robot as ROS said it, and where the bridge placed it on the map."""

    t_s: MissionTime
    x: Metres
    y: Metres
    yaw: Radians
    frame: RosName
    source: RosName  # the topic it came on (/amcl_pose, /odom)
    ros_s: RosTime = 0.0
    from_location: Name
    to_location: Name
    fraction: Fraction = 0.0
