"""The peers of a deployment as processes: start, wait until ready, stream, stop.

Every peer is a fresh ``python -m <module> --config JSON`` process (never a
fork: ZENOH.md), in its own process group so that a Ctrl-C reaches only the
launcher, which then stops the peers in order.  Readiness is each peer's
liveliness token ``alive/<name>``, watched from the launcher's own Zenoh
session, which also listens on the deployment's port: peers connect to it and
find each other by gossip.  Once every peer is ready the launcher starts the
mission clock: it writes the epoch (wall time) on each peer's stdin, so
mission time 0 is when the whole deployment is up.

Stopping sends SIGTERM to each peer (the last started first), waits, then
kills stragglers; each peer also stops by itself if the launcher disappears.
"""

from __future__ import annotations

import collections
import contextlib
import os
import queue
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import msgspec
import zenoh

from opportune.components.errors import OpportuneError
from opportune.components.runtime.clock import MissionClock
from opportune.components.runtime.session import open_session
from opportune.schemas.keys import Keys

from .deployment import MODULES, Deployment, PeerSpec, peer_config

STOP_GRACE_S = 5.0


class LaunchError(OpportuneError):
    """A peer failed to start (its output is in the message)."""


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class Peer:
    spec: PeerSpec
    process: subprocess.Popen[str]
    started: float
    output: collections.deque[str] = field(default_factory=lambda: collections.deque(maxlen=400))
    ready_after_s: float | None = None
    reader: threading.Thread | None = None

    @property
    def name(self) -> str:
        return self.spec.name


