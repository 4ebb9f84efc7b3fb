"""AMCL and odometry as Nav2 robots publish them, against the bridge's "the robot is lost" rule.

AMCL publishes ``amcl_pose`` only when its filter updates (after the robot moved
0.25 m or turned 0.2 rad), so a robot standing still in a move may say nothing on
it for a long time; odometry streams all the while.  Standing still is no loss;
silence on both is, and so is AMCL staying silent while odometry shows motion."""

from __future__ import annotations

import pytest

from opportune.components.ros2.core import Bridge, CancelGoal, Up
from opportune.components.ros2.goals import EXECUTING, GoalSeen
from opportune.components.ros2.poses import find_poses
from opportune.components.ros2.sources import PoseSources
from opportune.schemas.navigation import NavGoal

UUID = "1" * 32


@pytest.fixture
def table(office):
    return find_poses("office", office)


def moving(table, **settings) -> Bridge:  # noqa: ANN001, ANN003
    """A bridge at Home, AMCL's latched pose heard, sent to the Lab and Nav2 executing its goal."""
    bridge = Bridge(table, "r", lost_after_s=30.0, **settings)
    home = table.of("Home")
    bridge.on_pose(home.x, home.y, 0.0, 0.0, topic="amcl")
    bridge.command(NavGoal(goal_id="g1", t_s=0, start="Home", to="Lab", avoid=[]), 0.0, 0.0)
    bridge.on_statuses([GoalSeen(UUID, EXECUTING, 0.5)], 1.0, 1.0)
    return bridge


def failed(out: list) -> str | None:
    ups = [o.pose for o in out if isinstance(o, Up) and o.pose.status == "failed"]
    return ups[-1].detail if ups else None


def test_a_robot_standing_still_with_odometry_is_not_lost_however_long_amcl_is_silent(table):
    bridge = moving(table)
    home = table.of("Home")
    for t in range(2, 300):  # five minutes waiting (a door, the planner): odometry at 1 Hz, AMCL silent
        bridge.on_pose(home.x + 0.01, home.y, 0.0, float(t), topic="odom")
        assert failed(bridge.tick(float(t), float(t))) is None
    assert bridge.move is not None and bridge.status == "moving"


def test_odometry_once_amcl_speaks_moves_nothing_it_only_says_the_robot_is_there(table):
    bridge = moving(table)
    assert bridge.on_pose(100.0, 100.0, 0.0, 5.0, topic="odom") == []  # odom frame, drifting: not the position
    assert bridge.pose is not None and (bridge.pose.x, bridge.pose.y) == (table.of("Home").x, table.of("Home").y)
    assert bridge.sources.heard_s == 5.0


def test_a_silent_robot_is_lost_and_its_goal_cancelled(table):
    bridge = moving(table)
    bridge.on_pose(-30.0, 0.0, 0.0, 10.0, topic="odom")
    assert failed(bridge.tick(40.0, 40.0)) is None
    out = bridge.tick(41.0, 41.0)
    why = failed(out)
    assert why is not None and "no pose from the robot for 31 s" in why and "amcl_pose nor odom" in why
    assert [o.uuid for o in out if isinstance(o, CancelGoal)] == [UUID]


def test_amcl_silent_while_odometry_shows_the_robot_moving_is_lost_localization(table):
    bridge = moving(table, amcl_moved_m=1.0)
    for t in range(2, 40):  # odometry: driving at 0.5 m/s; AMCL never updates
        bridge.on_pose(-30.0 + 0.5 * t, 0.0, 0.0, float(t), topic="odom")
        why = failed(bridge.tick(float(t), float(t)))
        if why is not None:
            break
    assert t == 31  # the move began at 0: 31 s of AMCL's silence, odometry showing metres of motion
    assert why is not None and "AMCL published no pose for 31 s" in why and "localization is lost" in why


def test_amcl_updating_as_the_robot_moves_keeps_it_localized(table):
    bridge = moving(table)
    for t in range(2, 120):
        x = -30.0 + 0.1 * t
        bridge.on_pose(x, 0.0, 0.0, float(t), topic="odom")
        if t % 3 == 0:  # 0.3 m moved: AMCL's filter updates
            bridge.on_pose(x, 0.0, 0.0, float(t), topic="amcl")
        assert failed(bridge.tick(float(t), float(t))) is None


