"""The simulated robot (components/subtask/robot.py): around a blocked path, failing when no path is left,
stopping where it is, its progress; its moves handed to a navigation layer and taken back (or, for a real
robot, not: takeover off), and operations handed to the layer below."""

from __future__ import annotations

import msgspec

from opportune.components.domain.catalog import find_catalog
from opportune.components.navigation.core import Navigator
from opportune.components.subtask.generalize import location_of
from opportune.components.subtask.robot import SimRobot
from opportune.schemas.commands import InterruptSubtask, StartSubtask
from opportune.schemas.navigation import NavGoal, NavStop, Pose
from opportune.schemas.operations import OperationResult, StartOperation, StopOperation
from opportune.schemas.state import Path
from opportune.schemas.task import Subtask, Task, TaskRequest
from opportune.schemas.world import BlockPath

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
            assert isinstance(cmd, NavGoal | NavStop), f"an operation went down, not a move: {cmd}"
            for p in nav.command(cmd, t):
                robot.on_pose(p, t)
                seen.append((p, robot.state(t).location))
        t += dt
        for p in nav.advance(t):  # a pose, up to dt late
            robot.on_pose(p, t)
            seen.append((p, robot.state(t).location))
        robot.advance(t)
    return seen


def test_the_robot_routes_around_a_blocked_path(office):
    robot = SimRobot(office, "r", "Home")
    task = Task(id="g", request=TaskRequest(type="GoTo", owner="A", latest_end_s=9000, params={"room": "Lab"}),
                subtasks=find_catalog().decompose(TaskRequest(type="GoTo", owner="A", latest_end_s=9000, params={"room": "Lab"}), "g", office))  # fmt: skip
    robot.apply(BlockPath(a="Elevator1", b="Elevator2"), 0)
    robot.start(StartSubtask(subtask=task.subtasks[0], t_s=0, expected_end_s=1000), 0)
    for t in range(0, 2000, 10):
        robot.advance(t)
    # Home -> Corridor1 (60) -> stairs (360) -> Lab (120), then a 60 s visit
    assert robot.finished is not None
    assert robot.finished.outcome == "done" and robot.finished.t_s == 600 and robot.location == "Lab"


def test_the_robot_fails_when_no_path_is_left(office):
    robot = SimRobot(office, "r", "Home")
    sub = find_catalog().decompose(TaskRequest(type="GoTo", owner="A", latest_end_s=9000, params={"room": "Lab"}), "g", office)[0]  # fmt: skip
    robot.start(StartSubtask(subtask=sub, t_s=0, expected_end_s=1000), 0)
    robot.apply(BlockPath(a="Elevator1", b="Elevator2"), 1)
    robot.apply(BlockPath(a="Corridor1", b="Corridor2"), 1)
    robot.advance(100)
    assert robot.finished is not None
    assert robot.finished.outcome == "failed" and "no open path" in robot.finished.detail
    assert robot.location == "Corridor1" and robot.job is None


def test_an_interrupted_robot_reports_where_it_is(office):
    robot = SimRobot(office, "r", "Home")
    sub = find_catalog().decompose(TaskRequest(type="GoTo", owner="A", latest_end_s=9000, params={"room": "Lab"}), "g", office)[0]  # fmt: skip
    robot.start(StartSubtask(subtask=sub, t_s=0, expected_end_s=1000), 0)
    assert robot.interrupt(InterruptSubtask(subtask_id=sub.id, t_s=130, reason="VIP"), 130)
    state = robot.state(130)
    assert state.location == "Elevator1" and state.running is None  # Home -> Corridor1 -> Elevator1 at 120
    assert state.finished is not None and state.finished.outcome == "interrupted" and state.finished.detail == "VIP"


