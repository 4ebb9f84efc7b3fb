"""The board's rows say their times as times of day too, in the building's zone (what the HTTP API
gives: no client need know the deployment's clock); the page's clock from the deployment's day."""

from __future__ import annotations

from datetime import datetime

from opportune.components.dashboard.board import Board, Clock
from opportune.components.dashboard.layer import page_clock
from opportune.schemas.pool import PooledTask, TaskPool
from opportune.schemas.task import Subtask, Task, TaskRequest

EPOCH = 1_800_000_000.0  # Fri 15 Jan 2027 08:00 UTC


def _task(task_id: str) -> Task:
    request = TaskRequest(type="GoTo", owner="Ann", earliest_start_s=600, latest_end_s=3600, params={"room": "Lab"})
    visit = Subtask(id=f"{task_id}.visit", task_id=task_id, type="Visit", owner="Ann", start_location="Lab",
                    end_location="Lab", earliest_start_s=600, latest_end_s=3600, priority=7, operation_s=60)  # fmt: skip
    return Task(id=task_id, request=request, subtasks=[visit])


def test_rows_leave_the_board_with_their_times_of_day_in_the_buildings_zone():
    clock = page_clock(EPOCH, 60.0, "Asia/Tokyo", "10:00")  # mission 0:00 is 10:00 in Tokyo
    assert clock.timezone == "Asia/Tokyo" and clock.day_start_s == 10 * 3600
    board = Board("r1", [], clock)
    pool = TaskPool(robot="r1", t_s=700, tasks=[PooledTask(task=_task("t1-GoTo"), state="scheduled", since_s=700,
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
    board = Board("r1", [], Clock(epoch=EPOCH, speed=60.0, day_start_s=0.0))
    board.take_pool("r1", TaskPool(robot="r1", t_s=0, tasks=[PooledTask(task=_task("t1-GoTo"), state="accepted")]))
    assert board.view().tasks[0].at is None


def test_the_page_clock_takes_a_stated_start_as_an_iso_time_in_its_zone():
    # what `opportune dashboard` hands its layer from the launcher's answer: mission 0 as ISO 8601
    clock = page_clock(EPOCH, 1.0, "Europe/Madrid", "2027-01-15T09:00:00+01:00")
    assert clock.day_start_s == 9 * 3600 and clock.origin == EPOCH
    assert page_clock(EPOCH, 1.0, "UTC", "").day_start_s == 8 * 3600  # no start stated: the epoch's time
