"""The task layer's core (components/task/core.py) on the pure cores (tests/unit/cores.py), no Zenoh: tasks
solved, dispatched and done; one solve in flight; quotes that change nothing; the scheduler and the
subtask layer gone and back; a full pool; the core composed, not mixed."""

from __future__ import annotations

import ast
import copy
import sqlite3
from pathlib import Path

import msgspec

from opportune.components.domain.catalog import find_catalog
from opportune.components.fleet.core import Fleet, price
from opportune.components.scheduler import solve_request
from opportune.components.subtask.robot import SimRobot
from opportune.components.task import core
from opportune.components.task.core import TaskLayer
from opportune.components.task.held import Idle, Repairing, Solving
from opportune.components.task.journal import Journal
from opportune.components.task.monitor import TIMEOUT_GRACE_S
from opportune.components.task.pool import Pool
from opportune.components.user.core import Faults, UserLayer
from opportune.components.verify.validator import validate, validate_reply
from opportune.schemas.commands import InterruptSubtask, StartSubtask
from opportune.schemas.common import Error
from opportune.schemas.events import Failure
from opportune.schemas.requests import Accepted, Quote, Rejected
from opportune.schemas.solve import NoSolutionInTime, SolveOptions
from opportune.schemas.state import RobotState
from opportune.schemas.task import Task, TaskRequest
from tests.conftest import scheduled
from tests.unit.cores import COFFEE, NOTE, OPTIONS, World

# -- price and rank ---------------------------------------------------------------
TASK = Path(core.__file__).parent


EPOCH = 1_800_000_000.5


def _journal(tmp_path, epoch=EPOCH) -> Journal:
    return Journal(tmp_path / "task.sqlite", epoch)


def _answer(world: World, out) -> None:
    """The scheduler answers a solve the test took from ``step`` (as the peer's worker would)."""
    if out.solve is not None:
        world.task.on_solve_reply(solve_request(out.solve), world.now)


# -- the task layer's quote ----------------------------------------------------------
def test_a_quote_prices_the_task_and_changes_nothing(office):
    w = World(office)
    w.submit(COFFEE)
    w.run(120)  # the coffee is being made: a running subtask, a schedule, solves done
    assert w.task.pool.kept.running is not None and w.task.pool.kept.schedule.entries
    before = copy.deepcopy(vars(w.task.pool))  # the core's whole state
    fleet = Fleet(["r"], find_catalog(), office)
    _, note = fleet.new_task(NOTE, w.now)
    assert isinstance(note, Task), note
    quote = w.task.quote(note, w.now)
    assert isinstance(quote, Quote)
    assert vars(w.task.pool) == before
    without, with_task = quote.without, quote.with_task
    assert {s.id for s in with_task.subtasks} - {s.id for s in without.subtasks} == {
        s.id for s in note.subtasks
    }
    assert without.state.running is not None and without.state.running == with_task.state.running
    replies = [scheduled(solve_request(r)) for r in (without, with_task)]
    for request, reply in zip((without, with_task), replies, strict=True):
        assert validate_reply(request.subtasks, office, request.state, request.now_s, reply,
                              completed=request.completed) == []  # fmt: skip
    priced = price("r", replies[0], replies[1])
    assert priced.cost is not None and priced.cost > 0
    assert priced.cost == replies[1].objective - replies[0].objective


def test_a_quote_changes_nothing_even_when_the_running_subtask_is_late(office):
    """A solve sent now would expect the late subtask to end later (and count itself):
    a quote computes the same requests and keeps neither."""
    w = World(office)
    w.submit(COFFEE)
    w.run(120)
    running = w.task.pool.kept.running
    assert running is not None
    late = running.expected_end_s + TIMEOUT_GRACE_S + 120
    # the robot still at it, well past its expected end: a timeout waits for its reschedule
    w.task.on_state(msgspec.structs.replace(w.robot.state(w.now), t_s=late), late)
    assert [e.parameter for e in w.task.pool.phase.waiting.causes] == ["timeout"]
    before = copy.deepcopy(vars(w.task.pool))
    _, note = Fleet(["r"], find_catalog(), office).new_task(NOTE, late)
    assert isinstance(note, Task), note
    quote = w.task.quote(note, late)
    assert isinstance(quote, Quote)
    assert vars(w.task.pool) == before
    # both solves see the running subtask as a sent one would: ending later than planned
    assert quote.without.state.running == quote.with_task.state.running
    assert quote.without.state.running is not None
    assert quote.without.state.running.expected_end_s > running.expected_end_s


