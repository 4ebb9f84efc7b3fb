"""A fleet layer killed (SIGKILL) with tasks placed and under way, restarted by the launcher:
it reads its robots' pools before it answers anything, takes back every task its hand-offs made
there, follows them on (statuses, the owner's cancel), and numbers new ones past them, so no
id names two requests and no task is held twice (issue 25)."""

from __future__ import annotations

import os
import signal
from collections.abc import Iterator

import pytest

from opportune.components.launcher.client import Client
from opportune.components.launcher.deployment import load_deployment
from opportune.components.launcher.launch import Launch
from opportune.components.runtime.collect import Collector
from opportune.schemas import topics
from opportune.schemas.keys import Keys
from opportune.schemas.pool import Snapshot
from opportune.schemas.requests import Accepted
from opportune.schemas.task import TaskRequest
from tests.conftest import close_and_show
from tests.integration.test_fleet import FLEET, FleetRunning, goto, robot_snapshot

pytestmark = pytest.mark.slow  # processes, a kill and a restart

OVER = ("done", "cancelled", "rejected")


@pytest.fixture
def fleet(tmp_path) -> Iterator[FleetRunning]:
    path = tmp_path / "fleet-restart.toml"  # the tests' fleet, its peers restarted when they die
    path.write_text(FLEET.read_text().replace("record = false", 'record = false\nrestart = "on-failure"\nrestart_backoff_s = 0.1'))
    launch = Launch(load_deployment(path), port=0, echo=None)
    try:
        launch.start()
        assert launch.session is not None
        with Collector(launch.session, Keys("fleet"), (topics.STATUS, topics.ASSIGNMENTS), keep=True) as heard:
            running = FleetRunning(launch=launch, client=Client("fleet", [launch.endpoint], timeout_s=30), heard=heard)
            with running.client:
                yield running
    finally:
        close_and_show(launch)


def _fleet_copies(fleet: FleetRunning) -> dict[str, list[tuple[str, str, str]]]:
    """Each fleet task's copies in the robots' pools: (robot, its id there, state)."""
    out: dict[str, list[tuple[str, str, str]]] = {}
    for robot in ("r1", "r2", "r3"):
        for p in robot_snapshot(fleet, robot).pool.tasks:
            rid = p.task.request_id or ""
            if rid.startswith("fleet."):
                out.setdefault(rid.split(".")[1], []).append((robot, p.task.id, p.state))
    return out


def test_a_killed_fleet_layer_takes_its_tasks_back_and_numbers_on_past_them(fleet):
    placed: dict[str, str] = {}  # fleet id -> robot
    requests = [goto("Lab", "Grace", end=1200), goto("MailRoom", "Bob", end=1200),  # under way soon
                goto("Office203", "Frank", start=2400, end=6000), goto("Office101", "Alice", start=2400, end=6000),
                TaskRequest(type="DeliverMessage", owner="Carol", latest_end_s=3000, priority=2, params={"person": "Bob"})]  # fmt: skip
    for k, request in enumerate(requests):
        reply = fleet.client.submit(_now(fleet, request), request_id=f"before-{k}")
        assert isinstance(reply, Accepted) and reply.robot, reply
        placed[reply.task_id] = reply.robot
    fleet.until("a task under way", lambda: any(getattr(fleet.last(t), "state", None) == "running" for t in placed))
    before = {t: fleet.last(t) for t in placed}
    killed = next(p for p in fleet.launch.peers if p.name in ("user", "fleet/user"))
    os.kill(killed.process.pid, signal.SIGKILL)
    heard_before = len(fleet.statuses)
    history = fleet.launch.restarts.history
    fleet.until("the fleet layer back", lambda: bool(history) and history[0].ready_at is not None, timeout_s=60)

    # the restarted fleet knows every task, where it is, and says so: `opportune status --robot fleet`
    def known() -> dict[str, str]:
        snap = fleet.client.snapshot()
        assert isinstance(snap, Snapshot), snap
        return {p.task.id: p.reason.split(":")[0] for p in snap.pool.tasks}

    fleet.until("every task taken back", lambda: set(known()) >= set(placed))
    assert {t: r for t, r in known().items() if t in placed} == placed
    assert any(s.task_id in placed for s in fleet.statuses[heard_before:])  # statuses published again
    # a new request gets an id never used, and its hand-off is taken (no reused request id on a robot)
    reply = fleet.client.submit(_now(fleet, goto("Office102", "Dave", start=2400, end=6000)), request_id="after-0")
    assert isinstance(reply, Accepted) and reply.task_id not in placed, reply
    new_id = reply.task_id
    # the owner's cancel of a task taken back reaches its robot
    later = next(t for t in placed if before[t] is not None and before[t].state not in ("running", *OVER))
    cancelled = fleet.client.cancel(later, "changed my mind")
    assert cancelled == Accepted(task_id=later, robot=placed[later]), cancelled
    fleet.until("the cancel on its robot", lambda: any(
        c[2] == "cancelled" for c in _fleet_copies(fleet).get(later, [])), timeout_s=30)  # fmt: skip
    # every task ends, once, as its robot says; none is held twice, no id names two requests
    every = [*placed, new_id]
    fleet.until("every task over", lambda: all(getattr(fleet.last(t), "state", None) in OVER for t in every), timeout_s=120)
    copies = _fleet_copies(fleet)
    for task_id in every:
        assert len(copies.get(task_id, [])) == 1, (task_id, copies.get(task_id))  # one robot, one task there
        (robot, _, state) = copies[task_id][0]
        assert robot == (placed.get(task_id) or reply.robot) and fleet.last(task_id).state == state
        ends = [s.state for s in fleet.of(task_id) if s.state in OVER]
        assert len(set(ends)) == 1, (task_id, ends)  # told over one way, never another after
    assert fleet.last(later).state == "cancelled"
    assert all(s.state != "rejected" for s in fleet.statuses)


def _now(fleet: FleetRunning, request: TaskRequest) -> TaskRequest:
    import msgspec

    now = fleet.now_s()
    return msgspec.structs.replace(request, earliest_start_s=request.earliest_start_s + now,
                                   latest_end_s=request.latest_end_s + now)  # fmt: skip
