"""The task layer as a Zenoh peer.

- queryable ``srv/tasks``: :class:`AddTask` / :class:`Cancel` from the user
  layer (answered Accepted or Rejected once the pool holds the change), and
  :class:`GetSnapshot` from clients such as ``opportune status``;
- subscriber ``data/state``: the robot's generalized state;
- a ``session.get`` on ``srv/solve`` per solve, on a worker thread (a solve
  takes up to the time limit; neither a callback nor the main loop may wait);
- publishes ``data/command`` (down), ``data/pool`` and ``data/schedule`` (up),
  ``data/events`` (the monitor's opportunities and failures) and
  ``data/decisions`` (each decision with its cause);
- watches the liveliness tokens of the scheduler and the subtask layer: the
  schedule in force stays while the scheduler is gone; the subtask layer gone
  is a failure of the subtask it was running (core.py).

Durability: the pool is saved in a SQLite journal (journal.py) after every
change and before anything is said about it: before a request is answered
(so "accepted" means "on disk"), a command is sent or the pool is published.
Requests that arrive together are answered together after one save (one
fsync for a burst, not one each).
"""

from __future__ import annotations

import logging
import queue
import sys
import threading
from pathlib import Path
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
from opportune.schemas.requests import AddTask, Cancel, GetQuote, GetSnapshot, Rejected, TaskLayerRequest
from opportune.schemas.solve import SolveOptions, SolveReply, SolveRequest
from opportune.schemas.state import RobotState

from .core import MAX_ACTIVE_TASKS, TaskLayer
from .journal import Journal, JournalError

log = logging.getLogger("opportune.task")
JSON = "application/json"


class TaskConfig(PeerConfig, kw_only=True, forbid_unknown_fields=True):
    map: str = "office"
    options: SolveOptions = SolveOptions(time_limit_s=2.0, gap=0.05)
    # how long to wait for the scheduler beyond the solver's time limit
    solve_slack_s: Annotated[float, msgspec.Meta(gt=0, le=600)] = 5.0
    scheduler_peer: str = "scheduler"  # the scheduler's peer name (its liveliness token)
    subtask_peer: str = "subtask"  # the subtask layer's peer name (its liveliness token)
    # The journal: a path, or "" for <journal_folder>/<deployment>-<robot>-<name>.sqlite,
    # or "none" for no journal (a restart then starts with an empty pool).
    journal: str = ""
    journal_folder: str = "journal"
    deployment: str = ""  # the deployment file, naming the journal
    # Tasks not over the pool holds at most; more are rejected ("pool_full").
    max_active_tasks: Annotated[int, msgspec.Meta(ge=1, le=10_000)] = MAX_ACTIVE_TASKS
    # Requests answered after one save, at most (the rest wait for the next save).
    batch: Annotated[int, msgspec.Meta(ge=1, le=10_000)] = 64


def journal_path(config: TaskConfig) -> Path | None:
    if config.journal == "none":
        return None
    if config.journal:
        return Path(config.journal)
    stem = Path(config.deployment).stem if config.deployment else "deployment"
    return Path(config.journal_folder) / f"{stem}-{config.robot}-{config.name}.sqlite"


class TaskPeer:
    def __init__(self, rt: Runtime, config: TaskConfig) -> None:
        self.rt = rt
        self.config = config
        self.core = TaskLayer(
            find_map(config.map), config.robot, config.options, max_active=config.max_active_tasks
        )
        self.solves: queue.Queue[SolveRequest | None] = queue.Queue()
        self.worker = threading.Thread(target=self._solver, name="solve-client", daemon=True)
        self.worker.start()
        self.journal: Journal | None = None
        self.started = False
        self.answers: list[tuple[zenoh.Query, bytes]] = []  # replies waiting for the next save
        s = rt.session
        watched = {rt.keys.alive(config.scheduler_peer), rt.keys.alive(config.subtask_peer)}
        self.entities = [
            s.declare_queryable(rt.keys.task_service(), rt.enqueue("request")),
            s.declare_subscriber(rt.keys.state(), rt.enqueue("state")),
            *(s.liveliness().declare_subscriber(k, rt.enqueue("alive"), history=True) for k in watched),
        ]

    def _start(self) -> None:
        """Once the mission clock is known: open this mission's journal and take
        back what a previous task layer of the mission left in it."""
        self.started = True
        path = journal_path(self.config)
        if path is None:
            log.warning("no journal (journal = \"none\"): a restart starts with an empty pool")
            return
        assert self.rt.clock is not None
        try:
            self.journal = Journal(path, self.rt.clock.epoch)
            saved = self.journal.load()
        except (JournalError, OSError) as exc:
            # Accepting tasks that could not be kept would be lying to their owners.
            log.error("cannot use the journal: %s; stopping", exc)
            raise SystemExit(1) from None
        if saved is not None:
            self.core.restore(saved, self.rt.now_s())
        log.info("journal %s%s", path, " (restored)" if saved is not None else "")

    # -- inputs, on the main loop -------------------------------------------
    def handle(self, kind: str, item: Any) -> None:
        if not self.started:
            self._start()
        now = self.rt.now_s()
        if kind == "request":
            self._request(item, now)
            if len(self.answers) < self.config.batch and not self.rt.queue.empty():
                return  # more are queued: answer them together, after one save
        elif kind == "state":
            try:
                state = decode(item.payload.to_bytes(), RobotState)
            except DecodeError as exc:
                self.rt.reject("a robot state", exc)
                return
            self.core.on_state(state, now)
        elif kind == "alive":
            present = item.kind == zenoh.SampleKind.PUT
            name = str(item.key_expr).rsplit("/", 1)[-1]
            log.info("%s %s", name, "is alive" if present else "is gone")
            if name == self.config.scheduler_peer:
                self.core.on_scheduler(present, now)
            if name == self.config.subtask_peer:
                self.core.on_robot(present, now)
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
            self.rt.reject("a task-layer request", exc)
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
        if isinstance(reply, Rejected):
            self.rt.reject("a task-layer request", "; ".join(f"{e.where}: {e.detail}" for e in reply.errors))
        # Answered at the next flush: after the journal has the change and the
        # pool is published, so the user layer sees it no later than the answer.
        self.answers.append((query, encode(reply)))

    def tick(self) -> None:
        if not self.started:
            self._start()
        self._flush(self.rt.now_s())

    # -- outputs ------------------------------------------------------------
    def _flush(self, now: int) -> None:
        out = self.core.step(now)
        said = out.pool_changed or out.commands or out.solve or out.decisions or self.answers
        if self.journal is not None and said:
            self.journal.save(self.core.saved())  # before anything is said about it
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
        answers, self.answers = self.answers, []
        for query, body in answers:
            query.reply(self.rt.keys.task_service(), body, encoding=JSON)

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
        self._flush(self.rt.now_s())  # answer what is queued: nothing left unanswered
        self.solves.put(None)
        if self.journal is not None:
            self.journal.close()


def main(argv: list[str] | None = None) -> int:
    return serve(argv, TaskConfig, "task", TaskPeer)


if __name__ == "__main__":
    sys.exit(main())
