"""The layers' pure cores driven together without Zenoh: the user layer
validates, the task layer solves (with the real scheduler, called directly)
and dispatches, the simulated robot executes; the executed trace must pass the
independent validator."""

from __future__ import annotations

import msgspec
import pytest

from opportune.components.domain.catalog import find_catalog
from opportune.components.scheduler import solve_request
from opportune.components.subtask.robot import SimRobot
from opportune.components.task.core import TaskLayer
from opportune.components.user.core import Faults, UserLayer
from opportune.components.verify.validator import validate
from opportune.schemas.commands import InterruptSubtask, StartSubtask
from opportune.schemas.requests import Accepted, Rejected
from opportune.schemas.solve import SolveOptions
from opportune.schemas.state import RobotState
from opportune.schemas.task import Task, TaskRequest
from opportune.schemas.world import BlockPath
from tests.unit.cores import COFFEE, NOTE


def test_the_hot_coffee_is_made_delivered_and_valid(world, office):
    assert isinstance(world.submit(COFFEE), Accepted)
    world.run(1000)
    coffee = world.pooled("t1-DeliverDrink")
    assert coffee.state == "done" and coffee.expected_end_s <= 900
    executed = world.task.executed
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
    assert {p.state for p in world.task.pool(world.now).tasks} == {"done"}
    assert len(world.task.executed) == 5
    assert validate(world.all_subtasks(), office, RobotState(location="Home"), 0, world.task.executed) == []


def test_a_rejected_request_says_why_and_reaches_no_layer(world):
    reply = world.submit(
        TaskRequest(type="DeliverDrink", owner="Zed", latest_end_s=900, params={"person": "Zed"})
    )
    assert isinstance(reply, Rejected)
    assert reply.errors[0].code == "unknown_person"
    assert world.task.tasks == {}


@pytest.mark.parametrize(
    ("request_", "code"),
    [
        (TaskRequest(type="Teleport", owner="A", latest_end_s=60), "unknown_task_type"),
        (TaskRequest(type="GoTo", owner="A", latest_end_s=600, params={"room": "Mars"}), "unknown_location"),
        (TaskRequest(type="GoTo", owner="A", latest_end_s=600), "missing_parameter"),
    ],
)
def test_user_layer_rejections_name_the_fault(office, request_, code):
    _, errors = UserLayer(find_catalog(), office).new_task(request_, 0)
    assert isinstance(errors, Faults) and errors[0].code == code and errors[0].where.startswith("request")


def test_a_window_already_over_is_rejected(office):
    _, errors = UserLayer(find_catalog(), office).new_task(TaskRequest(type="GoTo", owner="A", latest_end_s=60, params={"room": "Lab"}), 100)  # fmt: skip
    assert isinstance(errors, Faults) and errors[0].code == "window_over"


def test_cancelling_the_running_task_interrupts_the_robot(world):
    world.submit(COFFEE)
    world.submit(NOTE)
    world.run(60)
    running = world.task.running
    assert running is not None and running.subtask.task_id == "t1-DeliverDrink"
    assert isinstance(world.task.cancel("t1-DeliverDrink", "Alice left", world.now), Accepted)
    world.run(61)
    # the interrupt goes down first; the next subtask may follow in the same step
    stop = next(k for k, c in enumerate(world.commands) if isinstance(c, InterruptSubtask))
    assert world.commands[stop].subtask_id == running.subtask.id
    assert all(isinstance(c, StartSubtask) and c.subtask.task_id != "t1-DeliverDrink"
               for c in world.commands[stop + 1 :])  # fmt: skip
    assert world.robot.finished.outcome == "interrupted"
    assert all(e.task_id != "t1-DeliverDrink" for e in world.task.schedule.entries)
    assert world.pooled("t1-DeliverDrink").reason == "Alice left"
    world.run(2000)
    assert world.pooled("t2-DeliverMessage").state == "done"


