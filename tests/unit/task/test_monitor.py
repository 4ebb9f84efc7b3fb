"""The monitor core driven with scripted states: which parameter changes
become which events, for which tasks, and that only changed parameters are
looked up."""

from __future__ import annotations

from opportune.components.domain.building import find_map
from opportune.components.domain.catalog import find_catalog
from opportune.components.task.monitor import TIMEOUT_GRACE_S, Monitor
from opportune.schemas.events import Failure, Opportunity
from opportune.schemas.state import Path, RobotState
from opportune.schemas.task import Task, TaskRequest

OFFICE = find_map("office")


CATALOG = find_catalog()


def task(task_id: str, type_: str, **params: str) -> Task:
    request = TaskRequest(type=type_, owner="Alice", latest_end_s=3600, params=params)
    return Task(id=task_id, request=request, subtasks=CATALOG.decompose(request, task_id, OFFICE))


def watching(*tasks: Task) -> Monitor:
    m = Monitor()
    for t in tasks:
        m.watch(t)
    m.check(RobotState(location="Home", t_s=0), {})  # the baseline
    return m


COFFEE = task("c", "DeliverDrink", person="Alice")


NOTE = task("n", "DeliverMessage", person="Bob")


VIP = task("v", "AttendVIP", person="Ivan")


def test_a_vip_is_a_domain_opportunity_of_every_task_that_lists_it():
    m = watching(COFFEE, NOTE, VIP)
    events = m.check(RobotState(location="Home", t_s=10, vip_present=True, people_seen={"Ivan": "Lobby"}), {})
    vip = [e for e in events if e.parameter == "vip"]
    assert len(vip) == 1 and isinstance(vip[0], Opportunity) and vip[0].scope == "domain"
    assert vip[0].tasks == ["c", "n"]  # the VIP task itself does not list it
    assert (
        m.check(RobotState(location="Home", t_s=11, vip_present=True, people_seen={"Ivan": "Lobby"}), {})
        == []
    )


def test_a_blocked_path_is_a_domain_failure_and_an_unblock_is_no_event():
    m = watching(COFFEE, NOTE)
    blocked = RobotState(location="Home", t_s=5, blocked_paths=[Path(a="Corridor1", b="Kitchen")])
    (event,) = m.check(blocked, {})
    assert isinstance(event, Failure) and event.scope == "domain" and event.tasks == ["c", "n"]
    assert "Corridor1-Kitchen" in event.detail
    assert m.check(RobotState(location="Home", t_s=6), {}) == []


def test_a_stolen_coffee_is_a_specific_failure_of_the_task_it_was_held_for():
    other = task("c2", "DeliverDrink", person="Bob")
    m = watching(COFFEE, other)
    make = COFFEE.subtasks[0].id
    m.check(RobotState(location="CoffeeMaker", t_s=480, held_objects=["HotCoffee"]), {make: 480})
    (event,) = m.check(RobotState(location="Kitchen", t_s=500), {make: 480})
    assert isinstance(event, Failure) and event.scope == "specific"
    assert event.task_id == "c" and event.tasks == ["c"] and "lost" in event.detail


def test_an_object_handed_over_is_no_failure():
    m = watching(COFFEE)
    make, deliver = (s.id for s in COFFEE.subtasks)
    m.check(RobotState(location="CoffeeMaker", t_s=480, held_objects=["HotCoffee"]), {make: 480})
    assert m.check(RobotState(location="Office101", t_s=780), {make: 480, deliver: 780}) == []


def test_the_target_person_met_on_the_way_is_a_specific_opportunity_once_the_coffee_is_made():
    m = watching(COFFEE)
    make = COFFEE.subtasks[0].id
    seen = RobotState(location="Kitchen", t_s=100, people_seen={"Alice": "Kitchen"})
    assert m.check(seen, {}) == []  # before the coffee is made, meeting Alice changes nothing
    m = watching(COFFEE)
    (event,) = m.check(RobotState(location="Kitchen", t_s=500, people_seen={"Alice": "Kitchen"}), {make: 480})
    assert isinstance(event, Opportunity) and event.scope == "specific" and event.task_id == "c"
    assert event.detail == "Alice seen at Kitchen"


def test_a_person_no_longer_seen_is_a_failure_of_the_tasks_that_need_them():
    m = watching(VIP)
    m.check(RobotState(location="Home", t_s=1, people_seen={"Ivan": "Lobby"}), {})
    (event,) = m.check(RobotState(location="Home", t_s=2), {})
    assert isinstance(event, Failure) and event.task_id == "v" and event.parameter == "person:Ivan"


def test_a_running_subtask_past_its_expected_end_is_a_timeout():
    m = watching(COFFEE, NOTE)
    make = COFFEE.subtasks[0]
    assert m.check(RobotState(location="Kitchen", t_s=480), {}, make, 480) == []
    (event,) = m.check(RobotState(location="Kitchen", t_s=481 + TIMEOUT_GRACE_S), {}, make, 480)
    assert isinstance(event, Failure) and event.parameter == "timeout" and event.tasks == ["c", "n"]
    # still late: the same timeout, not a new event
    assert m.check(RobotState(location="Kitchen", t_s=600), {}, make, 480) == []


def test_an_unwatched_task_gets_no_events():
    m = watching(COFFEE, NOTE)
    m.unwatch("c")
    (event,) = m.check(RobotState(location="Home", t_s=5, vip_present=True), {})
    assert event.tasks == ["n"]
    m.unwatch("n")
    assert m.index == {}


def test_only_changed_parameters_are_looked_up():
    tasks = [task(f"t{k}", "DeliverMessage", person="Bob") for k in range(100)]
    m = watching(*tasks)
    for t in range(1, 50):
        m.check(RobotState(location="Home", t_s=t), {})
    assert m.looked_up == 0  # nothing changed: nothing looked up, whatever the pool
    m.check(RobotState(location="Home", t_s=60, vip_present=True), {})
    assert m.looked_up == 1


def test_a_change_in_the_first_state_after_a_task_is_added_is_an_event():
    m = Monitor()
    m.check(RobotState(location="Home", t_s=0), {})
    m.watch(NOTE)  # added now; Bob is seen in the very next state
    (event,) = m.check(RobotState(location="Home", t_s=1, people_seen={"Bob": "Kitchen"}), {})
    assert isinstance(event, Opportunity) and event.task_id == "n"
