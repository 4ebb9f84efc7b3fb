"""The ROS 2 bridge's core driven without ROS: goals and cancels out, statuses and poses in.

``Nav2`` below plays the status topic as Nav2's action server fills it: each goal
sent on /goal_pose gets a UUID and a stamp, a new goal preempts (aborts) the one
under way, and every array lists every goal with its latest status."""

from __future__ import annotations

from dataclasses import dataclass, field

import pytest

from opportune.components.ros2.core import Bridge, CancelGoal, SendGoal, Up
from opportune.components.ros2.goals import ABORTED, ACCEPTED, CANCELED, EXECUTING, SUCCEEDED, GoalSeen
from opportune.components.ros2.poses import find_poses
from opportune.schemas.navigation import NavGoal, NavStop
from opportune.schemas.state import Path


@dataclass
class Nav2:
    goals: dict[str, tuple[int, float]] = field(default_factory=dict)  # uuid -> (status, stamp)
    order: list[str] = field(default_factory=list)

    def take(self, stamp: float) -> str:
        for uuid in self.order:  # a new goal preempts the one under way
            if self.goals[uuid][0] in (ACCEPTED, EXECUTING):
                self.goals[uuid] = (ABORTED, self.goals[uuid][1])
        uuid = f"{len(self.order) + 1:032x}"
        self.order.append(uuid)
        self.goals[uuid] = (EXECUTING, stamp)
        return uuid

    def set(self, uuid: str, status: int) -> None:
        self.goals[uuid] = (status, self.goals[uuid][1])

    def array(self) -> list[GoalSeen]:
        return [GoalSeen(u, s, t) for u, (s, t) in self.goals.items()]


@pytest.fixture
def table(office):
    return find_poses("office", office)


def goal(to: str, start: str = "Home", goal_id: str = "g1", avoid: list[Path] | None = None) -> NavGoal:
    return NavGoal(goal_id=goal_id, t_s=0, start=start, to=to, avoid=avoid or [])


def ups(out) -> list:
    return [o.pose for o in out if isinstance(o, Up)]


def sends(out) -> list[SendGoal]:
    return [o for o in out if isinstance(o, SendGoal)]


def under_way(table, to: str, **settings) -> tuple[Bridge, Nav2, str]:  # noqa: ANN001, ANN003
    """A bridge sent to ``to``, its first goal taken by Nav2: (the bridge, Nav2, the goal's UUID)."""
    bridge, nav2 = Bridge(table, "r", **settings), Nav2()
    bridge.command(goal(to), 0.0, 0.0)
    uuid = nav2.take(0.5)
    bridge.on_statuses(nav2.array(), 1.0, 1.0)
    return bridge, nav2, uuid


def drive(bridge: Bridge, nav2: Nav2, table, location: str, now: float) -> list:
    """The robot drives to ``location`` (a pose half-way and one there), and Nav2 says it succeeded."""
    here = bridge.pose or table.of("Home")
    there = table.of(location)
    out = bridge.on_pose((here.x + there.x) / 2, (here.y + there.y) / 2, 0.0, now)
    out += bridge.on_pose(there.x, there.y, 0.0, now + 1)
    nav2.set(nav2.order[-1], SUCCEEDED)
    return out + bridge.on_statuses(nav2.array(), now + 1, now + 1)


def test_a_goal_is_driven_location_by_location_and_each_location_nav2_reached_is_passed(table):
    bridge, nav2 = Bridge(table, "r"), Nav2()
    bridge.on_pose(-30.0, 0.0, 0.0, 0.0)  # at Home
    out = bridge.command(goal("Lab"), 0.0, 0.0)
    (first,) = sends(out)
    assert (first.location, first.pose, first.frame) == ("Corridor1", table.of("Corridor1"), "map")
    assert ups(out)[-1].status == "moving" and ups(out)[-1].from_location == "Home"
    passed = []
    t = 1.0
    for location in ["Corridor1", "Elevator1", "Elevator2", "Corridor2", "Lab"]:
        nav2.take(t)
        out = bridge.on_statuses(nav2.array(), t, t)
        out += drive(bridge, nav2, table, location, t + 10)
        half = [o for o in out if isinstance(o, Up)][0]
        assert half.pose.status == "moving" and 0.4 < half.pose.fraction < 0.6 and half.pose.to_location == location
        assert half.changed  # set off on a new edge: it goes up at once
        last = ups(out)[-1]
        passed.append((last.from_location, last.status))
        if location != "Lab":
            (nxt,) = sends(out)
            assert nxt.send == len(nav2.order) + 1
        t += 20
    assert passed == [("Corridor1", "moving"), ("Elevator1", "moving"), ("Elevator2", "moving"),
                      ("Corridor2", "moving"), ("Lab", "arrived")]  # fmt: skip
    assert bridge.move is None and bridge.status == "arrived"


