# docs/layers.md's example layer as version 0.2 documented it (git show 7c44f9c:docs/layers.md), word for word:
# tests/unit/layer/test_old_layers.py runs it on this version's API. Not to be brought up to date, so not
# type-checked either (its Config named twice and its set of str | None are its author's).
# mypy: ignore-errors
"""Counts the robot's moves and publishes the count."""
import sys

import msgspec
import zenoh

from opportune.components.layer import Layer, LayerConfig, Link, run_layer
from opportune.components.layer.keys import publishes, subscribes
from opportune.schemas import topics
from opportune.schemas.navigation import Pose


class Moves(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    t_s: float
    arrivals: int


# The topic this layer brings: its key, its type and schema name, what it is.
MOVES = topics.publication("moves", "data/moves", Moves, "example.Moves", "how many goals the robot reached")


class Config(LayerConfig, kw_only=True, forbid_unknown_fields=True):
    ROLES = {"below_state": subscribes(topics.NAV_POSE), "up": publishes(MOVES)}


class MoveCounter(Layer):
    Config = Config

    def __init__(self, link: Link, config: Config) -> None:
        super().__init__(link, config)
        self.arrived: set[str] = set()  # the goals reached
        self.up = link.upward("up", period_s=1.0)
        link.receive("below_state", self.on_pose)

    def on_pose(self, pose: Pose, sample: zenoh.Sample) -> None:
        # "arrived" comes again every half second while the robot stands: count goals
        new = pose.status == "arrived" and pose.goal_id not in self.arrived
        if new:
            self.arrived.add(pose.goal_id)
        self.up.offer(Moves(t_s=pose.t_s, arrivals=len(self.arrived)), changed=new)


if __name__ == "__main__":
    sys.exit(run_layer(None, MoveCounter, "moves"))