def test_cancel_of_an_unknown_or_finished_task_is_rejected(world):
    assert world.task.cancel("nope", "", 0).errors[0].code == "unknown_task"
    world.submit(COFFEE)
    world.run(1000)
    assert world.task.cancel("t1-DeliverDrink", "", world.now).errors[0].code == "task_over"


def test_a_duplicate_task_id_is_refused(world, office):
    task = Task(id="x", request=COFFEE, subtasks=find_catalog().decompose(COFFEE, "x", office))
    assert isinstance(world.task.add(task, 0), Accepted)
    assert world.task.add(task, 0).errors[0].code == "duplicate_task"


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
    assert world.task.in_flight == out.solve.request_id and world.task.schedule.entries == []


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


def test_the_robot_routes_around_a_blocked_path(office):
    robot = SimRobot(office, "r", "Home")
    task = Task(id="g", request=TaskRequest(type="GoTo", owner="A", latest_end_s=9000, params={"room": "Lab"}),
                subtasks=find_catalog().decompose(TaskRequest(type="GoTo", owner="A", latest_end_s=9000, params={"room": "Lab"}), "g", office))  # fmt: skip
    robot.apply(BlockPath(a="Elevator1", b="Elevator2"), 0)
    robot.start(StartSubtask(subtask=task.subtasks[0], t_s=0, expected_end_s=1000), 0)
    for t in range(0, 2000, 10):
        robot.advance(t)
    # Home -> Corridor1 (60) -> stairs (360) -> Lab (120), then a 60 s visit
    assert robot.finished.outcome == "done" and robot.finished.t_s == 600 and robot.location == "Lab"


def test_the_robot_fails_when_no_path_is_left(office):
    robot = SimRobot(office, "r", "Home")
    sub = find_catalog().decompose(TaskRequest(type="GoTo", owner="A", latest_end_s=9000, params={"room": "Lab"}), "g", office)[0]  # fmt: skip
    robot.start(StartSubtask(subtask=sub, t_s=0, expected_end_s=1000), 0)
    robot.apply(BlockPath(a="Elevator1", b="Elevator2"), 1)
    robot.apply(BlockPath(a="Corridor1", b="Corridor2"), 1)
    robot.advance(100)
    assert robot.finished.outcome == "failed" and "no open path" in robot.finished.detail
    assert robot.location == "Corridor1" and robot.job is None


def test_an_interrupted_robot_reports_where_it_is(office):
    robot = SimRobot(office, "r", "Home")
    sub = find_catalog().decompose(TaskRequest(type="GoTo", owner="A", latest_end_s=9000, params={"room": "Lab"}), "g", office)[0]  # fmt: skip
    robot.start(StartSubtask(subtask=sub, t_s=0, expected_end_s=1000), 0)
    assert robot.interrupt(InterruptSubtask(subtask_id=sub.id, t_s=130, reason="VIP"), 130)
    state = robot.state(130)
    assert state.location == "Elevator1" and state.running is None  # Home -> Corridor1 -> Elevator1 at 120
    assert state.finished.outcome == "interrupted" and state.finished.detail == "VIP"


def test_the_running_subtask_reports_progress(office):
    robot = SimRobot(office, "r", "Home")
    sub = find_catalog().decompose(TaskRequest(type="GoTo", owner="A", latest_end_s=9000, params={"room": "Home"}), "g", office)[0]  # fmt: skip
    robot.start(StartSubtask(subtask=sub, t_s=0, expected_end_s=60), 0)
    assert robot.state(30).running.progress == 0.5
    other = msgspec.structs.replace(sub, id="g.other")
    assert robot.start(StartSubtask(subtask=other, t_s=31, expected_end_s=90), 31) != []  # busy


def test_a_failed_solve_keeps_the_schedule_and_asks_again(world):
    from opportune.schemas.common import Error

    world.submit(COFFEE)
    first = world.task.step(0).solve
    world.task.on_solve_failed(Error(code="solve_unavailable", detail="no scheduler"))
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
    assert layer.tasks == {}
