"""The chaos test's checks over hand-made message sequences: each check passes a
run that keeps its promise and fails, with the task or subtask named, each
way a run can break it."""

from __future__ import annotations

from opportune.components.bench.chaos.checks import Alive, Seen, check
from opportune.schemas.commands import InterruptSubtask, StartSubtask
from opportune.schemas.pool import PooledTask, Snapshot, TaskPool
from opportune.schemas.requests import Accepted, Rejected, Submit
from opportune.schemas.schedule import Schedule
from opportune.schemas.state import FinishedSubtask, RobotState, RunningSubtask
from opportune.schemas.status import TaskStatus
from opportune.schemas.task import Subtask, Task, TaskRequest

REQUEST = TaskRequest(type="GoTo", owner="Grace", latest_end_s=3000, params={"room": "Lab"})


def sub(sid: str) -> Subtask:
    task_id = sid.split(".")[0]
    return Subtask(
        id=sid,
        task_id=task_id,
        type="Visit",
        owner="Grace",
        start_location="Lab",
        end_location="Lab",
        earliest_start_s=0,
        latest_end_s=3000,
        priority=1,
        operation_s=60,
    )


def start(sid: str, t: int) -> StartSubtask:
    return StartSubtask(subtask=sub(sid), t_s=t, expected_end_s=t + 100)


def state(
    t: int, running: str | None = None, finished: str | None = None, outcome: str = "done"
) -> RobotState:
    return RobotState(
        t_s=t,
        location="Lab",
        running=RunningSubtask(subtask_id=running, started_at_s=t, expected_end_s=t + 100, end_location="Lab")
        if running
        else None,
        finished=FinishedSubtask(subtask_id=finished, outcome=outcome, t_s=t) if finished else None,  # type: ignore[arg-type]
    )


def status(task_id: str, st: str, t: int, reason: str = "") -> TaskStatus:
    return TaskStatus(task_id=task_id, state=st, t_s=t, reason=reason)  # type: ignore[arg-type]


def pooled(task_id: str, st: str, reason: str = "") -> PooledTask:
    task = Task(id=task_id, request=REQUEST, subtasks=[sub(f"{task_id}.visit")])
    return PooledTask(task=task, state=st, reason=reason)  # type: ignore[arg-type]


def snapshot(*tasks: PooledTask) -> Snapshot:
    return Snapshot(pool=TaskPool(tasks=list(tasks)), schedule=Schedule(), state=state(3000))


def seq(*messages: object) -> list[Seen]:
    """Messages in the order received, each seen at its own time (or one second after the last)."""
    out, t = [], 0.0
    for m in messages:
        t = float(getattr(m, "t_s", t + 1))
        out.append(Seen(t=t, message=m))  # type: ignore[arg-type]
    return out


def good_run() -> list[Seen]:
    """Two tasks: t1 done, t2 cancelled with a reason; t1's subtask then t2's, one after the other."""
    return seq(
        Submit(request=REQUEST),
        Accepted(task_id="t1-GoTo"),
        status("t1-GoTo", "accepted", 10),
        Submit(request=REQUEST),
        Accepted(task_id="t2-GoTo"),
        status("t2-GoTo", "accepted", 11),
        start("t1-GoTo.visit", 20),
        state(21, running="t1-GoTo.visit"),
        status("t1-GoTo", "running", 20),
        state(200, finished="t1-GoTo.visit"),
        status("t1-GoTo", "done", 200),
        start("t2-GoTo.visit", 200),
        state(201, running="t2-GoTo.visit", finished="t1-GoTo.visit"),
        InterruptSubtask(subtask_id="t2-GoTo.visit", t_s=250, reason="a VIP"),
        state(250, finished="t2-GoTo.visit", outcome="interrupted"),
        status("t2-GoTo", "cancelled", 250, reason="cancelled for the VIP"),
        # a rejected request is no task of the robot's
        Rejected(errors=[]),
        status("t3-Nope", "rejected", 260, reason="unknown type"),
    )


FINAL = snapshot(pooled("t1-GoTo", "done"), pooled("t2-GoTo", "cancelled", "cancelled for the VIP"))


def test_a_run_that_keeps_every_promise_passes():
    verdict = check(good_run(), FINAL)
    assert verdict.ok, verdict.findings
    assert verdict.of("kept_word") == []  # t3, rejected and nothing else, broke no word
    assert verdict.accepted == ["t1-GoTo", "t2-GoTo"]
    assert set(verdict.checked) == {"t1-GoTo", "t2-GoTo"}  # not the rejected t3
    assert verdict.outcomes == {"done": 1, "cancelled": 1}


