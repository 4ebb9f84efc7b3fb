"""The fleet on real peers: three robots (each its scheduler, robot, task and
user layers, in its own namespace) and the fleet layer over them, every one
its own process on loopback, as `opportune up deploy/fleet.toml` runs them."""

from __future__ import annotations

import os
import signal
from collections.abc import Iterator

import pytest

from opportune.components.domain.building import find_map
from opportune.components.launcher.client import Client
from opportune.components.launcher.deployment import load_deployment
from opportune.components.launcher.launch import Launch
from opportune.components.runtime.collect import Collector
from opportune.components.verify.validator import validate
from opportune.schemas import topics
from opportune.schemas.codec import decode, encode
from opportune.schemas.fleet import Assignment
from opportune.schemas.keys import Keys
from opportune.schemas.pool import Snapshot
from opportune.schemas.records import Heard
from opportune.schemas.requests import Accepted
from opportune.schemas.state import RobotState
from opportune.schemas.task import TaskRequest
from opportune.schemas.world import BlockPath
from tests.conftest import ROOT, close_and_show
from tests.integration.conftest import Running

pytestmark = pytest.mark.slow  # every test here starts processes

FLEET = ROOT / "tests" / "fixtures" / "fleet.toml"
STARTS = {"r1": "Home", "r2": "Lab", "r3": "MailRoom"}


class FleetRunning(Running):
    @property
    def assignments(self) -> list[Assignment]:
        return self.heard.messages(topics.ASSIGNMENTS)

    def assignment(self, task_id: str, action: str = "assign") -> Assignment | None:
        return next((a for a in self.assignments if a.task_id == task_id and a.action == action), None)


@pytest.fixture
def fleet() -> Iterator[FleetRunning]:
    launch = Launch(load_deployment(FLEET), port=0, echo=None)
    try:
        launch.start()
        assert launch.session is not None
        with Collector(launch.session, Keys("fleet"), (topics.STATUS, topics.ASSIGNMENTS), keep=True) as heard:
            running = FleetRunning(launch=launch, client=Client("fleet", [launch.endpoint], timeout_s=30), heard=heard)
            with running.client:
                yield running
    finally:
        close_and_show(launch)


def goto(room: str, owner: str, start: int = 0, end: int = 3600, priority: int = 1) -> TaskRequest:
    return TaskRequest(type="GoTo", owner=owner, earliest_start_s=start, latest_end_s=end, priority=priority,
                       params={"room": room})  # fmt: skip


def done(fleet: FleetRunning, task_ids: list[str]) -> bool:
    return all(getattr(fleet.last(t), "state", None) == "done" for t in task_ids)


def robot_snapshot(fleet: FleetRunning, robot: str) -> Snapshot:
    with Client(robot, [fleet.launch.endpoint], timeout_s=30) as client:
        snap = client.snapshot()
    assert isinstance(snap, Snapshot), snap
    return snap


def assert_valid_chain(fleet: FleetRunning, robot: str) -> Snapshot:
    """The robot's executed chain, with its real times, obeys every constraint of the model."""
    snap = robot_snapshot(fleet, robot)
    executed = snap.pool.executed
    assert executed, f"{robot} did nothing"
    subtasks = [s for p in snap.pool.tasks for s in p.task.subtasks]
    start = RobotState(location=STARTS[robot])
    assert validate(subtasks, find_map("office"), start, executed[0].start_s, executed) == [], robot
    return snap


def test_requests_spread_over_the_robots_each_to_the_lowest_quote(fleet):
    requests = [
        goto("Lab", "Grace"),  # where r2 stands
        goto("MailRoom", "Bob"),  # where r3 stands
        TaskRequest(
            type="DeliverDrink", owner="Alice", latest_end_s=1200, priority=10, params={"person": "Alice"}
        ),  # near r1's dock  # fmt: skip
        goto("Office203", "Frank", priority=3),
        TaskRequest(
            type="DeliverMessage", owner="Carol", latest_end_s=3000, priority=2, params={"person": "Bob"}
        ),
    ]
    ids: dict[str, str] = {}
    for request in requests:
        reply = fleet.submit(request)
        assert isinstance(reply, Accepted) and reply.robot in STARTS, reply
        ids[reply.task_id] = reply.robot
    fleet.until("every assignment", lambda: all(fleet.assignment(t) for t in ids))
    for task_id, robot in ids.items():
        a = fleet.assignment(task_id)
        assert a is not None and a.robot == robot and a.robot_task_id
        assert sorted(q.robot for q in a.quotes) == sorted(STARTS), a.quotes  # every robot answered
        priced = [q for q in a.quotes if q.cost is not None]
        assert priced and all(q.cost == q.with_task - q.without for q in priced)
        lowest = min(q.cost for q in priced)
        assert next(q.cost for q in priced if q.robot == robot) == lowest, a.quotes
        # a tie goes to the robot listed first
        assert robot == next(q.robot for q in sorted(priced, key=lambda q: q.robot) if q.cost == lowest)
    assert len(set(ids.values())) == 3, ids  # spread over the three robots
    fleet.until("every task done", lambda: done(fleet, list(ids)), timeout_s=90)
    for robot in sorted(set(ids.values())):
        snap = assert_valid_chain(fleet, robot)
        mine = {a.robot_task_id for t, r in ids.items() if r == robot if (a := fleet.assignment(t))}
        assert {p.task.id for p in snap.pool.tasks} == mine  # each robot holds just what it was given
    # `opportune status --robot fleet` reads the fleet's own pool
    snap = fleet.client.snapshot()
    assert isinstance(snap, Snapshot) and {p.task.id for p in snap.pool.tasks} == set(ids)
    assert {p.state for p in snap.pool.tasks} == {"done"}


