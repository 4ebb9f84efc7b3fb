"""The user peer's glue on the real layer classes (components/layer/testing.py), without processes: it replies
once the task layer answered, statuses first; a task the task layer took is never told rejected."""

from __future__ import annotations

import msgspec

from opportune.components.bench.fuzz.payloads import TASK
from opportune.components.layer.testing import MockLayer
from opportune.components.user.peer import UserPeer
from opportune.schemas.pool import PooledTask, Snapshot, TaskPool
from opportune.schemas.records import Refused
from opportune.schemas.requests import Accepted, Rejected, Submit
from opportune.schemas.schedule import Schedule
from opportune.schemas.state import RobotState
from opportune.schemas.task import TaskRequest

GOTO = TaskRequest(type="GoTo", owner="Ann", latest_end_s=3600, params={"room": "Lab"})


def _pool(*task_ids: str) -> Snapshot:
    """A snapshot of a task layer whose pool holds ``task_ids``."""
    tasks = [PooledTask(task=msgspec.structs.replace(TASK, id=t), state="accepted", since_s=10) for t in task_ids]
    return Snapshot(pool=TaskPool(robot="r", t_s=10, tasks=tasks), schedule=Schedule(),
                    state=RobotState(location="Home"))  # fmt: skip


def test_the_user_layer_replies_when_the_task_layer_has_answered_and_statuses_come_first():
    with MockLayer(UserPeer, {"robot": "r", "name": "user"}, now_s=10) as user:
        query = user.query("above", Submit(request=GOTO))
        user.run()
        (sync,) = user.session.asked  # a user layer first reads the task layer's pool
        assert query.replies == []  # held until the pool is read: no id is given out before
        user.answer(sync, Snapshot(pool=TaskPool(robot="r", t_s=10, tasks=[]), schedule=Schedule(),
                                   state=RobotState(location="Home")))  # fmt: skip
        user.run()
        add = user.session.asked[-1]
        assert add.key.endswith("srv/tasks") and query.replies == []
        user.answer(add, Accepted(task_id="t1-GoTo"))
        user.run()
        assert user.replies(query) == [Accepted(task_id="t1-GoTo")]
        assert [s.state for s in user.published("up")] == ["accepted"]
        log = [what for what, key, _ in user.session.log if what in ("put", "reply") and "status" in key or what == "reply"]
        assert log == ["put", "reply"], "the status is published before the client hears accepted"
        assert user.published("requests") == [Submit(request=GOTO)]
        assert user.published("replies") == [Accepted(task_id="t1-GoTo")]


def test_a_rejected_submission_names_its_status_and_a_bad_payload_is_refused_by_its_size():
    with MockLayer(UserPeer, {"robot": "r", "name": "user"}, now_s=10) as user:
        user.layer.synced = True  # the pool was read already
        bad = TaskRequest(type="DeliverDrink", owner="Zed", latest_end_s=900, params={"person": "Zed"})
        query = user.query("above", Submit(request=bad))
        user.run()
        (reply,) = user.replies(query)
        assert isinstance(reply, Rejected) and reply.task_id == "t1-DeliverDrink"
        assert [(s.task_id, s.state) for s in user.published("up")] == [("t1-DeliverDrink", "rejected")]
        junk = b'{"type": "submit", "request": {"type": "GoTo", "prority": 50}}' + b" " * 1000
        query = user.query("above", None, raw=junk)
        user.run()
        (reply,) = user.replies(query)
        assert isinstance(reply, Rejected) and reply.task_id is None
        assert reply.errors[0].code == "invalid_field" and reply.errors[0].where == "$.request.prority"
        (refused,) = user.published("refused")
        assert isinstance(refused, Refused) and refused.size_bytes == len(junk) and refused.peer == "user"
        assert user.published("requests") == [Submit(request=bad)]  # the junk is not recorded as a request
        assert not any(what == "ask" for what, _, _ in user.session.log)  # nothing reached the task layer


