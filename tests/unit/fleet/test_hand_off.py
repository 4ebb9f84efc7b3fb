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


def _read_pools(fleet: MockLayer, pools: dict[str, list[PooledTask]], seen: set[int]) -> None:
    """Answer the starting fleet's reads of its robots' pools (it holds submits until then)."""
    for _ in pools:
        asked = _next_ask(fleet, "srv/tasks", seen)
        robot = asked.key.split("/")[1]
        assert isinstance(decode(asked.payload, TaskLayerRequest), GetSnapshot)
        pool = TaskPool(robot=robot, t_s=10, tasks=pools[robot])
        fleet.answer(asked, Snapshot(pool=pool, schedule=Schedule(robot=robot)))
    fleet.run()


def test_a_silent_robot_gets_the_hand_off_again_then_the_next_robot_and_its_copy_is_cancelled():
    config = {"robot": "fl", "name": "user", "robots": ["r1", "r2"], "policy": "random", "seed": 1,
              "submit_timeout_s": 1.0, "submit_attempts": 3}  # fmt: skip
    with MockLayer(FleetPeer, config, now_s=10) as fleet:
        fleet.layer.reachable = frozenset({"r1", "r2"})  # (their tokens, seen)
        client = fleet.query("above", Submit(request=COFFEE, request_id="client-1"))
        seen: set[int] = set()
        _read_pools(fleet, {"r1": [], "r2": []}, seen)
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


def test_a_starting_fleet_holds_requests_until_it_has_taken_back_its_robots_tasks():
    config = {"robot": "fl", "name": "user", "robots": ["r1", "r2"], "policy": "random", "seed": 1,
              "submit_timeout_s": 1.0, "recover_timeout_s": 60.0}  # fmt: skip
    with MockLayer(FleetPeer, config, now_s=10) as fleet:
        fleet.layer.reachable = frozenset({"r1", "r2"})
        seen: set[int] = set()
        cancel = fleet.query("above", Cancel(task_id="f7-DeliverDrink"))
        submit = fleet.query("above", Submit(request=COFFEE, request_id="client-2"))
        fleet.run()
        assert fleet.replies(cancel) == [] and fleet.replies(submit) == []  # held: nothing is known yet
        assert not any(a.key.endswith("srv/user") for a in fleet.session.asked)
        on_r2 = Task(id="t3-DeliverDrink", request=COFFEE, subtasks=[], request_id="fl.f7-DeliverDrink.0")
        _read_pools(fleet, {"r1": [], "r2": [PooledTask(task=on_r2, state="running", since_s=8)]}, seen)
        # taken back: its status published again, its cancel forwarded to r2 under r2's id
        assert [(s.task_id, s.state) for s in fleet.published("up")] == [("f7-DeliverDrink", "running")]
        forwarded = _next_ask(fleet, "r2/srv/user", seen)
        assert decode(forwarded.payload, UserRequest) == Cancel(task_id="t3-DeliverDrink")
        # the new request counts on past it, with a hand-off id never used
        hand = _next_ask(fleet, "srv/user", seen)
        assert decode(hand.payload, UserRequest).request_id == "fl.f1008-DeliverDrink.0"
        fleet.answer(forwarded, Accepted(task_id="t3-DeliverDrink"))
        fleet.run()
        assert fleet.replies(cancel) == [Accepted(task_id="f7-DeliverDrink", robot="r2")]


def test_a_robot_not_read_in_time_is_read_when_it_comes_and_a_cancel_meanwhile_says_try_again():
    config = {"robot": "fl", "name": "user", "robots": ["r1", "r2"], "policy": "random", "seed": 1,
              "submit_timeout_s": 1.0, "recover_timeout_s": 0.2}  # fmt: skip
    with MockLayer(FleetPeer, config, now_s=10) as fleet:
        seen: set[int] = set()
        _read_pools(fleet, {"r1": []}, seen)  # r2 does not answer
        time.sleep(0.3)
        fleet.run()
        assert fleet.layer.recovered and fleet.layer.unread == {"r2"}
        cancel = fleet.query("above", Cancel(task_id="f4-GoTo"))
        fleet.run()
        (refused,) = fleet.replies(cancel)
        assert refused.errors[0].code == "unavailable" and "r2" in refused.errors[0].detail
        fleet.layer.next_read = 0.0  # (UNSURE_READ_S passed) r2 is read again, and answers
        on_r2 = Task(id="t1-DeliverDrink", request=COFFEE, subtasks=[], request_id="fl.f4-DeliverDrink.1")
        _read_pools(fleet, {"r2": [PooledTask(task=on_r2, state="done", since_s=9)]}, seen)
        assert fleet.layer.unread == set()
        assert ("f4-DeliverDrink", "done") in [(s.task_id, s.state) for s in fleet.published("up")]
