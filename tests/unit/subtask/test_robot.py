"""The simulated robot (the subtask layer's core) under a real robot's navigation layer:
no takeover when the deployment forbids it, and operations handed to the layer below."""

from __future__ import annotations

from opportune.components.subtask.robot import SimRobot
from opportune.schemas.commands import InterruptSubtask, StartSubtask
from opportune.schemas.navigation import NavGoal, NavStop, Pose
from opportune.schemas.operations import OperationResult, StartOperation, StopOperation
from opportune.schemas.task import Subtask


def subtask(kind: str = "GoTo", at: str = "Kitchen", operation_s: int = 60) -> Subtask:
    return Subtask(id=f"t1.{kind}", task_id="t1", owner="Ann", type=kind, start_location=at, end_location=at,
                   earliest_start_s=0, latest_end_s=5000, priority=5, operation_s=operation_s)  # fmt: skip


def start(robot: SimRobot, sub: Subtask, now: float = 0.0) -> None:
    assert robot.start(StartSubtask(subtask=sub, t_s=int(now), expected_end_s=600), now) == []


def pose(goal: NavGoal, at: str, status: str = "moving", t: float = 10.0) -> Pose:
    return Pose(robot="r", t_s=t, from_location=at, to_location=at, goal_id=goal.goal_id, goal=goal.to,
                status=status)  # type: ignore[arg-type]  # fmt: skip


def test_with_takeover_off_a_navigation_layer_gone_mid_move_fails_the_move(office):
    robot = SimRobot(office, "r", "Home", takeover=False)
    robot.set_navigation(True, 0.0)
    start(robot, subtask())
    (goal,) = robot.take_outbox()
    assert isinstance(goal, NavGoal)
    robot.on_pose(pose(goal, "Corridor1"), 10.0)
    assert robot.set_navigation(False, 20.0)
    f = robot.finished
    assert f is not None and f.outcome == "failed" and "navigation layer went away during the move to Kitchen" in f.detail
    assert "last reported at Corridor1" in f.detail and robot.location == "Corridor1"
    # and no move is simulated while none is up
    start(robot, subtask(at="Lab"), 30.0)
    assert robot.finished.outcome == "failed" and "no navigation layer is up" in robot.finished.detail


def test_with_takeover_on_the_simulation_goes_on_as_before(office):
    robot = SimRobot(office, "r", "Home")  # the default: a simulated robot
    robot.set_navigation(True, 0.0)
    start(robot, subtask())
    robot.take_outbox()
    robot.set_navigation(False, 5.0)
    assert robot.job is not None and robot.finished is None
    robot.advance(1000.0)
    assert robot.finished is not None and robot.finished.outcome == "done"


def test_an_operation_below_is_handed_down_and_its_result_ends_it(office):
    robot = SimRobot(office, "r", "Kitchen", operations_below=frozenset({"PickUp"}), takeover=False)
    robot.set_navigation(True, 0.0)
    start(robot, subtask("PickUp"))
    (op,) = robot.take_outbox()
    assert isinstance(op, StartOperation) and (op.operation, op.location, op.subtask_id) == ("PickUp", "Kitchen", "t1.PickUp")
    robot.advance(500.0)
    assert robot.finished is None, "not timed here: it waits for the layer below"
    assert not robot.on_operation(OperationResult(op_id="o9", t_s=20.0, outcome="done"), 20.0)  # another's
    assert robot.on_operation(OperationResult(op_id=op.op_id, t_s=40.0, outcome="done"), 41.0)
    assert robot.finished is not None and robot.finished.outcome == "done" and robot.finished.t_s == 40


def test_an_operation_below_that_fails_fails_the_subtask_and_an_interrupt_stops_it(office):
    robot = SimRobot(office, "r", "Kitchen", operations_below=frozenset({"PickUp"}))
    robot.set_navigation(True, 0.0)
    start(robot, subtask("PickUp"))
    (op,) = robot.take_outbox()
    robot.on_operation(OperationResult(op_id=op.op_id, t_s=5.0, outcome="failed", detail="gripper jammed"), 5.0)
    assert robot.finished.outcome == "failed" and robot.finished.detail == "PickUp failed: gripper jammed"
    start(robot, subtask("PickUp"), 10.0)
    (op,) = robot.take_outbox()
    assert robot.interrupt(InterruptSubtask(subtask_id="t1.PickUp", t_s=12), 12.0)
    assert robot.take_outbox() == [StopOperation(op_id=op.op_id, t_s=12.0)]


def test_the_layer_below_gone_during_an_operation(office):
    strict = SimRobot(office, "r", "Kitchen", operations_below=frozenset({"PickUp"}), takeover=False)
    strict.set_navigation(True, 0.0)
    start(strict, subtask("PickUp"))
    strict.set_navigation(False, 10.0)
    assert strict.finished.outcome == "failed" and "went away during the PickUp operation" in strict.finished.detail
    lenient = SimRobot(office, "r", "Kitchen", operations_below=frozenset({"PickUp"}))
    lenient.set_navigation(True, 0.0)
    start(lenient, subtask("PickUp"))
    lenient.set_navigation(False, 10.0)
    lenient.advance(59.0)
    assert lenient.finished is None
    lenient.advance(61.0)  # the rest of the operation timed here, from its start
    assert lenient.finished.outcome == "done" and lenient.finished.t_s == 60


def test_a_stop_goes_down_for_an_interrupted_move(office):
    robot = SimRobot(office, "r", "Home", takeover=False)
    robot.set_navigation(True, 0.0)
    start(robot, subtask())
    (goal,) = robot.take_outbox()
    robot.interrupt(InterruptSubtask(subtask_id="t1.GoTo", t_s=5), 5.0)
    assert robot.take_outbox() == [NavStop(goal_id=goal.goal_id, t_s=5.0)]
