"""The supervisor (components/launcher/supervisor.py) on fakes: no process, no Zenoh.

A fake group stands for the processes (each a fake process whose exit code
the test sets) and records what the supervisor asks of it (kill, start again,
hand the epoch, say); liveliness tokens are put on the supervisor's queue as
its Zenoh callback would.  What is checked is the policy as the launcher
applies it: ready once every token is up, a failure for good without a
restart policy, and with one a restart after the back-off, a frozen peer
killed first, the running clock handed to the peer that is back."""

from __future__ import annotations

import time
from typing import Any, cast

import msgspec
import pytest

from opportune.components.launcher.deployment import Deployment, DeploymentFile, PeerSpec
from opportune.components.launcher.failures import LaunchError
from opportune.components.launcher.processes import Peer, ProcessGroup
from opportune.components.launcher.restart import Restarts
from opportune.components.launcher.supervisor import Supervisor, label_of

ROBOT = "sup"


class FakeProcess:
    pids = iter(range(4_200_000, 4_300_000))  # above any pid_max: never a real process

    def __init__(self) -> None:
        self.code: int | None = None  # None: it runs
        self.pid = next(self.pids)

    def poll(self) -> int | None:
        return self.code


class FakeGroup:
    """What the supervisor needs of a ProcessGroup, keeping what it was told to do."""

    def __init__(self, specs: list[PeerSpec]) -> None:
        self.peers = [Peer(spec=s, process=cast(Any, FakeProcess()), started=time.monotonic()) for s in specs]
        self.done: list[tuple[str, str]] = []  # (what, peer)
        self.said: list[str] = []

    def peer(self, name: str) -> Peer | None:
        return next((p for p in self.peers if p.name == name), None)

    def first_exit(self, peers: list[Peer], when: str = "") -> None:
        for p in peers:
            if p.process.poll() is not None:
                raise LaunchError(f"peer {p.name} exited {when}")

    def ask_stacks(self, p: Peer) -> None:
        self.done.append(("stacks", p.name))

    def kill(self, p: Peer) -> None:
        self.done.append(("kill", p.name))
        cast(FakeProcess, p.process).code = -9

    def replace(self, old: Peer, config: msgspec.Struct) -> Peer:
        self.done.append(("start", old.name))
        fresh = Peer(spec=old.spec, process=cast(Any, FakeProcess()), started=time.monotonic())
        self.peers[self.peers.index(old)] = fresh
        return fresh

    def send_epoch(self, p: Peer, epoch: float) -> None:
        self.done.append(("epoch", p.name))
        p.ready = True

    def say(self, text: str, err: bool = False) -> None:
        self.said.append(text)


def supervised(restart: str = "no", backoff_s: float = 0.0, ready_timeout_s: float = 5.0,
               max_restarts: int = 3) -> tuple[Supervisor, FakeGroup]:  # fmt: skip
    specs = [PeerSpec(name="task", kind="task"), PeerSpec(name="user", kind="user")]
    file = DeploymentFile(robot=ROBOT, restart=restart, restart_backoff_s=backoff_s,  # type: ignore[arg-type]
                          max_restarts=max_restarts, peers=specs)  # fmt: skip
    group = FakeGroup(specs)
    sup = Supervisor(cast(ProcessGroup, group), Restarts(Deployment(source="sup.toml", file=file)), ROBOT,
                     ready_timeout_s, config_of=lambda spec: spec)  # fmt: skip
    return sup, group


def token(sup: Supervisor, peer: str, up: bool, robot: str = ROBOT) -> None:
    sup.alive.put((f"opportune/{robot}/alive/{peer}", up, time.time()))


def running(sup: Supervisor, group: FakeGroup) -> None:
    token(sup, "task", True)
    token(sup, "user", True)
    sup.wait_ready(lambda: None)
    for p in group.peers:
        p.ready = True  # the launcher sends the epoch once all are ready
    sup.epoch = 1_000.0


