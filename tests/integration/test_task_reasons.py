"""Each task's own reason on real peers (issue 26): a timeout failure cancels one task
among several, and every other task's status, as the user layer publishes it on
``data/status/*``, says only its own story."""

from __future__ import annotations

import re

import pytest

from tests.integration.missions import assert_valid_trace, play

# Slower than the other scenarios: which task the timeout's repair cancels depends on
# where the robot is when the monitor reports it, and the dispatch latency (a tick of
# the task layer's loop, more on a loaded machine) is that many fewer mission seconds.
SPEED = 100


@pytest.mark.slow
def test_a_timeout_that_cancels_one_task_among_several_leaves_the_others_their_own_reasons(request):
    robot = re.sub(r"[^A-Za-z0-9_-]", "-", request.node.name)[:48]
    run = play("timeout_among_several", robot, speed=SPEED)
    assert any(e.parameter == "timeout" for e in run.events)
    cancel = next(d for d in run.decisions if d.action == "cancel")
    assert cancel.task_id == "t2-GoTo" and cancel.step == "failure_cancel_next"
    trip = run.last("t2-GoTo")
    assert trip.state == "cancelled"
    assert trip.reason.endswith("no plan holds every task; t2-GoTo is cancelled: lowest priority (1)")
    for other in ("t1-DeliverMessage", "t3-DeliverMessage", "t4-GoTo", "t5-GoTo"):
        said = [s.reason for s in run.statuses if s.task_id == other]
        assert run.last(other).state == "done", other
        # never another task's cancellation, nor the repair's reasoning: at most that it moved
        assert all(r == "" or r.startswith("moved by the repair of: ") for r in said), said
        assert not [r for r in said if "cancel" in r or "no plan" in r or "t2-GoTo is" in r], said
    # the message and the errands came earlier once the trip was cancelled: they were told so
    # (a loaded machine may make a later subtask late too: a later note then says that one)
    timeout = "moved by the repair of: t2-GoTo.visit is past its expected end"
    moved = {s.task_id for s in run.statuses if s.reason == timeout}
    assert moved and moved <= {"t3-DeliverMessage", "t4-GoTo", "t5-GoTo"}, run.statuses
    # done before the repair: nothing of it
    assert {s.reason for s in run.statuses if s.task_id == "t1-DeliverMessage"} == {""}
    assert_valid_trace(run)