class Launch:
    """One running deployment; use as a context manager so it always stops."""

    def __init__(
        self,
        deployment: Deployment,
        *,
        speed: float | None = None,
        port: int | None = None,
        robot: str | None = None,
        echo: Callable[[str], None] | None = print,
        ready_timeout_s: float | None = None,
    ) -> None:
        self.deployment = deployment
        self.speed = speed or deployment.file.speed
        self.robot = robot or deployment.robot
        self.keys = Keys(self.robot)
        chosen = deployment.file.port if port is None else port
        self.port = chosen or free_port()
        self.echo = echo
        self.ready_timeout_s = ready_timeout_s or deployment.file.ready_timeout_s
        self.peers: list[Peer] = []
        self.clock: MissionClock | None = None
        self.session: zenoh.Session | None = None
        self.alive: queue.Queue[tuple[str, bool]] = queue.Queue()
        self.stopping = False
        self._print_lock = threading.Lock()
        self._liveliness: object = None

    @property
    def endpoint(self) -> str:
        return f"tcp/127.0.0.1:{self.port}"

    # -- starting -------------------------------------------------------------
    def __enter__(self) -> Launch:
        try:
            self.start()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self) -> None:
        try:
            self.session = open_session(self.deployment.file.zenoh, listen=[self.endpoint])
        except zenoh.ZError as exc:
            raise LaunchError(
                f"cannot listen on {self.endpoint}: {exc} (is another deployment using the port? try --port 0)"
            ) from None
        self._liveliness = self.session.liveliness().declare_subscriber(
            self.keys.alive(), self._on_alive, history=True
        )
        for spec in self.deployment.file.peers:
            self.peers.append(self._spawn(spec))
        self._wait_ready()
        epoch = time.time()
        self.clock = MissionClock(epoch, self.speed)
        for p in self.peers:
            assert p.process.stdin is not None
            try:
                p.process.stdin.write(f"{epoch!r}\n")
                p.process.stdin.close()
            except OSError as exc:
                raise LaunchError(f"peer {p.name} stopped before the clock started: {exc}") from None

    def _on_alive(self, sample: zenoh.Sample) -> None:  # a Zenoh callback: hand over only
        self.alive.put((str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT))

    def _spawn(self, spec: PeerSpec) -> Peer:
        config = peer_config(self.deployment, spec, hub=self.port, speed=self.speed, robot=self.robot)
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        # The launcher's session is already open: Popen execs a fresh interpreter
        # right after its fork and closes inherited descriptors, so the child
        # opens its own session cleanly (ZENOH.md's "never fork after open" is
        # about a fork that goes on running Python, as multiprocessing's fork does).
        process = subprocess.Popen(
            [sys.executable, "-m", MODULES[spec.kind], "--config", msgspec.json.encode(config).decode()],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            bufsize=1,
            start_new_session=True,  # Ctrl-C reaches the launcher only; it stops the peers
            env=env,
        )
        peer = Peer(spec=spec, process=process, started=time.monotonic())
        peer.reader = threading.Thread(target=self._read, args=(peer,), name=f"log-{spec.name}", daemon=True)
        peer.reader.start()
        return peer

    def _read(self, peer: Peer) -> None:
        assert peer.process.stdout is not None
        width = max(len(p.name) for p in self.deployment.file.peers)
        for line in peer.process.stdout:
            line = line.rstrip("\n")
            peer.output.append(line)
            if self.echo is not None:
                with self._print_lock:
                    self.echo(f"{peer.name:>{width}} | {line}")

    def _wait_ready(self) -> None:
        waiting = {p.name: p for p in self.peers}
        deadline = time.monotonic() + self.ready_timeout_s
        while waiting:
            for p in list(waiting.values()):
                code = p.process.poll()
                if code is not None:
                    time.sleep(0.1)  # let the reader thread catch the last lines
                    raise LaunchError(_failure(p, f"exited with code {code} before it was ready"))
            if time.monotonic() > deadline:
                names = ", ".join(sorted(waiting))
                raise LaunchError(
                    f"not ready after {self.ready_timeout_s:.0f} s: {names}\n"
                    + "\n".join(_failure(p, "still starting") for p in waiting.values())
                )
            try:
                key, up = self.alive.get(timeout=0.05)
            except queue.Empty:
                continue
            name = key.rsplit("/", 1)[-1]
            if up and name in waiting:
                p = waiting.pop(name)
                p.ready_after_s = time.monotonic() - p.started

    # -- running --------------------------------------------------------------
    def check(self) -> str | None:
        """A peer's failure, if one has exited or dropped its liveliness token; never blocks."""
        for p in self.peers:
            code = p.process.poll()
            if code is not None:
                return _failure(p, f"exited with code {code}")
        while True:
            try:
                key, up = self.alive.get_nowait()
            except queue.Empty:
                return None
            if not up:
                return f"peer {key.rsplit('/', 1)[-1]} is gone (its liveliness token was dropped)"

    def wait(self, stop: threading.Event, until: Callable[[], bool] | None = None) -> str | None:
        """Run until ``stop`` is set or ``until()`` is true (None), or a peer fails (its failure)."""
        while not stop.is_set() and not (until is not None and until()):
            failure = self.check()
            if failure is not None:
                return failure
            stop.wait(0.05)
        return None

    # -- stopping -------------------------------------------------------------
    def close(self) -> dict[str, int]:
        """Stop every peer (SIGTERM, wait, SIGKILL stragglers); their exit codes (-9: killed)."""
        self.stopping = True
        for p in reversed(self.peers):
            if p.process.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    p.process.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + STOP_GRACE_S
        codes: dict[str, int] = {}
        for p in reversed(self.peers):
            try:
                codes[p.name] = p.process.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                self._say(f"peer {p.name} did not stop within {STOP_GRACE_S:.0f} s; killing it")
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(p.process.pid, signal.SIGKILL)
                codes[p.name] = p.process.wait()
            if p.reader is not None:
                p.reader.join(timeout=1.0)
            for stream in (p.process.stdin, p.process.stdout):
                if stream is not None:
                    with contextlib.suppress(OSError):
                        stream.close()
        if self.session is not None:
            self._liveliness = None
            self.session.close()
            self.session = None
        return codes

    def _say(self, text: str) -> None:
        with self._print_lock:
            print(text, file=sys.stderr, flush=True)

    def say(self, text: str, err: bool = False) -> None:
        """Print a line of the launcher's own, never in the middle of a peer's log line."""
        with self._print_lock:
            print(text, file=sys.stderr if err else sys.stdout, flush=True)


def _failure(peer: Peer, what: str) -> str:
    tail = "\n".join(f"    {line}" for line in list(peer.output)[-30:]) or "    (no output)"
    return f"peer {peer.name} ({peer.spec.kind}) {what}; its last output:\n{tail}"
