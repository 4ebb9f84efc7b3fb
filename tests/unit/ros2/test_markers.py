"""The plan drawn for RViz: locations, the route along open edges, the running subtask."""

from __future__ import annotations

from opportune.components.ros2.markers import plan_markers
from opportune.components.ros2.poses import find_poses
from opportune.schemas.schedule import Schedule, ScheduledSubtask
from opportune.schemas.state import Path, RobotState, RunningSubtask


def entry(sid: str, at: str) -> ScheduledSubtask:
    return ScheduledSubtask(subtask_id=sid, task_id=sid.split(".")[0], start_s=0, end_s=60, start_location=at,
                            end_location=at, priority=5)  # fmt: skip


def test_the_route_goes_along_open_edges_through_every_stop_in_order(office):
    table = find_poses("office", office)
    schedule = Schedule(entries=[entry("t1.make", "CoffeeMaker"), entry("t2.visit", "Lab")])
    running = RunningSubtask(subtask_id="t1.make", started_at_s=0, expected_end_s=400, end_location="CoffeeMaker")
    markers = plan_markers(table, schedule, RobotState(location="Home", running=running))
    assert len([m for m in markers if m.ns == "locations"]) == 20
    (route,) = [m for m in markers if m.ns == "route"]
    expected = ["Home", "Corridor1", "Kitchen", "CoffeeMaker", "Kitchen", "Corridor1", "Elevator1", "Elevator2",
                "Corridor2", "Lab"]  # fmt: skip
    assert [(p[0], p[1]) for p in route.points] == [(table.of(n).x, table.of(n).y) for n in expected]
    assert [m.text for m in markers if m.ns == "running" and m.kind == "text"] == ["now: t1.make"]
    assert [m.text for m in markers if m.ns == "stops"] == ["2. t2.visit"]
    # a blocked elevator: the stairs
    blocked = RobotState(location="Corridor1", blocked_paths=[Path(a="Elevator1", b="Elevator2")])
    (route,) = [m for m in plan_markers(table, Schedule(entries=[entry("t2.visit", "Lab")]), blocked) if m.ns == "route"]
    assert len(route.points) == 3  # Corridor1, Corridor2, Lab


def test_nothing_known_yet_draws_the_locations_alone(office):
    table = find_poses("office", office)
    markers = plan_markers(table, None, None)
    assert {m.ns for m in markers} == {"locations", "labels"}
