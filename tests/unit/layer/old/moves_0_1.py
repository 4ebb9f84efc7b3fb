# docs/layers.md's example layer as version 0.1 documented it (git show 3af1acb^:docs/layers.md), word for word:
# tests/unit/layer/test_old_layers.py runs it on this version's API. Not to be brought up to date, so not
# type-checked either (its Config named twice and its set of str | None are its author's).
# mypy: ignore-errors
"""Counts the robot's moves and publishes the count."""
import sys

import msgspec
import zenoh

from opportune.components.layer import Layer, LayerConfig, Link, run_layer
from opportune.schemas.keys import Keys
from opportune.schemas.navigation import Pose


class Moves(msgspec.Struct, frozen=True, kw_only=True):
    t_s: float
    arrivals: int


class Config(LayerConfig, kw_only=True, forbid_unknown_fields=True):
    ROLES = {"below_state": Keys.nav_pose, "up": lambda k: f"{k.base}/data/moves"}


class MoveCounter(Layer):
    Config = Config

    def __init__(self, link: Link, config: Config) -> None:
        super().__init__(link, config)
        self.arrived: set[str] = set()  # the goals reached
        self.up = link.upward("up", "example.Moves", period_s=1.0)
        link.receive("below_state", Pose, self.on_pose)

    def on_pose(self, pose: Pose, sample: zenoh.Sample) -> None:
        # "arrived" comes again every half second while the robot stands: count goals
        new = pose.status == "arrived" and pose.goal_id not in self.arrived
        if new:
            self.arrived.add(pose.goal_id)
        self.up.offer(Moves(t_s=pose.t_s, arrivals=len(self.arrived)), changed=new)


if __name__ == "__main__":
    sys.exit(run_layer(None, MoveCounter, "moves"))
