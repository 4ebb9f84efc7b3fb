"""The dashboard's board alone (components/dashboard/board.py): typed values in, the page's view and its updates out.

No Zenoh, no clock, no thread: what the layer would hand it from the wire is handed to it
directly, the mission time with it."""

from __future__ import annotations

from datetime import datetime

from opportune.components.bench.play import Played, play
from opportune.components.dashboard.board import FEED, Board, Clock, row_of
from opportune.components.dashboard.layer import page_clock
from opportune.components.world.scenario import find_scenario
from opportune.schemas.decisions import Decision
from opportune.schemas.events import Failure, Opportunity
from opportune.schemas.fleet import Assignment, RobotQuote
from opportune.schemas.pool import PooledTask, Snapshot, TaskPool
from opportune.schemas.schedule import Schedule, ScheduledSubtask
from opportune.schemas.solve import SolveOptions
from opportune.schemas.state import FinishedSubtask, Path, RobotState, RunningSubtask
from opportune.schemas.status import TaskStatus
from opportune.schemas.task import Subtask, Task, TaskRequest
from opportune.schemas.world import BlockPath
from tests.unit.cores import task_layer

CLOCK = Clock(epoch=1_700_000_000.0, speed=60.0, day_start_s=9 * 3600.0)


def _task(task_id: str, owner: str = "Ann", room: str = "Lab", priority: int | None = None) -> Task:
    request = TaskRequest(type="GoTo", owner=owner, earliest_start_s=10, latest_end_s=3600, params={"room": room},
                          priority=priority)  # fmt: skip
    visit = Subtask(id=f"{task_id}.visit", task_id=task_id, type="Visit", owner=owner, start_location=room,
                    end_location=room, earliest_start_s=10, latest_end_s=3600, priority=7, operation_s=60)  # fmt: skip
    return Task(id=task_id, request=request, subtasks=[visit])


def _entry(task_id: str, start: int, end: int) -> ScheduledSubtask:
    return ScheduledSubtask(subtask_id=f"{task_id}.visit", task_id=task_id, start_s=start, end_s=end,
                            start_location="Lab", end_location="Lab", priority=7)  # fmt: skip


def _pool(robot: str, t_s: int, *tasks: tuple[str, str]) -> TaskPool:
    return TaskPool(robot=robot, t_s=t_s, tasks=[PooledTask(task=_task(i), state=s) for i, s in tasks])  # type: ignore[arg-type]


OPTIONS = SolveOptions(time_limit_s=2.0, gap=0.05)


PARCEL, VIP = "t1-DeliverParcel", "t2-AttendVIP"


def parcel_late(policy: str) -> Played:
    return play(find_scenario("parcel_late"), OPTIONS, policy=policy, horizon_s=5000)


def test_a_pool_makes_the_task_table_and_an_update_says_only_what_changed() -> None:
    board = Board("r1", [], CLOCK)
    assert board.update() is None  # nothing heard, nothing to say
    board.take_pool("r1", TaskPool(robot="r1", t_s=30, tasks=[
        PooledTask(task=_task("t1-GoTo", priority=9), state="scheduled", expected_start_s=40, expected_end_s=300),
        PooledTask(task=_task("t2-GoTo", owner="Bob"), state="accepted"),
    ]))  # fmt: skip
    update = board.update()
    assert update is not None
    rows = {r.id: r for r in update.tasks}
    assert set(rows) == {"t1-GoTo", "t2-GoTo"}
    t1 = rows["t1-GoTo"]
    assert (t1.state, t1.owner, t1.priority, t1.robot) == ("scheduled", "Ann", 9, "r1")
    assert (t1.earliest_start_s, t1.latest_end_s, t1.expected_start_s, t1.expected_end_s) == (10, 3600, 40, 300)
    assert rows["t2-GoTo"].priority == 7  # no priority asked: the subtasks' (the catalog's default)
    assert [r.name for r in update.robots] == ["r1"]
    assert board.update() is None  # said once
    # a pool again: only the row that changed goes (t1's expected times are gone, t2 is as it was)
    board.take_pool("r1", TaskPool(robot="r1", t_s=31, tasks=[
        PooledTask(task=_task("t1-GoTo", priority=9), state="scheduled"),
        PooledTask(task=_task("t2-GoTo", owner="Bob"), state="accepted"),
    ]))  # fmt: skip
    again = board.update()
    assert again is not None and [r.id for r in again.tasks] == ["t1-GoTo"]