def test_the_running_subtask_reports_progress(office):
    robot = SimRobot(office, "r", "Home")
    sub = find_catalog().decompose(TaskRequest(type="GoTo", owner="A", latest_end_s=9000, params={"room": "Home"}), "g", office)[0]  # fmt: skip
    robot.start(StartSubtask(subtask=sub, t_s=0, expected_end_s=60), 0)
    running = robot.state(30).running
    assert running is not None and running.progress == 0.5
    other = msgspec.structs.replace(sub, id="g.other")
    assert robot.start(StartSubtask(subtask=other, t_s=31, expected_end_s=90), 31) != []  # busy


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
    assert isinstance(sent, NavGoal) and (sent.start, sent.to) == ("Corridor1", "Lab")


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
    assert isinstance(first, NavGoal)
    robot.apply(BlockPath(a="Elevator1", b="Elevator2"), 5)
    (again,) = robot.take_outbox()
    assert isinstance(again, NavGoal) and again.goal_id == first.goal_id and again.avoid == [Path(a="Elevator1", b="Elevator2")]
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
    assert isinstance(sent, NavGoal)
    failed = Pose(robot="r", t_s=1, from_location="Home", to_location="Home", goal_id=sent.goal_id,
                  status="failed", detail="no open path from Home to Lab")  # fmt: skip
    assert robot.on_pose(failed, 1)
    assert robot.finished is not None and robot.finished.outcome == "failed"
    assert robot.finished.detail == "no open path from Home to Lab"


# -- a real robot's deployment: no takeover; operations below ---------------------------
def below_subtask(kind: str = "GoTo", at: str = "Kitchen", operation_s: int = 60) -> Subtask:
    return Subtask(id=f"t1.{kind}", task_id="t1", owner="Ann", type=kind, start_location=at, end_location=at,
                   earliest_start_s=0, latest_end_s=5000, priority=5, operation_s=operation_s)  # fmt: skip


def begin(robot: SimRobot, sub: Subtask, now: float = 0.0) -> None:
    assert robot.start(StartSubtask(subtask=sub, t_s=int(now), expected_end_s=600), now) == []


def pose_of(goal: NavGoal, at: str, status: str = "moving", t: float = 10.0) -> Pose:
    return Pose(robot="r", t_s=t, from_location=at, to_location=at, goal_id=goal.goal_id, goal=goal.to,
                status=status)  # type: ignore[arg-type]  # fmt: skip


def test_with_takeover_off_a_navigation_layer_gone_mid_move_fails_the_move(office):
    robot = SimRobot(office, "r", "Home", takeover=False)
    robot.set_navigation(True, 0.0)
    begin(robot, below_subtask())
    (goal,) = robot.take_outbox()
    assert isinstance(goal, NavGoal)
    robot.on_pose(pose_of(goal, "Corridor1"), 10.0)
    assert robot.set_navigation(False, 20.0)
    f = robot.finished
    assert f is not None and f.outcome == "failed" and "navigation layer went away during the move to Kitchen" in f.detail
    assert "last reported at Corridor1" in f.detail and robot.location == "Corridor1"
    # and no move is simulated while none is up
    begin(robot, below_subtask(at="Lab"), 30.0)
    f = robot.finished
    assert f is not None and f.outcome == "failed" and "no navigation layer is up" in f.detail


def test_with_takeover_on_the_simulation_goes_on_as_before(office):
    robot = SimRobot(office, "r", "Home")  # the default: a simulated robot
    robot.set_navigation(True, 0.0)
    begin(robot, below_subtask())
    robot.take_outbox()
    robot.set_navigation(False, 5.0)
    assert robot.job is not None and robot.finished is None
    robot.advance(1000.0)
    assert robot.finished is not None and robot.finished.outcome == "done"


def test_an_operation_below_is_handed_down_and_its_result_ends_it(office):
    robot = SimRobot(office, "r", "Kitchen", operations_below=frozenset({"PickUp"}), takeover=False)
    robot.set_navigation(True, 0.0)
    begin(robot, below_subtask("PickUp"))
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
    begin(robot, below_subtask("PickUp"))
    (op,) = robot.take_outbox()
    assert isinstance(op, StartOperation)
    robot.on_operation(OperationResult(op_id=op.op_id, t_s=5.0, outcome="failed", detail="gripper jammed"), 5.0)
    assert robot.finished is not None and robot.finished.outcome == "failed" and robot.finished.detail == "PickUp failed: gripper jammed"
    begin(robot, below_subtask("PickUp"), 10.0)
    (op,) = robot.take_outbox()
    assert isinstance(op, StartOperation)
    assert robot.interrupt(InterruptSubtask(subtask_id="t1.PickUp", t_s=12), 12.0)
    assert robot.take_outbox() == [StopOperation(op_id=op.op_id, t_s=12.0)]


