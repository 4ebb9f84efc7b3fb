"""The observer's frame, from what it has heard (no Zenoh)."""

from __future__ import annotations

from opportune.components.observer.view import View, render
from opportune.schemas.navigation import Pose
from opportune.schemas.pool import PooledTask, TaskPool
from opportune.schemas.schedule import Schedule, ScheduledSubtask
from opportune.schemas.state import Path, RobotState, RunningSubtask
from opportune.schemas.task import Subtask, Task, TaskRequest

REQUEST = TaskRequest(type="GoTo", owner="Grace", latest_end_s=5000, params={"room": "Lab"})


VISIT = Subtask(id="t1-GoTo.visit", task_id="t1-GoTo", type="Visit", owner="Grace", start_location="Lab",
                end_location="Lab", earliest_start_s=0, latest_end_s=5000, priority=1, operation_s=60)  # fmt: skip


TASK = Task(id="t1-GoTo", request=REQUEST, subtasks=[VISIT])


def test_a_frame_before_anything_is_heard_says_what_it_waits_for():
    frame = render(View(robot="r1"))
    assert frame[0] == "robot r1 at mission 0:00; peers: -"
    assert frame[1].startswith("state: none heard yet") and frame[2].startswith("pool: none heard yet")
    assert frame[3] == "schedule: none heard yet"


def test_a_frame_shows_the_pool_the_schedule_the_robot_and_its_pose():
    view = View(robot="r1")
    for name in ("task", "subtask", "navigation"):
        view.peer(name, True)
    view.peer("navigation", False)
    view.take(TaskPool(robot="r1", t_s=600, tasks=[PooledTask(task=TASK, state="running", expected_start_s=600, expected_end_s=1080)]))  # fmt: skip
    view.take(Schedule(robot="r1", computed_at_s=590, entries=[ScheduledSubtask(subtask_id="t1-GoTo.visit", task_id="t1-GoTo", start_s=600, end_s=1080, start_location="Lab", end_location="Lab", priority=1)]))  # fmt: skip
    view.take(RobotState(robot="r1", t_s=700, location="Corridor1", blocked_paths=[Path(a="Lobby", b="Reception")],
                         running=RunningSubtask(subtask_id="t1-GoTo.visit", started_at_s=600, expected_end_s=1080,
                                                end_location="Lab", progress=0.21)))  # fmt: skip
    view.take(Pose(robot="r1", t_s=700, from_location="Corridor1", to_location="Elevator1", fraction=0.5,
                   goal_id="g1", goal="Lab", status="moving"))  # fmt: skip
    assert view.complete and view.received == 8
    frame = render(view)
    assert frame[0] == "robot r1 at mission 11:40; peers: subtask, task"
    assert frame[1] == "state: at Corridor1, running t1-GoTo.visit (21 %, expected end mission 18:00)"
    assert frame[2] == "  blocked Lobby-Reception"
    assert frame[3] == "  navigation: between Corridor1 and Elevator1 (50 % of the way), moving, towards Lab"
    assert frame[4] == "pool: 1 task, 0 subtasks executed"
    assert frame[5].split() == ["t1-GoTo", "running", "GoTo", "for", "Grace", "expected", "mission", "10:00-18:00"]
    assert frame[6] == "schedule: 1 subtask (computed at mission 9:50)"
    assert frame[7].split() == ["mission", "10:00-18:00", "t1-GoTo.visit", "Lab"]
    assert len(frame) == 8


def test_the_last_decisions_are_shown_with_their_reasons():
    from opportune.schemas.decisions import Decision

    view = View(robot="r1")
    for k in range(5):
        view.take(Decision(t_s=60 * k, action="reschedule", reason=f"a new task {k}"))
    view.take(Decision(t_s=400, action="cancel", task_id="t2-GoTo", reason="no plan keeps it in its window"))
    frame = render(view)
    start = frame.index("decisions (the last ones):")
    assert frame[start + 1 :] == [  # the last three, newest last
        "     3:00 reschedule: a new task 3",
        "     4:00 reschedule: a new task 4",
        "     6:40 cancel t2-GoTo: no plan keeps it in its window",
    ]


def test_with_the_deployments_day_times_are_said_as_times_of_day_too():
    from datetime import datetime
    from zoneinfo import ZoneInfo

    from opportune.components.runtime.timeofday import MissionDay

    nine = datetime(2026, 3, 2, 9, 0, tzinfo=ZoneInfo("Europe/Madrid")).timestamp()
    view = View(robot="r1", day=MissionDay(origin=nine, timezone="Europe/Madrid", speed=60, stated=True))
    view.take(TaskPool(robot="r1", t_s=600, tasks=[PooledTask(task=TASK, state="cancelled", reason="too late: it ends at mission 18:00")]))  # fmt: skip
    frame = render(view)
    assert frame[0] == "robot r1 at 09:10 (mission 10:00); peers: -"
    assert frame[2] == "pool: 1 task, 0 subtasks executed"
    assert frame[3].endswith("(too late: it ends at mission 18:00 (09:18))")