def test_a_quote_of_a_task_the_pool_cannot_take_is_rejected(office):
    w = World(office)
    fleet = Fleet(["r"], find_catalog(), office)
    _, coffee = fleet.new_task(COFFEE, 0)
    assert isinstance(coffee, Task), coffee
    w.task.add(coffee, 0)
    again = w.task.quote(coffee, 0)  # the same ids again
    assert isinstance(again, Rejected) and again.errors[0].code == "duplicate_task"
    assert len(w.task.pool.kept.tasks) == 1  # the pool's own copy stays
    fresh = TaskLayer(office, "r", OPTIONS)  # no robot state yet: nothing to price against
    assert isinstance(fresh.quote(coffee, 0), Rejected)


def test_the_hot_coffee_is_made_delivered_and_valid(world, office):
    assert isinstance(world.submit(COFFEE), Accepted)
    world.run(1000)
    coffee = world.pooled("t1-DeliverDrink")
    assert coffee.state == "done" and coffee.expected_end_s <= 900
    executed = world.task.pool.kept.executed
    assert [e.subtask_id for e in executed] == ["t1-DeliverDrink.make", "t1-DeliverDrink.deliver"]
    start = RobotState(location="Home")
    assert validate(world.all_subtasks(), office, start, 0, executed) == []
    states = [s.state for s in world.statuses if s.task_id == "t1-DeliverDrink"]
    assert list(dict.fromkeys(states)) == ["accepted", "scheduled", "running", "done"]
    assert world.robot.held == []  # the coffee was handed over


def test_tasks_arriving_later_are_all_done_in_a_valid_order(world, office):
    world.submit(COFFEE)
    world.run(120)
    world.submit(NOTE)
    world.submit(TaskRequest(type="Transport", owner="Dave", latest_end_s=3600, params={"object": "Mail", "from": "MailRoom", "to": "Office201"}))  # fmt: skip
    world.run(3700)
    assert {p.state for p in world.task.task_pool(world.now).tasks} == {"done"}
    assert len(world.task.pool.kept.executed) == 5
    assert validate(world.all_subtasks(), office, RobotState(location="Home"), 0, world.task.pool.kept.executed) == []


def test_cancelling_the_running_task_interrupts_the_robot(world):
    world.submit(COFFEE)
    world.submit(NOTE)
    world.run(60)
    running = world.task.pool.kept.running
    assert running is not None and running.subtask.task_id == "t1-DeliverDrink"
    assert isinstance(world.task.cancel("t1-DeliverDrink", "Alice left", world.now), Accepted)
    world.run(61)
    # the interrupt goes down first; the next subtask may follow in the same step
    stop = next(k for k, c in enumerate(world.commands) if isinstance(c, InterruptSubtask))
    assert world.commands[stop].subtask_id == running.subtask.id
    assert all(isinstance(c, StartSubtask) and c.subtask.task_id != "t1-DeliverDrink"
               for c in world.commands[stop + 1 :])  # fmt: skip
    assert world.robot.finished.outcome == "interrupted"
    assert all(e.task_id != "t1-DeliverDrink" for e in world.task.pool.kept.schedule.entries)
    assert world.pooled("t1-DeliverDrink").reason == "Alice left"
    world.run(2000)
    assert world.pooled("t2-DeliverMessage").state == "done"