def test_a_state_moves_the_robot_without_sending_its_plan_again() -> None:
    board = Board("r1", [], CLOCK)
    board.take_schedule("r1", Schedule(robot="r1", computed_at_s=5, entries=[_entry("t1-GoTo", 20, 200)]))
    board.update()
    running = RunningSubtask(subtask_id="t1-GoTo.visit", started_at_s=20, expected_end_s=200, end_location="Lab",
                             progress=0.5)  # fmt: skip
    board.take_state("r1", RobotState(robot="r1", t_s=110, location="Corridor1", running=running,
                                      blocked_paths=[Path(a="Home", b="Corridor1")], held_objects=["mail"]))  # fmt: skip
    update = board.update()
    assert update is not None and update.robots == [] and len(update.live) == 1
    live = update.live[0]
    assert (live.location, live.t_s, live.held, live.running) == ("Corridor1", 110, ["mail"], running)
    assert live.blocked == [Path(a="Home", b="Corridor1")]


def test_the_gantt_keeps_the_first_plan_and_numbers_each_reschedule_with_its_cause() -> None:
    board = Board("r1", [], CLOCK)
    board.take_pool("r1", _pool("r1", 0, ("t1-GoTo", "scheduled")))
    board.take_schedule("r1", Schedule(robot="r1", computed_at_s=1, entries=[_entry("t1-GoTo", 20, 200)]))
    board.take_pool("r1", _pool("r1", 50, ("t1-GoTo", "scheduled"), ("t2-GoTo", "scheduled")))
    board.take_schedule("r1", Schedule(robot="r1", computed_at_s=51, entries=[_entry("t2-GoTo", 60, 120),
                                                                          _entry("t1-GoTo", 130, 300)]))  # fmt: skip
    # the same order less what started: no reschedule
    board.take_schedule("r1", Schedule(robot="r1", computed_at_s=70, entries=[_entry("t1-GoTo", 130, 300)]))
    view = board.view()
    assert [(r.n, r.t_s, r.cause) for r in view.reschedules] == [(1, 1, "t1-GoTo added"), (2, 51, "t2-GoTo added")]
    (robot,) = view.robots
    firsts = {p.subtask_id: (p.start_s, p.end_s) for p in robot.first_plans}
    assert firsts == {"t1-GoTo.visit": (20, 200), "t2-GoTo.visit": (60, 120)}  # the first plan, not the latest
    assert robot.schedule is not None and robot.schedule.computed_at_s == 70
    # a world change and a subtask stopped short are causes too
    board.take_world("r1", BlockPath(a="Lab", b="Corridor2", t_s=80))
    board.take_state("r1", RobotState(robot="r1", t_s=81, location="Lab",
                                      finished=FinishedSubtask(subtask_id="t1-GoTo.visit", outcome="interrupted", t_s=81)))  # fmt: skip
    board.take_schedule("r1", Schedule(robot="r1", computed_at_s=82, entries=[_entry("t3-GoTo", 90, 150)]))
    assert board.view().reschedules[-1].cause == "BlockPath Lab Corridor2, t1-GoTo.visit interrupted"


def test_statuses_update_the_rows_of_the_namespace_people_address_only() -> None:
    board = Board("r1", [], CLOCK)
    board.take_pool("r1", _pool("r1", 0, ("t1-GoTo", "accepted")))
    board.take_status("r1", TaskStatus(task_id="t1-GoTo", state="scheduled", t_s=3, expected_start_s=10,
                                       expected_end_s=90))  # fmt: skip
    board.take_status("r9", TaskStatus(task_id="t1-GoTo", state="cancelled", t_s=4, reason="another robot's"))
    row = board.task("t1-GoTo")
    assert row is not None and (row.state, row.since_s, row.expected_end_s, row.type) == ("scheduled", 3, 90, "GoTo")
    # a status heard before any pool still makes a row, with what it says
    board.take_status("r1", TaskStatus(task_id="t5-Escort", state="rejected", t_s=6, reason="window_passed"))
    early = board.task("t5-Escort")
    assert early is not None and (early.state, early.reason, early.type) == ("rejected", "window_passed", "?")


