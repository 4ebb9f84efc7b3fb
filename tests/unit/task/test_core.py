"""The task core's phases (components/task/core.py, held.py): idle, solving,
repairing, each holding only its own state, left only by its transitions."""

from __future__ import annotations

import msgspec

from opportune.components.domain.catalog import find_catalog
from opportune.components.scheduler import solve_request
from opportune.components.subtask.robot import SimRobot
from opportune.components.task.core import TaskLayer
from opportune.components.task.held import Idle, Repairing, Solving
from opportune.components.task.monitor import TIMEOUT_GRACE_S
from opportune.components.user.core import Faults, UserLayer
from opportune.schemas.commands import StartSubtask
from opportune.schemas.common import Error
from opportune.schemas.solve import SolveOptions
from opportune.schemas.task import TaskRequest

OPTIONS = SolveOptions(time_limit_s=5.0)
COFFEE = TaskRequest(type="DeliverDrink", owner="Alice", latest_end_s=900, priority=10, params={"person": "Alice"})
# a second coffee for the same window cannot also be hot in time: no plan holds both
BOBS = TaskRequest(type="DeliverDrink", owner="Bob", latest_end_s=900, priority=10, params={"person": "Bob"})


class Robot:
    """The task core with the user layer's checks and a simulated robot, driven by hand."""

    def __init__(self, office) -> None:
        self.user = UserLayer(find_catalog(), office)
        self.layer = TaskLayer(office, "r", OPTIONS)
        self.robot = SimRobot(office, "r", "Home")
        self.layer.on_state(self.robot.state(0), 0)

    def add(self, request: TaskRequest, now: int) -> str:
        task_id, task = self.user.new_task(request, now)
        assert not isinstance(task, Faults)
        self.layer.add(task, now)
        return task_id

    def settle(self, now: int) -> None:
        """Every solve answered at once, the commands carried out."""
        out = self.layer.step(now)
        while out.solve is not None:
            self.layer.on_solve_reply(solve_request(out.solve), now)
            commands = out.commands
            out = self.layer.step(now)
            out.commands = commands + out.commands
        for cmd in out.commands:
            if isinstance(cmd, StartSubtask):
                assert self.robot.start(cmd, now) == []


def test_a_reschedule_in_flight_is_the_solving_phase_and_its_reply_leaves_it_idle(office):
    r = Robot(office)
    assert isinstance(r.layer.pool.phase, Idle) and r.layer.pool.phase.waiting.due  # the first state
    assert r.layer.step(0).solve is None and not r.layer.pool.phase.waiting.due  # nothing to schedule
    r.add(COFFEE, 0)
    assert isinstance(r.layer.pool.phase, Idle) and r.layer.pool.phase.waiting.due  # a solve is due
    out = r.layer.step(0)
    phase = r.layer.pool.phase
    assert out.solve is not None and isinstance(phase, Solving)
    assert phase.request_id == out.solve.request_id and not phase.waiting.due
    assert r.layer.step(0).solve is None  # one solve at a time
    r.layer.on_solve_reply(solve_request(out.solve), 0)
    assert isinstance(r.layer.pool.phase, Idle) and r.layer.pool.kept.schedule.entries


def test_events_that_arrive_while_solving_wait_for_the_next_solve(office):
    r = Robot(office)
    r.add(COFFEE, 0)
    r.settle(0)  # the coffee's first subtask runs
    running = r.layer.pool.kept.running
    assert running is not None
    r.add(TaskRequest(type="GoTo", owner="Ann", latest_end_s=5000, priority=1, params={"room": "Lab"}), 1)
    out = r.layer.step(1)
    assert out.solve is not None and isinstance(r.layer.pool.phase, Solving)
    # while that solve is out, the running subtask goes past its expected end
    late = running.expected_end_s + TIMEOUT_GRACE_S + 60
    r.layer.on_state(msgspec.structs.replace(r.robot.state(1), t_s=late), late)
    solving = r.layer.pool.phase
    assert isinstance(solving, Solving) and solving.causes == []
    assert [e.parameter for e in solving.waiting.causes] == ["timeout"] and solving.waiting.due
    r.layer.on_solve_reply(solve_request(out.solve), late)
    idle = r.layer.pool.phase
    assert isinstance(idle, Idle) and [e.parameter for e in idle.waiting.causes] == ["timeout"]
    out = r.layer.step(late)
    again = r.layer.pool.phase
    assert out.solve is not None and isinstance(again, Solving)
    assert [e.parameter for e in again.causes] == ["timeout"] and again.waiting.causes == []


def test_no_plan_starts_a_repair_whose_trials_are_in_flight_one_at_a_time_until_it_settles(office):
    r = Robot(office)
    r.add(COFFEE, 0)
    r.settle(0)
    bobs = r.add(BOBS, 1)
    out = r.layer.step(1)
    assert out.solve is not None
    r.layer.on_solve_reply(solve_request(out.solve), 1)  # no plan holds both coffees
    repairing = r.layer.pool.phase
    assert isinstance(repairing, Repairing)
    trial_out = r.layer.step(1)  # the first trial was asked for by the reply's transition
    assert trial_out.solve is not None and trial_out.solve.request_id == repairing.request_id
    assert repairing.search.tried == []  # nothing answered yet
    trials = 0
    while isinstance(r.layer.pool.phase, Repairing):
        phase = r.layer.pool.phase
        assert trial_out.solve is not None and trial_out.solve.request_id == phase.request_id
        r.layer.on_solve_reply(solve_request(trial_out.solve), 1)
        trials += 1
        if isinstance(r.layer.pool.phase, Repairing):
            assert r.layer.pool.phase.trial != phase.trial  # the next trial, its reply recorded
            assert phase.trial in r.layer.pool.phase.replies
            trial_out = r.layer.step(1)
    assert trials >= 1 and isinstance(r.layer.pool.phase, Idle)  # settled: its plan taken
    assert r.layer.pool.kept.tasks[bobs].state == "cancelled" and r.layer.pool.kept.tasks[bobs].reason


def test_a_repair_that_gets_no_reply_is_abandoned_and_its_events_wait_again(office):
    r = Robot(office)
    r.add(COFFEE, 0)
    r.settle(0)
    running = r.layer.pool.kept.running
    assert running is not None
    late = running.expected_end_s + TIMEOUT_GRACE_S + 60
    r.add(BOBS, 1)
    r.layer.on_state(msgspec.structs.replace(r.robot.state(1), t_s=late), late)  # a timeout too
    out = r.layer.step(late)
    assert out.solve is not None
    r.layer.on_solve_reply(solve_request(out.solve), late)
    repairing = r.layer.pool.phase
    assert isinstance(repairing, Repairing) and [e.parameter for e in repairing.causes] == ["timeout"]
    r.layer.on_solve_failed(Error(code="no_answer", detail="the scheduler did not answer", where="srv/solve"))
    idle = r.layer.pool.phase
    assert isinstance(idle, Idle) and idle.waiting.due
    assert [e.parameter for e in idle.waiting.causes] == ["timeout"]  # they still want their reschedule
    out = r.layer.step(late)
    assert any(n.startswith("repair abandoned (no reply)") for n in out.notes)
    assert out.solve is not None and isinstance(r.layer.pool.phase, Solving)  # asked again
    assert [e.parameter for e in r.layer.pool.phase.causes] == ["timeout"]
