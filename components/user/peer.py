"""The user layer as a layer peer.

Roles (``components/layer``; a deployment file may point any elsewhere):

- ``above`` ``srv/user``: a queryable for :class:`Submit` / :class:`Cancel`
  (JSON), answered :class:`Accepted` ``{task_id}`` or :class:`Rejected`
  ``{errors}``.  A valid submission is handed to the task layer (a query to
  ``below``, ``srv/tasks``, once ``below_alive``, ``alive/task``, is up) and
  accepted only once the task layer confirms it holds the task;
- ``below_state`` ``data/pool``: the task layer's pool, generalized into statuses;
- ``up`` ``data/status/*``: each task's :class:`TaskStatus` as it changes;
- ``requests``, ``replies`` ``data/user/request``, ``data/user/reply``: each
  request as sent and its reply, for the recorder (queries are not recorded).

The query to the task layer runs on the main loop: it is a loopback round
trip of a millisecond, and doing it in order keeps the statuses in order.
Once the mission runs (and before its first answer) the user layer reads the
task layer's pool (a snapshot from ``below``): a user layer restarted
mid-mission then numbers new tasks after the pool's (a reused id would be
refused as a duplicate, and the task holding it told "rejected") and
publishes every task's status again, those that ended while it was down
included.
"""

from __future__ import annotations

import logging
import sys
import time
from typing import Annotated

import msgspec
import zenoh

from opportune.components.domain.building import find_map
from opportune.components.domain.catalog import find_catalog
from opportune.components.layer import Layer, LayerConfig, Link, run_layer
from opportune.components.runtime.session import wait_alive
from opportune.schemas.codec import DecodeError, decode, encode
from opportune.schemas.common import Error
from opportune.schemas.keys import Keys
from opportune.schemas.pool import Snapshot, TaskPool
from opportune.schemas.requests import (
    Accepted,
    AddTask,
    Cancel,
    GetSnapshot,
    Rejected,
    Submit,
    TaskLayerReply,
    TaskLayerRequest,
    UserReply,
    UserRequest,
)
from opportune.schemas.status import TaskStatus

from .core import UserLayer

log = logging.getLogger("opportune.user")
JSON = "application/json"


class UserConfig(LayerConfig, kw_only=True, forbid_unknown_fields=True):
    map: str = "office"
    catalog: str = "default"
    task_timeout_s: Annotated[float, msgspec.Meta(gt=0, le=60)] = 3.0
    task_peer: str = "task"  # the task layer's peer name (its token), unless keys.below_alive says
    ROLES = {
        "above": Keys.user_service,
        "below": Keys.task_service,
        "below_alive": lambda k: k.alive("task"),
        "below_state": Keys.pool,
        "up": Keys.status,
        "requests": Keys.user_requests,
        "replies": Keys.user_replies,
    }


