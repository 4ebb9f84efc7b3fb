"""The soak's users: the plan's requests and cancels asked on the fleet's ``srv/user`` at their
mission times, from the bench's own session, every reply kept (the fleet publishes none of its
replies, so what it told its callers is known only to them)."""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Any

import zenoh

from opportune.components.runtime.wire import Asker
from opportune.components.world.scenario import Cancellation, Event, Submission
from opportune.schemas import topics
from opportune.schemas.common import Error
from opportune.schemas.keys import Keys
from opportune.schemas.requests import Accepted, Cancel, Rejected, Submit

ASK_S = 15.0  # wall seconds a request waits for its answer (a fleet restarting, quotes on a full disk)


@dataclass
class Told:
    at_s: float  # mission time asked
    name: str
    reply: Accepted | Rejected | Error


@dataclass
class Users:
    session: zenoh.Session
    namespace: str
    events: list[Event]
    told: list[Told] = field(default_factory=list)
    ids: dict[str, str] = field(default_factory=dict)  # a submission's name -> the task id it was given
    _lock: threading.Lock = field(default_factory=threading.Lock)
    _next: int = 0
    _asker: Any = None

    def __post_init__(self) -> None:
        self._asker = Asker(self.session, Keys(self.namespace).of(topics.USER_SERVICE), topics.USER_SERVICE)

    def due(self, now_s: float) -> None:
        """Ask every request due by ``now_s`` (mission time); the answers come back on their own."""
        while self._next < len(self.events) and self.events[self._next].at_s <= now_s:
            e = self.events[self._next]
            self._next += 1
            if isinstance(e, Submission):
                self._ask(e.name, Submit(request=e.request), now_s, submitted=True)
            elif isinstance(e, Cancellation):
                with self._lock:
                    task_id = self.ids.get(e.name)
                if task_id is not None:  # its submission was accepted, and told so already
                    self._ask(f"cancel {e.name}", Cancel(task_id=task_id, reason=e.reason), now_s, submitted=False)

    def _ask(self, name: str, request: Any, now_s: float, submitted: bool) -> None:
        def done(reply: Any) -> None:
            with self._lock:
                self.told.append(Told(at_s=now_s, name=name, reply=reply))
                if submitted and isinstance(reply, Accepted):
                    self.ids[name] = reply.task_id

        self._asker.ask_then(request, ASK_S, done)

    @property
    def played(self) -> bool:
        return self._next >= len(self.events)

    def replies(self) -> list[Told]:
        with self._lock:
            return list(self.told)

    def close(self) -> None:
        self._asker.close()