def test_a_peer_is_ready_when_its_token_is_up_and_another_robots_token_is_not_its():
    sup, group = supervised()
    token(sup, "task", True, robot="other")  # a fleet robot's task: "other/task", not ours
    token(sup, "task", True)
    token(sup, "user", True)
    sup.wait_ready(lambda: None)
    assert all(p.ready_after_s is not None for p in group.peers)
    assert label_of("opportune/other/alive/task", ROBOT) == "other/task"


def test_a_peer_that_exits_before_it_is_ready_or_never_comes_fails_the_start():
    sup, group = supervised(ready_timeout_s=0.2)
    token(sup, "task", True)
    with pytest.raises(LaunchError, match="not ready after 0 s: user"):
        sup.wait_ready(lambda: None)
    sup, group = supervised()
    cast(FakeProcess, group.peers[1].process).code = 3
    with pytest.raises(LaunchError, match="peer user exited before it was ready"):
        sup.wait_ready(lambda: None)


def test_without_a_restart_policy_a_dropped_token_is_a_failure_for_good():
    sup, group = supervised()
    running(sup, group)
    assert sup.check() is None  # all well: nothing to say
    cast(FakeProcess, group.peers[0].process).code = 1
    token(sup, "task", False)
    failure = sup.check()
    assert failure is not None and (failure.peer, failure.exit_code) == ("task", 1)
    assert failure.what == "exited with code 1" and group.done == []


def test_an_exit_seen_only_by_polling_is_a_failure_too_and_exit_0_is_never_restarted():
    sup, group = supervised(restart="on-failure")
    running(sup, group)
    cast(FakeProcess, group.peers[1].process).code = 0  # no token news yet: the poll sees it
    failure = sup.check()
    assert failure is not None and failure.peer == "user" and failure.exit_code == 0


def test_with_on_failure_a_peer_is_started_again_after_its_backoff_and_gets_the_running_clock():
    sup, group = supervised(restart="on-failure", backoff_s=0.05)
    running(sup, group)
    cast(FakeProcess, group.peers[0].process).code = -9
    token(sup, "task", False)
    assert sup.check() is None  # a restart is scheduled, not a failure
    assert group.done == [] and "restart 1 of 3 in 0.05 s" in group.said[-1]
    time.sleep(0.06)
    assert sup.check() is None and group.done == [("start", "task")]
    token(sup, "task", True)  # the new process's token
    assert sup.check() is None
    assert group.done == [("start", "task"), ("epoch", "task")]
    assert group.said[-1].startswith("peer task is back") and sup.restarts.history[0].ready_at is not None


def test_a_frozen_peer_whose_token_dropped_says_where_it_froze_and_is_killed_before_it_is_started_again():
    sup, group = supervised(restart="on-failure", backoff_s=0.0)
    running(sup, group)
    token(sup, "user", False)  # it still runs: frozen
    assert sup.check() is None
    assert group.done[:2] == [("stacks", "user"), ("kill", "user")]  # where it froze, then killed
    assert "it still ran: its threads' stacks are in its log, and it was killed" in group.said[-1]
    failure = sup.check()  # the back-off (0 s) is over: started again
    assert failure is None and group.done[2] == ("start", "user")


def test_past_max_restarts_or_not_back_in_time_the_deployment_fails():
    sup, group = supervised(restart="on-failure", backoff_s=0.0, max_restarts=1, ready_timeout_s=0.05)
    running(sup, group)
    cast(FakeProcess, group.peers[0].process).code = 1
    token(sup, "task", False)
    assert sup.check() is None  # restart 1 of 1 scheduled
    assert sup.check() is None and group.done == [("start", "task")]
    time.sleep(0.06)  # the new process never shows its token within ready_timeout_s
    failure = sup.check()
    assert failure is not None and failure.what == "was not ready in time after restart 1"
    assert "max_restarts = 1" in failure.not_restarted
