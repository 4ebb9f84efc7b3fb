"""Monitoring and repair on real peers: a few scenarios of deploy/scenarios/,
each played by a world peer, every layer its own process, the clock fast.

What each scenario decides and tells is checked in process, for every
scenario (tests/unit/task/test_repair.py). Here only what processes show: a
world change crossing the wire into the robot's state and the monitor's event
(the stolen coffee), an interrupt commanded across processes and the subtask
redone (the VIP first), a user's cancel through srv/user stopping the robot,
the repair policy of the deployment file reaching the task peer (the parcel
done late), and every executed trace, with the robot's real times and
latency, passing the validator. Everything is read from what the peers
publish and from the task layer's snapshot, never from a core's internals."""

from __future__ import annotations

import re

import pytest

from tests.integration.missions import assert_valid_trace, play

pytestmark = pytest.mark.slow


@pytest.fixture
def scenario(request: pytest.FixtureRequest):
    robot = re.sub(r"[^A-Za-z0-9_-]", "-", request.node.name)[:48]
    return lambda name, policy="slides": play(name, robot, policy)



def test_1_vip_first_then_resume_b(scenario):
    run = scenario("coffee_vip_first")
    assert ("interrupt", "opportunity_redo_subtask") in run.steps()
    assert run.executed() == ["t1-DeliverThermos.make", "t2-AttendVIP.greet", "t1-DeliverThermos.deliver"]
    assert run.last("t1-DeliverThermos").state == "done" and run.last("t2-AttendVIP").state == "done"
    assert any(
        "interrupted and redone later" in s.reason for s in run.statuses if s.task_id == "t1-DeliverThermos"
    )
    assert_valid_trace(run)


def test_a_stolen_coffee_is_made_again(scenario):
    run = scenario("stolen_coffee")
    lost = [e for e in run.events if e.parameter == "object:HotCoffee"]
    assert len(lost) == 1 and lost[0].scope == "specific" and lost[0].task_id == "t1-DeliverDrink"
    assert ("redo", "specific_repair") in run.steps()
    assert run.executed()[-2:] == ["t1-DeliverDrink.make.redo1", "t1-DeliverDrink.deliver.redo1"]
    assert run.last("t1-DeliverDrink").state == "done"
    assert_valid_trace(run)


def test_a_user_cancels_the_running_task(scenario):
    run = scenario("user_cancel")
    mine = [d.action for d in run.decisions if d.task_id == "t1-DeliverDrink"]
    assert mine[:2] == ["interrupt", "cancel"]
    coffee = run.last("t1-DeliverDrink")
    assert coffee.state == "cancelled" and coffee.reason == "Alice went to a meeting"
    assert run.last("t2-DeliverMessage").state == "done"
    assert_valid_trace(run)


def test_a_parcel_is_done_late_rather_than_cancelled(scenario):
    run = scenario("parcel_late", policy="weighed")
    late = [d for d in run.decisions if d.step == "done_late" and d.task_id == "t1-DeliverParcel"]
    assert len(late) == 1 and "min late rather than cancelled" in late[0].reason, run.decisions
    assert "cancel t1-DeliverParcel: loses" in late[0].reason  # what hard windows would have done, weighed
    assert not any(d.action in ("cancel", "reject") for d in run.decisions)
    told = [s for s in run.statuses if s.task_id == "t1-DeliverParcel" and s.expected_late_s]
    assert told and all(re.search(r"expected \d+ min late$", s.reason) for s in told)
    assert run.last("t1-DeliverParcel").state == "done" and run.last("t2-AttendVIP").state == "done"
    assert run.executed() == ["t1-DeliverParcel.pick", "t2-AttendVIP.greet", "t1-DeliverParcel.drop"]
    assert run.snapshot is not None and run.snapshot.pool.executed[-1].late_s > 0
    assert_valid_trace(run)