def test_the_layer_below_gone_during_an_operation(office):
    strict = SimRobot(office, "r", "Kitchen", operations_below=frozenset({"PickUp"}), takeover=False)
    strict.set_navigation(True, 0.0)
    begin(strict, below_subtask("PickUp"))
    strict.set_navigation(False, 10.0)
    assert strict.finished is not None
    assert strict.finished.outcome == "failed" and "went away during the PickUp operation" in strict.finished.detail
    lenient = SimRobot(office, "r", "Kitchen", operations_below=frozenset({"PickUp"}))
    lenient.set_navigation(True, 0.0)
    begin(lenient, below_subtask("PickUp"))
    lenient.set_navigation(False, 10.0)
    lenient.advance(59.0)
    assert lenient.finished is None
    lenient.advance(61.0)  # the rest of the operation timed here, from its start
    f = lenient.finished
    assert f is not None and f.outcome == "done" and f.t_s == 60


def test_a_stop_goes_down_for_an_interrupted_move(office):
    robot = SimRobot(office, "r", "Home", takeover=False)
    robot.set_navigation(True, 0.0)
    begin(robot, below_subtask())
    (goal,) = robot.take_outbox()
    assert isinstance(goal, NavGoal)
    robot.interrupt(InterruptSubtask(subtask_id="t1.GoTo", t_s=5), 5.0)
    assert robot.take_outbox() == [NavStop(goal_id=goal.goal_id, t_s=5.0)]


def test_a_robot_early_for_its_service_window_waits_before_the_operation(office):
    """"At the lab, not before 1000 s": the robot arrives at 420 s (Home -> Lab is 420 s),
    waits, and begins the 60 s visit at 1000 s; its state says it is there, running, meanwhile."""
    sub = msgspec.structs.replace(
        find_catalog().decompose(TaskRequest(type="GoTo", owner="A", latest_end_s=9000, params={"room": "Lab"}), "g", office)[0],  # fmt: skip
        earliest_service_s=1000)
    robot = SimRobot(office, "r", "Home")
    robot.start(StartSubtask(subtask=sub, t_s=0, expected_end_s=1060), 0)
    for t in range(0, 1059, 10):
        robot.advance(t)
    assert robot.finished is None and robot.location == "Lab" and robot.state(1050).running is not None
    robot.advance(1060)
    assert robot.finished is not None and (robot.finished.outcome, robot.finished.t_s) == ("done", 1060)


def test_a_robot_late_for_its_earliest_service_start_does_not_wait(office):
    sub = msgspec.structs.replace(
        find_catalog().decompose(TaskRequest(type="GoTo", owner="A", latest_end_s=9000, params={"room": "Lab"}), "g", office)[0],  # fmt: skip
        earliest_service_s=300)
    robot = SimRobot(office, "r", "Home")
    robot.start(StartSubtask(subtask=sub, t_s=0, expected_end_s=480), 0)
    for t in range(0, 700, 10):
        robot.advance(t)
    assert robot.finished is not None and (robot.finished.outcome, robot.finished.t_s) == ("done", 480)


def test_a_robot_waiting_to_serve_stops_at_once_when_interrupted(office):
    sub = msgspec.structs.replace(VISIT, earliest_service_s=2000)
    robot = SimRobot(office, "r", "Home")
    assert robot.start(StartSubtask(subtask=sub, t_s=0, expected_end_s=2030), 0) == []
    robot.advance(1500)
    assert robot.location == "Lab" and robot.interrupt(InterruptSubtask(subtask_id=sub.id, t_s=1500), 1500)
    assert robot.finished is not None and (robot.finished.outcome, robot.finished.t_s) == ("interrupted", 1500)


def test_an_operation_below_is_handed_down_once_the_service_may_start(office):
    sub = msgspec.structs.replace(VISIT, earliest_service_s=2000)
    robot = SimRobot(office, "r", "Home", operations_below=frozenset({"Visit"}), navigation=True)
    robot.location = "Lab"
    assert robot.start(StartSubtask(subtask=sub, t_s=0, expected_end_s=2030), 0) == []
    robot.advance(1999)
    assert not [c for c in robot.take_outbox() if isinstance(c, StartOperation)]
    robot.advance(2000)
    (op,) = [c for c in robot.take_outbox() if isinstance(c, StartOperation)]
    assert op.t_s == 2000 and op.subtask_id == sub.id
