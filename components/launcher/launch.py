"""The peers of a deployment as processes: start, wait until ready, run, stop.

A :class:`Launch` composes four parts, each its own module:

- :mod:`.processes` -- the process group: each peer a fresh ``python -m``
  process in its own process group, its output streamed to the console and
  its log file, stopped with SIGTERM and then SIGKILL;
- :mod:`.supervisor` -- readiness (each peer's liveliness token ``alive/<name>``,
  watched from the launcher's own Zenoh session) and health: a peer that exits or
  whose token drops is restarted by the deployment's policy (:mod:`.restart`) or
  is a typed :class:`~.failures.PeerFailure`;
- :mod:`.clock` -- the mission clock: picked once every peer is ready and
  written on each peer's stdin, so mission time 0 is when the whole deployment
  is up; over several hosts owned by one launcher and asked for by the others;
- :mod:`.access` -- under a profile that denies by default, the deployment's
  own access-control file;
- :mod:`.mesh` -- before the clock starts, every pair of peers linked: each peer
  says which peers it hears, one that most pairs miss is restarted once, and
  pairs still missing are a :class:`LaunchError` that names them.

The launcher's session listens on the deployment's port: peers connect to it
and find each other by gossip.  Over several hosts (``--host NAME`` with a
``[hosts]`` table; see docs/multihost.md) the launcher starts only that
host's peers, and its own session is a Zenoh router (``deploy/zenoh/host.json5``)
that its peers connect to on loopback and that connects to the deployment's
router.  Its peers' tokens reach it over loopback, so a cut link to the other
hosts drops only the remote tokens, which it does not watch.  Each peer also
stops by itself if the launcher disappears.
"""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Callable
from pathlib import Path

import msgspec
import zenoh

from opportune.components.errors import InputError
from opportune.components.runtime.clock import MissionClock
from opportune.components.runtime.session import open_session, warn_unused_credentials, zenoh_reason
from opportune.components.runtime.session import scheme as profile_scheme
from opportune.components.runtime.signals import StopFlag
from opportune.components.runtime.timeofday import MissionDay
from opportune.schemas.common import Error
from opportune.schemas.keys import Keys

from .access import remove_access_control, write_access_control
from .clock import ClockService, owns_clock
from .deployment import Deployment, PeerSpec, peer_config
from .failures import LaunchError, PeerFailure
from .mesh import MESH_TIMEOUT_S, Gap, ask_heard, describe, gaps, to_restart
from .processes import Peer, ProcessGroup
from .restart import Restarts
from .supervisor import Supervisor

