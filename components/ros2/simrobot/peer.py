"""The simulated ROS 2 robot as a process the launcher starts (deploy/ros2.toml's demo).

``python -m opportune.components.ros2.simrobot.peer --config JSON``: its node
speaks ROS 2 only; a Zenoh session serves the launcher alone (its token
``alive/<name>`` says the node is up, and it stops with the launcher), never
the bridge, which meets it on the ROS domain.
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Callable
from typing import Annotated, Any

import msgspec

from opportune.components.domain.building import find_map
from opportune.components.runtime.config import PeerConfig
from opportune.components.runtime.peer import Runtime, serve
from opportune.schemas.common import Name, Text

from ..config import DiscoveryRange, RosName, ros2_missing
from ..poses import find_poses
from .motion import Motion

log = logging.getLogger("opportune.simrobot")


class SimOperation(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """What an operation's Trigger service does: take so long (ROS seconds), then answer."""

    duration_s: Annotated[float, msgspec.Meta(ge=0, le=86_400)] = 0.0
    succeed: bool = True
    message: Text = ""


class SimRobotConfig(PeerConfig, kw_only=True, forbid_unknown_fields=True):
    map: str = "office"
    poses: str = "office"
    start: Name = "Home"  # where it stands at first
    speed_mps: Annotated[float, msgspec.Meta(gt=0, le=100)] = 0.5
    node_name: Annotated[str, msgspec.Meta(pattern=r"^[A-Za-z_][A-Za-z0-9_]*$(?!\n)")] = "simrobot"
    namespace: Annotated[str, msgspec.Meta(max_length=256, pattern=r"^(/[A-Za-z_][A-Za-z0-9_]*)*/?$(?!\n)")] = ""
    domain_id: Annotated[int, msgspec.Meta(ge=0, le=232)] | None = None
    discovery_range: DiscoveryRange | None = None
    use_sim_time: bool = True  # follow /clock
    frame: RosName = "map"
    goal_topic: RosName = "goal_pose"
    status_topic: RosName = "navigate_to_pose/_action/status"
    cancel_service: RosName = "navigate_to_pose/_action/cancel_goal"
    amcl_topic: RosName = "amcl_pose"
    odom_topic: RosName = "odom"
    publish_odom: bool = True
    pose_period_s: Annotated[float, msgspec.Meta(gt=0, le=60)] = 0.05  # wall seconds between two poses
    # amcl_pose as AMCL publishes it: only when its filter would update, after the robot moved this far
    # or turned this much since the last one (AMCL's update_min_d and update_min_a); odom every period
    amcl_update_m: Annotated[float, msgspec.Meta(ge=0, le=100)] = 0.25
    amcl_update_rad: Annotated[float, msgspec.Meta(ge=0, le=7)] = 0.2
    # faults on demand: goals to these locations are aborted after abort_after_s (ROS seconds) of driving;
    # from goal number lose_pose_at_goal on, after lose_after_s of it, no pose is published any more
    abort_at: list[Name] = []
    abort_after_s: Annotated[float, msgspec.Meta(ge=0)] = 5.0
    lose_pose_at_goal: Annotated[int, msgspec.Meta(ge=1)] | None = None
    lose_after_s: Annotated[float, msgspec.Meta(ge=0)] = 5.0
    # lost, its odometry goes on (only amcl_pose stops, as when AMCL's filter fails on a robot that drives)
    odom_when_lost: bool = False
    operations: dict[RosName, SimOperation] = {}  # service name -> what it does

    def __post_init__(self) -> None:
        super().__post_init__()  # the robot and the name, chunks of its keys
        missing = ros2_missing()
        if missing is not None:
            raise ValueError(missing)


Config = SimRobotConfig
unavailable = ros2_missing  # the launcher asks it before starting anything: the ros2 extra is needed


class SimRobot:
    """What :func:`serve` runs: the node lives on its own thread; the loop has nothing to do."""

    def __init__(self, config: SimRobotConfig) -> None:
        from ..node import dds_environment
        from .node import SimRobotNode  # the ROS side: loaded only to run

        table = find_poses(config.poses, find_map(config.map))
        try:
            start = table.of(config.start)
            aborts = [(table.of(n).x, table.of(n).y) for n in config.abort_at]
        except KeyError as exc:
            raise ValueError(str(exc).strip('"')) from None
        motion = Motion(start.x, start.y, start.yaw, speed_mps=config.speed_mps, abort_near=aborts,
                        abort_after_s=config.abort_after_s, lose_pose_at_goal=config.lose_pose_at_goal,
                        lose_after_s=config.lose_after_s)  # fmt: skip
        domain, reach = dds_environment(config.domain_id, config.discovery_range)
        self.node = SimRobotNode(motion=motion, domain_id=domain, namespace=config.namespace, config=config,
                                 operations=config.operations)  # fmt: skip
        log.info("simulated ROS 2 robot on domain %d (discovery %s), namespace %s, at %s (%.2f, %.2f), "
                 "%.2f m/s of %s", domain, reach, config.namespace or "/", config.start, start.x, start.y,
                 config.speed_mps, "ROS time from /clock" if config.use_sim_time else "wall time")  # fmt: skip

    def handle(self, handler: Callable[[Any], None], item: Any) -> None:
        pass

    def tick(self) -> None:
        pass

    def close(self) -> None:
        self.node.close()


def _build(rt: Runtime, config: SimRobotConfig) -> SimRobot:
    from opportune.components.errors import InputError
    from opportune.schemas.common import Error

    try:
        return SimRobot(config)
    except ValueError as exc:
        raise InputError(Error(code="invalid_config", detail=str(exc), where=config.name)) from None


def main(argv: list[str] | None = None) -> int:
    return serve(argv, SimRobotConfig, "simrobot", _build)


if __name__ == "__main__":
    sys.exit(main())
