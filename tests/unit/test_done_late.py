"""Soft windows in the repair (issue 18): a task that hard windows would cancel
is done late when that loses less than cancelling, and the decision says what
it weighed; statuses, the pool and the CLI say how late.  Played through the
pure cores (deploy/scenarios/parcel_late.toml; tests/integration/test_repair.py
plays it on real peers)."""

from __future__ import annotations

from opportune.components.bench.play import Played, play
from opportune.components.dashboard.board import row_of
from opportune.components.domain.building import find_map
from opportune.components.launcher.clients import status_lines
from opportune.components.task.lateness import (
    ALLOWANCE_S,
    allowance_s,
    hardened,
    late_by_task,
    late_loss,
    minutes_late,
    newly_late,
)
from opportune.components.verify.validator import validate, validate_reply
from opportune.components.world.scenario import Scenario, Submission, find_scenario
from opportune.schemas.pool import Snapshot
from opportune.schemas.schedule import Schedule, ScheduledSubtask
from opportune.schemas.solve import SolveOptions
from opportune.schemas.state import RobotState
from opportune.schemas.task import TaskRequest

OPTIONS = SolveOptions(time_limit_s=2.0, gap=0.05)
OFFICE = find_map("office")
PARCEL, VIP = "t1-DeliverParcel", "t2-AttendVIP"


def parcel_late(policy: str) -> Played:
    return play(find_scenario("parcel_late"), OPTIONS, policy=policy, horizon_s=5000)


def every_plan_valid(p: Played) -> None:
    """Every schedule the scheduler returned, the hard-window trials' too, passes the validator."""
    for s in p.solves:
        if s.reply.entries:
            r = s.request
            errors = validate_reply(r.subtasks, OFFICE, r.state, r.now_s, s.reply, completed=r.completed)
            assert errors == [], (s.reply.request_id, errors)


def hard_solves(p: Played) -> int:
    """Solves of the repair's hard-window trials (a soft subtask asked with its window hard)."""
    return sum(1 for s in p.solves if any(x.type in ("PickUp", "DropOff") and x.late_cost_per_min is None
                                          for x in s.request.subtasks if x.task_id.endswith("DeliverParcel")))  # fmt: skip


def test_the_weighed_policy_does_the_parcel_late_rather_than_cancel_it():
    p = parcel_late("weighed")
    late = [d for d in p.decisions if d.step == "done_late" and d.task_id == PARCEL]
    assert len(late) == 1
    reason = late[0].reason
    # what it weighed: 6 of the 60 minutes allowed, in priority 3, against cancelling it
    assert "is done 6 min late rather than cancelled" in reason
    assert "done 6 min late: loses 0.3" in reason and "cancel t1-DeliverParcel: loses 3.56" in reason
    assert not any(d.action in ("cancel", "reject") for d in p.decisions)
    assert p.last("parcel").state == "done" and p.last("vip").state == "done"
    executed = p.task.pool.kept.executed
    assert [e.subtask_id for e in executed] == [f"{PARCEL}.pick", f"{VIP}.greet", f"{PARCEL}.drop"]
    assert executed[-1].late_s == 360 and executed[-1].end_s == 1080 + 360
    subtasks = [s for h in p.task.pool.kept.tasks.values() for s in h.task.subtasks]
    assert validate(subtasks, OFFICE, RobotState(location="Home"), 0, executed) == []
    every_plan_valid(p)


def test_the_parcel_s_owner_is_told_how_late():
    p = parcel_late("weighed")
    told = [s for s in p.statuses if s.task_id == PARCEL and s.state in ("scheduled", "running")]
    late = [s for s in told if s.expected_late_s]
    assert late and all(s.expected_late_s == 360 and s.reason.endswith("expected 6 min late") for s in late)
    assert p.last("parcel").expected_late_s == 0  # done: the status says when, not how late it may be


def test_the_slides_policy_takes_the_late_plan_as_the_scheduler_found_it():
    p = parcel_late("slides")
    assert not any(d.step == "done_late" for d in p.decisions)  # nothing weighed
    assert hard_solves(p) == 0
    assert p.last("parcel").state == "done" and p.task.pool.kept.executed[-1].late_s == 360
    assert any(s.expected_late_s == 360 for s in p.statuses if s.task_id == PARCEL)
    every_plan_valid(p)


