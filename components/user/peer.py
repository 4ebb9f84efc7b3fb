"""The user layer as a layer peer.

Roles (``components/layer``; a deployment file may point any elsewhere):

- ``above`` ``srv/user``: a queryable for :class:`Submit` / :class:`Cancel`,
  answered :class:`Accepted` ``{task_id}`` or :class:`Rejected`
  ``{task_id, errors}``, and :class:`GetHistory`, answered :class:`History`:
  the requests it refused, whole (no pool holds them).  A valid submission is handed to the task layer (a
  query to ``below``, ``srv/tasks``) and accepted only once the task layer
  confirms it holds the task;
- ``below_state`` ``data/pool``: the task layer's pool, generalized into statuses;
- ``up`` ``data/status/*``: each task's :class:`TaskStatus` as it changes;
- ``requests``, ``replies`` ``data/user/request``, ``data/user/reply``: each
  request as decoded and its reply, for the recorder (queries are not
  recorded); ``refused`` ``data/refused``: each request that did not decode
  (its error and size, never its bytes), so a recording holds only what its
  schemas say.

The question to the task layer is asked without waiting: the main loop goes on
and the answer comes back to it (``Link.ask``), so one slow task layer holds
up no status.  Once the mission runs (and before its first answer) the user
layer reads the task layer's pool (a snapshot from ``below``): a user layer
restarted mid-mission then numbers new tasks after the pool's (a reused id
would be refused as a duplicate, and the task holding it told "rejected") and
publishes every task's status again, those that ended while it was down
included.  Requests that arrive before that are held, in order, until it
is read (or cannot be).

A task handed down that gets no answer (the task layer may have saved it and died
before replying) is never told "rejected" on that guess: the next read of the pool
settles it, accepted if the pool holds it, else handed down again (at most
``HAND_DOWN_ATTEMPTS`` times in all).
"""

from __future__ import annotations

import logging
import sys
import time
from typing import Annotated, Any

import msgspec
import zenoh

from opportune.components.domain.building import find_map
from opportune.components.domain.catalog import find_catalog
from opportune.layer import Layer, LayerConfig, Link, answers, asks, publishes, run_layer, subscribes, watches
from opportune.schemas import topics
from opportune.schemas.codec import DecodeError, decode, encode
from opportune.schemas.common import Error
from opportune.schemas.pool import Snapshot, TaskPool
from opportune.schemas.requests import (
    Accepted,
    AddTask,
    Cancel,
    GetHistory,
    GetSnapshot,
    Rejected,
    Submit,
    UserReply,
    UserRequest,
)
from opportune.schemas.status import TaskStatus
from opportune.schemas.task import Task

from .core import Faults, UserLayer
from .once import Again, New, Waits

log = logging.getLogger("opportune.user")


# its roles, typed by their topics: mypy checks each handler and what it sends against them
SERVICE = answers(topics.USER_SERVICE)  # above: submit, cancel, history
TASKS = asks(topics.TASK_SERVICE)  # below: the task layer's service
TASK_LAYER = watches("task")  # below_alive: its token
POOL = subscribes(topics.POOL)  # below_state: its pool
STATUS = publishes(topics.STATUS)  # up: each task's status
REQUESTS = publishes(topics.USER_REQUEST)  # requests: each request as decoded, for the recorder
REPLIES = publishes(topics.USER_REPLY)  # replies: and its reply
REFUSED = publishes(topics.REFUSED)  # refused: what did not decode (Link.refused publishes it)


class UserConfig(LayerConfig, kw_only=True, forbid_unknown_fields=True):
    map: str = "office"
    catalog: str = "default"
    task_timeout_s: Annotated[float, msgspec.Meta(gt=0, le=60)] = 3.0
    ROLES = {
        "above": SERVICE,
        "below": TASKS,
        "below_alive": TASK_LAYER,
        "below_state": POOL,
        "up": STATUS,
        "requests": REQUESTS,
        "replies": REPLIES,
        "refused": REFUSED,
    }


Config = UserConfig


