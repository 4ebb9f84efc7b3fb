"""The restart policy of a deployment: which failed peer starts again, when, and how often.

``restart = "on-failure"`` (the file's, or a peer's own) restarts a peer that
exited with an error or a signal, or whose liveliness token dropped while it
still ran (a frozen peer: the launcher kills it first).  A clean exit (code 0)
is no failure to restart: it ends the deployment as before.  Each peer may be
restarted ``max_restarts`` times; the n-th restart waits
``restart_backoff_s * 2**(n-1)`` seconds (at most 30), so a peer that dies at
once on every start does not spin.

This module only decides and keeps the record; :mod:`.launch` does the
processes.  Every restart is kept (``Restarts.history``) with its wall times,
which is what ``opportune bench restart`` and the tests measure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from .deployment import Deployment, PeerSpec

MAX_BACKOFF_S = 30.0


@dataclass
class Restart:
    peer: str
    attempt: int  # 1 for the peer's first restart
    cause: str  # what happened, as the launcher reported it
    exit_code: int | None  # None: its token dropped while it ran
    detected_at: float  # wall time (time.time()) the failure was noticed
    backoff_s: float
    spawned_at: float | None = None  # wall time the new process started
    ready_at: float | None = None  # wall time its token came back; nan: this attempt failed too

    @property
    def due_at(self) -> float:
        return self.detected_at + self.backoff_s

    @property
    def recovery_s(self) -> float:
        """From the failure noticed to the peer ready again."""
        return (self.ready_at or math.nan) - self.detected_at


class Restarts:
    def __init__(self, deployment: Deployment) -> None:
        self.deployment = deployment
        self.max_restarts = deployment.file.max_restarts
        self.history: list[Restart] = []

    def count(self, name: str) -> int:
        return sum(1 for r in self.history if r.peer == name)

    def failed(self, spec: PeerSpec, cause: str, code: int | None, wall: float) -> Restart | None:
        """A restart of ``spec`` to schedule, or None if the policy says the deployment fails."""
        if self.deployment.restart_policy(spec) != "on-failure" or code == 0:
            return None
        n = self.count(spec.label)
        if n >= self.max_restarts:
            return None
        backoff = min(MAX_BACKOFF_S, self.deployment.file.restart_backoff_s * 2**n)
        restart = Restart(
            peer=spec.label, attempt=n + 1, cause=cause, exit_code=code, detected_at=wall, backoff_s=backoff
        )
        self.history.append(restart)
        return restart

    def why_not(self, spec: PeerSpec) -> str:
        """Why a failure was not restarted, to add to the failure's message ("" if obvious)."""
        if self.deployment.restart_policy(spec) != "on-failure":
            return ""
        n = self.count(spec.label)
        if n >= self.max_restarts:
            return f" (restarted {n} times already: max_restarts = {self.max_restarts})"
        return ""

    def pending(self) -> list[Restart]:
        """Restarts not yet over: waiting for their back-off or for the peer's token."""
        return [r for r in self.history if r.ready_at is None]

    def current(self, name: str) -> Restart | None:
        """The restart of ``name`` whose new process is starting, if any."""
        for r in reversed(self.history):
            if r.peer == name and r.spawned_at is not None and r.ready_at is None:
                return r
        return None