def test_the_feed_says_events_decisions_and_peers_with_their_causes_and_gains() -> None:
    board = Board("r1", [], CLOCK)
    board.take_alive("r1", "task", True, 0)
    board.take_event("r1", Opportunity(parameter="person_location", scope="specific", task_id="t1-GoTo", t_s=40,
                                       detail="Ann seen in the Lab"))  # fmt: skip
    board.take_event("r1", Failure(parameter="blocked_paths", t_s=41, tasks=["t1-GoTo", "t2-GoTo"]))
    board.take_decision("r1", Decision(t_s=42, action="cancel", task_id="t2-GoTo", reason="it cannot be done in time",
                                       step="failure_cancel_next", events=[Failure(parameter="blocked_paths", t_s=41)],
                                       invariants=["blocked_paths", "vip_present"],
                                       gains={"cancel t2-GoTo": 40, "cancel t1-GoTo": 25}))  # fmt: skip
    board.take_alive("r1", "task", False, 50)
    feed = board.view().feed
    assert [(f.n, f.kind) for f in feed] == [(1, "event"), (2, "event"), (3, "decision"), (4, "peer")]
    assert feed[0].title == "opportunity on person_location (specific) for t1-GoTo"
    assert feed[0].detail == "Ann seen in the Lab" and feed[0].task_id == "t1-GoTo"
    assert feed[1].title == "failure on blocked_paths (domain) for t1-GoTo, t2-GoTo"
    d = feed[2]
    assert d.title == "cancel t2-GoTo [failure cancel next]" and d.detail == "it cannot be done in time"
    assert d.causes == ["failure blocked_paths", "invariant vip_present"]  # blocked_paths said once
    assert d.gains == {"cancel t2-GoTo": 40, "cancel t1-GoTo": 25}
    assert feed[3].title == "r1/task went away" and board.view().robots[0].live.peers == []
    update = board.update()
    assert update is not None and [f.n for f in update.feed] == [1, 2, 3, 4]


def test_the_feed_keeps_only_its_last_items() -> None:
    board = Board("r1", [], CLOCK)
    for k in range(FEED + 20):
        board.take_event("r1", Failure(parameter="held_objects", t_s=k))
    feed = board.view().feed
    assert len(feed) == FEED and feed[0].n == 21 and feed[-1].n == FEED + 20


def test_a_fleet_lists_its_own_tasks_with_the_robot_doing_each_and_that_robots_times() -> None:
    board = Board("fleet", ["r1", "r2"], CLOCK)
    assert board.fleet and [r.name for r in board.view().robots] == ["r1", "r2"]
    request = TaskRequest(type="GoTo", owner="Ann", earliest_start_s=0, latest_end_s=900, params={"room": "Lab"})
    board.take_assignment(Assignment(t_s=5, action="assign", task_id="f1-GoTo", policy="cost", request=request,
                                     robot="r2", robot_task_id="t4-GoTo", reason="the lowest added cost",
                                     quotes=[RobotQuote(robot="r1", cost=30), RobotQuote(robot="r2", cost=12),
                                             RobotQuote(robot="r3", detail="no state yet")]))  # fmt: skip
    row = board.task("f1-GoTo")
    assert row is not None and (row.robot, row.robot_task_id, row.latest_end_s) == ("r2", "t4-GoTo", 900)
    item = board.view().feed[-1]
    assert item.title == "assign f1-GoTo to r2" and item.causes == ["r1: 30", "r2: 12", "r3: cannot (no state yet)"]
    # r2's pool holds it under its own id: the fleet's row gets r2's expected times
    board.take_pool("r2", TaskPool(robot="r2", t_s=8, tasks=[
        PooledTask(task=_task("t4-GoTo"), state="scheduled", expected_start_s=20, expected_end_s=80),
    ]))  # fmt: skip
    row = board.task("f1-GoTo")
    assert row is not None and (row.expected_start_s, row.expected_end_s) == (20, 80)
    assert board.task("t4-GoTo") is None  # the robot's own id is not a row of the fleet's table
    # the fleet's status of it, and the fleet's namespace is no robot
    board.take_status("fleet", TaskStatus(task_id="f1-GoTo", state="running", t_s=21))
    board.take_state("fleet", RobotState(robot="fleet", t_s=21, location="Home"))
    board.take_alive("fleet", "user", True, 21)
    assert board.task("f1-GoTo").state == "running"  # type: ignore[union-attr]
    assert [r.name for r in board.view().robots] == ["r1", "r2"]
    # a robot heard on the wildcard keys that the file did not name joins the board
    board.take_state("r3", RobotState(robot="r3", t_s=22, location="MailRoom"))
    assert [r.name for r in board.view().robots] == ["r1", "r2", "r3"]


