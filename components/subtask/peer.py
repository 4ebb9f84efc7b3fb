"""The simulated robot as a layer peer (the subtask layer).

Roles (``components/layer``; a deployment file may point any elsewhere):

- ``above`` ``data/command``: StartSubtask, InterruptSubtask from the task layer;
- ``world`` ``data/world``: a scenario's world changes;
- ``up`` ``data/state``: the generalized :class:`RobotState`, at a steady rate
  (``state_period_s`` of real time, so late joiners see it soon) and at once
  on every change;
- ``below`` ``data/nav/goal``, ``below_state`` ``data/nav/pose``,
  ``below_alive`` ``alive/navigation``: a navigation layer, when one is
  attached, does the moving; its poses are generalized to "at location X"
  (``robot.py``, ``generalize.py``);
- ``below_op`` ``data/op/goal``, ``below_op_result`` ``data/op/result``: the
  operations of the subtask types named in ``operations_below``, done by the
  layer below (a ROS 2 robot's services, components/ros2).

``takeover`` says whether the simulation may stand in for the navigation
layer: move the robot while none is up, and take a move over when it goes
mid-move.  A deployment sets it (the deployment file's ``takeover``): on for
a simulated robot, off for a real one, where a move with no navigation layer,
or one whose layer went away, fails instead.
"""

from __future__ import annotations

import logging
import sys
from typing import Annotated

import msgspec
import zenoh

from opportune.components.domain.building import find_map
from opportune.layer import Layer, LayerConfig, Link, publishes, run_layer, subscribes, watches
from opportune.schemas import topics
from opportune.schemas.commands import InterruptSubtask, StartSubtask, SubtaskCommand
from opportune.schemas.common import Name
from opportune.schemas.navigation import NavCommand, NavGoal, NavStop, Pose
from opportune.schemas.operations import OperationResult, StartOperation
from opportune.schemas.world import WorldChange

from .robot import SimRobot
from .world import world_errors

log = logging.getLogger("opportune.subtask")


# its roles, typed by their topics: mypy checks each handler and what it sends against them
COMMANDS = subscribes(topics.COMMAND)  # above: start or interrupt a subtask
CHANGES = subscribes(topics.WORLD)  # world: a scenario's changes
STATE = publishes(topics.STATE)  # up: the generalized robot state
MOVES = publishes(topics.NAV_GOAL)  # below: goals for the navigation layer
POSES = subscribes(topics.NAV_POSE)  # below_state: its poses
NAVIGATION = watches("navigation")  # below_alive: its token
OPERATIONS = publishes(topics.OP_GOAL)  # below_op: operations the layer below does
OPERATION_RESULTS = subscribes(topics.OP_RESULT)  # below_op_result: how they ended


class SubtaskConfig(LayerConfig, kw_only=True, forbid_unknown_fields=True):
    map: str = "office"
    start: Name = "Home"  # where the robot is at mission time 0
    held_objects: list[Name] = []
    state_period_s: Annotated[float, msgspec.Meta(gt=0, le=60)] = 0.5
    # The simulation may move the robot when no navigation layer is up and take a
    # move over when one goes mid-move; a real robot's deployment says false.
    takeover: bool = True
    # Subtask types whose operation the layer below does (a ROS 2 service each), not timed here.
    operations_below: list[Name] = []
    ROLES = {
        "above": COMMANDS,
        "world": CHANGES,
        "up": STATE,
        "below": MOVES,
        "below_state": POSES,
        "below_alive": NAVIGATION,
        "below_op": OPERATIONS,
        "below_op_result": OPERATION_RESULTS,
    }