class UserPeer(Layer):
    Config = UserConfig

    def __init__(self, link: Link, config: UserConfig) -> None:
        super().__init__(link, config)
        self.core = UserLayer(find_catalog(config.catalog), find_map(config.map))
        link.answer(SERVICE, self._answer, refuse=lambda e: Rejected(errors=[e]), answered=self._record)
        link.receive(POOL, self.on_pool)
        link.watch(TASK_LAYER, self.on_task_layer)
        # A restarted user layer knows nothing of the tasks: until it has read the
        # task layer's pool, a new id could be one in use, and the statuses of the
        # tasks that ended while it was down would wait for the next pool.
        self.synced = False
        self.syncing = False
        self.next_sync = 0.0
        self.held: list[tuple[UserRequest, zenoh.Query]] = []  # requests that came before the pool was read
        # Tasks handed to the task layer that got no answer: it may have saved the task and
        # died before replying (a SIGKILL between the two). Telling their owners "rejected"
        # would take back what the restarted task layer then says, so they are settled by
        # the next read of its pool: there, accepted; not there, handed down again.
        self.unsettled: dict[str, tuple[Submit, Task, zenoh.Query, int]] = {}

    def on_pool(self, pool: TaskPool, sample: zenoh.Sample) -> None:
        self._publish(self.core.on_pool(pool))

    def on_task_layer(self, present: bool, key: str) -> None:
        if present and not self.synced:
            self.next_sync = 0.0  # read its pool now

    def _record(self, request: UserRequest, reply: UserReply) -> None:
        # Queries are not recorded: publish both sides for the recorder (replay --replace world).
        self.link.publish(REQUESTS, request)
        self.link.publish(REPLIES, reply)

    def _reply(self, query: zenoh.Query, request: UserRequest, reply: UserReply) -> None:
        if isinstance(request, Submit) and isinstance(reply, Accepted | Rejected):
            # every retry of its request id that waited gets the same answer (once.py)
            for waiting in self.core.once.answered(request.request_id, reply, query):
                self.link.reply(SERVICE, waiting, reply)
        else:
            self.link.reply(SERVICE, query, reply)
        self._record(request, reply)

    # -- requests, on the main loop ---------------------------------------------------
    def _answer(self, request: UserRequest, query: zenoh.Query) -> None:
        if isinstance(request, GetHistory):  # what is kept here, at once; it changes nothing, so unrecorded
            self.link.reply(SERVICE, query, self.core.history.history())
            return None
        if not self.synced:
            self.held.append((request, query))
            self._sync()
            return None
        match request:
            case Submit():
                match self.core.once.arrive(request.request_id, request.request, query):
                    case Again(answer=answer):  # a retry: the first answer, nothing made
                        log.info("submit %s again: answered as before (%s)", request.request_id, type(answer).__name__)
                        self.link.reply(SERVICE, query, answer)
                        self._record(request, answer)
                    case Waits():
                        log.info("submit %s again while the first is handed down: answered with it", request.request_id)
                    case New():
                        self._submit(request, query)
            case Cancel():
                self.link.ask(TASKS, request, self.config.task_timeout_s,
                              lambda answer: self._cancelled(request, query, answer))  # fmt: skip
        return None  # replied when the task layer has answered

    def _submit(self, submit: Submit, query: zenoh.Query) -> None:
        req, now = submit.request, self.link.rt.now_s()
        task_id, task = self.core.new_task(req, now, submit.request_id, submit.client)
        if isinstance(task, Faults):
            log.info("rejected %s for %s: %s", req.type, req.owner, "; ".join(e.detail for e in task))
            said = self._publish(self.core.rejected(task_id, task, now, req))
            self._reply(query, submit, Rejected(errors=list(task), task_id=task_id if said else None))
            return
        self._hand_down(submit, task, query, 1)

    def _hand_down(self, submit: Submit, task: Task, query: zenoh.Query, attempt: int) -> None:
        self.link.ask(TASKS, AddTask(task=task), self.config.task_timeout_s,
                      lambda answer: self._added(submit, task, query, answer, attempt))  # fmt: skip

    def _added(self, submit: Submit, task: Task, query: zenoh.Query, answer: Any, attempt: int = 1) -> None:
        now = self.link.rt.now_s()
        if isinstance(answer, Error) and answer.code == "no_answer" and attempt < HAND_DOWN_ATTEMPTS:
            log.warning("the task layer did not answer for %s (%s): it may hold it; its pool will tell",
                        task.id, answer.detail)  # fmt: skip
            self.unsettled[task.id] = (submit, task, query, attempt)
            self.synced, self.next_sync = False, 0.0  # read the pool as soon as it answers
            return
        if isinstance(answer, Accepted):
            log.info("accepted %s (%s for %s)", task.id, submit.request.type, submit.request.owner)
            self._publish(self.core.accepted(task.id, now))
            self._reply(query, submit, answer)
            return
        errors = answer.errors if isinstance(answer, Rejected) else [_why(answer)]
        log.warning("the task layer refused %s: %s", task.id, "; ".join(e.detail for e in errors))
        said = self._publish(self.core.rejected(task.id, errors, now, submit.request))
        self._reply(query, submit, Rejected(errors=errors, task_id=task.id if said else None))

    def _cancelled(self, cancel: Cancel, query: zenoh.Query, answer: Any) -> None:
        log.info("cancel %s: %s", cancel.task_id, type(answer).__name__)
        reply = answer if isinstance(answer, Accepted | Rejected) else Rejected(errors=[_why(answer)])
        self._reply(query, cancel, reply)

    # -- reading the task layer's pool --------------------------------------------------
    def tick(self, now: float) -> None:
        if not self.synced and not self.syncing and time.monotonic() >= self.next_sync:
            self._sync()

    def _sync(self) -> None:
        """Read the task layer's pool (a snapshot): ids go on after the pool's, and every
        task's status is published as the pool has it."""
        if self.syncing:
            return
        self.syncing = True
        self.link.ask(TASKS, GetSnapshot(), self.config.task_timeout_s, self._synced)

    def _synced(self, answer: Any) -> None:
        self.syncing = False
        self.next_sync = time.monotonic() + 1.0
        if isinstance(answer, Snapshot):
            self.synced = True
            self._publish(self.core.on_pool(answer.pool))
            log.info("read the task layer's pool: %d tasks", len(answer.pool.tasks))
            self._settle({p.task.id for p in answer.pool.tasks})
        elif self.held:
            log.warning("could not read the task layer's pool (%s); answering what waits", _why(answer).detail)
        held, self.held = self.held, []
        synced, self.synced = self.synced, True  # the held requests are answered now, in order
        for request, query in held:
            self._answer(request, query)
        self.synced = synced

    def _settle(self, pooled: set[str]) -> None:
        """Answer the handed-down tasks that got no answer, now that the pool is read."""
        unsettled, self.unsettled = self.unsettled, {}
        for task_id, (submit, task, query, attempt) in unsettled.items():
            if task_id in pooled:
                log.info("accepted %s (the task layer's pool holds it)", task_id)
                self._publish(self.core.accepted(task_id, self.link.rt.now_s()))
                self._reply(query, submit, Accepted(task_id=task_id))
            else:  # it never got there: hand it down again
                self._hand_down(submit, task, query, attempt + 1)

    # -- statuses ------------------------------------------------------------------------
    def _publish(self, statuses: list[TaskStatus]) -> set[str]:
        """Publish each status; the ids published (a status no key or decoder could carry is not)."""
        said: set[str] = set()
        for status in statuses:
            # A rejected request's id is made from what it asked for (t7-<type>): an
            # odd type can make an id no key or no TaskStatus can carry.  Its reply
            # says why it was rejected; a status nobody could decode is not sent.
            try:
                self.link.key(STATUS, status.task_id)  # checks the id is a key chunk
                decode(encode(status), TaskStatus)
            except (ValueError, DecodeError) as exc:
                self.link.rt.reject(f"publishing the status of {status.task_id[:80]!r}", exc)
                continue
            log.info("status %s: %s%s", status.task_id, status.state, f" ({status.reason})" if status.reason else "")
            self.link.publish(STATUS, status, status.task_id)
            said.add(status.task_id)
        return said


# How often in all a task that gets no answer is handed down (each time after a read of the pool
# that does not hold it) before its owner is told it was rejected.
HAND_DOWN_ATTEMPTS = 3


def _why(answer: Any) -> Error:
    if isinstance(answer, Error):
        return answer
    return Error(code="bad_reply", detail=f"the task layer answered {type(answer).__name__}", where=topics.TASK_SERVICE.pattern)


def main(argv: list[str] | None = None) -> int:
    return run_layer(argv, UserPeer, "user")


if __name__ == "__main__":
    sys.exit(main())
