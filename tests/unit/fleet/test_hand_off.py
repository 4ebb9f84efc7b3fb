"""The fleet peer's hand-off on the real layer classes, without processes (components/layer/testing.py):
a robot that does not answer gets the same hand-off again (its request id), then the next robot
is offered it, and the silent robot's pool is read and what it took there cancelled; a client's
retry of its own request id is answered with the first answer."""

from __future__ import annotations

import time
from typing import Any

import msgspec

from opportune.components.fleet.peer import FleetPeer
from opportune.components.layer.testing import MockLayer
from opportune.schemas.codec import decode
from opportune.schemas.pool import PooledTask, Snapshot, TaskPool
from opportune.schemas.requests import Accepted, Cancel, GetSnapshot, Submit, TaskLayerRequest, UserRequest
from opportune.schemas.schedule import Schedule
from opportune.schemas.task import Task
from tests.unit.cores import COFFEE


def _next_ask(fleet: MockLayer, key_end: str, seen: set[int], timeout_s: float = 10.0) -> Any:
    """The fleet's next ask on a key ending ``key_end`` (its worker asks from a thread of its own)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        fleet.run()
        for k, asked in enumerate(list(fleet.session.asked)):
            if k not in seen and asked.key.endswith(key_end):
                seen.add(k)
                return asked
        time.sleep(0.01)
    raise AssertionError(f"the fleet asked nothing on *{key_end} within {timeout_s} s: {[a.key for a in fleet.session.asked]}")


def test_a_silent_robot_gets_the_hand_off_again_then_the_next_robot_and_its_copy_is_cancelled():
    config = {"robot": "fl", "name": "user", "robots": ["r1", "r2"], "policy": "random", "seed": 1,
              "submit_timeout_s": 1.0, "submit_attempts": 3}  # fmt: skip
    with MockLayer(FleetPeer, config, now_s=10) as fleet:
        fleet.layer.reachable = frozenset({"r1", "r2"})  # (their tokens, seen)
        client = fleet.query("above", Submit(request=COFFEE, request_id="client-1"))
        seen: set[int] = set()
        first = _next_ask(fleet, "srv/user", seen)
        silent = first.key.split("/")[1]
        other = "r2" if silent == "r1" else "r1"
        hand = decode(first.payload, UserRequest)
        assert isinstance(hand, Submit) and hand.request_id == "fl.f1-DeliverDrink.0"
        fleet.expire(first)  # no answer: the robot took it, say, and its answer was lost
        for _ in range(2):  # sent again, the same id, to the same robot
            again = _next_ask(fleet, "srv/user", seen)
            assert again.key == first.key and decode(again.payload, UserRequest) == hand
            fleet.expire(again)
        offered = _next_ask(fleet, "srv/user", seen)
        assert offered.key == f"opportune/{other}/srv/user" and decode(offered.payload, UserRequest) == hand
        fleet.answer(offered, Accepted(task_id="t1-DeliverDrink"))
        # the client hears where it went; a retry of its request id gets the same answer
        deadline = time.monotonic() + 10
        while not client.replies and time.monotonic() < deadline:
            fleet.run()
            time.sleep(0.01)
        assert fleet.replies(client) == [Accepted(task_id="f1-DeliverDrink", robot=other)]
        retry = fleet.query("above", Submit(request=COFFEE, request_id="client-1"))
        fleet.run()
        assert fleet.replies(retry) == [Accepted(task_id="f1-DeliverDrink", robot=other)]
        # the silent robot's pool is read: it holds the task, which is cancelled there
        snapshot_ask = _next_ask(fleet, f"{silent}/srv/tasks", seen)
        assert isinstance(decode(snapshot_ask.payload, TaskLayerRequest), GetSnapshot)
        fleet.expire(snapshot_ask)  # still silent (its tokens up: a frozen layer): read again, later
        fleet.run()
        assert fleet.layer.unsure == {silent}
        fleet.layer.next_read = 0.0  # (UNSURE_READ_S passed)
        snapshot_ask = _next_ask(fleet, f"{silent}/srv/tasks", seen)
        made = Task(id="t7-DeliverDrink", request=COFFEE, subtasks=[], request_id=hand.request_id)
        made = msgspec.structs.replace(made, subtasks=fleet.layer.core.tasks["f1-DeliverDrink"].task.subtasks)
        pool = TaskPool(robot=silent, t_s=20, tasks=[PooledTask(task=made, state="accepted", since_s=12)])
        fleet.answer(snapshot_ask, Snapshot(pool=pool, schedule=Schedule(robot=silent)))
        cancel_ask = _next_ask(fleet, f"{silent}/srv/user", seen)
        cancel = decode(cancel_ask.payload, UserRequest)
        assert isinstance(cancel, Cancel) and cancel.task_id == "t7-DeliverDrink"
        assert f"placed f1-DeliverDrink on {other} after {silent} did not answer" in cancel.reason
        fleet.answer(cancel_ask, Accepted(task_id="t7-DeliverDrink"))
        assert fleet.layer.unsure == set()
