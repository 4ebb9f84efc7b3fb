"""Clients of a running deployment: submit, cancel, status.

Each opens a short-lived Zenoh session in client mode (``deploy/zenoh/client.json5``:
one link to the deployment's endpoint, whose peer routes the questions on, no
peer mesh to join first, no scouting), asks one service through the one way
to ask (:class:`~opportune.components.runtime.wire.Asker`, which waits until
something serves the key, within the timeout) and closes.  A failure to reach
the deployment comes back as a :class:`Rejected` whose error says so
(``unavailable``: nothing served the key in time; ``no_answer``: asked, no
reply), so a caller can tell it from a refusal.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import zenoh

from opportune.components.runtime.clock import MissionClock
from opportune.components.runtime.session import known_by_certificate, open_session, wait_alive
from opportune.components.runtime.timeofday import MissionDay, TimeError, zone
from opportune.components.runtime.wire import SUBMIT_FIELDS, Asker, older_peer_refused
from opportune.schemas import topics
from opportune.schemas.clock import ClockStart, GetClock
from opportune.schemas.common import Error
from opportune.schemas.keys import Keys
from opportune.schemas.pool import Snapshot
from opportune.schemas.requests import Cancel, GetHistory, GetSnapshot, History, Rejected, Submit, UserReply
from opportune.schemas.task import TaskRequest
from opportune.schemas.version import EARLIER

# The error codes that say the deployment was not reached (not that it refused).
UNREACHED = frozenset({"unavailable", "no_answer"})
# How long a client waits for srv/clock: a launcher answers it in milliseconds; peers
# started by hand have none, and the client then says mission times alone.
CLOCK_WAIT_S = 1.0


@dataclass(frozen=True)
class Told:
    """What a launcher told of its deployment's clock (srv/clock), on this machine's clock."""

    clock: MissionClock  # its epoch moved onto this machine's wall clock (the offset estimated)
    day: MissionDay | None  # the building's day; None from a launcher that does not say it
    host: str  # the host whose launcher answered
    offset_s: float  # how far that launcher's wall clock is ahead of this machine's


def told_of(start: ClockStart, asked_at: float, heard_at: float) -> Told:
    """A clock answer asked at ``asked_at`` and heard at ``heard_at`` (this machine's wall times):
    the answer was made within the round trip, taken as its middle (as NTP does)."""
    offset = start.answered_at - (asked_at + heard_at) / 2
    day = None
    if start.timezone and start.origin:
        try:
            zone(start.timezone)
            day = MissionDay(origin=start.origin, timezone=start.timezone, speed=start.speed, stated=start.stated)
        except TimeError:  # a zone this machine's tz database lacks: mission times only
            day = None
    return Told(clock=MissionClock(start.epoch - offset, start.speed), day=day, host=start.host, offset_s=offset)


class Client:
    def __init__(
        self,
        robot: str,
        connect: Sequence[str],
        timeout_s: float = 10.0,
        *,
        profile: str = "client",
        credentials: str = "",
        identity: str = "client",
    ) -> None:
        self.keys = Keys(robot)
        self.connect = list(connect)
        self.timeout_s = timeout_s
        # the profile, and under a security profile the folder and the identity in it (docs/security.md)
        self.profile, self.credentials, self.identity = profile, credentials, identity
        self.session: zenoh.Session | None = None
        self._askers: dict[str, Asker[Any]] = {}

    def __enter__(self) -> Client:
        # a client opens once it is connected: it waits for the deployment as long as for an answer
        self.session = open_session(self.profile, connect=self.connect, credentials=self.credentials,
                                    identity=self.identity, overrides=connect_within(self.timeout_s))  # fmt: skip
        return self

    def __exit__(self, *exc: object) -> None:
        for asker in self._askers.values():
            asker.close()
        if self.session is not None:
            self.session.close()

    def wait_for(self, peer: str) -> bool:
        """Wait until ``peer``'s liveliness token is visible (a bench's own raw queries need it)."""
        assert self.session is not None, "use the client in a with block"
        return wait_alive(self.session, self.keys.alive(peer), self.timeout_s)

    def _asker(self, topic: topics.Topic) -> Asker[Any]:
        assert self.session is not None, "use the client in a with block"
        asker = self._askers.get(topic.name)
        if asker is None:
            asker = self._askers[topic.name] = Asker(self.session, self.keys.of(topic), topic)
        return asker

    def _ask(self, topic: topics.Topic, request: Any, timeout_s: float | None = None) -> Any:
        answer = self._asker(topic).ask(request, self.timeout_s if timeout_s is None else timeout_s)
        return self._refused(answer) if isinstance(answer, Error) else answer

    def _refused(self, error: Error) -> Rejected:
        if error.code in UNREACHED:
            error = Error(
                code=error.code,
                detail=f"{error.detail}: is the deployment running (robot {self.keys.robot!r}, "
                f"--connect {' '.join(self.connect)})?",
                where=error.where,
            )
        return Rejected(errors=[error])

    @property
    def client_name(self) -> str | None:
        """Who this client is to the quotas: its certificate's (or user's) name under a
        security profile, else nobody in particular (the owner's quota alone applies)."""
        return self.identity if self.profile.startswith(("secure", "password")) else None

    def submit(self, request: TaskRequest, request_id: str | None = None, attempts: int = 1) -> UserReply:
        """Submit ``request``.  With ``request_id``, a submit that gets no answer (a timeout, a
        lost reply) is sent again with the same id, up to ``attempts`` times in all: the user
        layer answers a retry as it did the first, so none makes a second task.

        A user layer of 0.2.0 or earlier knows no request id and refuses the field: the
        submit is then sent once more without it (nothing was made by the refused one), and
        said on stderr, since a retry there would not be safe."""
        submit = Submit(request=request, request_id=request_id, client=self.client_name)
        reply: UserReply = self._ask(topics.USER_SERVICE, submit)
        for _ in range(attempts - 1):
            if not _no_answer(reply):
                break
            reply = self._ask(topics.USER_SERVICE, submit)
        if request_id is not None and older_peer_refused(reply, SUBMIT_FIELDS):
            print(f"warning: the deployment's user layer is of Opportune {EARLIER} and knows no request "
                  f"id: submitted without one (a retry of it would not be safe)", file=sys.stderr)  # fmt: skip
            reply = self._ask(topics.USER_SERVICE, Submit(request=request))
        return reply

    def cancel(self, task_id: str, reason: str = "") -> UserReply:
        return self._ask(topics.USER_SERVICE, Cancel(task_id=task_id, reason=reason))

    def clock(self, timeout_s: float = CLOCK_WAIT_S) -> Told | Rejected:
        """The deployment's clock and day, as its launcher tells them (``srv/clock``)."""
        asked_at = time.time()
        reply = self._ask(topics.CLOCK_SERVICE, GetClock(), min(timeout_s, self.timeout_s))
        heard_at = time.time()
        if isinstance(reply, ClockStart):
            return told_of(reply, asked_at, heard_at)
        if isinstance(reply, Rejected):
            return reply
        return Rejected(errors=[Error(code="bad_reply", detail=f"unexpected {type(reply).__name__}",
                                      where=self.keys.of(topics.CLOCK_SERVICE))])  # fmt: skip

    def may_ask(self, topic: topics.Topic[Any, Any]) -> bool:
        return may_ask(self.profile, self.identity, topic)

    def history(self) -> History | Rejected:
        """The requests the user layer (or the fleet) refused, whole (``srv/user``)."""
        reply = self._ask(topics.USER_SERVICE, GetHistory())
        if isinstance(reply, History | Rejected):
            return reply
        return Rejected(errors=[Error(code="bad_reply", detail=f"unexpected {type(reply).__name__}",
                                      where=self.keys.of(topics.USER_SERVICE))])  # fmt: skip

    def snapshot(self) -> Snapshot | Rejected:
        """The pool, its schedule and the robot, from ``srv/pool`` (read-only: under the secure
        profile the ``observer`` and ``dashboard`` identities may ask it, not ``srv/tasks``); from
        ``srv/tasks`` where ``srv/tasks`` is served and ``srv/pool`` not (a deployment of 0.2.0 or
        earlier; a task layer of this release declares both at once)."""
        if not (self.may_ask(topics.POOL_SERVICE) or self.may_ask(topics.TASK_SERVICE)):
            return Rejected(errors=[Error(code="unauthorized", where=self.keys.of(topics.POOL_SERVICE),
                                          detail=f"under the secure profile the {self.identity} identity may not "
                                          "read the pool: --identity observer may")])  # fmt: skip
        pool, tasks = self._asker(topics.POOL_SERVICE), self._asker(topics.TASK_SERVICE)
        started = time.monotonic()
        deadline = started + self.timeout_s
        while not (pool.available() or tasks.available()):
            if time.monotonic() >= deadline:  # (or the peers' rules let us see neither)
                waited = f"nothing serves it within {time.monotonic() - started:.1f} s"
                return self._refused(pool.error("unavailable", waited))
            time.sleep(0.02)  # what the session knows of the queryables comes just after it opens
        grace = time.monotonic() + SERVED_TOGETHER_S
        while not pool.available() and tasks.available() and time.monotonic() < grace:
            time.sleep(0.02)
        older = tasks.available() and not pool.available()
        topic: topics.Topic[Any, Any] = topics.TASK_SERVICE if older else topics.POOL_SERVICE
        reply = self._ask(topic, GetSnapshot(), max(0.1, deadline - time.monotonic()))
        if isinstance(reply, Snapshot | Rejected):
            return reply
        return Rejected(errors=[Error(code="bad_reply", detail=f"unexpected {type(reply).__name__}",
                                      where=self.keys.of(topic))])  # fmt: skip


def may_ask(profile: str | None, identity: str, topic: topics.Topic[Any, Any]) -> bool:
    """Whether the peers let a client of ``profile`` named ``identity`` ask ``topic``, as far as it
    can know: under mutual TLS (``secure-client``) they hold its name to what the topic table lets
    that role do, and a query beyond it gets no answer at all, after the whole timeout; elsewhere,
    yes."""
    return not (profile and known_by_certificate(profile)) or identity in topic.readers


# how long after a deployment's srv/tasks is seen its srv/pool may still be on its way (both are
# declared by the same peer at its start): past it, the peer is of a release without srv/pool
SERVED_TOGETHER_S = 0.5


def connect_within(timeout_s: float) -> dict[str, Any]:
    """A client session's connect settings: it keeps trying the endpoint for ``timeout_s``
    (every 0.1 s at first, then up to every second), then gives up (deploy/zenoh/client.json5)."""
    return {
        "connect/timeout_ms": max(1, round(timeout_s * 1000)),
        "connect/retry": {"period_init_ms": 100, "period_max_ms": 1000, "period_increase_factor": 2},
    }


def _no_answer(reply: object) -> bool:
    return isinstance(reply, Rejected) and any(e.code == "no_answer" for e in reply.errors)