def test_nav2_aborting_fails_the_move_with_nav2s_outcome(table):
    bridge, nav2, uuid = under_way(table, "Kitchen")
    nav2.set(uuid, ABORTED)
    failed = ups(bridge.on_statuses(nav2.array(), 2.0, 2.0))[-1]
    assert failed.status == "failed" and failed.goal_id == "g1"
    assert "Nav2 aborted the goal to Corridor1" in failed.detail and "ABORTED" in failed.detail


def test_a_goal_opportune_replaced_is_no_failure_but_one_someone_else_sent_is(table):
    bridge, nav2 = Bridge(table, "r"), Nav2()
    bridge.on_pose(-30.0, 0.0, 0.0, 0.0)
    bridge.command(goal("Corridor1"), 0.0, 0.0)
    nav2.take(0.5)
    bridge.on_statuses(nav2.array(), 1.0, 1.0)
    # a new goal of Opportune's (a new move) preempts it: Nav2 aborts the old one
    out = bridge.command(goal("Kitchen", goal_id="g2"), 2.0, 2.0)
    assert [s.location for s in sends(out)] == ["Corridor1"] and not [o for o in out if isinstance(o, CancelGoal)]
    nav2.take(2.5)
    out = bridge.on_statuses(nav2.array(), 3.0, 3.0)
    assert all(p.status == "moving" for p in ups(out)) and bridge.status == "moving"
    # a goal from RViz takes over: ours is aborted, and that fails the move, saying why
    foreign = nav2.take(4.0)
    failed = ups(bridge.on_statuses(nav2.array(), 4.5, 4.5))[-1]
    assert failed.status == "failed" and "another goal took over that Opportune did not send" in failed.detail
    assert foreign[:8] in failed.detail


def test_a_stop_cancels_nav2s_goal_and_the_cancellation_is_no_failure(table):
    bridge, nav2, uuid = under_way(table, "Lab")
    out = bridge.command(NavStop(goal_id="g1", t_s=2), 2.0, 2.0)
    (cancel,) = [o for o in out if isinstance(o, CancelGoal)]
    assert cancel.uuid == uuid and ups(out)[-1].status == "stopped"
    nav2.set(uuid, CANCELED)
    assert not ups(bridge.on_statuses(nav2.array(), 3.0, 3.0)) and bridge.status == "stopped"


def test_a_stop_before_nav2_showed_the_goal_cancels_it_when_it_shows(table):
    bridge, nav2 = Bridge(table, "r"), Nav2()
    bridge.command(goal("Lab"), 0.0, 0.0)
    assert not [o for o in bridge.command(NavStop(goal_id="g1", t_s=1), 1.0, 1.0) if isinstance(o, CancelGoal)]
    uuid = nav2.take(1.5)
    (cancel,) = [o for o in bridge.on_statuses(nav2.array(), 2.0, 2.0) if isinstance(o, CancelGoal)]
    assert cancel.uuid == uuid
    assert cancel.why == "stopped by the layer above, before Nav2 showed the goal"  # why, as when it was stopped


def test_a_cancellation_opportune_did_not_ask_for_fails_the_move(table):
    bridge, nav2, uuid = under_way(table, "Lab")
    nav2.set(uuid, CANCELED)
    failed = ups(bridge.on_statuses(nav2.array(), 2.0, 2.0))[-1]
    assert failed.status == "failed" and "Opportune did not ask for" in failed.detail


def test_no_pose_for_too_long_is_a_lost_robot(table):
    bridge, nav2 = Bridge(table, "r", lost_after_s=30.0), Nav2()
    bridge.on_pose(-30.0, 0.0, 0.0, 0.0)
    bridge.command(goal("Lab"), 0.0, 0.0)
    uuid = nav2.take(0.5)
    bridge.on_statuses(nav2.array(), 1.0, 1.0)
    bridge.on_pose(-20.0, 0.0, 0.0, 10.0)
    assert bridge.tick(39.0, 39.0) == []
    out = bridge.tick(41.0, 41.0)
    (cancel,) = [o for o in out if isinstance(o, CancelGoal)]
    assert cancel.uuid == uuid
    failed = ups(out)[-1]
    assert failed.status == "failed" and "no pose from the robot for 31 s" in failed.detail and "lost" in failed.detail
    assert bridge.tick(100.0, 100.0) == []  # said once


