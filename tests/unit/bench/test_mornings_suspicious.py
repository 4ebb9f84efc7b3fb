"""The bench's detection of decisions that bought nothing (components/bench/mornings_suspicious.py),
on runs written by hand: each kind found, and what is not suspicious left alone."""

from __future__ import annotations

from opportune.components.bench.mornings_suspicious import ROOM_S, SOON_S, suspicious
from opportune.components.bench.play import Played, Run
from opportune.schemas.decisions import Decision
from opportune.schemas.schedule import ScheduledSubtask


def entry(task_id: str, start: int) -> ScheduledSubtask:
    return ScheduledSubtask(subtask_id=f"{task_id}.1", task_id=task_id, start_s=start, end_s=start + 60,
                            start_location="Home", end_location="Lab", priority=1)  # fmt: skip


def interrupted_for_escort(cancel_at: int, step: str = "failure_cancel_next", who: str = "escort") -> Played:
    p = Played(scenario="by hand")
    p.schedules = [(0, [entry("thermos", 0)]), (100, [entry("escort", 100), entry("thermos", 400)])]
    p.runs = [Run("thermos.1", "thermos", 0, 100, "interrupted", "opportunity_redo_subtask")]
    p.decisions = [
        Decision(t_s=100, action="interrupt", task_id="thermos", subtask_id="thermos.1", reason="room",
                 step="opportunity_redo_subtask"),  # fmt: skip
        Decision(t_s=cancel_at, action="cancel", task_id=who, reason="no plan", step=step),  # type: ignore[arg-type]
    ]
    return p


def test_an_interruption_for_a_task_cancelled_before_it_started_bought_nothing():
    (found,) = suspicious(interrupted_for_escort(110))
    assert (found.kind, found.task_id, found.other) == ("room for nothing", "thermos", "escort")
    assert "10 s later" in found.detail


def test_an_interrupted_task_cancelled_soon_after():
    (found,) = suspicious(interrupted_for_escort(100 + SOON_S, who="thermos"))
    assert found.kind == "interrupted, then cancelled"
    assert suspicious(interrupted_for_escort(100 + SOON_S + 1, who="thermos")) == []


def test_late_cancels_and_owners_cancels_are_not_suspicious():
    assert suspicious(interrupted_for_escort(100 + ROOM_S + 1)) == []
    p = interrupted_for_escort(110)
    p.owner_cancelled.add("escort")
    assert suspicious(p) == []
    started = interrupted_for_escort(110)
    started.runs.append(Run("escort.1", "escort", 101, 110, "interrupted", ""))
    assert suspicious(started) == []  # it started: the interruption let it in