def _parcel_and_goto(allowed_late_s: int) -> Played:
    """A parcel picked up upstairs (by 18:00), then at 1:00 a GoTo to the lab by 11:40
    (priority 1): both fit only with the parcel 2 minutes late."""
    events = [
        Submission(at_s=0, name="parcel", request=TaskRequest(
            type="DeliverParcel", owner="Bob", latest_end_s=1080, latest_end_hard_s=1080 + allowed_late_s,
            params={"object": "Parcel", "from": "PrinterRoom", "to": "MailRoom"})),
        Submission(at_s=60, name="goto", request=TaskRequest(
            type="GoTo", owner="Carol", earliest_start_s=60, latest_end_s=700, params={"room": "Lab"})),
    ]  # fmt: skip
    return play(Scenario(source="parcel and goto", description="", events=events), OPTIONS, policy="weighed",
                horizon_s=5000)  # fmt: skip


def test_lateness_cheaper_than_turning_the_goto_away_is_taken():
    p = _parcel_and_goto(600)  # 2 of 10 minutes allowed: 0.6, against the GoTo's 1
    late = next(d for d in p.decisions if d.step == "done_late" and d.task_id == PARCEL)
    assert "done 2 min late: loses 0.6; cancel t2-GoTo: loses 1" in late.reason
    assert p.last("goto").state == "done" and p.task.pool.kept.executed[-1].late_s == 120
    every_plan_valid(p)


def test_lateness_dearer_than_a_cancellation_cancels_and_says_what_it_weighed():
    p = _parcel_and_goto(120)  # as late as its hard end: as bad as cancelling the parcel (3)
    reject = next(d for d in p.decisions if d.action == "reject")
    assert reject.task_id == "t2-GoTo" and reject.step == "opportunity_cancel_new"
    assert "rather than t1-DeliverParcel done 2 min late, which loses 3" in reject.reason
    assert p.last("parcel").state == "done" and all(e.late_s == 0 for e in p.task.pool.kept.executed)
    assert hard_solves(p) >= 2  # the plan with every window hard, then the search's trials
    every_plan_valid(p)


def test_a_plan_as_late_as_before_is_not_weighed_again():
    p = parcel_late("weighed")
    # the VIP's event comes with the next state (one more reschedule, the same lateness): one weighing
    assert len([d for d in p.decisions if d.step == "done_late" and d.task_id is None]) == 1
    reschedules = [d for d in p.decisions if d.action == "reschedule" and d.step == ""]
    assert reschedules, "the event's reschedule"
    checks = hard_solves(p)
    assert 1 <= checks <= 6  # the plan with every window hard and the search's few trials, once


# -- the pure parts -------------------------------------------------------------
def _entry(task: str, late: int) -> ScheduledSubtask:
    return ScheduledSubtask(subtask_id=f"{task}.x", task_id=task, start_s=0, end_s=60, start_location="Home",
                            end_location="Home", priority=3, late_s=late)  # fmt: skip


def test_lateness_is_weighed_as_a_share_of_what_may_be_late_in_the_task_s_priority():
    p = play(find_scenario("parcel_late"), OPTIONS, horizon_s=10)
    parcel = p.task.pool.kept.tasks[PARCEL].task
    assert allowance_s(parcel) == 3600  # the catalog's max_late_s
    assert late_by_task([_entry("a", 0), _entry("b", 60), _entry("b", 360)]) == {"b": 360}
    assert late_loss({PARCEL: 360}, {PARCEL: parcel}) == 0.3  # 3 x 360 / 3600
    assert late_loss({PARCEL: 7200}, {PARCEL: parcel}) == 3.0  # past the allowance: as bad as cancelled
    assert all(s.late_cost_per_min is None and s.latest_end_hard_s is None for s in hardened(parcel.subtasks))
    assert ALLOWANCE_S == 3600


def test_only_new_or_much_greater_lateness_is_weighed_again():
    assert newly_late({"a": 60}, {}) == ["a"]
    assert newly_late({"a": 400}, {"a": 360}) == []
    assert newly_late({"a": 700}, {"a": 360}) == ["a"]
    assert minutes_late(0) == 0 and minutes_late(20) == 1 and minutes_late(360) == 6


def test_the_cli_status_says_how_late():
    p = play(find_scenario("parcel_late"), OPTIONS, policy="weighed", horizon_s=200)
    pool = p.task.task_pool(200)
    assert any(t.expected_late_s == 360 for t in pool.tasks)
    lines = status_lines(Snapshot(pool=pool, schedule=Schedule(robot="bench")), None)
    assert any(PARCEL in line and "expected 6 min late" in line for line in lines)


def test_the_dashboard_s_task_row_says_how_late():
    p = play(find_scenario("parcel_late"), OPTIONS, policy="weighed", horizon_s=200)
    parcel = next(t for t in p.task.task_pool(200).tasks if t.task.id == PARCEL)
    assert row_of(parcel, None).expected_late_s == 360
