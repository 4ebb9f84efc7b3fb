"""The collector of subscribed messages, on a fake session (no Zenoh network)."""

from __future__ import annotations

import threading

import pytest
import zenoh

from opportune.components.layer.testing import FakeSample, FakeSession
from opportune.components.runtime.collect import Collector
from opportune.schemas import topics
from opportune.schemas.codec import DecodeError, encode
from opportune.schemas.keys import Keys
from opportune.schemas.status import TaskState, TaskStatus

KEYS = Keys("collect-test")


def status(task_id: str, state: TaskState) -> TaskStatus:
    return TaskStatus(task_id=task_id, state=state, t_s=1)


def arrive(session: FakeSession, topic: topics.Topic, key: str, payload: bytes) -> None:
    session.subscribers[KEYS.of(topic)].callback(FakeSample(key, payload))  # type: ignore[misc]


def token(session: FakeSession, peer: str, up: bool) -> None:
    sample = FakeSample(KEYS.alive(peer), b"")
    sample.kind = zenoh.SampleKind.PUT if up else zenoh.SampleKind.DELETE
    watcher = next(w for w in session.watchers if w.key == KEYS.alive())
    watcher.callback(sample)  # type: ignore[misc]


def test_the_keys_come_from_the_table_and_each_sample_decodes_as_its_rows_type():
    session = FakeSession()
    with Collector(session, KEYS, (topics.STATUS, topics.POOL, topics.ALIVE), keep=True) as heard:  # type: ignore[arg-type]
        assert set(session.subscribers) == {KEYS.of(topics.STATUS), KEYS.of(topics.POOL)}
        assert [w.key for w in session.watchers] == [KEYS.alive()]
        arrive(session, topics.STATUS, KEYS.of(topics.STATUS, "t1"), encode(status("t1", "accepted")))
        token(session, "task", True)
        arrive(session, topics.STATUS, KEYS.of(topics.STATUS, "t1"), encode(status("t1", "scheduled")))
        token(session, "task", False)
        assert [s.state for s in heard.messages(topics.STATUS)] == ["accepted", "scheduled"]
        assert [(h.peer, h.up) for h in heard.heard(topics.ALIVE)] == [("task", True), ("task", False)]
        assert [h.topic.name for h in heard.heard()] == ["status", "alive", "status", "alive"]  # arrival order
        last = heard.last(topics.STATUS)
        assert last is not None and last.key == KEYS.of(topics.STATUS, "t1") and last.message().state == "scheduled"
        assert heard.last(topics.POOL) is None
    assert sorted(session.undeclared) == sorted([KEYS.of(topics.STATUS), KEYS.of(topics.POOL), KEYS.alive()])


def test_a_payload_that_is_not_its_topics_type_is_an_error_when_read_not_in_the_callback():
    session = FakeSession()
    heard = Collector(session, KEYS, (topics.STATUS,), keep=True)  # type: ignore[arg-type]
    arrive(session, topics.STATUS, KEYS.of(topics.STATUS, "t1"), b'{"task_id": "t1", "colour": "red"}')
    (sample,) = heard.heard()
    with pytest.raises(DecodeError):
        sample.message()
    heard.close()


def test_take_hands_each_sample_out_once_and_keeps_nothing_unless_told():
    session = FakeSession()
    live = Collector(session, KEYS, (topics.STATUS,))  # type: ignore[arg-type]
    assert live.take() == []
    for state in ("accepted", "scheduled"):
        arrive(session, topics.STATUS, KEYS.of(topics.STATUS, "t1"), encode(status("t1", state)))
    assert [h.message().state for h in live.take()] == ["accepted", "scheduled"]
    assert live.take() == [] and live.heard() == []  # handed out, not kept


def test_take_waits_for_the_next_sample():
    session = FakeSession()
    heard = Collector(session, KEYS, (topics.STATUS,), keep=True)  # type: ignore[arg-type]
    later = threading.Timer(
        0.05, arrive, (session, topics.STATUS, KEYS.of(topics.STATUS, "t2"), encode(status("t2", "accepted")))
    )
    later.start()
    got = heard.take(timeout_s=10.0)  # returns when the sample comes, not after 10 s
    later.join()
    assert [h.key for h in got] == [KEYS.of(topics.STATUS, "t2")]
    assert heard.take() == [] and len(heard.heard()) == 1  # kept: handed out once, still there


def test_a_queryable_cannot_be_collected():
    with pytest.raises(ValueError, match="task_service is a queryable"):
        Collector(FakeSession(), KEYS, (topics.TASK_SERVICE,))  # type: ignore[arg-type]