def test_a_goal_nav2_never_shows_is_sent_again_then_fails(table):
    bridge = Bridge(table, "r", accept_after_s=10.0, resends=1, lost_after_s=1000.0)
    first = sends(bridge.command(goal("Lab"), 0.0, 0.0))
    again = sends(bridge.tick(11.0, 11.0))
    assert [s.location for s in first + again] == ["Corridor1", "Corridor1"]
    failed = ups(bridge.tick(22.0, 22.0))[-1]
    assert failed.status == "failed" and "showed no goal" in failed.detail and "2 sends on /goal_pose" in failed.detail


def test_nav2_saying_reached_far_from_the_location_is_no_arrival(table):
    bridge, nav2 = Bridge(table, "r", confirm_after_s=10.0), Nav2()
    bridge.on_pose(-30.0, 0.0, 0.0, 0.0)
    bridge.command(goal("Corridor1"), 0.0, 0.0)
    uuid = nav2.take(0.5)
    bridge.on_statuses(nav2.array(), 1.0, 1.0)
    bridge.on_pose(-10.0, 0.0, 0.0, 5.0)  # 10 m short
    nav2.set(uuid, SUCCEEDED)
    assert ups(bridge.on_statuses(nav2.array(), 6.0, 6.0)) == []  # the last pose may be older than the status
    assert ups(bridge.on_pose(-9.0, 0.0, 0.0, 7.0))[-1].status == "moving" and bridge.tick(15.0, 15.0) == []
    failed = ups(bridge.tick(17.0, 17.0))[-1]  # no pose showed it within confirm_after_s
    assert failed.status == "failed" and "9.0 m from Corridor1" in failed.detail


def test_a_pose_after_the_status_confirms_the_arrival(table):
    bridge, nav2 = Bridge(table, "r"), Nav2()
    bridge.on_pose(-30.0, 0.0, 0.0, 0.0)
    bridge.command(goal("Corridor1"), 0.0, 0.0)
    uuid = nav2.take(0.5)
    bridge.on_statuses(nav2.array(), 1.0, 1.0)
    bridge.on_pose(-2.0, 0.0, 0.0, 5.0)
    nav2.set(uuid, SUCCEEDED)
    bridge.on_statuses(nav2.array(), 6.0, 6.0)
    arrived = ups(bridge.on_pose(-0.1, 0.0, 0.0, 6.5))[-1]
    assert (arrived.status, arrived.from_location) == ("arrived", "Corridor1")


def test_from_the_middle_of_an_edge_it_sets_off_towards_the_nearer_way(table):
    bridge = Bridge(table, "r")
    bridge.on_pose(-5.0, 0.0, 0.0, 0.0)  # between Home and Corridor1, near Corridor1
    assert sends(bridge.command(goal("Home", start="Corridor1"), 0.0, 0.0))[0].location == "Home"
    bridge2 = Bridge(table, "r")
    bridge2.on_pose(-5.0, 0.0, 0.0, 0.0)
    assert sends(bridge2.command(goal("Kitchen", start="Home"), 0.0, 0.0))[0].location == "Corridor1"


def test_a_blocked_path_reroutes_only_when_the_next_location_changes(table):
    bridge, nav2 = Bridge(table, "r"), Nav2()
    bridge.on_pose(0.0, 0.0, 0.0, 0.0)  # at Corridor1
    bridge.command(goal("Lab", start="Corridor1"), 0.0, 0.0)
    nav2.take(0.5)
    bridge.on_statuses(nav2.array(), 1.0, 1.0)
    assert bridge.move is not None and bridge.move.target == "Elevator1"
    same = bridge.command(goal("Lab", start="Corridor1", avoid=[Path(a="Corridor2", b="Lab")]), 2.0, 2.0)
    assert sends(same) == []  # Elevator1 is still the way
    # the elevator blocked: the stairs, and Nav2's goal replaced (its abort is no failure)
    out = bridge.command(goal("Lab", start="Corridor1", avoid=[Path(a="Elevator1", b="Elevator2")]), 3.0, 3.0)
    assert [s.location for s in sends(out)] == ["Corridor2"]
    nav2.take(3.5)
    assert all(p.status == "moving" for p in ups(bridge.on_statuses(nav2.array(), 4.0, 4.0)))


