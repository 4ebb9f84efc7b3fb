"""The navigation layer's core, and the subtask layer handing its moves to it
and generalizing its poses, driven together without Zenoh."""

from __future__ import annotations

import pytest

from opportune.components.domain.travel import TravelMap
from opportune.components.navigation.core import Navigator
from opportune.components.subtask.generalize import location_of
from opportune.components.subtask.robot import SimRobot
from opportune.schemas.commands import InterruptSubtask, StartSubtask
from opportune.schemas.navigation import NavGoal, NavStop, Pose
from opportune.schemas.state import Path
from opportune.schemas.task import Subtask
from opportune.schemas.world import BlockPath


def goal(to: str, start: str = "Home", goal_id: str = "g1", avoid: list[Path] | None = None) -> NavGoal:
    return NavGoal(goal_id=goal_id, t_s=0, start=start, to=to, avoid=avoid or [])


def drive(nav: Navigator, until_s: float, dt: float = 1.0) -> list[Pose]:
    poses, t = [], nav.now
    while nav.status == "moving" and t < until_s:
        t += dt
        poses += nav.advance(t)
    return poses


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


def test_a_pose_is_generalized_to_the_last_location_passed():
    def pose(fraction: float) -> Pose:
        return Pose(robot="r", t_s=0, from_location="Corridor1", to_location="Kitchen", fraction=fraction)

    assert location_of(pose(0.0)) == "Corridor1"
    assert location_of(pose(0.99)) == "Corridor1"
    assert location_of(pose(1.0)) == "Kitchen"


# -- the subtask layer with a navigation layer below -----------------------------
VISIT = Subtask(id="t1.visit", task_id="t1", type="Visit", owner="Grace", start_location="Lab",
                end_location="Lab", earliest_start_s=0, latest_end_s=5000, priority=1, operation_s=30)  # fmt: skip


def start(robot: SimRobot, now: float = 0) -> None:
    assert robot.start(StartSubtask(subtask=VISIT, t_s=int(now), expected_end_s=450), now) == []


def relay(robot: SimRobot, nav: Navigator, until_s: float, dt: float = 1.0) -> list[tuple[Pose, str]]:
    """Goals down, poses up, as the two peers do; (pose, the location the state then says)."""
    seen, t = [], robot.now
    while t < until_s and robot.job is not None:
        for cmd in robot.take_outbox():  # a goal is heard at once
            for p in nav.command(cmd, t):
                robot.on_pose(p, t)
                seen.append((p, robot.state(t).location))
        t += dt
        for p in nav.advance(t):  # a pose, up to dt late
            robot.on_pose(p, t)
            seen.append((p, robot.state(t).location))
        robot.advance(t)
    return seen


def test_the_robot_hands_its_moves_down_and_reports_the_poses_as_locations(office):
    robot = SimRobot(office, "r", "Home")
    robot.set_navigation(True, 0)
    start(robot)
    (sent,) = robot.outbox
    assert isinstance(sent, NavGoal) and (sent.start, sent.to) == ("Home", "Lab")
    nav = Navigator(office, "r", None)
    seen = relay(robot, nav, 2000, dt=7)  # poses heard up to 7 s after the arrival
    assert all(state_location == location_of(p) for p, state_location in seen)
    assert [loc for _, loc in seen if _.fraction == 0.0][-1] == "Lab"
    assert robot.finished is not None and robot.finished.outcome == "done"
    assert robot.finished.t_s == 420 + 30  # the travel, then the operation: from the arrival, not the hearing


def test_a_move_under_way_is_finished_by_the_simulation_and_the_next_one_handed_down(office):
    robot = SimRobot(office, "r", "Home")
    start(robot)
    robot.advance(10)  # hopping Home -> Corridor1 in the simulation
    robot.set_navigation(True, 10)
    assert robot.outbox == []  # not in the middle of the hop
    robot.advance(60)  # at Corridor1: the rest of the move goes down
    (sent,) = robot.take_outbox()
    assert (sent.start, sent.to) == ("Corridor1", "Lab")


def test_when_the_navigation_layer_goes_the_simulation_takes_the_move_over(office):
    robot = SimRobot(office, "r", "Home")
    robot.set_navigation(True, 0)
    start(robot)
    nav = Navigator(office, "r", None)
    relay(robot, nav, 130)  # past Elevator1, on the way to Elevator2
    assert robot.location == "Elevator1"
    assert robot.set_navigation(False, 130) is True
    robot.advance(5000)
    assert robot.finished is not None and robot.finished.outcome == "done"
    assert robot.location == "Lab"
    # from Elevator1 at 130: 120 + 60 + 120 to Lab, then 30 s of work
    assert robot.finished.t_s == 130 + 300 + 30


def test_an_interrupt_stops_the_navigation_layer_and_a_block_reroutes_it(office):
    robot = SimRobot(office, "r", "Home")
    robot.set_navigation(True, 0)
    start(robot)
    first = robot.take_outbox()[0]
    robot.apply(BlockPath(a="Elevator1", b="Elevator2"), 5)
    (again,) = robot.take_outbox()
    assert again.goal_id == first.goal_id and again.avoid == [Path(a="Elevator1", b="Elevator2")]
    assert robot.interrupt(InterruptSubtask(subtask_id="t1.visit", t_s=6), 6)
    (stop,) = robot.take_outbox()
    assert isinstance(stop, NavStop) and stop.goal_id == first.goal_id
    # a late pose of the stopped move changes nothing
    late = Pose(robot="r", t_s=7, from_location="Corridor1", to_location="Elevator1", goal_id=first.goal_id)
    assert robot.on_pose(late, 7) is False and robot.location == "Home"


def test_a_failed_move_fails_the_subtask(office):
    robot = SimRobot(office, "r", "Home")
    robot.set_navigation(True, 0)
    start(robot)
    (sent,) = robot.take_outbox()
    failed = Pose(robot="r", t_s=1, from_location="Home", to_location="Home", goal_id=sent.goal_id,
                  status="failed", detail="no open path from Home to Lab")  # fmt: skip
    assert robot.on_pose(failed, 1)
    assert robot.finished is not None and robot.finished.outcome == "failed"
    assert robot.finished.detail == "no open path from Home to Lab"
