"""The simulated ROS 2 robot's core: Nav2's goal handling seen from outside, and the faults."""

from __future__ import annotations

import pytest

from opportune.components.ros2.simrobot.motion import (
    ABORTED,
    CANCELED,
    EXECUTING,
    SUCCEEDED,
    ZERO_UUID,
    Motion,
)


def status(m: Motion, uuid: str) -> int:
    return next(s for u, s, _ in m.statuses() if u == uuid)


def test_it_drives_straight_at_its_speed_and_succeeds_there():
    m = Motion(0.0, 0.0, speed_mps=0.5)
    m.take("a" * 32, 30.0, 0.0, 1.0, t=0.0)
    m.advance(30.0)
    assert m.pose() == pytest.approx((15.0, 0.0, 0.0)) and status(m, "a" * 32) == EXECUTING
    m.advance(60.0)
    assert m.pose() == pytest.approx((30.0, 0.0, 1.0)) and status(m, "a" * 32) == SUCCEEDED and not m.moving


def test_a_new_goal_preempts_and_a_cancel_cancels():
    m = Motion(0.0, 0.0)
    m.take("a" * 32, 30.0, 0.0, 0.0, t=0.0)
    m.take("b" * 32, 0.0, 30.0, 0.0, t=1.0)
    assert status(m, "a" * 32) == ABORTED and status(m, "b" * 32) == EXECUTING
    assert m.cancel("c" * 32, 2.0) == []
    assert m.cancel(ZERO_UUID, 2.0) == ["b" * 32] and status(m, "b" * 32) == CANCELED


def test_faults_abort_near_a_pose_and_lose_the_pose():
    m = Motion(0.0, 0.0, abort_near=[(30.0, 0.0)], abort_after_s=5.0, lose_pose_at_goal=2, lose_after_s=1.0)
    m.take("a" * 32, 30.0, 0.0, 0.0, t=0.0)
    m.advance(4.0)
    assert status(m, "a" * 32) == EXECUTING
    m.advance(6.0)
    assert status(m, "a" * 32) == ABORTED and m.pose() is not None
    m.take("b" * 32, 0.0, 30.0, 0.0, t=10.0)
    m.advance(12.0)
    assert m.pose() is None  # lost from the second goal on
    m.regain()
    assert m.pose() is not None


def test_ended_goals_are_forgotten_after_a_while():
    m = Motion(0.0, 0.0, keep_s=100.0)
    m.take("a" * 32, 1.0, 0.0, 0.0, t=0.0)
    m.advance(10.0)
    m.advance(200.0)
    assert m.statuses() == []


def test_amcl_publishes_only_when_its_filter_would_update():
    from opportune.components.ros2.simrobot.motion import AmclGate

    gate = AmclGate(update_m=0.25, update_rad=0.2)
    assert gate.due(0.0, 0.0, 0.0)  # the first pose
    assert not any(gate.due(0.0, 0.0, 0.0) for _ in range(100))  # standing still: nothing
    assert not gate.due(0.2, 0.0, 0.0) and gate.due(0.3, 0.0, 0.0)  # 0.3 m from the last one published
    assert not gate.due(0.3, 0.0, 0.15) and gate.due(0.3, 0.0, 0.25)  # turning 0.25 rad
    assert gate.due(0.3, 0.0, 0.25 + 6.2832) is False  # a whole turn is no turn