def test_direct_mode_sends_the_destination_and_passes_locations_by_the_poses(table):
    bridge, nav2 = Bridge(table, "r", route="direct"), Nav2()
    bridge.on_pose(-30.0, 0.0, 0.0, 0.0)
    assert [s.location for s in sends(bridge.command(goal("Elevator2"), 0.0, 0.0))] == ["Elevator2"]
    nav2.take(0.5)
    bridge.on_statuses(nav2.array(), 1.0, 1.0)
    seen = [ups(bridge.on_pose(x, 0.0, 0.0, 1.0 + x))[-1].from_location for x in (-20.0, 5.0, 40.0)]
    assert seen == ["Home", "Corridor1", "Elevator1"]
    bridge.on_pose(90.0, 0.0, 0.0, 100.0)
    nav2.set(nav2.order[-1], SUCCEEDED)
    arrived = ups(bridge.on_statuses(nav2.array(), 101.0, 101.0))[-1]
    assert (arrived.status, arrived.from_location) == ("arrived", "Elevator2")


def test_goals_the_table_or_the_map_cannot_serve_fail_at_once(table):
    bridge = Bridge(table, "r")
    out = bridge.command(goal("Lab", avoid=[Path(a="Corridor2", b="Lab"), Path(a="Office203", b="Lab")]), 0.0, 0.0)
    assert sends(out) == [] and "no open path from Home to Lab" in ups(out)[-1].detail
    out = bridge.command(NavGoal(goal_id="g2", t_s=0, start="Home", to="Attic"), 1.0, 1.0)
    assert ups(out)[-1].status == "failed" and "no pose for Attic" in ups(out)[-1].detail
    out = bridge.command(goal("Home", goal_id="g3"), 2.0, 2.0)
    assert sends(out) == [] and ups(out)[-1].status == "arrived"


def test_a_nan_pose_is_ignored_and_nav2_gone_fails_a_move(table):
    bridge = Bridge(table, "r")
    assert bridge.on_pose(float("nan"), 0.0, 0.0, 0.0) == [] and bridge.pose is None
    assert bridge.nav2_gone(0.0, "gone") == []
    bridge.command(goal("Lab"), 0.0, 0.0)
    assert ups(bridge.nav2_gone(1.0, "Nav2 is gone"))[-1].detail == "Nav2 is gone"


def test_through_the_action_an_abort_gives_nav2s_own_outcome_from_the_goals_result(table):
    bridge, nav2 = Bridge(table, "r", results=True, result_wait_s=2.0), Nav2()
    bridge.command(goal("Kitchen"), 0.0, 0.0)
    uuid = nav2.take(0.5)
    bridge.book.known_as(1, uuid)  # through the action, the bridge chose the goal's UUID
    bridge.on_statuses(nav2.array(), 1.0, 1.0)
    nav2.set(uuid, ABORTED)
    assert ups(bridge.on_statuses(nav2.array(), 2.0, 2.0)) == []  # the result, which says why, is on its way
    failed = ups(bridge.outcome(uuid, "error_code 104: no valid path found", 2.5))[-1]
    assert failed.status == "failed" and "Nav2 aborted the goal to Corridor1" in failed.detail
    assert "error_code 104: no valid path found" in failed.detail and "ABORTED" in failed.detail

    # no result within result_wait_s: the failure says so, without Nav2's words
    bridge, nav2 = Bridge(table, "r", results=True, result_wait_s=2.0), Nav2()
    bridge.command(goal("Kitchen"), 0.0, 0.0)
    uuid = nav2.take(0.5)
    bridge.book.known_as(1, uuid)
    bridge.on_statuses(nav2.array(), 1.0, 1.0)
    nav2.set(uuid, ABORTED)
    bridge.on_statuses(nav2.array(), 2.0, 2.0)
    assert bridge.tick(3.5, 3.5) == []
    failed = ups(bridge.tick(4.5, 4.5))[-1]
    assert failed.status == "failed" and "did not come within 2 s" in failed.detail

    # the result before the status: the failure is at once, with it
    bridge, nav2 = Bridge(table, "r", results=True), Nav2()
    bridge.command(goal("Kitchen"), 0.0, 0.0)
    uuid = nav2.take(0.5)
    bridge.book.known_as(1, uuid)
    bridge.on_statuses(nav2.array(), 1.0, 1.0)
    assert bridge.outcome(uuid, "error_code 9000: controller failed", 1.5) == []
    nav2.set(uuid, ABORTED)
    failed = ups(bridge.on_statuses(nav2.array(), 2.0, 2.0))[-1]
    assert failed.status == "failed" and "controller failed" in failed.detail