class SubtaskPeer(Layer):
    Config = SubtaskConfig

    def __init__(self, link: Link, config: SubtaskConfig) -> None:
        super().__init__(link, config)
        building = find_map(config.map)
        if config.start not in {loc.name for loc in building.locations}:
            raise ValueError(f"start location {config.start!r} is not in map {building.name}")
        self.robot = SimRobot(building, config.robot, config.start, held=list(config.held_objects),
                              takeover=config.takeover, operations_below=frozenset(config.operations_below))  # fmt: skip
        self.up = link.upward(STATE, config.state_period_s)
        self.navigators: set[str] = set()  # the navigation layers' tokens seen up
        link.receive(COMMANDS, self.on_command)
        link.receive(CHANGES, self.on_world)
        link.receive(POSES, self.on_pose)
        link.watch(NAVIGATION, self.on_navigation)
        link.receive(OPERATION_RESULTS, self.on_operation)

    # -- from above -------------------------------------------------------------
    def on_command(self, cmd: SubtaskCommand, sample: zenoh.Sample) -> None:
        now = self.link.now()
        if isinstance(cmd, StartSubtask):
            problems = self.robot.start(cmd, now)
            if problems:
                self.link.rt.reject(f"start {cmd.subtask.id}", "; ".join(problems))
            else:
                log.info("start %s (%s at %s)", cmd.subtask.id, cmd.subtask.type, cmd.subtask.start_location)
        elif isinstance(cmd, InterruptSubtask):
            if self.robot.interrupt(cmd, now):
                log.info("interrupted %s at %s: %s", cmd.subtask_id, self.robot.location, cmd.reason)
            else:
                log.warning("interrupt of %s ignored: it is not running", cmd.subtask_id)
        self._report(now, changed=True)

    def on_world(self, change: WorldChange, sample: zenoh.Sample) -> None:
        errors = world_errors(change, self.robot.building)
        if errors:  # the robot's state stays as it was
            detail = "; ".join(f"{e.where}: {e.detail}" for e in errors)
            self.link.rt.reject(f"a world change on {sample.key_expr}", detail)
            return
        log.info("world: %s", change)
        now = self.link.now()
        self.robot.apply(change, now)
        self._report(now, changed=True)

    # -- from below -------------------------------------------------------------
    def on_pose(self, pose: Pose, sample: zenoh.Sample) -> None:
        now = self.link.now()
        self._report(now, changed=self.robot.on_pose(pose, now))

    def on_operation(self, result: OperationResult, sample: zenoh.Sample) -> None:
        now = self.link.now()
        self._report(now, changed=self.robot.on_operation(result, now))

    def on_navigation(self, present: bool, key: str) -> None:
        # below_alive may be a wildcard: moves go down while any such token is up
        (self.navigators.add if present else self.navigators.discard)(key)
        now = self.link.now()
        gone = "the robot simulates its moves again" if self.robot.takeover else "moves fail until one is back"
        log.info("navigation layer %s (%s): %s", "up" if present else "gone", key,
                 "moves go to it from the next location on" if present else gone)  # fmt: skip
        self._report(now, changed=self.robot.set_navigation(bool(self.navigators), now))

    # -- time and output --------------------------------------------------------
    def tick(self, now: float) -> None:
        finished_before = self.robot.finished
        changed = self.robot.advance(now)
        if self.robot.finished is not finished_before and self.robot.finished is not None:
            f = self.robot.finished
            log.info("%s %s at %s", f.subtask_id, f.outcome, self.robot.location)
        self._report(now, changed)

    def _report(self, now: float, changed: bool) -> None:
        for cmd in self.robot.take_outbox():
            if isinstance(cmd, NavGoal):
                log.info("move %s: %s -> %s, handed to the navigation layer", cmd.goal_id, cmd.start, cmd.to)
            elif isinstance(cmd, NavStop):
                log.info("move %s: stop", cmd.goal_id)
            elif isinstance(cmd, StartOperation):
                log.info("operation %s: %s of %s, handed to the layer below", cmd.op_id, cmd.operation, cmd.subtask_id)
            else:
                log.info("operation %s: stop", cmd.op_id)
            if isinstance(cmd, NavCommand):
                self.link.publish(MOVES, cmd)
            else:
                self.link.publish(OPERATIONS, cmd)
        self.up.offer(self.robot.state(now), changed)


def main(argv: list[str] | None = None) -> int:
    return run_layer(argv, SubtaskPeer, "subtask")


if __name__ == "__main__":
    sys.exit(main())
