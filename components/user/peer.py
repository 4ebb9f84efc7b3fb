"""The user layer as a Zenoh peer.

- queryable ``srv/user``: :class:`Submit` / :class:`Cancel` (JSON), answered
  :class:`Accepted` ``{task_id}`` or :class:`Rejected` ``{errors}``.  A valid
  submission is handed to the task layer (a query to ``srv/tasks``) and
  accepted only once the task layer confirms it holds the task;
- subscriber ``data/pool``: the task layer's pool, turned into statuses;
- publishes ``data/status/<task>``: each task's :class:`TaskStatus` as it changes.

The query to the task layer runs on the main loop: it is a loopback round
trip of a millisecond, and doing it in order keeps the statuses in order.
Once the mission runs (and before its first answer) the user layer reads the
task layer's pool from ``srv/tasks``: a user layer restarted mid-mission then
numbers new tasks after the pool's (a reused id would be refused as a
duplicate, and the task holding it told "rejected") and publishes every
task's status again, those that ended while it was down included.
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
from opportune.components.runtime.config import PeerConfig
from opportune.components.runtime.peer import Runtime, serve
from opportune.components.runtime.session import wait_alive
from opportune.schemas.codec import DecodeError, decode, encode
from opportune.schemas.common import Error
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


class UserConfig(PeerConfig, kw_only=True, forbid_unknown_fields=True):
    map: str = "office"
    catalog: str = "default"
    task_timeout_s: Annotated[float, msgspec.Meta(gt=0, le=60)] = 3.0
    task_peer: str = "task"  # the task layer's peer name (its liveliness token)


class UserPeer:
    def __init__(self, rt: Runtime, config: UserConfig) -> None:
        self.rt = rt
        self.config = config
        self.core = UserLayer(find_catalog(config.catalog), find_map(config.map))
        s = rt.session
        self.entities = [
            s.declare_queryable(rt.keys.user_service(), rt.enqueue("request")),
            s.declare_subscriber(rt.keys.pool(), rt.enqueue("pool")),
        ]
        # A restarted user layer knows nothing of the tasks: until it has read the
        # task layer's pool, a new id could be one in use, and the statuses of the
        # tasks that ended while it was down would wait for the next pool.
        self.synced = False
        self.next_sync = 0.0

    def handle(self, kind: str, item: Any) -> None:
        now = self.rt.now_s()
        if kind == "pool":
            try:
                pool = decode(item.payload.to_bytes(), TaskPool)
            except DecodeError as exc:
                self.rt.reject("a pool", exc)
                return
            self._publish(self.core.on_pool(pool))
            return
        query: zenoh.Query = item
        if not self.synced:
            self._sync()
        try:
            reply = self._answer(query, now)
        except Exception as exc:  # answered, not swallowed: the caller learns of it
            log.exception("request failed")
            reply = Rejected(errors=[Error(code="internal_error", detail=str(exc), where="user layer")])
        query.reply(self.rt.keys.user_service(), encode(reply), encoding=JSON)
        # Queries are not recorded: publish both sides for the recorder (replay --replace world).
        self.rt.session.put(
            self.rt.keys.user_requests(), query.payload.to_bytes() if query.payload else b"{}", encoding=JSON
        )
        self.rt.put(self.rt.keys.user_replies(), reply, "opportune.UserReply")

    def _answer(self, query: zenoh.Query, now: int) -> UserReply:
        payload = query.payload
        try:
            request = decode(payload.to_bytes() if payload is not None else b"", UserRequest)
        except DecodeError as exc:
            self.rt.reject("a malformed request", exc)
            return Rejected(errors=[exc.error])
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
        key = self.rt.keys.task_service()
        if not wait_alive(
            self.rt.session, self.rt.keys.alive(self.config.task_peer), self.config.task_timeout_s
        ):
            return Rejected(
                errors=[
                    Error(
                        code="task_layer_unavailable",
                        detail=f"no task layer is alive ({self.rt.keys.alive(self.config.task_peer)}); nothing was accepted",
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

    def _publish(self, statuses: list[TaskStatus]) -> None:
        for status in statuses:
            # A rejected request's id is made from what it asked for (t7-<type>): an
            # odd type can make an id no key or no TaskStatus can carry.  Its reply
            # says why it was rejected; a status nobody could decode is not sent.
            try:
                key = self.rt.keys.status(status.task_id)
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

    def tick(self) -> None:
        if not self.synced and self.rt.clock is not None and time.monotonic() >= self.next_sync:
            self.next_sync = time.monotonic() + 1.0
            self._sync()

    def _sync(self) -> None:
        """Read the task layer's pool (a snapshot), if it is up: ids go on after the
        pool's, and every task's status is published as the pool has it."""
        if not wait_alive(self.rt.session, self.rt.keys.alive(self.config.task_peer), 0.2):
            return
        answer = self._ask_task_layer(GetSnapshot())
        if isinstance(answer, Snapshot):
            self.synced = True
            self._publish(self.core.on_pool(answer.pool))
            log.info("read the task layer's pool: %d tasks", len(answer.pool.tasks))


def _unexpected(answer: object) -> Rejected:
    return Rejected(errors=[Error(code="unexpected_reply", detail=f"unexpected {type(answer).__name__}")])


def main(argv: list[str] | None = None) -> int:
    return serve(argv, UserConfig, "user", UserPeer)


if __name__ == "__main__":
    sys.exit(main())
