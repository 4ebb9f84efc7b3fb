"""Readiness and health of a launch's peers: liveliness tokens, exits, restarts.

A peer is ready once its liveliness token ``alive/<name>`` is seen (the
launcher's session subscribes to the tokens of every namespace the deployment
uses); :meth:`Supervisor.wait_ready` waits for all of them.  While the
deployment runs, :meth:`Supervisor.check` (never blocking, called in a loop)
notices a peer that exits or whose token drops, and either schedules its
restart (``restart = "on-failure"``, the policy in :mod:`.restart`: after a
back-off, at most ``max_restarts`` times; a frozen peer is killed first) or
returns a :class:`~.failures.PeerFailure`.  A restarted peer whose token is
back gets the running mission clock's epoch, so mission time goes on.  Only
this launcher's own peers count: another host's tokens come and go with the
link and are not its business.
"""

from __future__ import annotations

import queue
import time
from collections.abc import Callable

import msgspec
import zenoh

from .deployment import PeerSpec
from .failures import LaunchError, PeerFailure
from .processes import Peer, ProcessGroup
from .restart import Restarts


def label_of(alive_key: str, robot: str) -> str:
    """The peer a liveliness key names: ``<name>`` in ``robot``'s own namespace,
    ``<robot>/<name>`` in another's (a fleet's)."""
    parts = alive_key.split("/")  # opportune/<robot>/alive/<name>
    owner, name = parts[1], parts[-1]
    return name if owner == robot else f"{owner}/{name}"


class Supervisor:
    """Watches a :class:`ProcessGroup`'s peers and restarts them by the deployment's policy."""

    def __init__(
        self,
        group: ProcessGroup,
        restarts: Restarts,
        robot: str,
        ready_timeout_s: float,
        config_of: Callable[[PeerSpec], msgspec.Struct],
    ) -> None:
        self.group = group
        self.restarts = restarts
        self.robot = robot
        self.ready_timeout_s = ready_timeout_s
        self.config_of = config_of  # a peer's config, to start it again
        self.epoch: float | None = None  # the mission clock's, once it runs: what a restarted peer gets
        # (key, up, wall time it arrived): the time is what restart detection is measured by
        self.alive: queue.Queue[tuple[str, bool, float]] = queue.Queue()

    def on_alive(self, sample: zenoh.Sample) -> None:  # a Zenoh callback: hand over only
        self.alive.put((str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT, time.time()))

    def label(self, alive_key: str) -> str:
        return label_of(alive_key, self.robot)

    # -- starting ------------------------------------------------------------------
    def wait_ready(self, interrupted: Callable[[], None], peers: list[Peer] | None = None) -> None:
        """Until every peer's token (or ``peers``') is up; a :class:`LaunchError` when one exits
        first or the time is up (``interrupted`` raises one on a signal)."""
        waiting = {p.name: p for p in (self.group.peers if peers is None else peers)}
        deadline = time.monotonic() + self.ready_timeout_s
        while waiting:
            interrupted()
            self.group.first_exit(list(waiting.values()), "before it was ready")
            if time.monotonic() > deadline:
                names = ", ".join(sorted(waiting))
                raise LaunchError(
                    f"not ready after {self.ready_timeout_s:.0f} s: {names}\n"
                    + "\n".join(p.describe("still starting") for p in waiting.values())
                )
            try:
                key, up, _ = self.alive.get(timeout=0.05)
            except queue.Empty:
                continue
            name = self.label(key)
            if up and name in waiting:
                p = waiting.pop(name)
                p.ready_after_s = time.monotonic() - p.started

    # -- running -------------------------------------------------------------------
    def check(self) -> PeerFailure | None:
        """A peer's failure, if one has exited or dropped its liveliness token and
        is not to be restarted; never blocks.  Restarts happen here, in steps."""
        # liveliness first: a token's DELETE arrives within milliseconds of a kill, before a poll sees it
        while True:
            try:
                key, up, wall = self.alive.get_nowait()
            except queue.Empty:
                break
            p = self.group.peer(self.label(key))
            if p is None:
                continue
            if up and not p.ready:
                self._back(p, wall)
            elif not up and p.ready:
                code = p.process.poll()
                what = "is gone (its liveliness token was dropped)" if code is None else f"exited with code {code}"
                failure = self._down(p, what, code, wall)
                if failure:
                    return failure
        for p in self.group.peers:
            code = p.process.poll()
            if code is not None and p.ready:
                failure = self._down(p, f"exited with code {code}", code, time.time())
                if failure:
                    return failure
        return self._restart_due()

    def _down(self, p: Peer, what: str, code: int | None, wall: float) -> PeerFailure | None:
        """``p`` failed (detected at ``wall``): its failure, or None when a restart is scheduled."""
        p.ready = False
        restart = self.restarts.failed(p.spec, what, code, wall)
        if restart is None:
            return PeerFailure(
                peer=p.name,
                kind=p.spec.kind,
                what=what,
                exit_code=code,
                not_restarted=self.restarts.why_not(p.spec),
                output=tuple(p.output) if code is not None else (),
            )
        frozen = p.process.poll() is None  # its token dropped but it runs: stop it for good
        if frozen:
            self.group.ask_stacks(p)  # where it froze, in its log
            self.group.kill(p)
        self.group.say(
            f"peer {p.name} (pid {p.process.pid}) {what}; restart {restart.attempt} of "
            f"{self.restarts.max_restarts} in {restart.backoff_s:.2f} s"
            + ("; it still ran: its threads' stacks are in its log, and it was killed" if frozen else ""),
            err=True,
        )
        return None

    def _restart_due(self) -> PeerFailure | None:
        """Start the peers whose back-off is over; fail one that did not come back in time."""
        now = time.time()
        for restart in self.restarts.pending():
            p = self.group.peer(restart.peer)
            assert p is not None
            if restart.spawned_at is None and now >= restart.due_at:
                self.group.replace(p, self.config_of(p.spec))
                restart.spawned_at = time.time()
            elif restart.spawned_at is not None and restart.ready_at is None:
                code = p.process.poll()
                late = now - restart.spawned_at > self.ready_timeout_s
                if code is not None or late:
                    what = f"exited with code {code}" if code is not None else "was not ready in time"
                    restart.ready_at = float("nan")  # this attempt is over
                    failure = self._down(p, f"{what} after restart {restart.attempt}", code, now)
                    if failure:
                        return failure
        return None

    def _back(self, p: Peer, wall: float) -> None:
        """A restarted peer's token is up: give it the running clock."""
        restart = self.restarts.current(p.name)
        if restart is None or self.epoch is None:
            return
        try:
            self.group.send_epoch(p, self.epoch)
        except OSError:
            return  # it died meanwhile: the next check sees its exit
        restart.ready_at = wall
        p.ready_after_s = time.monotonic() - p.started
        self.group.say(
            f"peer {p.name} is back (pid {p.process.pid}), ready {restart.recovery_s:.2f} s after its failure"
        )
