"""The fleet layer as a Zenoh peer (docs/fleet.md).

- queryable ``opportune/<fleet>/srv/user``: the same :class:`Submit` /
  :class:`Cancel` as a robot's user layer, answered :class:`Accepted`
  ``{task_id, robot}`` or :class:`Rejected`, so ``opportune submit --robot
  <fleet>`` works as it does on one robot (the peer is named ``user``);
- for each new request, every robot is asked its price at once, on a pool of
  threads: ``srv/tasks`` :class:`GetQuote` (the solve its task layer would send
  now, without the task and with it), then both to its ``srv/solve``; a robot
  that does not answer within ``quote_timeout_s`` is skipped.  The request goes
  to the best robot's ``srv/user`` (the next one if it refuses);
- subscribers ``opportune/<robot>/data/status/*``: each robot's statuses, turned
  into the fleet's own (``opportune/<fleet>/data/status/<task>``); a task its
  robot gave up is offered to the others the same way;
- publishes ``opportune/<fleet>/data/assignments``: every :class:`Assignment`.

Assignments are made one at a time, on one worker thread: each quote sees the
pools as the previous assignment left them.  The core is touched only on the
main loop; the worker does the asking and hands its outcome back.
"""

from __future__ import annotations

import logging
import queue
import random
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Annotated, Any

import msgspec
import zenoh

from opportune.components.domain.building import find_map
from opportune.components.domain.catalog import find_catalog
from opportune.components.errors import InputError
from opportune.components.runtime.config import PeerConfig
from opportune.components.runtime.peer import Runtime, serve
from opportune.schemas.codec import DecodeError, decode, encode
from opportune.schemas.common import Error, Name
from opportune.schemas.fleet import Assignment, Policy, RobotQuote
from opportune.schemas.keys import Keys
from opportune.schemas.requests import (
    Accepted,
    Cancel,
    GetQuote,
    GetSnapshot,
    Quote,
    Rejected,
    Submit,
    TaskLayerReply,
    TaskLayerRequest,
    UserReply,
    UserRequest,
)
from opportune.schemas.solve import SolveOptions, SolveReply, SolveRequest
from opportune.schemas.status import TaskStatus
from opportune.schemas.task import Task

from .core import Fleet, Move, price, rank

log = logging.getLogger("opportune.fleet")
JSON = "application/json"


class FleetConfig(PeerConfig, kw_only=True, forbid_unknown_fields=True):
    robots: Annotated[list[Name], msgspec.Meta(min_length=1, max_length=64)]  # their namespaces
    map: str = "office"
    catalog: str = "default"
    policy: Policy = "cost"
    seed: int = 0  # of the random policy's draws
    max_moves: Annotated[int, msgspec.Meta(ge=0, le=64)] = 2  # how often one task may change robots
    # one robot's whole quote: its task layer's answer and both solves
    quote_timeout_s: Annotated[float, msgspec.Meta(gt=0, le=600)] = 15.0
    submit_timeout_s: Annotated[float, msgspec.Meta(gt=0, le=60)] = 5.0
    # the solver options of the quotes; None: each robot's own (its task layer's)
    quote_options: SolveOptions | None = None


@dataclass
class Job:
    task_id: str
    task: Task
    candidates: tuple[str, ...]
    query: zenoh.Query | None = None  # a new request's caller, answered when it is placed
    move: Move | None = None


