"""The chaos test's observer: what a deployment says, seen from outside.

It is a session of its own (the deployment's client profile, connected to the
launcher's endpoint, like ``opportune status``), opened before the peers start
so that it misses nothing, and it depends on no peer: not on the recorder
(which is killed too), not on the launcher's session.  It keeps (a
:class:`~opportune.components.runtime.collect.Collector`) every user request
and reply, task status, robot state, command and liveliness change with the
wall time it arrived; :meth:`seen` decodes them for
:func:`opportune.components.bench.chaos.checks.check`.
"""

from __future__ import annotations

from typing import Any

import zenoh

from opportune.components.bench.chaos.checks import Alive, Seen
from opportune.components.runtime.clock import MissionClock
from opportune.components.runtime.collect import Collector
from opportune.components.runtime.session import open_session
from opportune.components.runtime.wire import Asker
from opportune.schemas import topics
from opportune.schemas.codec import DecodeError
from opportune.schemas.keys import Keys
from opportune.schemas.pool import Snapshot
from opportune.schemas.requests import GetSnapshot
from opportune.schemas.state import RobotState

RETRY = {"period_init_ms": 100, "period_max_ms": 200, "period_increase_factor": 1.0}
WATCHED = (topics.USER_REQUEST, topics.USER_REPLY, topics.STATUS, topics.STATE, topics.COMMAND, topics.ALIVE)


class Observer:
    """Use as a context manager, so its session is always closed."""

    def __init__(self, robot: str, endpoint: str, *, profile: str = "peer", credentials: str = "") -> None:
        self.keys = Keys(robot)
        self.endpoint, self.profile, self.credentials = endpoint, profile, credentials
        self.session: zenoh.Session | None = None
        self.heard: Collector | None = None
        self.undecodable: list[str] = []

    def __enter__(self) -> Observer:
        # Opened before the launcher listens, so as a peer (a Zenoh client would open only
        # once connected, and fail): Zenoh retries the connection in the background, here every 0.1 s (not its default 1 s, then longer), so the
        # observer is connected well before the peers are up and misses nothing.
        self.session = open_session(
            self.profile,
            connect=[self.endpoint],
            credentials=self.credentials,
            identity="client",
            overrides={"connect/retry": RETRY},
        )
        self.heard = Collector(self.session, self.keys, WATCHED, keep=True)
        return self

    def __exit__(self, *exc: object) -> None:
        if self.heard is not None:
            self.heard.close()
            self.heard = None
        if self.session is not None:
            self.session.close()
            self.session = None

    # -- reading ---------------------------------------------------------------
    def seen(self, clock: MissionClock) -> list[Seen]:
        """Everything so far, decoded, in the order it arrived (mission time from ``clock``)."""
        assert self.heard is not None
        out = []
        self.undecodable = []
        for heard in self.heard.heard():
            if heard.topic is topics.ALIVE:
                out.append(Seen(t=clock.now(heard.wall), message=Alive(peer=heard.peer, up=heard.up)))
                continue
            try:
                out.append(Seen(t=clock.now(heard.wall), message=heard.message()))
            except DecodeError as exc:
                self.undecodable.append(f"a {heard.topic.name}: {exc}")
        return out

    def robot_state(self) -> RobotState | None:
        """The robot's latest state (what it runs now)."""
        last = self.heard.last(topics.STATE) if self.heard is not None else None
        if last is None:
            return None
        try:
            state: RobotState = last.message()
        except DecodeError:
            return None
        return state

    def snapshot(self, timeout_s: float = 5.0) -> Snapshot | None:
        """The task layer's snapshot (``srv/tasks``), or None if it does not answer."""
        assert self.session is not None
        asker: Asker[Any] = Asker(self.session, self.keys.of(topics.TASK_SERVICE), topics.TASK_SERVICE)
        try:
            answer = asker.ask(GetSnapshot(), timeout_s)
        finally:
            asker.close()
        return answer if isinstance(answer, Snapshot) else None
