"""The peers of a launch as processes: spawned, their output streamed, stopped.

Every peer is a fresh ``python -m <module> --config JSON`` process (never a
fork: docs/zenoh.md), in its own process group so that a Ctrl-C reaches only
the launcher, which then stops the peers in order: SIGTERM to each (the last
started first), a grace, then for a straggler SIGUSR1 (a peer writes its threads'
stacks to its log: where it was stuck) and SIGKILL; a second Ctrl-C while they
stop kills those left at once.  A reader thread per
peer keeps its last lines (for a failure's message), appends each line to the
peer's log file and echoes it prefixed with the peer's name; the launcher's
own lines go through the same lock, so no line is cut by another.
"""

from __future__ import annotations

import collections
import contextlib
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, TextIO

import msgspec

from opportune.components.runtime.signals import STACKS_SIGNAL

from .deployment import PeerSpec
from .failures import LaunchError, tail

STOP_GRACE_S = 5.0
STACKS_WAIT_S = 0.5  # for a peer that did not stop to write its threads' stacks before it is killed
HURRY_POLL_S = 0.1  # how soon a second Ctrl-C during the stop is acted on


@dataclass
class Peer:
    spec: PeerSpec
    process: subprocess.Popen[str]
    started: float
    output: collections.deque[str] = field(default_factory=lambda: collections.deque(maxlen=400))
    ready_after_s: float | None = None
    reader: threading.Thread | None = None
    ready: bool = False  # its liveliness token has been seen (and, after a restart, the epoch sent)
    log: PeerLog | None = None  # its log file (a launch with a data folder), appended to across restarts

    @property
    def name(self) -> str:
        return self.spec.label  # <robot>/<name> for a peer of another robot (a fleet)

    def describe(self, what: str) -> str:
        """``peer task (task) <what>; its last output:`` and its last lines."""
        return tail(self.name, self.spec.kind, what, tuple(self.output))


