"""A scenario played through the pure cores (user, task, scheduler, robot),
one mission second a step, without Zenoh: the fast check of a scenario's
numbers.  The integration tests play the same files on real peers."""

from __future__ import annotations

from dataclasses import dataclass, field

from opportune.components.domain.building import find_map
from opportune.components.domain.catalog import find_catalog
from opportune.components.scheduler import solve_request
from opportune.components.subtask.robot import SimRobot
from opportune.components.task.core import TaskLayer
from opportune.components.user.core import UserLayer
from opportune.components.world.scenario import Cancellation, Change, Submission, find_scenario
from opportune.schemas.commands import StartSubtask
from opportune.schemas.decisions import Decision
from opportune.schemas.events import Event
from opportune.schemas.solve import SolveOptions
from opportune.schemas.status import TaskStatus


@dataclass
class Played:
    statuses: list[TaskStatus] = field(default_factory=list)
    decisions: list[Decision] = field(default_factory=list)
    events: list[Event] = field(default_factory=list)
    names: dict[str, str] = field(default_factory=dict)  # scenario name -> task id
    orders: list[list[str]] = field(default_factory=list)  # each new order of the schedule
    task: TaskLayer | None = None

    def last(self, name: str) -> TaskStatus:
        tid = self.names[name]
        return [s for s in self.statuses if s.task_id == tid][-1]


def play(scenario: str, until_s: int = 4000) -> Played:
    office = find_map("office")
    user = UserLayer(find_catalog(), office)
    task = TaskLayer(office, "r", SolveOptions(time_limit_s=2.0, gap=0.05))
    robot = SimRobot(office, "r", "Home")
    events = list(find_scenario(scenario).events)
    out = Played(task=task)
    task.on_state(robot.state(0), 0)
    for now in range(until_s):
        while events and events[0].at_s <= now:
            e = events.pop(0)
            if isinstance(e, Submission):
                tid, made = user.new_task(e.request, now)
                if isinstance(made, list):  # rejected by the user layer (the demo's Zed)
                    out.statuses += user.rejected(tid, made, now)
                    continue
                out.names[e.name] = tid
                task.add(made, now)
                out.statuses += user.accepted(tid, now)
            elif isinstance(e, Cancellation):
                task.cancel(out.names[e.name], e.reason, now)
            elif isinstance(e, Change):
                robot.apply(e.change, now)
        step = task.step(now)
        commands, changed = list(step.commands), step.pool_changed
        out.decisions += step.decisions
        out.events += step.events
        while step.solve is not None:
            task.on_solve_reply(solve_request(step.solve), now)
            step = task.step(now)
            commands += step.commands
            changed |= step.pool_changed
            out.decisions += step.decisions
            out.events += step.events
        for cmd in commands:
            if isinstance(cmd, StartSubtask):
                assert robot.start(cmd, now) == []
            else:
                robot.interrupt(cmd, now)
        if changed:
            out.statuses += user.on_pool(task.pool(now))
            order = [e.subtask_id for e in task.schedule.entries]
            if order and (not out.orders or order != out.orders[-1][-len(order) :]):
                out.orders.append(order)
        robot.advance(now + 1)
        task.on_state(robot.state(now + 1), now + 1)
        if not events and all(h.state in ("done", "cancelled") for h in task.tasks.values()):
            break
    out.statuses += user.on_pool(task.pool(now))
    return out
