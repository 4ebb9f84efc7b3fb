"""Operations as a robot's Trigger services: the bridge's pure side."""

from __future__ import annotations

from opportune.components.ros2.operations import CallService, Operations
from opportune.schemas.operations import OperationResult, StartOperation, StopOperation


def op(kind: str = "PickUp", op_id: str = "o1") -> StartOperation:
    return StartOperation(op_id=op_id, t_s=0.0, subtask_id="t1.pick", operation=kind, location="MailRoom")


def test_a_mapped_operation_calls_its_service_and_its_answer_ends_it():
    ops = Operations({"PickUp": "/pick_up"}, timeout_s=100.0)
    assert ops.command(op(), 0.0) == [CallService("o1", "PickUp", "/pick_up")]
    (done,) = ops.answered("o1", True, "picked", 30.0)
    assert (done.outcome, done.detail, done.t_s) == ("done", "picked", 30.0)
    assert ops.answered("o1", True, "again", 31.0) == []  # answered once


def test_failures_name_the_service_and_why():
    ops = Operations({"PickUp": "/pick_up"}, timeout_s=100.0)
    (unmapped,) = ops.command(op("SayMessage"), 0.0)
    assert isinstance(unmapped, OperationResult) and unmapped.outcome == "failed" and "no ROS 2 service does SayMessage" in unmapped.detail
    ops.command(op(), 0.0)
    (refused,) = ops.answered("o1", False, "gripper jammed", 5.0)
    assert refused.detail == "/pick_up said: gripper jammed"
    ops.command(op(op_id="o2"), 10.0)
    (nobody,) = ops.unavailable("o2", "/pick_up", 10.0)
    assert "nobody serves /pick_up (std_srvs/srv/Trigger)" in nobody.detail
    ops.command(op(op_id="o3"), 20.0)
    assert ops.tick(119.0) == []
    (late,) = ops.tick(121.0)
    assert late.op_id == "o3" and "gave no answer within 100 s" in late.detail


def test_a_stopped_operations_late_answer_is_dropped():
    ops = Operations({"PickUp": "/pick_up"})
    ops.command(op(), 0.0)
    assert ops.command(StopOperation(op_id="o1", t_s=3.0), 3.0) == []
    assert ops.answered("o1", True, "picked", 9.0) == []
