"""Exactly once across the user layer (issue 25, item 3): a client's submit and the user layer's
hand-off to the task layer each have their answers dropped, delayed and duplicated, the user
layer restarts on the way, and every request id ends as one task, held once, every answer
to it the same.

The user layer is the real peer on the layer classes without processes
(components/layer/testing.py); the task layer that answers it is the real task core
(a restart of the user layer keeps it, as a task layer with its journal would)."""

from __future__ import annotations

import random
from collections import Counter

import pytest

from opportune.components.layer.testing import FakeQuery, MockLayer
from opportune.components.task.core import TaskLayer
from opportune.components.user.once import Again, New, Once, Waits
from opportune.components.user.peer import UserPeer
from opportune.schemas.codec import decode
from opportune.schemas.requests import Accepted, AddTask, Rejected, Submit, TaskLayerRequest
from opportune.schemas.task import TaskRequest
from tests.unit.cores import OPTIONS

NOW = 10


def _request(k: int) -> TaskRequest:
    person = ("Alice", "Bob", "Carol")[k % 3]
    return TaskRequest(type="DeliverMessage", owner=f"owner{k}", latest_end_s=20_000 + k, priority=1 + k % 5,
                       params={"person": person})  # fmt: skip


class TaskSide:
    """The task layer the user layer hands down to: its real core, answering each ask
    (or dropping, delaying, duplicating the answer when the test says so)."""

    def __init__(self, office):
        self.core = TaskLayer(office, "r", OPTIONS)
        self.delayed: list = []

    def take(self, asked):
        request = decode(asked.payload, TaskLayerRequest)
        return self.core.add(request.task, NOW) if isinstance(request, AddTask) else self.core.snapshot(NOW)


def _user() -> MockLayer:
    return MockLayer(UserPeer, {"robot": "r", "name": "user", "task_timeout_s": 1.0}, now_s=NOW)


def _serve(user: MockLayer, side: TaskSide, rng: random.Random, chaos: bool) -> None:
    """Answer what the user layer asked: each answer given, lost (the task layer did the
    change, the answer never came), late (after the next round) or given twice."""
    asked, user.session.asked[:] = list(user.session.asked), []
    for a in side.delayed:
        user.answer(a, side.take(a))
    side.delayed = []
    for a in asked:
        fate = rng.choice(["given", "lost", "late", "twice"]) if chaos else "given"
        if fate == "late":
            side.delayed.append(a)
            continue
        answer = side.take(a)  # the task layer acts on it whatever becomes of its answer
        if fate == "lost":
            user.expire(a)
        else:
            user.answer(a, answer)
            if fate == "twice":
                user.answer(a, answer)


@pytest.mark.parametrize("seed", range(6))
def test_every_request_id_is_one_task_held_once_whatever_becomes_of_the_answers(office, seed):
    rng = random.Random(seed)
    side = TaskSide(office)
    ids = [f"client-{seed}-{k}" for k in range(12)]
    requests = {rid: _request(k) for k, rid in enumerate(ids)}
    seen: dict[str, list] = {rid: [] for rid in ids}  # every answer the client got, per id
    final: dict[str, object] = {}
    user = _user()
    for round_ in range(40):
        if round_ == 15:  # the user layer restarts: what it was asked and had not answered is lost
            user.host.close()
            user = _user()
        queries: list[tuple[str, FakeQuery]] = []
        for rid in ids:
            if rid in final:
                continue
            sends = 2 if rng.random() < 0.3 else 1  # a duplicate: the client sends it twice at once
            for _ in range(sends):
                queries.append((rid, user.query("above", Submit(request=requests[rid], request_id=rid))))
        for _ in range(3):
            user.run()
            _serve(user, side, rng, chaos=round_ < 30)
            user.run(ticks=2)
        user.layer.next_sync = 0.0  # its second's wait between reads, passed
        for rid, query in queries:
            for answer in user.replies(query):
                seen[rid].append(answer)
                if rng.random() < 0.4 and round_ < 30:
                    continue  # the client never got this answer: it sends the request again
                final[rid] = answer
        if len(final) == len(ids):
            break
    user.host.close()
    assert set(final) == set(ids), f"requests never answered: {sorted(set(ids) - set(final))}"
    holders = Counter(h.task.request_id for h in side.core.pool.kept.tasks.values())
    assert holders == Counter(ids), "each request id is exactly one task in the pool"
    for rid in ids:
        assert all(isinstance(a, Accepted) for a in seen[rid]), seen[rid]
        assert len(set(seen[rid])) == 1, f"{rid} got different answers: {seen[rid]}"
        (task_id,) = {a.task_id for a in seen[rid]}
        assert side.core.pool.kept.tasks[task_id].task.request_id == rid


def test_a_request_id_used_for_another_request_is_refused_and_makes_nothing(office):
    side = TaskSide(office)
    with _user() as user:
        first = user.query("above", Submit(request=_request(1), request_id="same"))
        for _ in range(2):
            user.run()
            _serve(user, side, random.Random(0), chaos=False)
        other = user.query("above", Submit(request=_request(2), request_id="same"))
        user.run()
        (accepted,) = user.replies(first)
        (refused,) = user.replies(other)
        assert isinstance(accepted, Accepted)
        assert isinstance(refused, Rejected) and refused.errors[0].code == "reused_request_id"
        assert "DeliverMessage for owner1" in refused.errors[0].detail
        assert len(side.core.pool.kept.tasks) == 1


def test_a_refusal_that_says_try_again_is_not_kept_and_a_final_one_is():
    once: Once[str] = Once()
    request = _request(0)
    assert once.arrive("a", request, "q1") == New()
    assert once.arrive("a", request, "q2") == Waits()
    full = decode(b'{"type":"rejected","errors":[{"code":"pool_full","detail":"full","where":"task"}]}', Rejected)
    assert once.answered("a", full, "q1") == ["q1", "q2"]
    assert once.arrive("a", request, "q3") == New()  # asked anew: nothing was made
    over = decode(b'{"type":"rejected","errors":[{"code":"window_over","detail":"over","where":"x"}]}', Rejected)
    assert once.answered("a", over, "q3") == ["q3"]
    assert once.arrive("a", request, "q4") == Again(over)
    small: Once[str] = Once(keep=2)
    for rid in ("x", "y", "z"):
        small.arrive(rid, request, rid)
        small.answered(rid, Accepted(task_id=rid), rid)
    assert list(small.answers) == ["y", "z"]  # the oldest answers go first
