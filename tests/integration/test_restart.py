"""The launcher's restart policy with real peers: a peer killed with SIGKILL is
noticed (its liveliness token, or its exit), started again after the back-off,
gets the running mission clock, and the deployment goes on; past
``max_restarts`` the failure ends the deployment as without the policy."""

from __future__ import annotations

import os
import signal
import time
from collections.abc import Callable

import pytest

from opportune.components.launcher.client import Client
from opportune.components.launcher.deployment import load_deployment
from opportune.components.launcher.launch import Launch
from opportune.schemas.pool import Snapshot
from opportune.schemas.requests import Accepted
from opportune.schemas.task import TaskRequest
from tests.conftest import ROOT, close_and_show, until

pytestmark = pytest.mark.slow  # every test here starts processes

LAYERS = ROOT / "tests" / "fixtures" / "layers.toml"
POLICY = 'record = false\nrestart = "on-failure"\nmax_restarts = 1\nrestart_backoff_s = 0.1'


def _until(launch: Launch, what: str, done: Callable[[], bool], timeout_s: float = 60.0) -> str | None:
    """Drive the launcher (check() does the restarts) until ``done``; the failure if one ends it."""
    failures: list[str] = []

    def done_or_failed() -> bool:
        failure = launch.check()
        if failure is not None:
            failures.append(failure)
        return bool(failures) or done()

    until(what, done_or_failed, timeout_s, every_s=0.01)
    return failures[0] if failures else None


def test_a_killed_peer_is_restarted_once_then_the_deployment_fails(tmp_path):
    path = tmp_path / "restart.toml"
    path.write_text(LAYERS.read_text().replace("record = false", POLICY))
    launch = Launch(load_deployment(path), robot="it-restart", port=0, echo=None)
    try:
        launch.start()
        scheduler = next(p for p in launch.peers if p.name == "scheduler")
        killed_at = time.time()
        os.kill(scheduler.process.pid, signal.SIGKILL)
        history = launch.restarts.history
        assert (
            _until(launch, "the scheduler back", lambda: bool(history) and history[0].ready_at is not None)
            is None
        )
        restart = history[0]
        assert restart.detected_at is not None and restart.ready_at is not None, restart
        detect_s, recovery_s = restart.detected_at - killed_at, restart.ready_at - killed_at
        print(f"restart: detected {1000 * detect_s:.1f} ms after SIGKILL ({restart.cause}); "
              f"running again {recovery_s:.2f} s after (back-off {restart.backoff_s:.1f} s)")  # fmt: skip
        assert restart.exit_code in (None, -9) and 0 <= detect_s < recovery_s
        fresh = next(p for p in launch.peers if p.name == "scheduler")
        assert fresh.process.pid != scheduler.process.pid and fresh.process.poll() is None
        # the deployment works on: a new task is solved by the new scheduler
        with Client(launch.robot, [launch.endpoint]) as client:
            now = launch.clock.now_s() if launch.clock else 0
            request = TaskRequest(type="GoTo", owner="Grace", earliest_start_s=now, latest_end_s=now + 9000, params={"room": "Lab"})  # fmt: skip
            reply = client.submit(request)
            assert isinstance(reply, Accepted), reply

            def scheduled() -> bool:
                snap = client.snapshot()
                pool = snap.pool.tasks if isinstance(snap, Snapshot) else []
                return any(p.task.id == reply.task_id and p.state != "accepted" for p in pool)

            assert _until(launch, "the task scheduled after the restart", scheduled) is None
        # a second death is one more than max_restarts = 1: the deployment fails with why
        os.kill(fresh.process.pid, signal.SIGKILL)
        failure = _until(launch, "the failure", lambda: False)
        assert failure is not None and "max_restarts = 1" in failure and "scheduler" in failure, failure
    finally:
        close_and_show(launch)