# -- ended --------------------------------------------------------------------
def test_a_task_whose_last_status_is_not_over_fails_ended():
    seen = good_run()[:11]  # up to t1 done: t2 never started
    final = snapshot(pooled("t1-GoTo", "done"), pooled("t2-GoTo", "scheduled"))
    verdict = check(seen, final)
    ended = verdict.of("ended")
    assert [f.subject for f in ended] == ["t2-GoTo"]
    assert "last status accepted at 11 s" in ended[0].detail
    assert "the task layer holds it scheduled" in ended[0].detail


def test_cancelled_without_a_reason_fails_ended():
    seen = [*good_run(), Seen(t=300, message=status("t2-GoTo", "cancelled", 300, reason=""))]
    final = snapshot(pooled("t1-GoTo", "done"), pooled("t2-GoTo", "cancelled", ""))
    ended = check(seen, final).of("ended")
    assert [f.subject for f in ended] == ["t2-GoTo"]
    assert "with no reason" in ended[0].detail


def test_a_status_that_disagrees_with_the_pool_fails_ended():
    # the user layer said done, but the task layer still has the task to do
    final = snapshot(pooled("t1-GoTo", "scheduled"), pooled("t2-GoTo", "cancelled", "cancelled for the VIP"))
    ended = check(good_run(), final).of("ended")
    assert [f.subject for f in ended] == ["t1-GoTo"]
    assert "holds it scheduled" in ended[0].detail


def test_a_task_the_pool_ended_but_its_status_never_said_so_fails_ended():
    seen = [s for s in good_run() if s.message != status("t1-GoTo", "done", 200)]
    ended = check(seen, FINAL).of("ended")
    assert [f.subject for f in ended] == ["t1-GoTo"]
    assert "last status running at 20 s" in ended[0].detail and "holds it done" in ended[0].detail


def test_an_accepted_task_without_any_status_fails_ended():
    seen = [*good_run(), Seen(t=300, message=Accepted(task_id="t4-GoTo"))]
    final = snapshot(*FINAL.pool.tasks, pooled("t4-GoTo", "done"))
    ended = check(seen, final).of("ended")
    assert [f.subject for f in ended] == ["t4-GoTo"]
    assert "no status was ever published" in ended[0].detail


# -- vanished -----------------------------------------------------------------
def test_an_accepted_task_missing_from_the_final_pool_vanished():
    final = snapshot(pooled("t2-GoTo", "cancelled", "cancelled for the VIP"))  # t1 is gone
    verdict = check(good_run(), final)
    vanished = verdict.of("vanished")
    assert [f.subject for f in vanished] == ["t1-GoTo"]
    assert "after it had ended" in vanished[0].detail and "last status done at 200 s" in vanished[0].detail


def test_a_task_lost_while_under_way_says_what_was_last_seen():
    seen = good_run()[:9]  # up to t1 running
    final = snapshot()  # a task layer that came back empty
    verdict = check(seen, final)
    vanished = {f.subject: f.detail for f in verdict.of("vanished")}
    assert set(vanished) == {"t1-GoTo", "t2-GoTo"}
    assert "while under way" in vanished["t1-GoTo"] and "last status running at 20 s" in vanished["t1-GoTo"]
    assert {f.subject for f in verdict.of("ended")} == {"t1-GoTo", "t2-GoTo"}


def test_a_task_accepted_only_by_a_reply_is_tracked_too():
    # the user layer died after replying: no status, nothing in the pool
    seen = [*good_run(), Seen(t=300, message=Accepted(task_id="t9-GoTo"))]
    verdict = check(seen, FINAL)
    assert [f.subject for f in verdict.of("vanished")] == ["t9-GoTo"]


def test_no_final_snapshot_fails_vanished():
    vanished = check(good_run(), None).of("vanished")
    assert len(vanished) == 1 and "no snapshot" in vanished[0].detail


# -- kept word ----------------------------------------------------------------
def test_a_rejected_task_that_runs_anyway_breaks_its_word():
    # the user layer said nothing was accepted (the task layer did not answer in
    # time), but the task layer held it and the robot did it
    seen = [
        *good_run(),
        Seen(t=300, message=Rejected(errors=[])),
        Seen(t=300, message=status("t4-GoTo", "rejected", 300, reason="no answer from the task layer")),
        Seen(t=320, message=status("t4-GoTo", "scheduled", 320)),
        Seen(t=400, message=status("t4-GoTo", "done", 400)),
    ]
    final = snapshot(*FINAL.pool.tasks, pooled("t4-GoTo", "done"))
    verdict = check(seen, final)
    word = verdict.of("kept_word")
    assert [f.subject for f in word] == ["t4-GoTo"]
    assert "told rejected at 300 s (no answer from the task layer), then scheduled at 320 s" in word[0].detail
    assert verdict.of("ended") == [] and verdict.of("vanished") == []