def test_a_duplicate_task_id_is_refused(world, office):
    task = Task(id="x", request=COFFEE, subtasks=find_catalog().decompose(COFFEE, "x", office))
    assert isinstance(world.task.add(task, 0), Accepted)
    other = Task(id="x", request=NOTE, subtasks=find_catalog().decompose(NOTE, "x", office))
    assert world.task.add(other, 0).errors[0].code == "duplicate_task"
    # the same task again is the same hand-off retried (its answer was lost): its first answer
    assert world.task.add(task, 0) == Accepted(task_id="x")
    assert list(world.task.pool.kept.tasks) == ["x"]


def test_one_solve_in_flight_and_one_more_after_changes(world, office):
    t = world.task
    _, coffee = world.user.new_task(COFFEE, 0)
    t.add(coffee, 0)
    first = t.step(0).solve
    assert first is not None
    _, note = world.user.new_task(NOTE, 0)
    t.add(note, 0)
    assert t.step(0).solve is None  # coalesced: the first is still in flight
    t.on_solve_reply(solve_request(first), 0)
    second = t.step(0)
    assert second.solve is not None and {s.task_id for s in second.solve.subtasks} == {coffee.id, note.id}
    assert t.step(0).solve is None  # nothing changed since


def test_a_stale_reply_is_ignored(world):
    world.submit(COFFEE)
    out = world.task.step(0)
    reply = solve_request(out.solve)
    world.task.on_solve_reply(msgspec.structs.replace(reply, request_id="old"), 0)
    phase = world.task.pool.phase
    assert isinstance(phase, Solving) and phase.request_id == out.solve.request_id
    assert world.task.pool.kept.schedule.entries == []


def test_an_infeasible_newcomer_is_cancelled_with_a_reason(world):
    world.submit(COFFEE)
    world.run(5)
    # a second coffee for the same window cannot also be hot in time
    world.submit(
        TaskRequest(type="DeliverDrink", owner="Bob", latest_end_s=900, priority=10, params={"person": "Bob"})
    )
    world.run(1000)
    bob = world.pooled("t2-DeliverDrink")
    assert bob.state == "cancelled" and bob.reason
    assert world.pooled("t1-DeliverDrink").state == "done"


def test_a_failed_solve_keeps_the_schedule_and_asks_again(world):
    from opportune.schemas.common import Error

    world.submit(COFFEE)
    first = world.task.step(0).solve
    world.task.on_solve_failed(Error(code="unavailable", detail="no scheduler"))
    again = world.task.step(0).solve
    assert first is not None and again is not None and again.request_id != first.request_id


def test_a_lost_start_command_is_sent_again(world):
    world.submit(COFFEE)
    out = world.task.step(0)
    world.task.on_solve_reply(solve_request(out.solve), 0)
    start = world.task.step(0).commands
    assert isinstance(start[0], StartSubtask)  # ... and the robot never gets it
    for t in range(1, 6):
        world.task.on_state(world.robot.state(t), t)
    again = world.task.step(6).commands
    assert again and isinstance(again[0], StartSubtask) and again[0].subtask.id == start[0].subtask.id
    assert world.robot.start(again[0], 6) == [] and world.robot.start(again[0], 7) == []  # idempotent


def test_the_task_layer_refuses_a_malformed_task_and_keeps_its_pool():
    from opportune.components.domain.building import find_map
    from opportune.schemas.requests import Rejected
    from opportune.schemas.task import Subtask, Task, TaskRequest

    layer = TaskLayer(find_map("office"), "robot", SolveOptions())
    bad = Subtask(id="x.a", task_id="y", type="Visit", owner="o", start_location="Atlantis", end_location="Lab",
                  earliest_start_s=0, latest_end_s=600, priority=1, operation_s=60, depends_on="x.a")  # fmt: skip
    task = Task(id="x", request=TaskRequest(type="GoTo", owner="o", latest_end_s=600), subtasks=[bad])
    reply = layer.add(task, 0)
    assert isinstance(reply, Rejected)
    assert {e.code for e in reply.errors} >= {"mismatch", "unknown_location", "dependency_cycle"}
    assert layer.pool.kept.tasks == {}