class UserPeer(Layer):
    Config = UserConfig

    def __init__(self, link: Link, config: UserConfig) -> None:
        super().__init__(link, config)
        self.rt = link.rt
        if "below_alive" not in config.keys:
            link.keys["below_alive"] = self.rt.keys.alive(config.task_peer)
        self.core = UserLayer(find_catalog(config.catalog), find_map(config.map))
        link.answer(
            "above", UserRequest, self._answer, refuse=lambda e: Rejected(errors=[e]), answered=self._record
        )
        link.receive("below_state", TaskPool, self.on_pool)
        # A restarted user layer knows nothing of the tasks: until it has read the
        # task layer's pool, a new id could be one in use, and the statuses of the
        # tasks that ended while it was down would wait for the next pool.
        self.synced = False
        self.next_sync = 0.0

    def on_pool(self, pool: TaskPool, sample: zenoh.Sample) -> None:
        self._publish(self.core.on_pool(pool))

    def _record(self, query: zenoh.Query, reply: msgspec.Struct) -> None:
        # Queries are not recorded: publish both sides for the recorder (replay --replace world).
        self.rt.session.put(
            self.link.key("requests"), query.payload.to_bytes() if query.payload else b"{}", encoding=JSON
        )
        self.link.publish("replies", reply, "opportune.UserReply")

    def _answer(self, request: UserRequest, query: zenoh.Query) -> UserReply:
        if not self.synced:
            self._sync()
        now = self.rt.now_s()
        match request:
            case Submit(request=req):
                task_id, task = self.core.new_task(req, now)
                if isinstance(task, list):
                    log.info("rejected %s for %s: %s", req.type, req.owner, "; ".join(e.detail for e in task))
                    self._publish(self.core.rejected(task_id, task, now))
                    return Rejected(errors=task)
                answer = self._ask_task_layer(AddTask(task=task))
                if isinstance(answer, Accepted):
                    log.info("accepted %s (%s for %s)", task.id, req.type, req.owner)
                    self._publish(self.core.accepted(task.id, now))
                    return answer
                log.warning("the task layer refused %s: %s", task.id, answer)
                refused = answer if isinstance(answer, Rejected) else _unexpected(answer)
                self._publish(self.core.rejected(task_id, refused.errors, now))
                return refused
            case Cancel():
                answer = self._ask_task_layer(request)
                log.info("cancel %s: %s", request.task_id, type(answer).__name__)
                return answer if isinstance(answer, Accepted | Rejected) else _unexpected(answer)
        return _unexpected(request)

    def _ask_task_layer(self, request: TaskLayerRequest) -> TaskLayerReply:
        key, alive = self.link.key("below"), self.link.key("below_alive")
        if not wait_alive(self.rt.session, alive, self.config.task_timeout_s):
            return Rejected(
                errors=[
                    Error(
                        code="task_layer_unavailable",
                        detail=f"no task layer is alive ({alive}); nothing was accepted",
                        where=key,
                    )
                ]
            )
        for reply in self.rt.session.get(
            key, payload=encode(request), encoding=JSON, timeout=self.config.task_timeout_s
        ):
            if reply.ok is not None:
                try:
                    return decode(reply.ok.payload.to_bytes(), TaskLayerReply)
                except DecodeError as exc:
                    return Rejected(errors=[Error(code="bad_task_layer_reply", detail=str(exc), where=key)])
            try:
                return Rejected(errors=[decode(reply.err.payload.to_bytes(), Error)])
            except DecodeError:
                return Rejected(
                    errors=[Error(code="task_layer_error", detail=reply.err.payload.to_string(), where=key)]
                )
        return Rejected(
            errors=[
                Error(
                    code="task_layer_unavailable",
                    detail=f"no answer from the task layer within {self.config.task_timeout_s} s; nothing was accepted",
                    where=key,
                )
            ]
        )

    def tick(self, now: float) -> None:
        if not self.synced and time.monotonic() >= self.next_sync:
            self.next_sync = time.monotonic() + 1.0
            self._sync()

    def _sync(self) -> None:
        """Read the task layer's pool (a snapshot), if it is up: ids go on after the
        pool's, and every task's status is published as the pool has it."""
        if not wait_alive(self.rt.session, self.link.key("below_alive"), 0.2):
            return
        answer = self._ask_task_layer(GetSnapshot())
        if isinstance(answer, Snapshot):
            self.synced = True
            self._publish(self.core.on_pool(answer.pool))
            log.info("read the task layer's pool: %d tasks", len(answer.pool.tasks))

    def _publish(self, statuses: list[TaskStatus]) -> None:
        for status in statuses:
            # A rejected request's id is made from what it asked for (t7-<type>): an
            # odd type can make an id no key or no TaskStatus can carry.  Its reply
            # says why it was rejected; a status nobody could decode is not sent.
            try:
                key = self.rt.keys.status(status.task_id)  # checks the id is a key chunk
                key = self.link.key("up", status.task_id)
                decode(encode(status), TaskStatus)
            except (ValueError, DecodeError) as exc:
                self.rt.reject(f"publishing the status of {status.task_id[:80]!r}", exc)
                continue
            log.info(
                "status %s: %s%s",
                status.task_id,
                status.state,
                f" ({status.reason})" if status.reason else "",
            )
            self.rt.put(key, status, "opportune.TaskStatus")


def _unexpected(answer: object) -> Rejected:
    return Rejected(errors=[Error(code="unexpected_reply", detail=f"unexpected {type(answer).__name__}")])


def main(argv: list[str] | None = None) -> int:
    return run_layer(argv, UserPeer, "user")


if __name__ == "__main__":
    sys.exit(main())
