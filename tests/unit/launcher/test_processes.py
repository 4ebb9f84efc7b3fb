"""A launch's processes (components/launcher/processes.py) on fakes: no process is started; and a peer's log file bounded over a long run (PeerLog).

The group is given a fake ``popen`` (a process whose output, exit and
patience the test sets) and a fake ``killpg``, so what is checked is what it
does with them: the command line a peer is started with, its lines read into
its tail, its log file and the console; the epoch on its stdin; SIGTERM to
every peer, the last started first, and SIGKILL to its process group for one
that does not stop in time; a restart in the old one's place; the first exit
named with its last lines."""

from __future__ import annotations

import io
import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, cast

import msgspec
import pytest

from opportune.components.launcher.deployment import PeerSpec
from opportune.components.launcher.failures import LaunchError
from opportune.components.launcher.processes import PeerLog, ProcessGroup


class FakeProcess:
    pids = iter(range(4_200_000, 4_300_000))  # above any pid_max (4194304): never a real process

    def __init__(self, argv: list[str], lines: str = "", stubborn: bool = False) -> None:
        self.argv = argv
        self.pid = next(self.pids)
        self.stdin = io.StringIO()
        self.stdout = io.StringIO(lines)
        self.code: int | None = None
        self.stubborn = stubborn  # ignores SIGTERM
        self.signals: list[int] = []

    def poll(self) -> int | None:
        return self.code

    def send_signal(self, sig: int) -> None:
        self.signals.append(sig)
        if not self.stubborn:
            self.code = -sig

    def wait(self, timeout: float | None = None) -> int:
        if self.code is None:
            raise subprocess.TimeoutExpired("peer", timeout or 0)
        return self.code


class World:
    """The operating system as the group sees it: what was started and what was killed."""

    def __init__(self, lines: str = "", stubborn: set[str] = frozenset()) -> None:  # type: ignore[assignment]
        self.lines, self.stubborn = lines, stubborn
        self.started: list[tuple[FakeProcess, dict[str, Any]]] = []
        self.killed: list[tuple[int, int]] = []
        self.closed_stdin: list[str] = []

    def popen(self, argv: list[str], **options: Any) -> FakeProcess:
        config = json.loads(argv[-1])
        process = FakeProcess(argv, self.lines, stubborn=config["name"] in self.stubborn)
        self.started.append((process, options))
        return process

    def killpg(self, pid: int, sig: int) -> None:
        self.killed.append((pid, sig))
        for process, _ in self.started:
            if process.pid == pid:
                process.code = -sig


class Named(msgspec.Struct):
    name: str


def group(world: World, logs: Path | None = None, echo: list[str] | None = None) -> ProcessGroup:
    return ProcessGroup(["task", "r1/user"], echo.append if echo is not None else None, logs,
                        popen=cast(Callable[..., "subprocess.Popen[str]"], world.popen), killpg=world.killpg)  # fmt: skip


def test_a_peer_is_started_as_its_module_with_its_config_and_its_lines_are_kept(tmp_path):
    world, echoed = World(lines="hello\nready\n"), list[str]()
    g = group(world, logs=tmp_path, echo=echoed)
    p = g.spawn(PeerSpec(name="user", kind="user", robot="r1"), Named(name="user"))
    assert p.reader is not None
    p.reader.join(timeout=5)
    (process, options) = world.started[0]
    assert process.argv == [sys.executable, "-m", "opportune.components.user.peer", "--config", '{"name":"user"}']
    assert options["start_new_session"] is True  # Ctrl-C reaches the launcher, which stops the peers
    assert options["env"]["PYTHONUNBUFFERED"] == "1"
    assert list(p.output) == ["hello", "ready"] and p.name == "r1/user"
    assert echoed == ["r1/user | hello", "r1/user | ready"]  # padded to the widest label
    g.close_streams(p)
    assert (tmp_path / "r1.user.log").read_text() == "hello\nready\n"