class FleetPeer:
    def __init__(self, rt: Runtime, config: FleetConfig) -> None:
        if rt.config.robot in config.robots:
            raise InputError(Error(code="invalid_config", where="FleetConfig robots",
                                   detail=f"the fleet's own namespace {rt.config.robot!r} is not one of its robots"))  # fmt: skip
        self.rt = rt
        self.config = config
        self.core = Fleet(config.robots, find_catalog(config.catalog), find_map(config.map),
                          config.policy, config.max_moves)  # fmt: skip
        self.rng = random.Random(config.seed)  # the worker's alone
        self.jobs: queue.Queue[Job | None] = queue.Queue()
        self.askers = ThreadPoolExecutor(max_workers=len(config.robots), thread_name_prefix="quote")
        self.worker = threading.Thread(target=self._work, name="assign", daemon=True)
        self.worker.start()
        s = rt.session
        self.entities = [
            s.declare_queryable(rt.keys.user_service(), rt.enqueue("request")),
            s.declare_queryable(rt.keys.task_service(), rt.enqueue("snapshot")),
        ]
        for robot in config.robots:
            self.entities.append(s.declare_subscriber(Keys(robot).status(), self._status_of(robot)))
        # Clients ask srv/tasks for the mission time and the pool once its task
        # peer is visible: the fleet answers those snapshots itself.
        self.token = s.liveliness().declare_token(rt.keys.alive("task"))

    def _status_of(self, robot: str) -> Any:
        def callback(sample: zenoh.Sample) -> None:  # a Zenoh callback: hand over only
            self.rt.queue.put(("status", (robot, sample)))

        return callback

    # -- the main loop ------------------------------------------------------------
    def handle(self, kind: str, item: Any) -> None:
        now = self.rt.now_s()
        if kind == "request":
            self._request(item, now)
        elif kind == "status":
            robot, sample = item
            try:
                status = decode(sample.payload.to_bytes(), TaskStatus)
            except DecodeError as exc:
                self.rt.reject(f"a status from {robot}", exc)
                return
            statuses, move = self.core.on_status(robot, status, now)
            self._publish(statuses)
            if move is not None:
                log.info("%s: %s; offered to %s", move.task_id, move.reason, ", ".join(move.candidates))
                self.jobs.put(Job(task_id=move.task_id, task=self.core.priced_task(move.task_id, now),
                                  candidates=move.candidates, move=move))  # fmt: skip
        elif kind == "placed":
            self._placed(item, now)
        elif kind == "snapshot":
            self._snapshot(item, now)

    def _snapshot(self, query: zenoh.Query, now: int) -> None:
        payload = query.payload
        try:
            request = decode(payload.to_bytes() if payload is not None else b"", TaskLayerRequest)
        except DecodeError as exc:
            self.rt.reject("a malformed srv/tasks request", exc)
            reply: TaskLayerReply = Rejected(errors=[exc.error])
        else:
            reply = (self.core.snapshot(self.rt.config.robot, now) if isinstance(request, GetSnapshot)
                     else Rejected(errors=[Error(code="not_served", where=self.rt.keys.task_service(),
                                                 detail="the fleet answers snapshots here; submit on srv/user")]))  # fmt: skip
        query.reply(self.rt.keys.task_service(), encode(reply), encoding=JSON)

    def _request(self, query: zenoh.Query, now: int) -> None:
        payload = query.payload
        try:
            request = decode(payload.to_bytes() if payload is not None else b"", UserRequest)
        except DecodeError as exc:
            self.rt.reject("a malformed request", exc)
            self._reply(query, Rejected(errors=[exc.error]))
            return
        if isinstance(request, Cancel):
            self._reply(query, self._cancel(request))
            return
        assert isinstance(request, Submit)
        task_id, task = self.core.new_task(request.request, now)
        if isinstance(task, list):
            log.info("rejected %s for %s: %s", request.request.type, request.request.owner,
                     "; ".join(e.detail for e in task))  # fmt: skip
            self._publish(self.core.rejected(task_id, task, now))
            self._reply(query, Rejected(errors=task))
            return
        self.jobs.put(Job(task_id=task_id, task=task, candidates=tuple(self.config.robots), query=query))

    def _cancel(self, request: Cancel) -> UserReply:
        where = self.core.cancel(request.task_id)
        if isinstance(where, Error):
            return Rejected(errors=[where])
        if where is None:
            return Accepted(task_id=request.task_id)  # being moved: cancelled where it lands
        robot, robot_task_id = where
        answer = self._ask(Keys(robot).user_service(), Cancel(task_id=robot_task_id, reason=request.reason),
                           UserReply, self.config.submit_timeout_s)  # fmt: skip
        if isinstance(answer, Error):
            return Rejected(errors=[answer])
        return Accepted(task_id=request.task_id, robot=robot) if isinstance(answer, Accepted) else answer

    def _placed(self, outcome: tuple[Job, str | None, str, list[RobotQuote]], now: int) -> None:
        """The worker's outcome: the robot that took the job's task (and its id
        there), or None and why not."""
        job, robot, said, quotes = outcome
        if robot is not None:
            assignment, statuses = self.core.assigned(job.task_id, robot, said, quotes, now)
        else:
            assignment, statuses = self.core.unassigned(job.task_id, quotes, said, now)
        self._announce(assignment)
        self._publish(statuses)
        if job.query is not None:
            reply: UserReply = (
                Accepted(task_id=job.task_id, robot=robot)
                if robot is not None
                else Rejected(errors=[Error(code="no_robot", detail=said, where="fleet")])
            )
            self._reply(job.query, reply)
            job.query = None  # a query is final once its last reference goes: the caller waits for that
        ft = self.core.tasks.get(job.task_id)
        if robot is not None and ft is not None and ft.owner_cancelled:  # cancelled while it moved
            self._ask(Keys(robot).user_service(), Cancel(task_id=said, reason="cancelled by its owner"),
                      UserReply, self.config.submit_timeout_s)  # fmt: skip

    def tick(self) -> None:
        pass

    # -- outputs ------------------------------------------------------------------
    def _reply(self, query: zenoh.Query, reply: UserReply) -> None:
        query.reply(self.rt.keys.user_service(), encode(reply), encoding=JSON)

    def _announce(self, a: Assignment) -> None:
        quoted = ", ".join(f"{q.robot}: {q.cost if q.cost is not None else q.detail}" for q in a.quotes)
        log.info("%s %s -> %s (%s)%s", a.action, a.task_id, a.robot or "nobody", a.reason,
                 f"; quotes {quoted}" if quoted else "")  # fmt: skip
        self.rt.put(self.rt.keys.assignments(), a, "opportune.Assignment")

    def _publish(self, statuses: list[TaskStatus]) -> None:
        for status in statuses:
            self.rt.put(self.rt.keys.status(status.task_id), status, "opportune.TaskStatus")

    # -- the worker: asking the robots ---------------------------------------------
    def _work(self) -> None:
        while True:
            job = self.jobs.get()
            if job is None:
                return
            try:
                outcome = self._place(job)
            except Exception as exc:  # answered, not swallowed: the caller learns of it
                log.exception("placing %s failed", job.task_id)
                outcome = (job, None, f"the fleet failed: {exc}", [])
            self.rt.queue.put(("placed", outcome))
            del job, outcome  # the main loop holds the query now (see _placed)

    def _place(self, job: Job) -> tuple[Job, str | None, str, list[RobotQuote]]:
        quotes: list[RobotQuote] = []
        if self.config.policy == "cost":
            quotes = list(self.askers.map(lambda r: self._quote(r, job.task), job.candidates))
        order = rank(self.config.policy, quotes, job.candidates, self.rng)
        refused = [f"{q.robot}: {q.detail}" for q in quotes if q.cost is None]
        for robot in order:
            answer = self._ask(Keys(robot).user_service(), Submit(request=job.task.request), UserReply,
                               self.config.submit_timeout_s)  # fmt: skip
            if isinstance(answer, Accepted):
                return job, robot, answer.task_id, quotes
            detail = (
                answer.detail if isinstance(answer, Error) else "; ".join(e.detail for e in answer.errors)
            )
            refused.append(f"{robot} refused it: {detail}")
        return job, None, "; ".join(refused) or "no robot to offer it to", quotes

    def _quote(self, robot: str, task: Task) -> RobotQuote:
        """``robot``'s price of ``task``, within ``quote_timeout_s`` in all."""
        start = time.monotonic()
        deadline = start + self.config.quote_timeout_s
        keys = Keys(robot)
        answer = self._ask(
            keys.task_service(), GetQuote(task=task), TaskLayerReply, self.config.quote_timeout_s
        )
        if not isinstance(answer, Quote):
            why = (answer.detail if isinstance(answer, Error)
                   else "; ".join(e.detail for e in answer.errors) if isinstance(answer, Rejected)
                   else f"unexpected {type(answer).__name__}")  # fmt: skip
            return RobotQuote(robot=robot, detail=f"no quote: {why}", took_s=time.monotonic() - start)
        replies: list[SolveReply] = []
        for request in (answer.without, answer.with_task):
            if self.config.quote_options is not None:
                request = msgspec.structs.replace(request, options=self.config.quote_options)
            left = deadline - time.monotonic()
            reply = self._solve(keys, request, left) if left > 0 else None
            if not isinstance(reply, SolveReply):
                why = reply.detail if isinstance(reply, Error) else "the quote's time ran out"
                return RobotQuote(robot=robot, detail=f"no solve: {why}", took_s=time.monotonic() - start)
            replies.append(reply)
        return price(robot, replies[0], replies[1], took_s=time.monotonic() - start)

    def _solve(self, keys: Keys, request: SolveRequest, timeout_s: float) -> SolveReply | Error:
        answer = self._ask(keys.solve_service(), request, SolveReply, timeout_s)
        return (
            answer if isinstance(answer, SolveReply | Error) else Error(code="bad_reply", detail=str(answer))
        )

    def _ask(self, key: str, request: msgspec.Struct, kind: Any, timeout_s: float) -> Any:
        """One query: the decoded reply, or an :class:`Error` saying why there is none."""
        try:
            for reply in self.rt.session.get(key, payload=encode(request), encoding=JSON, timeout=timeout_s):
                if reply.ok is not None:
                    return decode(reply.ok.payload.to_bytes(), kind)
                try:
                    return decode(reply.err.payload.to_bytes(), Error)
                except DecodeError:
                    return Error(code="error_reply", detail=reply.err.payload.to_string(), where=key)
        except DecodeError as exc:
            return Error(code="bad_reply", detail=str(exc), where=key)
        except Exception as exc:  # a closed session while stopping, mostly
            return Error(code="unavailable", detail=str(exc), where=key)
        return Error(code="no_answer", detail=f"no answer from {key} within {timeout_s:.1f} s", where=key)

    def close(self) -> None:
        self.token.undeclare()
        self.jobs.put(None)
        self.askers.shutdown(wait=False, cancel_futures=True)


def main(argv: list[str] | None = None) -> int:
    return serve(argv, FleetConfig, "fleet", FleetPeer)


if __name__ == "__main__":
    sys.exit(main())