def test_without_amcl_odometry_is_the_position(table):
    bridge = Bridge(table, "r")
    out = bridge.on_pose(-30.0, 0.0, 0.0, 0.0, topic="odom")
    assert [o.pose.from_location for o in out if isinstance(o, Up)] == ["Home"]
    assert bridge.pose is not None and bridge.pose.x == -30.0


def test_the_choices():
    odom_only = PoseSources("odom")
    assert not odom_only.heard("amcl", 1.0, 1.0, 1.0) and odom_only.heard_s is None  # not listened to
    assert odom_only.heard("odom", 1.0, 1.0, 2.0)
    amcl_only = PoseSources("amcl_pose")
    assert not amcl_only.heard("odom", 1.0, 1.0, 1.0) and amcl_only.heard_s == 1.0  # a sign of life only
    assert amcl_only.heard("amcl", 1.0, 1.0, 2.0)
    auto = PoseSources("auto")
    assert auto.heard("odom", 0.0, 0.0, 1.0) and auto.heard("amcl", 5.0, 5.0, 2.0)
    assert not auto.heard("odom", 0.0, 0.0, 3.0) and auto.by_amcl()
    assert auto.lost(3.0, 0.0, 10.0) is None
    assert "no pose" in (auto.lost(14.0, 0.0, 10.0) or "")  # 11 s since the last odometry


def test_with_amcl_on_the_graph_odometry_in_its_own_frame_never_places_the_robot(table):
    """AMCL is there (a publisher of amcl_pose) but its latched pose has not come yet: odometry,
    whose origin is where the robot started, would put a robot at Home at (0, 0), Corridor1."""
    bridge = Bridge(table, "r")
    bridge.sources.amcl_present = True
    assert bridge.on_pose(0.0, 0.0, 0.0, 0.0, topic="odom") == [] and bridge.pose is None
    home = table.of("Home")
    out = bridge.on_pose(home.x, home.y, 0.0, 0.5, topic="amcl")
    assert [o.pose.from_location for o in out if isinstance(o, Up)] == ["Home"]


def test_the_odometry_matched_to_amcls_pose_is_the_one_stamped_nearest_whichever_came_first():
    """A fast robot: 1.5 m between two odometry messages.  AMCL's pose of the instant odometry was
    at 3.0 m arrives before that odometry does; matched to the odometry heard before it (1.5 m),
    a robot that then stands still would seem to have moved 1.5 m with AMCL silent, and be lost."""
    sources = PoseSources("auto", amcl_moved_m=1.0)
    sources.heard("odom", 1.5, 0.0, 1.0, stamp_s=101.0)
    sources.heard("amcl", 3.0, 0.0, 1.9, stamp_s=102.0)  # the same instant as the next odometry
    sources.heard("odom", 3.0, 0.0, 2.0, stamp_s=102.0)
    assert sources.odom_at_amcl == (3.0, 0.0) and sources.odom_moved() == 0.0
    for t in range(3, 100):  # standing still, odometry streaming, AMCL silent: no loss
        sources.heard("odom", 3.0, 0.0, float(t), stamp_s=100.0 + t)
        assert sources.lost(float(t), 0.0, 30.0) is None
    # and the robot killed just after AMCL spoke: silence, said as such, not as a lost localization
    assert "no pose from the robot" in (sources.lost(140.0, 0.0, 30.0) or "")


def test_without_stamps_the_latest_odometry_is_amcls_match():
    sources = PoseSources("auto")
    sources.heard("odom", 1.0, 0.0, 1.0)
    sources.heard("amcl", 5.0, 5.0, 2.0)
    assert sources.odom_at_amcl == (1.0, 0.0)
    sources.heard("odom", 1.2, 0.0, 3.0)
    assert sources.odom_at_amcl == (1.0, 0.0) and abs(sources.odom_moved() - 0.2) < 1e-9
