"""The pure cores (user, task, scheduler, robot) wired as the peers wire them,
without Zenoh: ``World`` steps them one mission second at a time, ``play`` a
scenario file through them (the mission bench's player, components/bench/play.py)."""

from __future__ import annotations

from opportune.components.bench.play import Played
from opportune.components.bench.play import play as play_mission
from opportune.components.domain.catalog import find_catalog
from opportune.components.scheduler import solve_request
from opportune.components.subtask.robot import SimRobot
from opportune.components.task.core import TaskLayer
from opportune.components.user.core import Faults, UserLayer
from opportune.components.world.scenario import find_scenario
from opportune.schemas.commands import StartSubtask
from opportune.schemas.map import Map
from opportune.schemas.pool import PooledTask
from opportune.schemas.requests import Accepted, Rejected
from opportune.schemas.schedule import ScheduledSubtask
from opportune.schemas.solve import SolveOptions
from opportune.schemas.task import Subtask, TaskRequest

__all__ = ["COFFEE", "NOTE", "OPTIONS", "Played", "World", "executed", "orders", "play", "task_layer"]

OPTIONS = SolveOptions(time_limit_s=5.0)
COFFEE = TaskRequest(
    type="DeliverDrink", owner="Alice", latest_end_s=900, priority=10, params={"person": "Alice"}
)
NOTE = TaskRequest(
    type="DeliverMessage", owner="Carol", latest_end_s=2400, priority=2, params={"person": "Bob"}
)


def play(scenario: str, until_s: int = 4000) -> Played:
    return play_mission(find_scenario(scenario), SolveOptions(time_limit_s=2.0, gap=0.05), horizon_s=until_s)


def task_layer(p: Played) -> TaskLayer:
    """The task layer the scenario was played through."""
    assert p.task is not None, f"{p.scenario}: no task layer was played"
    return p.task


def executed(p: Played) -> list[ScheduledSubtask]:
    """The subtasks the played task layer ran, in order (the pool's executed trace)."""
    return task_layer(p).pool.kept.executed


def orders(p: Played) -> list[list[str]]:
    """Each new order of the schedule (the same order less what started is no new one)."""
    out: list[list[str]] = []
    for _, entries in p.schedules:
        order = [e.subtask_id for e in entries]
        if order and (not out or order != out[-1][-len(order) :]):
            out.append(order)
    return out


class World:
    """The three cores wired as the peers wire them, one mission second a step."""

    def __init__(self, office: Map) -> None:
        self.map = office
        self.user = UserLayer(find_catalog(), office)
        self.task = TaskLayer(office, "r", OPTIONS)
        self.robot = SimRobot(office, "r", "Home")
        self.now = 0
        self.commands: list = []
        self.statuses: list = []
        self.task.on_state(self.robot.state(0), 0)

    def submit(self, request: TaskRequest) -> Accepted | Rejected:
        task_id, task = self.user.new_task(request, self.now)
        if isinstance(task, Faults):
            return Rejected(errors=list(task))
        answer = self.task.add(task, self.now)
        if isinstance(answer, Accepted):
            self.statuses += self.user.accepted(task_id, self.now)
        return answer

    def run(self, until_s: int) -> None:
        while self.now < until_s:
            out = self.task.step(self.now)
            while out.solve is not None:  # the scheduler answers "at once" in mission time
                self.task.on_solve_reply(solve_request(out.solve), self.now)
                out2 = self.task.step(self.now)
                out.commands += out2.commands
                out.pool_changed |= out2.pool_changed
                out.decisions += out2.decisions
                out.solve = out2.solve  # a repair asks again at once, trial after trial
            for cmd in out.commands:
                self.commands.append(cmd)
                if isinstance(cmd, StartSubtask):
                    assert self.robot.start(cmd, self.now) == []
                else:
                    self.robot.interrupt(cmd, self.now)
            if out.pool_changed:
                self.statuses += self.user.on_pool(self.task.task_pool(self.now))
            self.now += 1
            self.robot.advance(self.now)
            self.task.on_state(self.robot.state(self.now), self.now)

    def pooled(self, task_id: str) -> PooledTask:
        return next(p for p in self.task.task_pool(self.now).tasks if p.task.id == task_id)

    def all_subtasks(self) -> list[Subtask]:
        return [s for h in self.task.pool.kept.tasks.values() for s in h.task.subtasks]