def test_the_task_layer_inherits_nothing():
    assert TaskLayer.__mro__ == (TaskLayer, object)
    assert Pool.__mro__ == (Pool, object)


def test_no_class_of_the_task_layer_derives_from_another_of_its_modules_but_the_policy():
    """A base from a sibling module is the repair policy (a policy to vary: the
    weighed one, and the look-ahead one that builds on it), never a part of the core's
    state or behaviour."""
    found = []
    for path in sorted(TASK.glob("*.py")):
        tree = ast.parse(path.read_text())
        siblings = {
            alias.asname or alias.name: node.module
            for node in ast.walk(tree)
            if isinstance(node, ast.ImportFrom) and node.level == 1
            for alias in node.names
        }
        for node in ast.walk(tree):
            if isinstance(node, ast.ClassDef):
                found += [(path.name, node.name, base.id) for base in node.bases
                          if isinstance(base, ast.Name) and base.id in siblings]  # fmt: skip
    assert found == [("lookahead.py", "LookaheadRepair", "WeighedRepair"), ("weighed.py", "WeighedRepair", "Repair")]


def test_no_solve_is_sent_while_the_scheduler_is_gone_and_one_when_it_is_back(office):
    world = World(office)
    world.task.on_scheduler(False, 0)
    world.submit(COFFEE)
    out = world.task.step(0)
    assert out.solve is None
    assert [d.action for d in out.decisions] == ["keep"]
    assert "scheduler is gone" in out.decisions[0].reason
    world.task.on_scheduler(True, 5)
    assert world.task.step(5).solve is not None


def test_the_schedule_in_force_is_followed_while_the_scheduler_is_gone(office):
    world = World(office)
    world.submit(COFFEE)
    world.run(5)  # scheduled
    world.task.on_scheduler(False, world.now)
    world.submit(NOTE)  # accepted, waits for a scheduler
    world.run(1000)
    pool = {p.task.id: p.state for p in world.task.task_pool(world.now).tasks}
    assert pool == {"t1-DeliverDrink": "done", "t2-DeliverMessage": "accepted"}


def test_the_subtask_layer_gone_fails_the_running_subtask_which_is_done_again(office):
    world = World(office)
    world.submit(COFFEE)
    world.run(30)
    running = world.task.pool.kept.running
    assert running is not None
    world.task.on_robot(False, world.now)
    out = world.task.step(world.now)
    assert [type(e) for e in out.events] == [Failure]
    assert out.events[0].parameter == "subtask_layer" and out.events[0].task_id == running.subtask.task_id
    assert [(d.action, d.subtask_id) for d in out.decisions] == [("redo", running.subtask.id)]
    assert not [c for c in out.commands if isinstance(c, StartSubtask)]
    _answer(world, out)
    # a new robot (restarted: it knows nothing of the old command) comes back at Home

    world.robot = SimRobot(office, "r", "Home")
    world.task.on_robot(True, world.now)
    world.task.on_state(world.robot.state(world.now), world.now)
    world.run(world.now + 1200)
    coffee = world.pooled("t1-DeliverDrink")
    assert coffee.state == "done"
    executed = [e.subtask_id for e in world.task.pool.kept.executed]
    assert executed.count(running.subtask.id) == 1  # done once, after the robot was back


def test_a_robot_out_of_reach_that_still_runs_its_subtask_is_taken_as_it_is(office):
    world = World(office)
    world.submit(COFFEE)
    world.run(30)
    running = world.task.pool.kept.running
    assert running is not None
    world.task.on_robot(False, world.now)  # a link cut: the robot goes on by itself
    _answer(world, world.task.step(world.now))
    for _ in range(20):
        world.now += 1
        world.robot.advance(world.now)
    world.task.on_robot(True, world.now)
    world.task.on_state(world.robot.state(world.now), world.now)
    assert world.task.pool.kept.running is not None and world.task.pool.kept.running.subtask.id == running.subtask.id
    world.run(world.now + 1200)
    assert world.pooled("t1-DeliverDrink").state == "done"
    assert [e.subtask_id for e in world.task.pool.kept.executed].count(running.subtask.id) == 1