__all__ = ["Launch", "LaunchError", "Peer", "PeerFailure", "free_port"]


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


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
        credentials: str | None = None,
        host: str | None = None,
        connect: list[str] | None = None,
        epoch: float | None = None,
        data: Path | None = None,
        log_level: str | None = None,
        stand_ins: tuple[str, ...] = (),
        answers_clock: bool = True,
        mesh_timeout_s: float = MESH_TIMEOUT_S,
    ) -> None:
        self.deployment = deployment
        # how long the peers may take to be all linked once ready (0: not checked; mesh.py)
        self.mesh_timeout_s = mesh_timeout_s
        self.heard: dict[str, set[str]] = {}  # what each peer said it hears, at the last asking
        # answers srv/clock once the clock runs (schemas/clock.py); not a launcher that only adds
        # layers to a running deployment (attach), whose file does not say the building's day
        self.answers_clock = answers_clock
        # peers of the deployment's namespace that the launcher's own session stands in
        # for (replay --replace): their liveliness tokens, declared before any peer starts
        self.stand_ins = stand_ins
        if host is not None and host not in deployment.file.hosts:
            known = ", ".join(sorted(deployment.file.hosts)) or "none"
            raise InputError(
                Error(
                    code="unknown_host",
                    detail=f"no host {host!r} in {deployment.source} (hosts: {known})",
                    where="--host",
                )
            )
        self.host = host  # None: every peer of the file, on this machine
        self.specs = deployment.peers_on(host)
        if not self.specs:
            raise InputError(
                Error(code="no_peers", detail=f"host {host!r} runs no peer", where=deployment.source)
            )
        self.connect = list(connect or (deployment.file.hosts[host].connect if host else []))
        self.epoch = epoch
        self.scheme = profile_scheme(deployment.file.zenoh)  # tcp, or tls under a security profile
        if host is not None and self.scheme != "tcp":
            raise InputError(
                Error(
                    code="secure_hosts",
                    detail=f"a deployment over hosts runs on plain TCP so far, and profile "
                    f"{deployment.file.zenoh!r} uses {self.scheme} (docs/multihost.md)",
                    where=f"{deployment.source}, zenoh",
                )
            )
        self.credentials = deployment.credentials(credentials)
        # asked for, and not used: a deployment the user may think secured runs in the open
        warn_unused_credentials(credentials or "", deployment.file.zenoh, f"of {deployment.source}")
        self.speed = speed or deployment.file.speed
        self.robot = robot or deployment.robot
        self.keys = Keys(self.robot)
        chosen = deployment.file.port if port is None else port
        self.port = chosen or free_port()
        self.ready_timeout_s = ready_timeout_s or deployment.file.ready_timeout_s
        # With a data folder (opportune up, demo): the recording, the journal and
        # one log file per peer go there, named after this run.
        self.data = data
        self.log_level = log_level  # the peers' own (None: their config's)
        self.run = f"{deployment.name}-{self.robot}-{time.strftime('%Y%m%d-%H%M%S')}"
        self.recording: Path | None = None  # the recorder's file, when this launch named it
        self.logs: Path | None = (data / "recordings" / f"{self.run}.logs") if data is not None else None
        self.group = ProcessGroup([s.label for s in self.specs], echo, self.logs)
        self.restarts = Restarts(deployment)
        self.supervisor = Supervisor(self.group, self.restarts, self.robot, self.ready_timeout_s, self._config)
        self.clock: MissionClock | None = None
        self.day: MissionDay | None = None  # the building's time of day, once the clock runs
        self.session: zenoh.Session | None = None
        self.failure: PeerFailure | None = None  # the last a check found
        self.acl = ""  # the deployment's access-control file, under a profile that denies by default
        self._clock_service: ClockService | None = None
        self._liveliness: object = None
        self._tokens: list[zenoh.LivelinessToken] = []
        self._stop: threading.Event | None = None  # set by a signal: stop waiting (start)

    @property
    def peers(self) -> list[Peer]:
        return self.group.peers

    @property
    def owns_clock(self) -> bool:
        return owns_clock(self.deployment, self.host, self.epoch)

    @property
    def clock_offset_s(self) -> float:
        """How far the clock owner's wall clock is ahead of this host's (estimated; 0 on one host)."""
        return self._clock_service.offset_s if self._clock_service else 0.0

    @property
    def clock_round_trip_s(self) -> float:
        """The round trip the offset was estimated from (its error is below half of it)."""
        return self._clock_service.round_trip_s if self._clock_service else 0.0

    @property
    def endpoint(self) -> str:
        return f"{self.scheme}/127.0.0.1:{self.port}"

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

    def start(self, stop: threading.Event | None = None) -> None:
        """Start the peers; returns once the mission clock runs.  ``stop`` (a
        signal) ends the waiting, which over hosts can be long: for the others."""
        self._stop = stop
        acl = write_access_control(self.deployment, speed=self.speed, robot=self.robot)
        self.acl = str(acl) if acl else ""
        # Every config made (and so checked) before a session opens: a bad one is bad input with
        # nothing to undo (raised later, its traceback kept a Zenoh callback thread alive, and the
        # process never ended).
        configs = [self._config(spec) for spec in self.specs]
        self.session = self._open_session()
        clock = self._clock_service = ClockService(
            self.session,
            self.deployment,
            robot=self.robot,
            host=self.host,
            speed=self.speed,
            epoch=self.epoch,
            ready_timeout_s=self.ready_timeout_s,
            connect=self.connect,
            local={s.label for s in self.specs},
            still_starting=self._still_starting,
        )
        # one subscriber per namespace: a fleet's peers live in several (label_of sorts them)
        self._liveliness = [
            self.session.liveliness().declare_subscriber(Keys(r).alive(), self.supervisor.on_alive, history=True)
            for r in clock.namespaces()
        ]
        self._tokens = [self.session.liveliness().declare_token(self.keys.alive(name)) for name in self.stand_ins]
        for spec, config in zip(self.specs, configs, strict=True):
            self.group.spawn(spec, config)
        self.supervisor.wait_ready(self._interrupted)
        self._wait_linked()
        self.clock = clock.start()
        self.supervisor.epoch = self.clock.epoch
        self.day = clock.day(self.clock)
        if self.answers_clock:
            clock.answer(self.clock, self.day)
        for p in self.peers:
            try:
                self.group.send_epoch(p, self.clock.epoch)
            except OSError as exc:
                raise LaunchError(f"peer {p.name} stopped before the clock started: {exc}") from None

    def _wait_linked(self) -> None:
        """Until every peer hears every other of its namespace (mesh.py); one restart halfway."""
        if self.mesh_timeout_s <= 0 or self.session is None or self._clock_service is None:
            return
        namespaces = {p.name: p.spec.robot or self.robot for p in self.group.peers}
        kinds = {p.name: p.spec.kind for p in self.group.peers}
        started, restarted = time.monotonic(), False
        while True:
            self._interrupted()
            self.group.first_exit(when="before the mission clock started")
            self.heard, spanning = ask_heard(self.session, self._clock_service.namespaces(), self.robot)
            found = gaps(namespaces, self.heard, spanning)
            waited = time.monotonic() - started
            if not found:
                if restarted:
                    self.say(f"every pair of peers is linked after {waited:.1f} s")
                silent = [name for name in namespaces if name not in self.heard]
                if silent:
                    self.say(f"peers {', '.join(silent)} did not say which peers they hear (of an older "
                             "release?): the others hear them, their own links are not checked", err=True)  # fmt: skip
                return
            if waited >= self.mesh_timeout_s:
                raise LaunchError(describe(found, waited, self.deployment.file.zenoh))
            if not restarted and waited >= self.mesh_timeout_s / 2:
                restarted = True
                self._restart_unlinked(to_restart(found, kinds), found)
            else:
                time.sleep(0.2)

    def _restart_unlinked(self, name: str | None, found: list[Gap]) -> None:
        """Start ``name`` afresh (before the clock: it has no state yet) and wait for its token."""
        p = self.group.peer(name) if name is not None else None
        if p is None:
            return
        said = "; ".join(f"{g.peer} does not hear {', '.join(g.unheard)}" for g in found)
        self.say(f"peers not all linked ({said}): restarting peer {p.name}", err=True)
        self.group.kill(p)
        fresh = self.group.replace(p, self._config(p.spec))
        self.supervisor.wait_ready(self._interrupted, [fresh])

    def _open_session(self) -> zenoh.Session:
        profile, listen = self.deployment.file.zenoh, [self.endpoint]
        if self.host is not None:  # a router for this host's peers, connected to the deployment's router
            host = self.deployment.file.hosts[self.host]
            profile, listen = host.zenoh, [self.endpoint, *host.listen]
        try:
            return open_session(
                profile,
                listen=listen,
                connect=self.connect,
                credentials=self.credentials,
                identity="launcher",  # its certificate or user under a security profile
                access_control=self.acl,
            )
        except zenoh.ZError as exc:
            raise LaunchError(
                f"cannot listen on {', '.join(listen)}: {zenoh_reason(exc)} "
                "(is another deployment using the port? try --port 0)"
            ) from None

    def _config(self, spec: PeerSpec) -> msgspec.Struct:
        """A peer's config as it is started (again, after a restart: a recorder gets a new file)."""
        return peer_config(
            self.deployment,
            self._placed(spec),
            hub=self.port,
            speed=self.speed,
            robot=self.robot,
            scheme=self.scheme,
            credentials=self.credentials,
            access_control=self.acl,
        )

    def _placed(self, spec: PeerSpec) -> PeerSpec:
        """The spec with this run's places in the data folder, where the file names none."""
        if self.data is None:
            return spec
        config = dict(spec.config)
        if spec.kind == "recorder" and not spec.module and not config.get("file") and "folder" not in config:
            folder = self.data / "recordings"
            path, k = folder / f"{self.run}.mcap", 1
            while path.exists():  # a restarted recorder starts a file of its own
                path, k = folder / f"{self.run}-{k}.mcap", k + 1
            config["file"] = str(path)
            self.recording = self.recording or path
        if (
            spec.kind == "task"
            and not spec.module
            and not config.get("journal")
            and "journal_folder" not in config
        ):
            config["journal_folder"] = str(self.data / "journal")
        if self.log_level is not None:
            config["log_level"] = self.log_level
        return msgspec.structs.replace(spec, config=config)

    def _interrupted(self) -> None:
        if self._stop is not None and self._stop.is_set():
            raise LaunchError("stopped by a signal before the mission clock started")

    def _still_starting(self) -> None:
        """While waiting for the other hosts, a peer of ours that exits, or a signal, ends the launch."""
        self._interrupted()
        self.group.first_exit(when="before the mission clock started")

    # -- running --------------------------------------------------------------
    def check(self) -> str | None:
        """A peer's failure, if one has exited or dropped its liveliness token and
        is not to be restarted (its message; the typed one is :attr:`failure`);
        never blocks.  Restarts happen here, in steps."""
        failure = self.supervisor.check()
        if failure is None:
            return None
        self.failure = failure
        return str(failure)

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
        """Stop every peer (SIGTERM, wait, SIGKILL stragglers, all those left on a second
        signal); their exit codes (-9: killed)."""
        # a signal during the stop hurries it: the second Ctrl-C, or the first when the run ended on its own
        codes = self.group.stop(hurry=self._stop.hurry() if isinstance(self._stop, StopFlag) else None)
        if self.session is not None:
            self._liveliness = None
            self._tokens = []  # they go with the session
            if self._clock_service is not None:
                self._clock_service.close()
            self.session.close()
            self.session = None
        self.group.close()
        if self.acl:
            remove_access_control(Path(self.acl))
            self.acl = ""
        return codes

    def say(self, text: str, err: bool = False) -> None:
        """Print a line of the launcher's own, never in the middle of a peer's log line
        (and keep it in the run's ``launcher.log``)."""
        self.group.say(text, err)
