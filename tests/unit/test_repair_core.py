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