def test_no_schedule_within_the_time_limit_keeps_the_schedule_in_force(office):
    world = World(office)
    world.submit(COFFEE)
    world.run(5)
    before = world.task.pool.kept.schedule
    world.submit(NOTE)
    out = world.task.step(world.now)
    assert out.solve is not None
    timed_out = NoSolutionInTime(request_id=out.solve.request_id, now_s=world.now)
    world.task.on_solve_reply(timed_out, world.now)
    out = world.task.step(world.now)
    assert isinstance(world.task.pool.phase, Idle)  # no repair: nothing cancelled for want of time
    assert [d.action for d in out.decisions] == ["keep"]
    assert world.task.pool.kept.schedule.entries == before.entries
    note = world.pooled("t2-DeliverMessage")
    assert note.state == "accepted" and "time limit" in note.reason
    # the next change asks again, and then it is scheduled
    world.task.on_state(msgspec.structs.replace(world.robot.state(world.now), vip_present=True), world.now)
    out = world.task.step(world.now)
    assert out.solve is not None
    world.task.on_solve_reply(solve_request(out.solve), world.now)
    assert world.pooled("t2-DeliverMessage").state == "scheduled"


def test_a_full_pool_rejects_a_request_at_once_and_says_why(office):
    world = World(office)
    world.task = TaskLayer(office, "r", OPTIONS, max_active=2)
    world.task.on_state(world.robot.state(0), 0)
    assert isinstance(world.submit(COFFEE), Accepted)
    assert isinstance(world.submit(NOTE), Accepted)
    third = world.submit(msgspec.structs.replace(NOTE, owner="Dave"))
    assert not isinstance(third, Accepted)
    assert third.errors[0].code == "pool_full" and "at most 2" in third.errors[0].detail
    assert len(world.task.pool.kept.tasks) == 2  # nothing changed
    world.task.cancel("t2-DeliverMessage", "", world.now)  # a place is free again
    assert isinstance(world.submit(msgspec.structs.replace(NOTE, owner="Erin")), Accepted)


def test_the_oldest_finished_tasks_leave_the_pool_and_the_journal(tmp_path, office, monkeypatch):
    from opportune.components.task import core

    monkeypatch.setattr(core, "FINISHED_KEPT", 1)
    world = World(office)
    journal = _journal(tmp_path)
    world.submit(COFFEE)
    world.submit(NOTE)
    world.submit(msgspec.structs.replace(NOTE, owner="Dave"))
    world.task.cancel("t2-DeliverMessage", "first", 1)
    world.task.cancel("t3-DeliverMessage", "second", 2)
    journal.save(world.task.saved())
    world.task.step(3)
    assert set(world.task.pool.kept.tasks) == {"t1-DeliverDrink", "t3-DeliverMessage"}  # the newest finished stays
    journal.save(world.task.saved())
    ids = [r[0] for r in sqlite3.connect(journal.path).execute("SELECT id FROM task ORDER BY seq")]
    assert ids == ["t1-DeliverDrink", "t3-DeliverMessage"]


def test_back_from_a_cut_the_reschedule_waits_for_the_robots_first_state(office):
    world = World(office)
    world.submit(COFFEE)
    world.run(30)
    world.task.on_robot(False, world.now)
    _answer(world, world.task.step(world.now))
    for _ in range(20):  # the robot goes on out of reach
        world.now += 1
        world.robot.advance(world.now)
    world.task.on_robot(True, world.now)
    assert world.task.step(world.now).solve is None  # not from the state of before the cut
    world.task.on_state(world.robot.state(world.now), world.now)
    out = world.task.step(world.now)
    assert out.solve is not None and out.solve.state.location == world.robot.state(world.now).location


# -- the phases: idle, solving, repairing ---------------------------------------------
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
