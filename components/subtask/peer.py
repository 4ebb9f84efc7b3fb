"""The simulated robot as a Zenoh peer.

Subscribes to ``data/command`` (StartSubtask, InterruptSubtask) and
``data/world`` (a scenario's world changes); publishes the generalized
:class:`RobotState` on ``data/state`` at a steady rate (``state_period_s`` of
real time, so late joiners see it soon) and at once on every change.
"""

from __future__ import annotations

import logging
import sys
import time
from typing import Annotated, Any

import msgspec

from opportune.components.domain.building import find_map
from opportune.components.runtime.config import PeerConfig
from opportune.components.runtime.peer import Runtime, serve
from opportune.schemas.codec import DecodeError, decode
from opportune.schemas.commands import InterruptSubtask, StartSubtask, SubtaskCommand
from opportune.schemas.common import Name
from opportune.schemas.world import WorldChange

from .robot import SimRobot
from .world import world_errors

log = logging.getLogger("opportune.subtask")


class SubtaskConfig(PeerConfig, kw_only=True, forbid_unknown_fields=True):
    map: str = "office"
    start: Name = "Home"  # where the robot is at mission time 0
    held_objects: list[Name] = []
    state_period_s: Annotated[float, msgspec.Meta(gt=0, le=60)] = 0.5


class SubtaskPeer:
    def __init__(self, rt: Runtime, config: SubtaskConfig) -> None:
        self.rt = rt
        self.config = config
        building = find_map(config.map)
        if config.start not in {loc.name for loc in building.locations}:
            raise ValueError(f"start location {config.start!r} is not in map {building.name}")
        self.robot = SimRobot(building, config.robot, config.start, held=list(config.held_objects))
        self.next_periodic = 0.0
        self.subs = [
            rt.session.declare_subscriber(rt.keys.subtask_command(), rt.enqueue("command")),
            rt.session.declare_subscriber(rt.keys.world(), rt.enqueue("world")),
        ]

    def handle(self, kind: str, sample: Any) -> None:
        now = self.rt.clock.now() if self.rt.clock else 0.0
        payload = sample.payload.to_bytes()
        try:
            if kind == "command":
                self._command(decode(payload, SubtaskCommand), now)
            else:
                change = decode(payload, WorldChange)
                errors = world_errors(change, self.robot.building)
                if errors:  # the robot's state stays as it was
                    self.rt.reject(
                        f"a {kind} on {sample.key_expr}", "; ".join(f"{e.where}: {e.detail}" for e in errors)
                    )
                    return
                log.info("world: %s", change)
                self.robot.apply(change, now)
        except DecodeError as exc:
            self.rt.reject(f"a bad {kind} on {sample.key_expr}", exc)
            return
        self._publish(now, force=True)

    def _command(self, cmd: SubtaskCommand, now: float) -> None:
        if isinstance(cmd, StartSubtask):
            problems = self.robot.start(cmd, now)
            if problems:
                self.rt.reject(f"start {cmd.subtask.id}", "; ".join(problems))
            else:
                log.info("start %s (%s at %s)", cmd.subtask.id, cmd.subtask.type, cmd.subtask.start_location)
        elif isinstance(cmd, InterruptSubtask):
            if self.robot.interrupt(cmd, now):
                log.info("interrupted %s at %s: %s", cmd.subtask_id, self.robot.location, cmd.reason)
            else:
                log.warning("interrupt of %s ignored: it is not running", cmd.subtask_id)

    def tick(self) -> None:
        if self.rt.clock is None:
            return
        now = self.rt.clock.now()
        finished_before = self.robot.finished
        changed = self.robot.advance(now)
        if self.robot.finished is not finished_before and self.robot.finished is not None:
            f = self.robot.finished
            log.info("%s %s at %s", f.subtask_id, f.outcome, self.robot.location)
        self._publish(now, force=changed)

    def _publish(self, now: float, force: bool) -> None:
        wall = time.monotonic()
        if not force and wall < self.next_periodic:
            return
        self.next_periodic = wall + self.config.state_period_s
        self.rt.put(self.rt.keys.state(), self.robot.state(now), "opportune.RobotState")


def build(rt: Runtime, config: SubtaskConfig) -> SubtaskPeer:
    try:
        return SubtaskPeer(rt, config)
    except ValueError as exc:
        from opportune.components.errors import InputError
        from opportune.schemas.common import Error

        raise InputError(Error(code="invalid_config", detail=str(exc), where="subtask.start")) from None


def main(argv: list[str] | None = None) -> int:
    return serve(argv, SubtaskConfig, "subtask", build)


if __name__ == "__main__":
    sys.exit(main())
