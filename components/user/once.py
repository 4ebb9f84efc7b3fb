"""Exactly once: the first answer of each request id, given again to every retry of it.

A client that gets no answer (a timeout, a lost reply) cannot know whether its submit made a
task; sending it again must not make a second one.  A :class:`~opportune.schemas.requests.Submit`
with a ``request_id`` is therefore answered once: a retry that arrives while the first is in
flight waits for its answer; one that arrives after gets that answer again; either way no
second task.  The same id with another request is refused (``reused_request_id``): the id is
the client's to make unique.

What is kept, and for how long: the answers of the latest ``KEEP`` ids in memory; across a
restart, the ids of the tasks the pool holds (the task layer's journal keeps each task's
request id, and the user layer reads the pool before it answers anything).  A refusal that
says "try again" (a full pool or quota, a disk that cannot save, a layer that did not answer)
(or a fleet that found no robot) is not kept: the retry is asked anew, as the refusal said it should be, and nothing was made
the first time.

Pure: no Zenoh; the waiters are whatever the peer replies to (its queries).
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Generic, TypeVar

from opportune.schemas.common import Error
from opportune.schemas.requests import Accepted, Rejected
from opportune.schemas.task import TaskRequest

W = TypeVar("W")
KEEP = 10_000  # request ids whose answers are kept in memory (the oldest go first)
# Refusals that say "try again": a retry is asked anew (nothing was made the first time).
# (no_robot: a fleet whose robots were out of reach or full; what a silent one took is cancelled there)
AGAIN = frozenset({"pool_full", "quota_full", "storage_unavailable", "unavailable", "no_answer", "bad_reply",
                   "error_reply", "internal_error", "no_robot"})  # fmt: skip

Answer = Accepted | Rejected


@dataclass
class _InFlight(Generic[W]):
    request: TaskRequest
    waiters: list[W] = field(default_factory=list)


@dataclass(frozen=True)
class Again:
    """The id was answered before: this is its first answer."""

    answer: Answer


@dataclass(frozen=True)
class Waits:
    """The id's first submit is in flight: the retry is answered with it."""


@dataclass(frozen=True)
class New:
    """An id not seen (or no id): handle the submit, then :meth:`Once.answered`."""


Arrival = Again | Waits | New


class Once(Generic[W]):
    def __init__(self, keep: int = KEEP) -> None:
        self.keep = keep
        self.answers: OrderedDict[str, tuple[TaskRequest, Answer]] = OrderedDict()
        self.in_flight: dict[str, _InFlight[W]] = {}

    def arrive(self, request_id: str | None, request: TaskRequest, waiter: W) -> Arrival:
        """A submit with ``request_id``: its first answer, a wait for it, or a new submit."""
        if request_id is None:
            return New()
        kept = self.answers.get(request_id)
        flying = self.in_flight.get(request_id)
        first = kept[0] if kept is not None else flying.request if flying is not None else None
        if first is not None and first != request:
            return Again(Rejected(errors=[Error(
                code="reused_request_id", where="request_id",
                detail=f"request id {request_id!r} was used for another request ({first.type} for "
                       f"{first.owner}); a retry sends the same request (a window said from now, as "
                       f"--by +2h, moves with the time it is said: give its ends as times), a new request a new id")]))  # fmt: skip
        if kept is not None:
            self.answers.move_to_end(request_id)
            return Again(kept[1])
        if flying is not None:
            flying.waiters.append(waiter)
            return Waits()
        self.in_flight[request_id] = _InFlight(request, [waiter])
        return New()

    def answered(self, request_id: str | None, answer: Answer, waiter: W) -> list[W]:
        """The submit's answer: whom to give it to (every retry that waited, or ``waiter`` alone)."""
        if request_id is None:
            return [waiter]
        flying = self.in_flight.pop(request_id, None)
        waiters = flying.waiters if flying is not None else [waiter]
        if flying is not None and not _again(answer):
            self._keep(request_id, flying.request, answer)
        return waiters

    def held(self, request_id: str, request: TaskRequest, task_id: str) -> None:
        """A task of the pool made by ``request_id`` (read after a restart): its answer."""
        if request_id not in self.answers:
            self._keep(request_id, request, Accepted(task_id=task_id))

    def first(self, request_id: str, request: TaskRequest, answer: Answer) -> None:
        """The first answer of ``request_id``, as read back after a restart (a fleet's, from
        the hand-off that carried it): it replaces one kept for that id."""
        self._keep(request_id, request, answer)

    def _keep(self, request_id: str, request: TaskRequest, answer: Answer) -> None:
        self.answers[request_id] = (request, answer)
        self.answers.move_to_end(request_id)
        while len(self.answers) > self.keep:
            self.answers.popitem(last=False)


def _again(answer: Answer) -> bool:
    return isinstance(answer, Rejected) and any(e.code in AGAIN for e in answer.errors)
