"""The ROS 2 bridge's settings: a strict Struct, read without ROS.

Every topic and service name is configurable and, unless it starts with
``/``, relative to the robot's ROS ``namespace`` (``/robot1/goal_pose``),
as Nav2 names its interfaces under a namespace; ``/clock`` is global.
"""

from __future__ import annotations

import importlib.util
from typing import Annotated, Literal

import msgspec

from opportune.layer import LayerConfig, publishes, subscribes
from opportune.schemas import topics
from opportune.schemas.common import Name

Seconds = Annotated[float, msgspec.Meta(gt=0, le=86_400)]
RosName = Annotated[str, msgspec.Meta(min_length=1, max_length=256, pattern=r"^[/~A-Za-z_][A-Za-z0-9_/~{}]*$(?!\n)")]
DiscoveryRange = Literal["LOCALHOST", "SUBNET", "SYSTEM_DEFAULT", "OFF"]


def ros2_missing() -> str | None:
    """Why the ROS 2 side cannot run here (None: it can)."""
    if importlib.util.find_spec("rclpy") is None:
        return "the ros2 extra is not installed (pip install 'opportune[ros2]'): no module rclpy"
    return None


# the bridge's roles, typed by their topics: mypy checks each handler and what it sends against them
GOALS = subscribes(topics.NAV_GOAL)  # above: the subtask layer's goals and stops
POSES = publishes(topics.NAV_POSE)  # up: where the robot is, as a location or between two
OPERATIONS = subscribes(topics.OP_GOAL)  # operations: what the subtask layer hands down
OPERATION_RESULTS = publishes(topics.OP_RESULT)  # operation_results: how they ended
SENT = publishes(topics.ROS2_SENT)  # sent: what went to ROS 2, for the recorder
HEARD = publishes(topics.ROS2_HEARD)  # heard: what ROS 2 said
ROS_POSES = publishes(topics.ROS2_POSE)  # poses: the poses heard, in the map's frame
SCHEDULE = subscribes(topics.SCHEDULE)  # schedule: the plan, drawn as markers
STATE = subscribes(topics.STATE)  # state: the robot's state


class Ros2BridgeConfig(LayerConfig, kw_only=True, forbid_unknown_fields=True):
    map: str = "office"
    poses: str = "office"  # the map's pose table: a built-in name (deploy/poses/NAME.toml) or a path
    # -- the ROS side -----------------------------------------------------------
    namespace: Annotated[str, msgspec.Meta(max_length=256, pattern=r"^(/[A-Za-z_][A-Za-z0-9_]*)*/?$(?!\n)")] = ""
    domain_id: Annotated[int, msgspec.Meta(ge=0, le=232)] | None = None  # None: $ROS_DOMAIN_ID, else 0
    # None: $ROS_AUTOMATIC_DISCOVERY_RANGE, else LOCALHOST (DDS stays on this host)
    discovery_range: DiscoveryRange | None = None
    goal_via: Literal["auto", "action", "topic"] = "auto"  # auto: the NavigateToPose action if nav2_msgs imports
    goal_topic: RosName = "goal_pose"
    action: RosName = "navigate_to_pose"
    status_topic: RosName = "navigate_to_pose/_action/status"
    cancel_service: RosName = "navigate_to_pose/_action/cancel_goal"
    # where the position comes from; auto: amcl_pose once heard, else odom.  Odometry is listened to
    # in every case, as the sign that a robot standing still (so AMCL silent) is there
    pose_source: Literal["auto", "amcl_pose", "odom"] = "auto"
    amcl_topic: RosName = "amcl_pose"
    odom_topic: RosName = "odom"
    # wall seconds the bridge waits, before it says it is ready, for DDS to match Nav2's interfaces
    wait_for_nav2_s: Annotated[float, msgspec.Meta(ge=0, le=600)] = 10.0
    # -- moves --------------------------------------------------------------------
    route: Literal["waypoints", "direct"] = "waypoints"
    # wall seconds of a move without any pose (amcl_pose nor odom), or without amcl_pose while odometry
    # shows the robot moved more than amcl_moved_m: the robot is lost (components/ros2/sources.py)
    lost_after_s: Seconds = 10.0
    amcl_moved_m: Annotated[float, msgspec.Meta(gt=0, le=1000)] = 1.0
    accept_after_s: Seconds = 5.0  # wall seconds for Nav2 to show a goal sent, before a resend
    resends: Annotated[int, msgspec.Meta(ge=0, le=10)] = 1
    confirm_after_s: Seconds = 2.0  # wall seconds for a pose to show a location Nav2 says it reached
    pose_period_s: Seconds = 0.5  # the pose goes up at least this often (wall seconds)
    # -- time ---------------------------------------------------------------------
    # Publish the mission clock on /clock (simulation: ROS 2 nodes with use_sim_time follow a
    # sped-up mission).  Off, ROS time is wall time and the mission clock must run at speed 1.
    publish_clock: bool = False
    clock_topic: RosName = "/clock"
    clock_hz: Annotated[float, msgspec.Meta(gt=0, le=1000)] = 100.0
    # -- operations: subtask type -> its std_srvs/srv/Trigger service --------------
    operations: dict[Name, RosName] = {}
    operation_timeout_s: Seconds = 600.0  # mission seconds an operation's service may take
    # -- seen from ROS 2, and recorded -------------------------------------------------
    markers_topic: RosName = "opportune/plan"
    markers_period_s: Seconds = 2.0
    record_pose_period_s: Annotated[float, msgspec.Meta(ge=0, le=60)] = 0.2  # 0: record every pose

    ROLES = {
        "above": GOALS,
        "up": POSES,
        "operations": OPERATIONS,
        "operation_results": OPERATION_RESULTS,
        "sent": SENT,
        "heard": HEARD,
        "poses": ROS_POSES,
        "schedule": SCHEDULE,
        "state": STATE,
    }

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.speed != 1.0 and not self.publish_clock:
            raise ValueError(
                f"speed = {self.speed:g}: a real robot's ROS time is wall time, so its mission clock runs at "
                "speed 1; for ROS 2 nodes on use_sim_time, publish the mission clock (publish_clock = true)"
            )
        missing = ros2_missing()
        if missing is not None:
            raise ValueError(missing)


Config = Ros2BridgeConfig  # what the launcher reads a ``kind = "layer"`` entry's config as