def test_a_task_whose_robot_cannot_reach_it_any_more_moves_to_another(fleet):
    # Office102 a while from now: the robot that gets it has time to find its way blocked
    reply = fleet.submit(goto("Office102", "Bob", start=900, end=3000, priority=4))
    assert isinstance(reply, Accepted), reply
    first = reply.robot
    assert first is not None
    # every way into Office102 is blocked, for that robot only: each robot has its own world
    world = Keys(first).of(topics.WORLD)
    for a, b in (("Office102", "Corridor1"), ("Office101", "Office102"), ("Office102", "Office103")):
        fleet.launch.session.put(world, encode(BlockPath(a=a, b=b)))
    fleet.until("the move", lambda: fleet.assignment(reply.task_id, "move") is not None, timeout_s=60)
    move = fleet.assignment(reply.task_id, "move")
    assert move is not None and move.from_robot == first and move.robot not in (None, first)
    assert f"{first} cancelled it" in move.reason and "Office102" in move.reason
    assert sorted(q.robot for q in move.quotes) == sorted(r for r in STARTS if r != first)  # not back
    priced = [q for q in move.quotes if q.cost is not None]
    assert next(q.cost for q in priced if q.robot == move.robot) == min(q.cost for q in priced)
    fleet.until("the moved task done", lambda: done(fleet, [reply.task_id]), timeout_s=90)
    states = [s.state for s in fleet.of(reply.task_id)]
    assert "cancelled" not in states  # its owner never saw it cancelled: it moved
    assert any(s.reason.startswith(f"moved from {first}") for s in fleet.of(reply.task_id))
    # the robot that gave it up holds it cancelled, with why; the new one did it, validly
    gave_up = robot_snapshot(fleet, first)
    dropped = next(p for p in gave_up.pool.tasks if p.task.id == next(
        a.robot_task_id for a in fleet.assignments if a.task_id == reply.task_id and a.action == "assign"))  # fmt: skip
    assert dropped.state == "cancelled" and dropped.reason
    snap = assert_valid_chain(fleet, move.robot)
    assert [p.state for p in snap.pool.tasks if p.task.id == move.robot_task_id] == ["done"]


def test_a_robot_that_does_not_answer_is_skipped(fleet):
    # r1's task layer frozen (SIGSTOP): its quote cannot come; the others' do.  Frozen only once
    # the fleet has read every robot's pool and sees each reachable: frozen before, the fleet holds
    # the submit while it reads (recover_timeout_s), and a process stopped that long loses its
    # Zenoh lease, so r1 would count as not reachable rather than as silent
    fleet_log = next(p for p in fleet.launch.peers if p.spec.kind == "fleet").output
    fleet.until("the fleet's pools read and every robot reachable", lambda: any(
        "took back" in line for line in fleet_log) and all(any(f"{r} is reachable" in line for line in fleet_log)
                                                            for r in STARTS))  # fmt: skip
    frozen = next(p for p in fleet.launch.peers if p.name == "r1/task")
    os.kill(frozen.process.pid, signal.SIGSTOP)
    try:
        reply = fleet.submit(goto("Office101", "Alice"))  # next to r1's dock: r1 would have been cheapest
    finally:
        os.kill(frozen.process.pid, signal.SIGCONT)
    assert isinstance(reply, Accepted) and reply.robot in ("r2", "r3"), reply
    fleet.until("the assignment", lambda: fleet.assignment(reply.task_id) is not None)
    a = fleet.assignment(reply.task_id)
    silent = next(q for q in a.quotes if q.robot == "r1")
    assert silent.cost is None and silent.detail.startswith("no quote") and silent.took_s >= 4.5
    assert all(q.cost is not None for q in a.quotes if q.robot != "r1")
    fleet.until("the task done", lambda: done(fleet, [reply.task_id]), timeout_s=60)


def test_the_fleet_layer_says_whom_it_hears_in_every_robot_s_namespace(fleet: FleetRunning) -> None:
    """The launch's mesh check holds the fleet layer to every robot's peers (launcher/mesh.py):
    its presence watches every robot's tokens and says whom it hears in each; a robot's own
    layer watches its own and says nothing of the others."""
    launch = fleet.launch
    assert launch.session is not None
    every = {f"{r}/{p}" for r in ("r1", "r2") for p in ("scheduler", "subtask", "task", "user")}
    assert launch.heard["user"] >= every, sorted(launch.heard["user"])  # the fleet peer, named user
    replies = list(launch.session.get(Keys("fleet").heard("user"), timeout=5.0))
    answer = decode(replies[0].ok.payload.to_bytes(), Heard) if replies and replies[0].ok else None
    assert answer is not None and answer.others is not None, replies
    for r in ("r1", "r2"):
        assert set(answer.others.get(r, [])) >= {"scheduler", "subtask", "task", "user"}, answer.others
    robot = list(launch.session.get(Keys("r1").heard("task"), timeout=5.0))
    assert robot and robot[0].ok is not None
    assert decode(robot[0].ok.payload.to_bytes(), Heard).others is None