class ProcessGroup:
    """The processes of one launch's peers, and the launcher's own console lines."""

    def __init__(
        self,
        labels: Sequence[str],
        echo: Callable[[str], None] | None,
        logs: Path | None,
        *,
        popen: Callable[..., subprocess.Popen[str]] = subprocess.Popen,
        killpg: Callable[[int, int], None] = os.killpg,
    ) -> None:
        # how a process is started and a process group killed: the operating system's,
        # or a unit test's fakes (tests/unit/launcher/test_processes.py)
        self.popen, self.killpg = popen, killpg
        self.peers: list[Peer] = []
        self.echo = echo  # where the peers' lines go, prefixed with their names (None: nowhere)
        self.logs = logs  # the folder of the peers' log files and the launcher's own (None: no files)
        self.width = max((len(label) for label in labels), default=0)
        self._print_lock = threading.Lock()
        self._own_log: PeerLog | None = None

    def spawn(self, spec: PeerSpec, config: msgspec.Struct) -> Peer:
        """Start one peer with its resolved config and add it to the group."""
        peer = self._start(spec, config)
        self.peers.append(peer)
        return peer

    def replace(self, old: Peer, config: msgspec.Struct) -> Peer:
        """A restart: ``old``'s streams closed, a fresh process in its place."""
        self.close_streams(old)
        fresh = self._start(old.spec, config)
        self.peers[self.peers.index(old)] = fresh
        return fresh

    def peer(self, name: str) -> Peer | None:
        return next((p for p in self.peers if p.name == name), None)

    def first_exit(self, peers: Sequence[Peer] | None = None, when: str = "") -> None:
        """Raise a :class:`LaunchError` naming the first of ``peers`` that has exited (``when``: before what)."""
        for p in self.peers if peers is None else peers:
            code = p.process.poll()
            if code is not None:
                time.sleep(0.1)  # let the reader thread catch the last lines
                raise LaunchError(p.describe(f"exited with code {code} {when}".rstrip()))

    @staticmethod
    def send_epoch(p: Peer, epoch: float) -> None:
        """Start ``p``'s mission clock: the epoch on its stdin (which is then closed)."""
        assert p.process.stdin is not None
        p.process.stdin.write(f"{epoch!r}\n")
        p.process.stdin.close()
        p.ready = True

    def kill(self, p: Peer) -> None:
        """SIGKILL ``p``'s process group (a frozen peer), and reap it."""
        with contextlib.suppress(ProcessLookupError):
            self.killpg(p.process.pid, signal.SIGKILL)
        p.process.wait()

    def stop(self, grace_s: float = STOP_GRACE_S, hurry: Callable[[], bool] | None = None) -> dict[str, int]:
        """SIGTERM every peer (the last started first), wait, SIGKILL stragglers; their exit codes.

        ``hurry`` is asked while waiting: once it is true (Ctrl-C pressed again), the peers still
        stopping are killed at once, without the grace or their stacks."""
        for p in reversed(self.peers):
            if p.process.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    p.process.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + grace_s
        codes: dict[str, int] = {}
        hurried = False
        for p in reversed(self.peers):
            code = p.process.poll() if hurried else self._stopped(p, deadline, hurry)
            if code is None and not hurried and hurry is not None and hurry():
                hurried = True
                left = [q.name for q in reversed(self.peers) if q.name not in codes and q.process.poll() is None]
                self.say(f"asked to stop again: killing {', '.join(left)} without waiting "
                         "(a recording killed keeps what it wrote up to its last chunk)", err=True)  # fmt: skip
            if code is None:
                if not hurried:
                    self.say(f"peer {p.name} did not stop within {grace_s:.0f} s; its threads' stacks go to its log; "
                             "killing it", err=True)  # fmt: skip
                    self.ask_stacks(p)
                self.kill(p)
                code = p.process.wait()
            codes[p.name] = code
            self.close_streams(p)
        return codes

    def _stopped(self, p: Peer, deadline: float, hurry: Callable[[], bool] | None) -> int | None:
        """``p``'s exit code once it exits, waiting until ``deadline`` (a tenth of a second at least);
        None if it still runs then, or as soon as ``hurry()`` is true."""
        end = max(deadline, time.monotonic() + 0.1)
        while True:
            if hurry is not None and hurry():
                return p.process.poll()
            try:
                return p.process.wait(timeout=max(0.0, min(HURRY_POLL_S, end - time.monotonic())))
            except subprocess.TimeoutExpired:
                if time.monotonic() >= end:
                    return None

    def ask_stacks(self, p: Peer) -> None:
        """Ask a peer that did not stop, or froze, where it is (runtime/signals.py: its threads' stacks on its
        stderr, read into its log like any line) and give it a moment to write them."""
        with contextlib.suppress(ProcessLookupError):
            p.process.send_signal(STACKS_SIGNAL)
        with contextlib.suppress(subprocess.TimeoutExpired):
            p.process.wait(timeout=STACKS_WAIT_S)  # it does not exit (it is stuck): the time to write

    def close_streams(self, p: Peer) -> None:
        """``p``'s pipes and log file, once its reader has read what is left."""
        if p.reader is not None:
            p.reader.join(timeout=1.0)
        for stream in (p.process.stdin, p.process.stdout, p.log):
            if stream is not None:
                with contextlib.suppress(OSError):
                    stream.close()

    def say(self, text: str, err: bool = False) -> None:
        """Print a line of the launcher's own, never in the middle of a peer's log line
        (and keep it in the run's ``launcher.log``)."""
        with self._print_lock:
            print(text, file=sys.stderr if err else sys.stdout, flush=True)
            if self.logs is not None:
                if self._own_log is None:
                    self.logs.mkdir(parents=True, exist_ok=True)
                    self._own_log = PeerLog(self.logs / "launcher.log")
                self._own_log.write(text + "\n")

    def close(self) -> None:
        """The launcher's own log (after :meth:`stop`)."""
        if self._own_log is not None:
            self._own_log.close()
            self._own_log = None

    # -- one process ---------------------------------------------------------------
    def _start(self, spec: PeerSpec, config: msgspec.Struct) -> Peer:
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        # The launcher's session is already open: Popen execs a fresh interpreter
        # right after its fork and closes inherited descriptors, so the child
        # opens its own session cleanly (docs/zenoh.md's "no fork after a session is open" is
        # about a fork that goes on running Python, as multiprocessing's fork does).
        process = self.popen(
            [sys.executable, "-m", spec.module_name(), "--config", msgspec.json.encode(config).decode()],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
            start_new_session=True,  # Ctrl-C reaches the launcher only; it stops the peers
            env=env,
        )
        peer = Peer(spec=spec, process=process, started=time.monotonic(), log=self._open_log(spec))
        peer.reader = threading.Thread(target=self._read, args=(peer,), name=f"log-{spec.name}", daemon=True)
        peer.reader.start()
        return peer

    def _open_log(self, spec: PeerSpec) -> PeerLog | None:
        if self.logs is None:
            return None
        self.logs.mkdir(parents=True, exist_ok=True)
        return PeerLog(self.logs / f"{log_name(spec.label)}.log")

    def _read(self, peer: Peer) -> None:
        assert peer.process.stdout is not None
        for line in peer.process.stdout:
            line = line.rstrip("\n")
            peer.output.append(line)
            if peer.log is not None:
                peer.log.write(line + "\n")
            if self.echo is not None:
                with self._print_lock:
                    self.echo(f"{peer.name:>{self.width}} | {line}")


def append_to(path: Path) -> TextIO:
    """A log file, line-buffered so that ``opportune logs`` sees each line as it comes."""
    return open(path, "a", encoding="utf-8", buffering=1)


LOG_MAX_BYTES = 32 * 1024 * 1024  # a peer's log file is cut here: it and the one before, 64 MiB at most


class PeerLog:
    """A peer's log file that stays bounded over a run of weeks: past ``max_bytes`` it
    becomes ``<name>.log.1`` (the one before it goes) and a new ``<name>.log`` starts
    (``opportune logs`` follows the new one)."""

    def __init__(self, path: Path, max_bytes: int = LOG_MAX_BYTES) -> None:
        self.path, self.max_bytes = path, max_bytes
        self._file: IO[str] = append_to(path)
        self.size = path.stat().st_size

    def write(self, text: str) -> None:
        n = len(text.encode("utf-8", errors="replace"))
        if self.size and self.size + n > self.max_bytes:
            self._turn()
        self._file.write(text)
        self.size += n

    def _turn(self) -> None:
        self._file.close()
        with contextlib.suppress(OSError):  # a full disk: go on in the same file
            os.replace(self.path, self.path.with_name(self.path.name + ".1"))
        self._file = append_to(self.path)
        self.size = self.path.stat().st_size

    def close(self) -> None:
        self._file.close()


def log_name(label: str) -> str:
    """A peer's log file name: ``task``, or ``r1.task`` for a fleet robot's peer (``r1/task``)."""
    return label.replace("/", ".")