def test_the_epoch_goes_on_the_peers_stdin_which_is_then_closed():
    world = World()
    g = group(world)
    p = g.spawn(PeerSpec(name="task", kind="task"), Named(name="task"))
    stdin = p.process.stdin
    assert isinstance(stdin, io.StringIO)
    seen: list[str] = []
    stdin.close = lambda: seen.append(stdin.getvalue())  # type: ignore[method-assign]
    g.send_epoch(p, 1234.5)
    assert seen == ["1234.5\n"] and p.ready


def test_stop_terms_the_last_started_first_and_kills_the_group_of_one_that_does_not_stop(capsys):
    world = World(stubborn={"user"})
    g = group(world)
    task = g.spawn(PeerSpec(name="task", kind="task"), Named(name="task"))
    user = g.spawn(PeerSpec(name="user", kind="user"), Named(name="user"))
    codes = g.stop(grace_s=0.0)
    assert task.process.signals == [signal.SIGTERM]  # type: ignore[attr-defined]
    # the stubborn one is asked for its threads' stacks, then killed by its process group
    assert user.process.signals == [signal.SIGTERM, signal.SIGUSR1]  # type: ignore[attr-defined]
    assert world.killed == [(user.process.pid, signal.SIGKILL)]
    assert codes == {"user": -signal.SIGKILL, "task": -signal.SIGTERM}
    assert list(codes) == ["user", "task"]  # the last started first
    assert "peer user did not stop within 0 s; its threads' stacks go to its log; killing it" in capsys.readouterr().err
    assert task.process.poll() is not None


def test_asked_to_stop_again_the_group_kills_the_peers_left_at_once_without_their_stacks(capsys):
    world = World(stubborn={"user", "task"})
    g = group(world)
    task = g.spawn(PeerSpec(name="task", kind="task"), Named(name="task"))
    user = g.spawn(PeerSpec(name="user", kind="user"), Named(name="user"))
    asked = iter([False, False, False])  # the second Ctrl-C comes while the group waits for user
    codes = g.stop(grace_s=600.0, hurry=lambda: next(asked, True))
    # no grace left to wait out, no stacks asked: both killed by their process groups
    assert user.process.signals == [signal.SIGTERM]  # type: ignore[attr-defined]
    assert task.process.signals == [signal.SIGTERM]  # type: ignore[attr-defined]
    assert world.killed == [(user.process.pid, signal.SIGKILL), (task.process.pid, signal.SIGKILL)]
    assert codes == {"user": -signal.SIGKILL, "task": -signal.SIGKILL}
    err = capsys.readouterr().err
    assert "asked to stop again: killing user, task without waiting" in err
    assert "did not stop within" not in err


def test_a_peer_that_stopped_before_the_second_ctrl_c_keeps_its_own_exit_code(capsys):
    world = World(stubborn={"task"})
    g = group(world)
    g.spawn(PeerSpec(name="task", kind="task"), Named(name="task"))
    g.spawn(PeerSpec(name="user", kind="user"), Named(name="user"))
    codes = g.stop(grace_s=600.0, hurry=lambda: True)
    assert codes == {"user": -signal.SIGTERM, "task": -signal.SIGKILL}  # user had stopped at its SIGTERM
    assert "asked to stop again: killing task without waiting" in capsys.readouterr().err


# A peer stuck at its stop, as a real process: the peer's own stack dump on request
# (runtime/signals.py), SIGTERM ignored, the main thread waiting where it cannot be woken.
STUCK = """
import signal, threading
from opportune.components.runtime.signals import stacks_on_request
stacks_on_request()
signal.signal(signal.SIGTERM, signal.SIG_IGN)
def stuck_in_close():
    threading.Event().wait()
print("ready", flush=True)
stuck_in_close()
"""


