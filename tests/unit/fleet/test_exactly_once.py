"""The fleet's hand-off to a robot, exactly once (issue 25, item 3): each hand-off carries a
request id of its own, the same on every retry to that robot, so a retry whose first answer
was lost gets that answer; a robot that never answered, and took the task meanwhile, has it
cancelled there once its pool is read (``Fleet.strays``), so one robot holds it."""

from __future__ import annotations

import msgspec

from opportune.components.fleet.core import Fleet
from opportune.components.user.core import Faults
from opportune.schemas.requests import Accepted
from tests.unit.cores import COFFEE
from tests.unit.fleet.test_core import robot_world


def _hand(world, request, request_id: str):
    """What a robot's user layer does with the fleet's submit: name it, decompose it, hand it down."""
    task_id, task = world.user.new_task(request, world.now, request_id, None)
    assert not isinstance(task, Faults)
    return world.task.add(task, world.now)


def _active(world) -> list[str]:
    return [h.task.id for h in world.task.pool.kept.tasks.values() if h.state in ("accepted", "scheduled", "running")]


def test_a_retried_hand_off_is_answered_as_the_first_and_makes_one_task(office):
    fleet = Fleet(["r1", "r2"], robot_world(office, "r1").user.catalog, office)
    r1 = robot_world(office, "r1")
    task_id, task = fleet.new_task(COFFEE, 0)
    hand_off = fleet.hand_off_id("fleet", task_id)
    assert hand_off == "fleet.f1-DeliverDrink.0" and fleet.hand_off_id("fleet", task_id) == hand_off
    first = _hand(r1, COFFEE, hand_off)  # its answer is lost on the way back
    again = _hand(r1, COFFEE, hand_off)  # the retry, the same id
    assert first == again == Accepted(task_id="t1-DeliverDrink")
    assert _active(r1) == ["t1-DeliverDrink"]


def test_a_robot_that_did_not_answer_has_the_task_cancelled_once_the_next_one_took_it(office):
    r1, r2 = robot_world(office, "r1"), robot_world(office, "r2")
    fleet = Fleet(["r1", "r2"], r1.user.catalog, office)
    task_id, task = fleet.new_task(COFFEE, 0)
    hand_off = fleet.hand_off_id("fleet", task_id)
    _hand(r1, COFFEE, hand_off)  # r1 took it; every answer of its was lost: the fleet moved on
    took = _hand(r2, COFFEE, hand_off)
    assert isinstance(took, Accepted)
    fleet.assigned(task_id, "r2", took.task_id, [], 0)
    assert len(_active(r1)) + len(_active(r2)) == 2  # held twice, until r1's pool is read
    assert fleet.strays("r2", r2.task.task_pool(0).tasks) == []  # where it is placed: no stray
    strays = fleet.strays("r1", r1.task.task_pool(0).tasks)
    assert strays == [("t1-DeliverDrink", "the fleet placed f1-DeliverDrink on r2 after r1 did not answer its hand-off")]
    for robot_task_id, why in strays:  # the fleet cancels it there
        assert isinstance(r1.task.cancel(robot_task_id, why, 1), Accepted)
    assert _active(r1) == [] and _active(r2) == [took.task_id]
    assert fleet.strays("r1", r1.task.task_pool(1).tasks) == []  # cancelled: nothing more to do


def test_a_hand_off_still_under_way_and_others_tasks_are_no_strays(office):
    r1 = robot_world(office, "r1")
    fleet = Fleet(["r1", "r2"], r1.user.catalog, office)
    task_id, _ = fleet.new_task(COFFEE, 0)
    _hand(r1, COFFEE, fleet.hand_off_id("fleet", task_id))
    _hand(r1, msgspec.structs.replace(COFFEE, owner="Bob"), "someone-elses-id")
    _hand(r1, msgspec.structs.replace(COFFEE, owner="Carol"), "fleet.f9-DeliverDrink.0")  # not one we sent
    assert fleet.strays("r1", r1.task.task_pool(0).tasks) == []  # placing: the worker awaits r1's answer
    refused_id, _ = fleet.new_task(msgspec.structs.replace(COFFEE, owner="Dave"), 0)
    _hand(r1, msgspec.structs.replace(COFFEE, owner="Dave"), fleet.hand_off_id("fleet", refused_id))
    fleet.rejected(refused_id, [], 0, COFFEE)  # no robot answered: its owner was told rejected
    (stray,) = fleet.strays("r1", r1.task.task_pool(0).tasks)
    assert stray[1] == f"the fleet refused {refused_id} after r1 did not answer its hand-off"