def test_a_snapshot_shows_a_late_page_the_state_at_once() -> None:
    board = Board("r1", [], CLOCK)
    pool = TaskPool(robot="r1", t_s=70, tasks=[PooledTask(task=_task("t1-GoTo"), state="running")],
                    executed=[_entry("t0-GoTo", 5, 50)])  # fmt: skip
    schedule = Schedule(robot="r1", computed_at_s=60, entries=[_entry("t1-GoTo", 60, 140)])
    board.take_snapshot("r1", Snapshot(pool=pool, schedule=schedule,
                                       state=RobotState(robot="r1", t_s=70, location="Lab")))  # fmt: skip
    view = board.view()
    (robot,) = view.robots
    assert robot.live.location == "Lab" and robot.schedule == schedule and robot.executed == pool.executed
    assert [(r.id, r.state) for r in view.tasks] == [("t1-GoTo", "running")]
    # a fleet's snapshot: its tasks, the robot doing each named in the reason's head
    fleet = Board("fleet", ["r1", "r2"], CLOCK)
    fleet.take_snapshot("fleet", Snapshot(pool=TaskPool(robot="fleet", tasks=[
        PooledTask(task=_task("f1-GoTo"), state="scheduled", reason="r2: the lowest added cost"),
    ]), schedule=Schedule(robot="fleet")))  # fmt: skip
    row = fleet.task("f1-GoTo")
    assert row is not None and row.robot == "r2" and [r.name for r in fleet.view().robots] == ["r1", "r2"]


def test_the_dashboard_s_task_row_says_how_late():
    p = play(find_scenario("parcel_late"), OPTIONS, policy="weighed", horizon_s=200)
    parcel = next(t for t in task_layer(p).task_pool(200).tasks if t.task.id == PARCEL)
    assert row_of(parcel, None).expected_late_s == 360


# -- times of day: the rows say their times in the building's zone too (what the HTTP API gives:
# no client need know the deployment's clock)

TIMES_EPOCH = 1_800_000_000.0  # Fri 15 Jan 2027 08:00 UTC


def _timed_task(task_id: str) -> Task:
    request = TaskRequest(type="GoTo", owner="Ann", earliest_start_s=600, latest_end_s=3600, params={"room": "Lab"})
    visit = Subtask(id=f"{task_id}.visit", task_id=task_id, type="Visit", owner="Ann", start_location="Lab",
                    end_location="Lab", earliest_start_s=600, latest_end_s=3600, priority=7, operation_s=60)  # fmt: skip
    return Task(id=task_id, request=request, subtasks=[visit])


def test_rows_leave_the_board_with_their_times_of_day_in_the_buildings_zone():
    clock = page_clock(TIMES_EPOCH, 60.0, "Asia/Tokyo", "10:00")  # mission 0:00 is 10:00 in Tokyo
    assert clock.timezone == "Asia/Tokyo" and clock.day_start_s == 10 * 3600
    board = Board("r1", [], clock)
    pool = TaskPool(robot="r1", t_s=700, tasks=[PooledTask(task=_timed_task("t1-GoTo"), state="scheduled", since_s=700,
                                                           expected_start_s=900, expected_end_s=1500)])  # fmt: skip
    board.take_pool("r1", pool)
    update = board.update()
    assert update is not None
    at = update.tasks[0].at
    assert at is not None
    assert at.earliest_start == "2027-01-15T10:10:00+09:00" and at.latest_end == "2027-01-15T11:00:00+09:00"
    assert (at.expected_start, at.expected_end) == ("2027-01-15T10:15:00+09:00", "2027-01-15T10:25:00+09:00")
    assert datetime.fromisoformat(at.since or "").minute == 11  # mission 11:40
    assert board.view().tasks[0].at == at  # the snapshot says the same
    assert board.tasks["t1-GoTo"].at is None  # kept as mission times; said as times of day on the way out


