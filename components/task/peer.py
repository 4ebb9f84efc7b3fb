"""The task layer as a Zenoh peer.

- queryable ``srv/tasks``: :class:`AddTask` / :class:`Cancel` from the user
  layer (answered Accepted or Rejected once the pool holds the change), and
  :class:`GetSnapshot` from clients such as ``opportune status``;
- subscriber ``data/state``: the robot's generalized state;
- a ``session.get`` on ``srv/solve`` per solve, on a worker thread (a solve
  takes up to the time limit; neither a callback nor the main loop may wait);
- publishes ``data/command`` (down), ``data/pool`` and ``data/schedule`` (up),
  ``data/events`` (the monitor's opportunities and failures) and
  ``data/decisions`` (each decision with its cause).
"""

from __future__ import annotations

import logging
import queue
import sys
import threading
from typing import Annotated, Any

import msgspec
import zenoh

from opportune.components.domain.building import find_map
from opportune.components.runtime.config import PeerConfig
from opportune.components.runtime.peer import Runtime, serve
from opportune.components.runtime.session import wait_alive
from opportune.schemas.codec import DecodeError, decode, encode
from opportune.schemas.commands import StartSubtask
from opportune.schemas.common import Error
from opportune.schemas.requests import AddTask, Cancel, GetQuote, GetSnapshot, TaskLayerRequest
from opportune.schemas.solve import SolveOptions, SolveReply, SolveRequest
from opportune.schemas.state import RobotState

from .core import TaskLayer

log = logging.getLogger("opportune.task")
JSON = "application/json"


class TaskConfig(PeerConfig, kw_only=True, forbid_unknown_fields=True):
    map: str = "office"
    options: SolveOptions = SolveOptions(time_limit_s=2.0, gap=0.05)
    # how long to wait for the scheduler beyond the solver's time limit
    solve_slack_s: Annotated[float, msgspec.Meta(gt=0, le=600)] = 5.0
    scheduler_peer: str = "scheduler"  # the scheduler's peer name (its liveliness token)


class TaskPeer:
    def __init__(self, rt: Runtime, config: TaskConfig) -> None:
        self.rt = rt
        self.config = config
        self.core = TaskLayer(find_map(config.map), config.robot, config.options)
        self.solves: queue.Queue[SolveRequest | None] = queue.Queue()
        self.worker = threading.Thread(target=self._solver, name="solve-client", daemon=True)
        self.worker.start()
        s = rt.session
        self.entities = [
            s.declare_queryable(rt.keys.task_service(), rt.enqueue("request")),
            s.declare_subscriber(rt.keys.state(), rt.enqueue("state")),
        ]

    # -- inputs, on the main loop -------------------------------------------
    def handle(self, kind: str, item: Any) -> None:
        now = self.rt.now_s()
        if kind == "request":
            self._request(item, now)
        elif kind == "state":
            try:
                state = decode(item.payload.to_bytes(), RobotState)
            except DecodeError as exc:
                log.error("ignored a bad robot state: %s", exc)
                return
            self.core.on_state(state, now)
        elif kind == "solved":
            if isinstance(item, SolveReply):
                self.core.on_solve_reply(item, now)
            else:
                log.error("solve failed: %s", item.detail)
                self.core.on_solve_failed(item)
        self._flush(now)

    def _request(self, query: zenoh.Query, now: int) -> None:
        payload = query.payload
        try:
            request = decode(payload.to_bytes() if payload is not None else b"", TaskLayerRequest)
        except DecodeError as exc:
            log.warning("bad task-layer request: %s", exc)
            query.reply_err(encode(exc.error), encoding=JSON)
            return
        match request:
            case AddTask(task=task):
                reply: Any = self.core.add(task, now)
            case Cancel(task_id=task_id, reason=reason):
                reply = self.core.cancel(task_id, reason, now)
            case GetSnapshot():
                reply = self.core.snapshot(now)
            case GetQuote(task=task):  # a fleet prices a task here (docs/fleet.md); nothing changes
                reply = self.core.quote(task, now)
        # Publish the pool before answering, so the user layer sees the change
        # no later than the answer.
        self._flush(now)
        query.reply(self.rt.keys.task_service(), encode(reply), encoding=JSON)

    def tick(self) -> None:
        self._flush(self.rt.now_s())

    # -- outputs ------------------------------------------------------------
    def _flush(self, now: int) -> None:
        out = self.core.step(now)
        for note in out.notes:
            log.info("%s", note)
        for cmd in out.commands:
            what = (
                f"start {cmd.subtask.id}" if isinstance(cmd, StartSubtask) else f"interrupt {cmd.subtask_id}"
            )
            log.info("command: %s", what)
            self.rt.put(self.rt.keys.subtask_command(), cmd, "opportune.SubtaskCommand")
        for event in out.events:
            log.info("event: %s %s (%s)", type(event).__name__.lower(), event.parameter, event.detail)
            self.rt.put(self.rt.keys.events(), event, "opportune.Event")
        for decision in out.decisions:
            self.rt.put(self.rt.keys.decisions(), decision, "opportune.Decision")
        if out.pool_changed:
            self.rt.put(self.rt.keys.pool(), self.core.pool(now), "opportune.TaskPool")
            self.rt.put(self.rt.keys.schedule(), self.core.schedule, "opportune.Schedule")
        if out.solve is not None:
            self.solves.put(out.solve)

    # -- the solve client, on its own thread --------------------------------
    def _solver(self) -> None:
        while True:
            request = self.solves.get()
            if request is None:
                return
            # Queries are not recorded: publish both sides for the recorder (replay --check).
            self.rt.put(self.rt.keys.solve_requests(), request, "opportune.SolveRequest")
            result = self._ask(request)
            if isinstance(result, SolveReply):
                self.rt.put(self.rt.keys.solve_replies(), result, "opportune.SolveReply")
            self.rt.queue.put(("solved", result))

    def _ask(self, request: SolveRequest) -> SolveReply | Error:
        timeout = request.options.time_limit_s + self.config.solve_slack_s
        alive = self.rt.keys.alive(self.config.scheduler_peer)
        try:
            if not wait_alive(self.rt.session, alive, self.config.solve_slack_s):
                return Error(
                    code="solve_unavailable",
                    detail=f"no scheduler is alive ({alive})",
                    where=request.request_id,
                )
            replies = self.rt.session.get(
                self.rt.keys.solve_service(), payload=encode(request), encoding=JSON, timeout=timeout
            )
            for reply in replies:
                if reply.ok is not None:
                    return decode(reply.ok.payload.to_bytes(), SolveReply)
                try:
                    return decode(reply.err.payload.to_bytes(), Error)
                except DecodeError:
                    return Error(code="solve_error", detail=reply.err.payload.to_string())
        except DecodeError as exc:
            return Error(code="bad_solve_reply", detail=str(exc), where=request.request_id)
        except Exception as exc:  # a closed session while stopping, mostly
            return Error(code="solve_unavailable", detail=str(exc), where=request.request_id)
        return Error(
            code="solve_unavailable",
            detail=f"no reply from {self.rt.keys.solve_service()} within {timeout:.1f} s",
            where=request.request_id,
        )

    def close(self) -> None:
        self.solves.put(None)


def main(argv: list[str] | None = None) -> int:
    return serve(argv, TaskConfig, "task", TaskPeer)


if __name__ == "__main__":
    sys.exit(main())
