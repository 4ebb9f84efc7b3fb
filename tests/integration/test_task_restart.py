"""The task layer with real peers when a process dies (issue 7).

- the task layer SIGKILLed right after it accepted tasks comes back (the
  launcher's restart policy) with every one of them, from its SQLite journal,
  and the robot does them all;
- the scheduler gone for a while: the robot follows the schedule in force,
  and a task submitted meanwhile is scheduled once a scheduler is back;
- the subtask layer SIGKILLed while a subtask runs: that subtask failed, it is
  done again by the restarted robot, and the task ends done.
"""

from __future__ import annotations

import os
import signal
from collections.abc import Callable, Iterator

import msgspec
import pytest

from opportune.components.domain.building import find_map
from opportune.components.launcher.client import Client
from opportune.components.launcher.deployment import load_deployment
from opportune.components.launcher.launch import Launch
from opportune.components.verify.validator import validate
from opportune.schemas import topics
from opportune.schemas.codec import decode
from opportune.schemas.decisions import Decision
from opportune.schemas.pool import Snapshot
from opportune.schemas.requests import Accepted
from opportune.schemas.state import RobotState, RunningSubtask
from opportune.schemas.task import TaskRequest
from tests.conftest import ROOT, close_and_show, until

pytestmark = pytest.mark.slow  # every test here starts processes

LAYERS = ROOT / "tests" / "fixtures" / "layers.toml"
GOTO = TaskRequest(type="GoTo", owner="Grace", latest_end_s=20_000, params={"room": "Lab"})
NOTE = TaskRequest(type="DeliverMessage", owner="Carol", latest_end_s=20_000, priority=2, params={"person": "Bob"})
COFFEE = TaskRequest(type="DeliverDrink", owner="Alice", latest_end_s=3000, priority=10, params={"person": "Alice"})


class Deployment:
    def __init__(self, launch: Launch, client: Client) -> None:
        self.launch = launch
        self.client = client
        self.decisions: list[Decision] = []

    def now_s(self) -> int:
        assert self.launch.clock is not None
        return self.launch.clock.now_s()

    def submit(self, request: TaskRequest) -> str:
        now = self.now_s()
        shifted = msgspec.structs.replace(request, earliest_start_s=now, latest_end_s=now + request.latest_end_s)
        reply = self.client.submit(shifted)
        assert isinstance(reply, Accepted), reply
        return reply.task_id

    def snapshot(self) -> Snapshot:
        snap = self.client.snapshot()
        assert isinstance(snap, Snapshot), snap
        return snap

    def states(self) -> dict[str, str]:
        return {p.task.id: p.state for p in self.snapshot().pool.tasks}

    def peer(self, name: str):
        return next(p for p in self.launch.peers if p.name == name)

    def until(self, what: str, done: Callable[[], bool], timeout_s: float = 60.0) -> None:
        until(what, done, timeout_s, every_s=0.02, failed=self.launch.check)  # check() also does the restarts


@pytest.fixture
def deployment(request: pytest.FixtureRequest, tmp_path) -> Iterator[Deployment]:
    backoff = getattr(request, "param", 0.1)
    path = tmp_path / "durable.toml"
    text = LAYERS.read_text().replace(
        "record = false", f'record = false\nrestart = "on-failure"\nmax_restarts = 2\nrestart_backoff_s = {backoff}'
    )
    journal = tmp_path / "task.sqlite"
    path.write_text(text.replace("config = { options", f'config = {{ journal = "{journal}", options'))
    robot = request.node.name.replace("[", "-").replace("]", "")[:40]
    launch = Launch(load_deployment(path), robot=robot, port=0, echo=None)
    try:
        launch.start()
        assert launch.session is not None
        d = Deployment(launch, Client(robot, [launch.endpoint]))
        sub = launch.session.declare_subscriber(
            launch.keys.of(topics.DECISIONS), lambda s: d.decisions.append(decode(s.payload.to_bytes(), Decision))
        )
        with d.client:
            yield d
        sub.undeclare()
    finally:
        close_and_show(launch)


def _all_done(d: Deployment, ids: list[str]) -> bool:
    states = d.states()
    return all(states.get(t) == "done" for t in ids)


def _valid(d: Deployment) -> None:
    snap = d.snapshot()
    subtasks = [s for p in snap.pool.tasks if p.state == "done" for s in p.task.subtasks]
    done = {s.id for s in subtasks}
    executed = [e for e in snap.pool.executed if e.subtask_id in done]
    assert len(executed) == len(subtasks)
    start = executed[0].start_s
    # the executed trace satisfies the model from the first start, as the robot ran it
    violations = validate(subtasks, find_map("office"), RobotState(location="Home"), start, executed)
    assert violations == [], violations


def test_a_killed_task_layer_comes_back_with_every_accepted_task(deployment: Deployment):
    d = deployment
    ids = [d.submit(GOTO), d.submit(NOTE), d.submit(COFFEE)]
    task = d.peer("task")
    os.kill(task.process.pid, signal.SIGKILL)  # at once: the replies said "accepted", so they are on disk
    history = d.launch.restarts.history
    d.until("the task layer back", lambda: bool(history) and history[0].ready_at is not None)
    assert set(ids) <= set(d.states()), d.states()
    d.until("every task done", lambda: _all_done(d, ids), timeout_s=90)
    restored = [line for line in d.peer("task").output if "restored from the journal" in line]
    assert restored, "the restarted task layer did not restore its pool"


@pytest.mark.parametrize("deployment", [3.0], indirect=True)  # the scheduler stays away 3 s (10 mission min)
def test_without_a_scheduler_the_robot_follows_the_schedule_in_force(deployment: Deployment):
    d = deployment
    first = [d.submit(GOTO), d.submit(NOTE)]
    d.until("both scheduled", lambda: all(d.states()[t] in ("scheduled", "running") for t in first))
    os.kill(d.peer("scheduler").process.pid, signal.SIGKILL)
    d.until("the task layer to know", lambda: any("scheduler is gone" in x.reason for x in d.decisions), 10)
    late = d.submit(COFFEE)  # accepted, though nothing can schedule it yet
    d.until("the robot working on", lambda: len(d.snapshot().pool.executed) >= 1, timeout_s=3)
    assert d.states()[late] == "accepted"
    assert not any(r.ready_at for r in d.launch.restarts.history)  # still away while the robot went on
    d.until("every task done", lambda: _all_done(d, [*first, late]), timeout_s=90)
    _valid(d)


def test_a_killed_subtask_layer_fails_its_running_subtask_which_is_done_again(deployment: Deployment):
    d = deployment
    coffee = d.submit(COFFEE)
    def under_way() -> RunningSubtask | None:
        state = d.snapshot().state
        return state.running if state is not None else None

    d.until("the coffee under way", lambda: under_way() is not None)
    running_now = under_way()
    assert running_now is not None  # and it stays so until the subtask layer is killed below
    running = running_now.subtask_id
    os.kill(d.peer("subtask").process.pid, signal.SIGKILL)
    d.until("the coffee done", lambda: _all_done(d, [coffee]), timeout_s=90)
    redo = [x for x in d.decisions if x.action == "redo" and x.subtask_id == running]
    assert redo and "subtask layer stopped" in redo[0].reason, d.decisions
    assert [e.subtask_id for e in d.snapshot().pool.executed].count(running) == 1
    _valid(d)