def test_a_task_the_task_layer_took_without_answering_is_accepted_never_rejected():
    # The task layer saved the task and died before replying (a SIGKILL between the two):
    # the owner must not be told "rejected" and then see the restarted layer run it.
    with MockLayer(UserPeer, {"robot": "r", "name": "user"}, now_s=10) as user:
        user.layer.synced = True
        query = user.query("above", Submit(request=GOTO))
        user.run()
        (add,) = user.session.asked
        user.expire(add)
        user.run()
        assert query.replies == [] and user.published("up") == []  # nothing said on a guess
        sync = user.session.asked[-1]
        assert sync.key.endswith("srv/tasks") and sync is not add  # the pool is read again
        user.answer(sync, _pool("t1-GoTo"))
        user.run()
        assert user.replies(query) == [Accepted(task_id="t1-GoTo")]
        assert "rejected" not in [s.state for s in user.published("up")]
        assert user.published("up")[-1].state == "accepted"


def test_a_task_that_never_reached_the_task_layer_is_handed_down_again_then_rejected():
    with MockLayer(UserPeer, {"robot": "r", "name": "user"}, now_s=10) as user:
        user.layer.synced = True
        query = user.query("above", Submit(request=GOTO))
        user.run()
        adds = 0
        for _ in range(10):
            asked = user.session.asked[-1]
            if b'"add"' in asked.payload:  # an AddTask (a snapshot's ask is tagged "snapshot")
                adds += 1
                user.expire(asked)  # no answer, again
            else:
                user.answer(asked, _pool())  # the pool does not hold it
            user.run()
            if query.replies:
                break
        (reply,) = user.replies(query)
        assert adds == 3 and isinstance(reply, Rejected) and reply.errors[0].code == "no_answer"
        assert [s.state for s in user.published("up")] == ["rejected"]


def test_a_rejected_request_is_kept_whole_in_its_status_and_told_on_srv_user():
    """Two requests missing a parameter and one the task layer refuses: each status carries the
    request as asked and every fault with its code and place, and GetHistory tells all three,
    at once (before the pool is read too), without recording the question."""
    from opportune.schemas.common import Error
    from opportune.schemas.requests import GetHistory, History

    with MockLayer(UserPeer, {"robot": "r", "name": "user"}, now_s=10) as user:
        user.layer.synced = True
        carry = TaskRequest(type="Transport", owner="Ann", earliest_start_s=60, latest_end_s=1800, priority=4,
                            params={"object": "Parcel"})  # fmt: skip
        note = TaskRequest(type="DeliverMessage", owner="Bob", latest_end_s=900, params={})
        for request in (carry, note):
            user.query("above", Submit(request=request))
            user.run()
        full = user.query("above", Submit(request=GOTO))
        user.run()
        (add,) = user.session.asked
        user.answer(add, Rejected(errors=[Error(code="pool_full", detail="100 tasks", where="pool")]))
        user.run()
        statuses = user.published("up")
        assert [(s.task_id, s.state) for s in statuses] == [
            ("t1-Transport", "rejected"), ("t2-DeliverMessage", "rejected"), ("t3-GoTo", "rejected")]
        assert [s.request for s in statuses] == [carry, note, GOTO]  # the request as asked, whole
        transport = statuses[0].errors
        assert {e.code for e in transport} == {"missing_parameter"} and all(e.where for e in transport)
        assert [e.code for e in statuses[1].errors] == ["missing_parameter"]
        assert [(e.code, e.where) for e in statuses[2].errors] == [("pool_full", "pool")]
        assert user.replies(full) == [Rejected(errors=statuses[2].errors, task_id="t3-GoTo")]
        recorded = len(user.published("requests"))
        user.layer.synced = False  # a history is answered while unsynced too
        asked = user.query("above", GetHistory())
        user.run()
        (history,) = user.replies(asked)
        assert isinstance(history, History)
        assert [(r.task_id, r.request, r.errors, r.t_s) for r in history.rejected] == [
            (s.task_id, s.request, s.errors, 10) for s in statuses]
        assert len(user.published("requests")) == recorded  # a question that changes nothing is not recorded
