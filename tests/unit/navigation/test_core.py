"""The navigation layer's core (components/navigation/core.py): along the map's edges in small steps, around
what to avoid, from where it stopped, failing with the reason."""

from __future__ import annotations

import pytest

from opportune.components.domain.travel import TravelMap
from opportune.components.navigation.core import Navigator
from opportune.components.subtask.robot import SimRobot
from opportune.schemas.commands import StartSubtask
from opportune.schemas.navigation import NavGoal, NavStop, Pose
from opportune.schemas.state import Path
from opportune.schemas.task import Subtask


def goal(to: str, start: str = "Home", goal_id: str = "g1", avoid: list[Path] | None = None) -> NavGoal:
    return NavGoal(goal_id=goal_id, t_s=0, start=start, to=to, avoid=avoid or [])


def drive(nav: Navigator, until_s: float, dt: float = 1.0) -> list[Pose]:
    poses, t = [], nav.now
    while nav.status == "moving" and t < until_s:
        t += dt
        poses += nav.advance(t)
    return poses


# -- the subtask layer with a navigation layer below -----------------------------
VISIT = Subtask(id="t1.visit", task_id="t1", type="Visit", owner="Grace", start_location="Lab",
                end_location="Lab", earliest_start_s=0, latest_end_s=5000, priority=1, operation_s=30)  # fmt: skip


def start(robot: SimRobot, now: float = 0) -> None:
    assert robot.start(StartSubtask(subtask=VISIT, t_s=int(now), expected_end_s=450), now) == []


def test_it_moves_along_a_shortest_path_in_small_steps(office):
    nav = Navigator(office, "r", "Home", step_s=5)
    first = nav.command(goal("Lab"), 0)
    assert first[0].status == "moving" and (first[0].from_location, first[0].to_location) == (
        "Home",
        "Corridor1",
    )
    poses = drive(nav, 2000)
    at_nodes = [p for p in poses if p.fraction == 0.0]
    assert [p.from_location for p in at_nodes] == ["Corridor1", "Elevator1", "Elevator2", "Corridor2", "Lab"]
    # arrives when the shortest travel time says, and says so
    assert poses[-1].status == "arrived" and poses[-1].t_s == TravelMap(office).d("Home", "Lab") == 420
    # on the way: a pose at least every step, the fraction growing along each edge
    times = [p.t_s for p in poses]
    assert max(b - a for a, b in zip(times, times[1:], strict=False)) <= 5 + 1e-9
    on_edge = [p for p in poses if 0 < p.fraction < 1]
    assert len(on_edge) > 60
    firsts = [p.fraction for p in on_edge if p.from_location == "Elevator1"]
    assert firsts == sorted(firsts) and len(firsts) >= 20


def test_a_path_to_avoid_is_routed_around(office):
    nav = Navigator(office, "r", "Home")
    nav.command(goal("Lab", avoid=[Path(a="Elevator1", b="Elevator2")]), 0)
    poses = drive(nav, 5000)
    passed = [p.from_location for p in poses if p.fraction == 0.0]
    assert "Elevator2" not in passed and "Corridor2" in passed  # the stairs
    blocked = TravelMap(office, [("Elevator1", "Elevator2")])
    assert poses[-1].status == "arrived" and poses[-1].t_s == blocked.d("Home", "Lab")


def test_stopped_between_two_locations_it_sets_off_from_where_it_is(office):
    nav = Navigator(office, "r", "Home")
    nav.command(goal("Lab"), 0)
    nav.advance(100)  # 40 s along Corridor1 -> Elevator1 (60 s)
    stopped = nav.command(NavStop(goal_id="g1", t_s=100), 100)[-1]
    assert stopped.status == "stopped" and stopped.from_location == "Corridor1"
    assert stopped.to_location == "Elevator1" and stopped.fraction == pytest.approx(40 / 60, abs=1e-3)
    assert nav.advance(200) == []  # it stays stopped
    # Kitchen is off Corridor1: going back 40 s is shorter than on to Elevator1 and back
    nav.command(goal("Kitchen", start="Corridor1", goal_id="g2"), 200)
    poses = drive(nav, 1000)
    assert [p.from_location for p in poses if p.fraction == 0.0] == ["Corridor1", "Kitchen"]
    assert poses[-1].t_s == pytest.approx(200 + 40 + 60)


def test_no_open_path_and_unknown_places_fail_with_the_reason(office):
    nav = Navigator(office, "r", "Home")
    walled = [Path(a="Lab", b="Corridor2"), Path(a="Lab", b="Office203")]
    failed = nav.command(goal("Lab", avoid=walled), 0)[-1]
    assert failed.status == "failed" and failed.detail == "no open path from Home to Lab"
    unknown = nav.command(goal("Mars", goal_id="g2"), 1)[-1]
    assert unknown.status == "failed" and "Mars" in unknown.detail
    assert nav.here == "Home"  # nothing moved


def test_a_layer_attached_later_takes_the_robot_where_the_goal_says_it_is(office):
    nav = Navigator(office, "r", None)
    pose = nav.command(goal("Kitchen", start="Corridor1"), 0)[-1]
    assert pose.from_location == "Corridor1" and pose.to_location == "Kitchen"
    with pytest.raises(ValueError, match="not in map"):
        Navigator(office, "r", "Mars")
