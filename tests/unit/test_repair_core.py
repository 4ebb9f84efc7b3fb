"""The task layer's repair wiring, driven directly: events that arrive
together cause one reschedule, and its decision names them all."""

from __future__ import annotations

from opportune.components.domain.building import find_map
from opportune.components.domain.catalog import find_catalog
from opportune.components.scheduler import solve_request
from opportune.components.task.core import TaskLayer
from opportune.schemas.solve import SolveOptions
from opportune.schemas.state import Path, RobotState
from opportune.schemas.task import Task, TaskRequest

OFFICE = find_map("office")


def task(task_id: str, request: TaskRequest) -> Task:
    return Task(id=task_id, request=request, subtasks=find_catalog().decompose(request, task_id, OFFICE))


def settled(layer: TaskLayer, now: int) -> list:
    """Step, answering every solve at once; the solve requests sent."""
    asked = []
    out = layer.step(now)
    while out.solve is not None:
        asked.append(out.solve)
        layer.on_solve_reply(solve_request(out.solve), now)
        out = layer.step(now)
    return asked


def test_events_of_one_tick_are_one_reschedule_naming_every_cause():
    layer = TaskLayer(OFFICE, "r", SolveOptions(time_limit_s=2.0))
    layer.on_state(RobotState(location="Home", t_s=0), 0)
    later = TaskRequest(
        type="GoTo", owner="Grace", earliest_start_s=3000, latest_end_s=9000, params={"room": "Lab"}
    )
    note = TaskRequest(type="DeliverMessage", owner="Carol", earliest_start_s=3000, latest_end_s=9000,
                       params={"person": "Bob"})  # fmt: skip
    layer.add(task("a", later), 0)
    layer.add(task("b", note), 0)
    assert len(settled(layer, 0)) == 1
    # two states before the next tick: a VIP, a blocked path, Bob seen elsewhere
    layer.on_state(RobotState(location="Home", t_s=10, vip_present=True), 10)
    layer.on_state(
        RobotState(
            location="Home", t_s=11, vip_present=True, blocked_paths=[Path(a="Elevator1", b="Elevator2")]
        ),
        11,
    )
    asked = settled(layer, 11)
    assert len(asked) == 1  # one reschedule for all of them
    # the previous order goes with it, a start for the new one
    assert sorted(asked[0].hint) == ["a.visit", "b.tell"]


def test_the_reschedule_decision_names_the_events_and_invariants():
    layer = TaskLayer(OFFICE, "r", SolveOptions(time_limit_s=2.0))
    layer.on_state(RobotState(location="Home", t_s=0), 0)
    later = TaskRequest(
        type="GoTo", owner="Grace", earliest_start_s=3000, latest_end_s=9000, params={"room": "Lab"}
    )
    layer.add(task("a", later), 0)
    settled(layer, 0)
    layer.on_state(RobotState(location="Home", t_s=10, vip_present=True), 10)
    layer.on_state(
        RobotState(
            location="Home", t_s=11, vip_present=True, blocked_paths=[Path(a="Elevator1", b="Elevator2")]
        ),
        11,
    )
    out = layer.step(11)
    assert out.solve is not None and [type(e).__name__ for e in out.events] == ["Opportunity", "Failure"]
    layer.on_solve_reply(solve_request(out.solve), 11)
    out = layer.step(11)
    (decision,) = out.decisions
    assert decision.action == "reschedule" and decision.invariants == ["vip", "blocked_path"]
    assert decision.request_id == "r-solve-2" and "Elevator1-Elevator2 blocked" in decision.reason
    assert out.solve is None


def test_a_repair_cancels_a_minimal_set_each_task_with_its_own_reason():
    # Bob's coffee (9) holds only if the robot starts now; a GoTo to the Lab
    # (7) and one to Office203 (6) fit together, but not beside the coffee;
    # two GoTos nearby (2, 4) fit beside anything.  Cancelling the lowest
    # priority first finds a plan only once 2, 4, 6 and 7 are out; putting
    # each back, the highest first, keeps 2 and 4.
    layer = TaskLayer(OFFICE, "r", SolveOptions(time_limit_s=2.0))
    layer.on_state(RobotState(location="Home", t_s=0), 0)

    def goto(room: str, end: int, priority: int) -> TaskRequest:
        return TaskRequest(type="GoTo", owner="x", latest_end_s=end, priority=priority, params={"room": room})

    layer.add(task("coffee", TaskRequest(type="DeliverDrink", owner="Bob", latest_end_s=840, priority=9,
                                         params={"person": "Bob"})), 0)  # fmt: skip
    layer.add(task("lab", goto("Lab", 600, 7)), 0)
    layer.add(task("o203", goto("Office203", 600, 6)), 0)
    layer.add(task("kitchen", goto("Kitchen", 5000, 4)), 0)
    layer.add(task("home", goto("Home", 5000, 2)), 0)
    out = layer.step(0)
    decisions = []
    while out.solve is not None:
        layer.on_solve_reply(solve_request(out.solve), 0)
        decisions += out.decisions
        out = layer.step(0)
    decisions += out.decisions
    cancelled = {d.task_id: d for d in decisions if d.action in ("cancel", "reject")}
    assert set(cancelled) == {"lab", "o203"}
    assert {t for t, h in layer.pool.kept.tasks.items() if h.state in ("scheduled", "running")} == {"coffee", "kitchen", "home"}
    lab, o203 = layer.pool.kept.tasks["lab"].reason, layer.pool.kept.tasks["o203"].reason
    assert "lab is cancelled: lowest priority (7); putting it back left no plan" in lab
    assert "o203 is cancelled: lowest priority (6); putting it back left no plan" in o203
    (resched,) = [d for d in decisions if d.action == "reschedule"]
    assert resched.tried == [
        "cancel home: no plan",
        "cancel home, kitchen: no plan",
        "cancel home, kitchen, o203: no plan",
        "cancel home, kitchen, o203, lab: a plan",
        "put back lab, cancel home, kitchen, o203: no plan",
        "put back o203, cancel home, kitchen, lab: no plan",
        "put back kitchen, cancel home, o203, lab: a plan",
        "put back home, cancel o203, lab: a plan",
    ]
    assert cancelled["lab"].tried == resched.tried and "home, kitchen put back" in resched.reason
