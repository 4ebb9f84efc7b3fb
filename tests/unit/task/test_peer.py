"""The task peer's glue on the real layer classes (components/layer/testing.py), without processes: save before
``accepted``, publish before replying, solves asked without waiting."""

from __future__ import annotations

import logging

from opportune.components.bench.fuzz.payloads import TASK
from opportune.components.layer.testing import MockLayer
from opportune.components.task.journal import Journal
from opportune.components.task.peer import TaskPeer
from opportune.schemas.common import Error
from opportune.schemas.pool import TaskPool
from opportune.schemas.requests import Accepted, AddTask
from opportune.schemas.state import RobotState


def test_the_task_layer_saves_before_it_says_accepted_and_publishes_before_it_replies(tmp_path):
    journal = tmp_path / "j.sqlite"
    seen_on_disk: list[int] = []

    def look() -> None:  # just before the reply goes out: is the task on disk already?
        other = Journal(journal, 0.0)  # a second reader, as a restarted task layer would be
        saved = other.load()
        other.close()
        seen_on_disk.append(len(saved.tasks) if saved is not None else 0)

    with MockLayer(TaskPeer, {"robot": "r", "name": "task", "journal": str(journal)}, now_s=5) as task:
        task.session.before_reply = look
        task.sample("below_state", RobotState(robot="r", t_s=5, location="Home"))
        query = task.query("above", AddTask(task=TASK))
        task.run()
        assert task.replies(query) == [Accepted(task_id=TASK.id)]
        assert seen_on_disk == [1], "the reply went out before the journal held the task"
        log = [(what, key.rsplit("/", 2)[-1]) for what, key, _ in task.session.log]
        assert log.index(("put", "pool")) < log.index(("reply", "tasks")), "the pool after the reply"
        assert task.published("up")[-1].tasks[0].task.id == TASK.id


def test_the_task_layer_asks_its_solve_without_waiting_and_takes_the_answer_on_its_loop(tmp_path):
    with MockLayer(TaskPeer, {"robot": "r", "name": "task", "journal": "none"}, now_s=5) as task:
        task.sample("below_state", RobotState(robot="r", t_s=5, location="Home"))
        task.query("above", AddTask(task=TASK))
        task.run(ticks=2)
        solves = [a for a in task.session.asked if a.key.endswith("srv/solve")]
        assert len(solves) == 1  # asked, and the loop went on (the test is still here)
        assert task.published("solve_requests")[-1].subtasks[0].task_id == TASK.id
        task.expire(solves[0])  # no scheduler answers: the task waits, nothing is cancelled
        task.run()
        (pool,) = task.published("up")[-1:]
        assert isinstance(pool, TaskPool) and pool.tasks[0].state == "accepted"


def test_a_solve_that_nothing_serves_says_whether_the_scheduler_was_ever_heard(caplog):
    unserved = Error(code="unavailable", detail="nothing serves it within 7.0 s", where="opportune/r/srv/solve")
    config = {"robot": "r", "name": "task", "journal": "none"}
    with MockLayer(TaskPeer, config, now_s=5) as task, caplog.at_level(logging.ERROR, logger="opportune.task"):
        task.layer.on_solved(unserved)  # no token yet: the scheduler is down, or no link reaches it
        task.layer.on_scheduler(True, "opportune/r/alive/scheduler")
        task.layer.on_solved(unserved)  # heard, yet its srv/solve is not
        task.layer.on_solved(Error(code="no_answer", detail="no answer within 7.0 s", where="x"))
    failed = [r.getMessage() for r in caplog.records if r.getMessage().startswith("solve failed")]
    assert failed == [
        "solve failed: nothing serves it within 7.0 s"
        " (the scheduler's token was never heard here: it is not running, or no link reaches it)",
        "solve failed: nothing serves it within 7.0 s (the scheduler's token is heard here, its srv/solve is not)",
        "solve failed: no answer within 7.0 s",
    ]
