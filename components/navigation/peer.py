"""The navigation layer as a layer peer, under the subtask layer.

Roles (``components/layer``; a deployment file may point any elsewhere):

- ``above`` ``data/nav/goal``: :class:`NavGoal` and :class:`NavStop` from the
  subtask layer;
- ``up`` ``data/nav/pose``: a :class:`Pose` at every location passed, one
  every ``step_s`` of mission time on the way, and one every
  ``pose_period_s`` of real time while it stands still.

The subtask layer watches this peer's liveliness token (``alive/navigation``
by default) and hands its moves down only while it is up, so this peer can
be attached to a running deployment, and stopped, at any time:

    opportune attach navigation        # next to `opportune up office`, found by its state file
"""

from __future__ import annotations

import logging
import sys
from typing import Annotated

import msgspec
import zenoh

from opportune.components.domain.building import find_map
from opportune.layer import Layer, LayerConfig, Link, publishes, run_layer, subscribes
from opportune.schemas import topics
from opportune.schemas.common import Name
from opportune.schemas.navigation import NavCommand, NavGoal, Pose

from .core import Navigator

log = logging.getLogger("opportune.navigation")


# its roles, typed by their topics: mypy checks the handler and what goes up against them
GOALS = subscribes(topics.NAV_GOAL)  # above: goals from the subtask layer
POSES = publishes(topics.NAV_POSE)  # up: where the robot is


class NavigationConfig(LayerConfig, kw_only=True, forbid_unknown_fields=True):
    map: str = "office"
    # Where the robot is when this layer starts; None: the first goal's ``start``
    # (attached to a running robot, the layer above knows where it is).
    start: Name | None = None
    step_s: Annotated[float, msgspec.Meta(gt=0, le=600)] = 5.0
    pose_period_s: Annotated[float, msgspec.Meta(gt=0, le=60)] = 0.5
    ROLES = {"above": GOALS, "up": POSES}


Config = NavigationConfig  # what the launcher reads a ``kind = "layer"`` entry's config as


class NavigationPeer(Layer):
    Config = NavigationConfig

    def __init__(self, link: Link, config: NavigationConfig) -> None:
        super().__init__(link, config)
        self.nav = Navigator(find_map(config.map), config.robot, config.start, step_s=config.step_s)
        self.up = link.upward(POSES, config.pose_period_s)
        link.receive(GOALS, self.on_command)

    def on_command(self, cmd: NavCommand, sample: zenoh.Sample) -> None:
        now = self.link.now()
        if isinstance(cmd, NavGoal):
            log.info("goal %s: %s -> %s (avoid %d paths)", cmd.goal_id, cmd.start, cmd.to, len(cmd.avoid))
        else:
            log.info("stop %s", cmd.goal_id)
        self._send(self.nav.command(cmd, now))

    def tick(self, now: float) -> None:
        self._send(self.nav.advance(now))
        if self.nav.here is not None:
            self.up.offer(self.nav.pose())  # standing still: every pose_period_s

    def _send(self, poses: list[Pose]) -> None:
        for pose in poses:
            if pose.status in ("arrived", "failed", "stopped"):
                log.info("%s %s at %s %s", pose.goal_id, pose.status, pose.from_location, pose.detail)
            self.up.offer(pose, changed=True)


def main(argv: list[str] | None = None) -> int:
    return run_layer(argv, NavigationPeer, "navigation")


if __name__ == "__main__":
    sys.exit(main())