@pytest.fixture
def stuck_peer(tmp_path: Path) -> Iterator[ProcessGroup]:
    """A group of one real peer (``STUCK``, its log in ``tmp_path``), once it has said it is ready;
    killed afterwards if the test left it running (it ignores SIGTERM and would wait for ever)."""

    def popen(argv: list[str], **options: Any) -> subprocess.Popen[str]:
        return subprocess.Popen([sys.executable, "-c", STUCK], **options)

    g = ProcessGroup(["world"], None, tmp_path, popen=cast(Callable[..., "subprocess.Popen[str]"], popen),
                     killpg=os.killpg)  # fmt: skip
    p = g.spawn(PeerSpec(name="world", kind="world"), Named(name="world"))
    try:
        deadline = time.monotonic() + 30
        while "ready" not in p.output and time.monotonic() < deadline:
            time.sleep(0.02)
        assert "ready" in p.output
        yield g
    finally:
        if p.process.poll() is None:
            g.kill(p)


def test_a_real_peer_that_does_not_stop_writes_where_it_is_stuck_to_its_log_before_it_is_killed(
    stuck_peer: ProcessGroup, tmp_path: Path
) -> None:
    """A peer that hung at its stop was killed with nothing in its log to say where: now its
    threads' stacks are there, read like its other lines."""
    codes = stuck_peer.stop(grace_s=0.2)
    assert codes == {"world": -signal.SIGKILL}
    log = (tmp_path / "world.log").read_text()
    assert "most recent call first" in log and "in stuck_in_close" in log, log


def test_a_real_peer_stuck_at_its_stop_is_killed_at_once_when_asked_again(
    stuck_peer: ProcessGroup, tmp_path: Path
) -> None:
    """Ctrl-C pressed again while a peer does not stop: no waiting out the grace."""
    again = threading.Event()
    threading.Timer(0.3, again.set).start()
    codes = stuck_peer.stop(grace_s=600.0, hurry=again.is_set)  # without the hurry: ten minutes, then its stacks
    assert codes == {"world": -signal.SIGKILL}
    assert "most recent call first" not in (tmp_path / "world.log").read_text()  # killed, not asked


def test_a_restart_takes_the_old_ones_place_and_the_first_exit_is_named_with_its_lines():
    world = World(lines="boom: no map\n")
    g = group(world)
    first = g.spawn(PeerSpec(name="task", kind="task"), Named(name="task"))
    g.spawn(PeerSpec(name="user", kind="user"), Named(name="user"))
    fresh = g.replace(first, Named(name="task"))
    assert g.peers[0] is fresh and fresh.process is not first.process and len(world.started) == 3
    assert fresh.reader is not None
    fresh.reader.join(timeout=5)
    g.first_exit()  # nobody has exited: nothing to say
    cast(FakeProcess, fresh.process).code = 2
    with pytest.raises(LaunchError, match=r"peer task \(task\) exited with code 2 before it was ready") as err:
        g.first_exit(when="before it was ready")
    assert "boom: no map" in str(err.value)
    assert g.peer("task") is fresh and g.peer("nobody") is None


def test_a_peers_log_turns_at_its_size_and_keeps_the_one_before(tmp_path: Path) -> None:
    path = tmp_path / "task.log"
    log = PeerLog(path, max_bytes=10_000)
    lines = [f"{k:05d} INFO a line of the task layer\n" for k in range(3000)]  # about 100 KB
    for line in lines:
        log.write(line)
    log.close()
    files = sorted(p.name for p in tmp_path.iterdir())
    assert files == ["task.log", "task.log.1"]  # the file and the one before it, no more
    assert path.stat().st_size <= 10_000 and (tmp_path / "task.log.1").stat().st_size <= 10_000
    together = (tmp_path / "task.log.1").read_text() + path.read_text()
    assert together.endswith(lines[-1]) and lines[-1] in path.read_text()  # the newest lines kept, in order
    kept = together.splitlines(keepends=True)
    assert kept == lines[-len(kept):]
    # appended to across restarts, as before
    again = PeerLog(path, max_bytes=10_000)
    again.write("after the restart\n")
    again.close()
    assert path.read_text().endswith("after the restart\n")
