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
    assert (bridge.pose.x, bridge.pose.y) == (table.of("Home").x, table.of("Home").y)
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