def test_with_no_day_told_rows_have_mission_times_only():
    board = Board("r1", [], Clock(epoch=TIMES_EPOCH, speed=60.0, day_start_s=0.0))
    board.take_pool("r1", TaskPool(robot="r1", t_s=0, tasks=[PooledTask(task=_timed_task("t1-GoTo"), state="accepted")]))
    assert board.view().tasks[0].at is None


def test_a_rejected_status_makes_a_row_of_the_request_as_asked_not_question_marks() -> None:
    from opportune.schemas.common import Error

    board = Board("r1", [], CLOCK)
    asked = TaskRequest(type="DeliverMessage", owner="Bob", earliest_start_s=120, latest_end_s=900, priority=3)
    fault = Error(code="missing_parameter", detail="DeliverMessage needs parameter 'person'", where="request.params")
    board.take_status("r1", TaskStatus(task_id="t4-DeliverMessage", state="rejected", t_s=100,
                                       reason="request.params: DeliverMessage needs parameter 'person'",
                                       request=asked, errors=[fault]))  # fmt: skip
    (row,) = board.view().tasks
    assert (row.type, row.owner, row.priority, row.earliest_start_s, row.latest_end_s) == (
        "DeliverMessage", "Bob", 3, 120, 900)
    assert (row.state, row.since_s, row.params, row.errors) == ("rejected", 100, {}, [fault])
    assert row.reason == "request.params: DeliverMessage needs parameter 'person'"


def test_a_board_that_runs_for_weeks_stays_flat() -> None:
    """Thousands of tasks through a robot's pool (which keeps its newest finished ones, as the
    task layer's does), each scheduled, rescheduled and done: what the board holds stops growing."""
    from opportune.components.dashboard.board import FINISHED_ROWS, RESCHEDULES

    board = Board("r1", [], CLOCK)
    done: list[str] = []
    sizes = []
    for k in range(3000):
        task_id = f"t{k}-GoTo"
        active = [(f"t{k}-GoTo", "scheduled"), (f"t{k + 1}-GoTo", "accepted")]
        board.take_pool("r1", _pool("r1", k * 60, *[(t, "done") for t in done[-20:]], *active))
        # the order changes each time: a reschedule
        board.take_schedule("r1", Schedule(robot="r1", computed_at_s=k * 60,
                                           entries=[_entry(f"t{k + 1}-GoTo", k * 60 + 5, k * 60 + 50),
                                                    _entry(task_id, k * 60 + 50, k * 60 + 90)]))  # fmt: skip
        board.take_status("r1", TaskStatus(task_id=task_id, state="done", t_s=k * 60 + 90))
        board.take_state("r1", RobotState(robot="r1", t_s=k * 60, location="Lab"))
        done.append(task_id)
        board.update()
        if k % 500 == 499:
            r = board.robots["r1"]
            sizes.append((len(board.tasks), len(board.reschedules), len(r.first_plans), len(r.known),
                          len(r.changes.causes), len(board.feed)))  # fmt: skip
    assert len(board.tasks) <= FINISHED_ROWS + 2
    assert len(board.reschedules) == RESCHEDULES
    assert board.reschedules[-1].n > RESCHEDULES  # numbered from the run's start all the same
    r = board.robots["r1"]
    assert len(r.first_plans) <= 22 and len(r.known) <= 22  # what the last pool holds
    assert sizes[-1] == sizes[1], sizes  # flat from the second thousand on
    assert "t2999-GoTo" in board.tasks and "t0-GoTo" not in board.tasks  # the newest kept
