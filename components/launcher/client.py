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
from opportune.components.runtime.session import open_session, wait_alive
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

    def _ask(self, topic: topics.Topic, request: Any, timeout_s: float | None = None) -> Any:
        assert self.session is not None, "use the client in a with block"
        asker = self._askers.get(topic.name)
        if asker is None:
            asker = self._askers[topic.name] = Asker(self.session, self.keys.of(topic), topic)
        answer = asker.ask(request, self.timeout_s if timeout_s is None else timeout_s)
        if isinstance(answer, Error):
            if answer.code in UNREACHED:
                answer = Error(
                    code=answer.code,
                    detail=f"{answer.detail}: is the deployment running (robot {self.keys.robot!r}, "
                    f"--connect {' '.join(self.connect)})?",
                    where=answer.where,
                )
            return Rejected(errors=[answer])
        return answer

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

    def history(self) -> History | Rejected:
        """The requests the user layer (or the fleet) refused, whole (``srv/user``)."""
        reply = self._ask(topics.USER_SERVICE, GetHistory())
        if isinstance(reply, History | Rejected):
            return reply
        return Rejected(errors=[Error(code="bad_reply", detail=f"unexpected {type(reply).__name__}",
                                      where=self.keys.of(topics.USER_SERVICE))])  # fmt: skip

    def snapshot(self) -> Snapshot | Rejected:
        reply = self._ask(topics.TASK_SERVICE, GetSnapshot())
        if isinstance(reply, Snapshot | Rejected):
            return reply
        return Rejected(errors=[Error(code="bad_reply", detail=f"unexpected {type(reply).__name__}",
                                      where=self.keys.of(topics.TASK_SERVICE))])  # fmt: skip


def connect_within(timeout_s: float) -> dict[str, Any]:
    """A client session's connect settings: it keeps trying the endpoint for ``timeout_s``
    (every 0.1 s at first, then up to every second), then gives up (deploy/zenoh/client.json5)."""
    return {
        "connect/timeout_ms": max(1, round(timeout_s * 1000)),
        "connect/retry": {"period_init_ms": 100, "period_max_ms": 1000, "period_increase_factor": 2},
    }


def _no_answer(reply: object) -> bool:
    return isinstance(reply, Rejected) and any(e.code == "no_answer" for e in reply.errors)