def test_an_accepted_task_told_rejected_later_breaks_its_word():
    # a restarted user layer gave a new request an id in use: the old task is told "rejected"
    seen = [*good_run(), Seen(t=300, message=status("t1-GoTo", "rejected", 300, reason="duplicate_task"))]
    seen.append(Seen(t=310, message=status("t1-GoTo", "done", 200)))  # the next pool puts it right
    word = check(seen, FINAL).of("kept_word")
    assert [f.subject for f in word] == ["t1-GoTo"]
    assert "told accepted at 10 s, then rejected at 300 s" in word[0].detail
    only_reply = seq(Accepted(task_id="t7-GoTo"), status("t7-GoTo", "rejected", 5, reason="?"))
    assert "accepted by its reply" in check(only_reply, None).of("kept_word")[0].detail


# -- one at a time ------------------------------------------------------------
def test_a_start_while_another_subtask_runs_fails():
    seen = seq(
        Accepted(task_id="t1-GoTo"),
        start("t1-GoTo.visit", 20),
        state(21, running="t1-GoTo.visit"),
        start("t2-GoTo.visit", 60),  # t1's visit neither finished nor interrupted
        state(200, finished="t1-GoTo.visit"),
    )
    found = check(seen, None).of("one_at_a_time")
    assert [f.subject for f in found] == ["t2-GoTo.visit"]
    assert "t1-GoTo.visit (started 20 s)" in found[0].detail and "ended only at 200 s" in found[0].detail


def test_a_start_while_another_never_ended_fails():
    seen = seq(start("t1-GoTo.visit", 20), start("t2-GoTo.visit", 60))
    found = check(seen, None).of("one_at_a_time")
    assert len(found) == 1 and "no end of it was ever seen" in found[0].detail


def test_a_start_after_the_end_is_fine_even_if_seen_before_the_end():
    # the task layer's command can reach the observer before the robot's state it reacted to
    seen = seq(
        start("t1-GoTo.visit", 20),
        start("t2-GoTo.visit", 200),
        state(200, running="t2-GoTo.visit", finished="t1-GoTo.visit"),
    )
    assert check(seen, None).of("one_at_a_time") == []


def test_an_interrupt_or_the_robots_death_ends_a_subtask():
    interrupted = seq(
        start("t1-GoTo.visit", 20),
        InterruptSubtask(subtask_id="t1-GoTo.visit", t_s=50),
        start("t2-GoTo.visit", 50),
    )
    assert check(interrupted, None).of("one_at_a_time") == []
    died = [
        Seen(t=20, message=start("t1-GoTo.visit", 20)),
        Seen(t=40.5, message=Alive(peer="subtask", up=False)),
        Seen(t=42, message=Alive(peer="subtask", up=True)),
        Seen(t=45, message=start("t2-GoTo.visit", 45)),
    ]
    assert check(died, None).of("one_at_a_time") == []
    # another peer's death ends nothing
    other = [*died[:1], Seen(t=40.5, message=Alive(peer="task", up=False)), died[-1]]
    assert len(check(other, None).of("one_at_a_time")) == 1


def test_the_same_start_sent_again_is_one_run():
    seen = seq(start("t1-GoTo.visit", 20), start("t1-GoTo.visit", 30), state(100, finished="t1-GoTo.visit"))
    assert check(seen, None).of("one_at_a_time") == []


def test_the_robot_reporting_a_new_subtask_without_finishing_the_last_fails():
    seen = seq(state(20, running="t1-GoTo.visit"), state(30, running="t2-GoTo.visit"))
    found = check(seen, None).of("one_at_a_time")
    assert [f.subject for f in found] == ["t2-GoTo.visit"]
    assert "without reporting t1-GoTo.visit finished" in found[0].detail
    finished = seq(
        state(20, running="t1-GoTo.visit"), state(30, running="t2-GoTo.visit", finished="t1-GoTo.visit")
    )
    assert check(finished, None).of("one_at_a_time") == []
    restarted = [
        Seen(t=20, message=state(20, running="t1-GoTo.visit")),
        Seen(t=25, message=Alive(peer="subtask", up=False)),
        Seen(t=30, message=state(30, running="t2-GoTo.visit")),
    ]
    assert check(restarted, None).of("one_at_a_time") == []
