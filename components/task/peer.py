"""The task layer as a layer peer.

Roles (``components/layer``; a deployment file may point any elsewhere):

- ``above`` ``srv/tasks``: a queryable for :class:`AddTask` / :class:`Cancel`
  from the user layer (answered Accepted or Rejected once the pool holds the
  change), and :class:`GetSnapshot` from clients such as ``opportune status``;
- ``below_state`` ``data/state``: the robot's generalized state;
- ``solve`` ``srv/solve``: one ask per solve, never waited for (a solve takes
  up to the time limit): the reply comes back to the main loop;
- ``below`` ``data/command``: commands down; ``up`` ``data/pool`` and
  ``schedule`` ``data/schedule``: the pool and the schedule, up;
  ``events`` ``data/events`` (the monitor's opportunities and failures),
  ``decisions`` ``data/decisions`` (each decision with its cause),
  ``solve_requests`` and ``solve_replies`` ``data/solve/*`` (for the recorder);
- watches ``solver_alive`` and ``below_alive`` (``alive/subtask``): the
  schedule in force stays while the scheduler is gone; the subtask layer gone
  is a failure of the subtask it was running (core.py).

Durability: the pool is saved in a SQLite journal (journal.py) after every
change and before anything is said about it: before a request is answered
(so "accepted" means "on disk"), a command is sent or the pool is published.
Requests that arrive together are answered together after one save (one
fsync for a burst, not one each).  A save that fails (a full disk) changes
nothing: the core goes back to the journal's last save, the batch's change
requests are answered ``rejected`` (``storage_unavailable``), nothing is
published or commanded, and the layer goes on by itself once a save reaches
the disk again (storage.py).  With ``republish_s`` the last pool and
schedule published go out again at that period (already said, so already
saved), for layers that attach later, such as ``opportune observe``.
"""

from __future__ import annotations

import logging
import sys
from pathlib import Path
from typing import Annotated, Literal, TypeVar

import msgspec
import zenoh

from opportune.components.domain.building import find_map
from opportune.components.runtime.datadir import data_dir
from opportune.layer import (
    Layer,
    LayerConfig,
    Link,
    Upward,
    answers,
    asks,
    publishes,
    run_layer,
    subscribes,
    watches,
)
from opportune.schemas import topics
from opportune.schemas.commands import StartSubtask
from opportune.schemas.common import Error
from opportune.schemas.requests import (
    AddTask,
    Cancel,
    GetQuote,
    GetSnapshot,
    Rejected,
    TaskLayerReply,
    TaskLayerRequest,
)
from opportune.schemas.solve import SolveOptions, SolveReply, SolveRequest
from opportune.schemas.state import RobotState

from .core import MAX_ACTIVE_TASKS, TaskLayer
from .journal import Journal, JournalError
from .quotas import Quotas
from .storage import Storage

log = logging.getLogger("opportune.task")
M = TypeVar("M")  # what an Upward carries


# its roles, typed by their topics: mypy checks each handler and what it sends against them
SERVICE = answers(topics.TASK_SERVICE)  # above: add, cancel, snapshot, quote
POOL_SNAPSHOT = answers(topics.POOL_SERVICE)  # pool: the snapshot alone, for those who may only read
COMMANDS = publishes(topics.COMMAND)  # below: start or interrupt a subtask
STATE = subscribes(topics.STATE)  # below_state: the robot's state
ROBOT = watches("subtask")  # below_alive: the subtask layer's token
SOLVE = asks(topics.SOLVE_SERVICE)  # solve: the scheduler
SCHEDULER = watches("scheduler")  # solver_alive: its token
POOL = publishes(topics.POOL)  # up: the task pool
SCHEDULE = publishes(topics.SCHEDULE)  # schedule: the plan in force
EVENTS = publishes(topics.EVENTS)  # events: what the monitor saw
DECISIONS = publishes(topics.DECISIONS)  # decisions: each repair's, with its reasons
SOLVE_REQUESTS = publishes(topics.SOLVE_REQUEST)  # solve_requests: each solve asked, for the recorder
SOLVE_REPLIES = publishes(topics.SOLVE_REPLY)  # solve_replies: and its reply


class TaskConfig(LayerConfig, kw_only=True, forbid_unknown_fields=True):
    map: str = "office"
    options: SolveOptions = SolveOptions(time_limit_s=2.0, gap=0.05)
    # how long to wait for the scheduler beyond the solver's time limit
    solve_slack_s: Annotated[float, msgspec.Meta(gt=0, le=600)] = 5.0
    # The journal: a path, or "" for <journal_folder>/<deployment>-<robot>-<name>.sqlite,
    # or "none" for no journal (a restart then starts with an empty pool).
    journal: str = ""
    # "": the data folder's journal/ (runtime/datadir.py), as for `opportune up`; it was the
    # working folder's, so a peer started by hand or a test left journals wherever it ran
    journal_folder: str = ""
    deployment: str = ""  # the deployment file, naming the journal
    # Tasks not over the pool holds at most; more are rejected ("pool_full").
    max_active_tasks: Annotated[int, msgspec.Meta(ge=1, le=10_000)] = MAX_ACTIVE_TASKS
    # Tasks not done one owner, or one client (a certificate's common name under the secure
    # profile), may hold; beyond, a request is rejected ("quota_full", naming whose). 0: no quota.
    quota_per_owner: Annotated[int, msgspec.Meta(ge=0, le=10_000)] = 0
    quota_per_client: Annotated[int, msgspec.Meta(ge=0, le=10_000)] = 0
    # Requests answered after one save, at most (the rest wait for the next save).
    batch: Annotated[int, msgspec.Meta(ge=1, le=10_000)] = 64
    # The last pool and schedule again every this many real seconds (0: only when they change).
    republish_s: Annotated[float, msgspec.Meta(ge=0, le=3600)] = 0.0
    # The repair policy when no plan holds every task: the one that weighs what it loses
    # ("weighed", the default since 0.3.0: the better on the bench's mornings and the
    # second generator's, docs/policies.md), the slides' ("slides", the reference), or the
    # weighed one choosing by futures sampled from the pool's own history ("lookahead").
    policy: Literal["slides", "weighed", "lookahead"] = "weighed"
    ROLES = {
        "above": SERVICE,
        "pool": POOL_SNAPSHOT,
        "below": COMMANDS,
        "below_state": STATE,
        "below_alive": ROBOT,
        "solve": SOLVE,
        "solver_alive": SCHEDULER,
        "up": POOL,
        "schedule": SCHEDULE,
        "events": EVENTS,
        "decisions": DECISIONS,
        "solve_requests": SOLVE_REQUESTS,
        "solve_replies": SOLVE_REPLIES,
    }


def journal_path(config: TaskConfig) -> Path | None:
    if config.journal == "none":
        return None
    if config.journal:
        return Path(config.journal)
    stem = Path(config.deployment).stem if config.deployment else "deployment"
    folder = Path(config.journal_folder) if config.journal_folder else data_dir() / "journal"
    return folder / f"{stem}-{config.robot}-{config.name}.sqlite"


class TaskPeer(Layer):
    Config = TaskConfig

    def __init__(self, link: Link, config: TaskConfig) -> None:
        super().__init__(link, config)
        self.rt = link.rt
        self.map = find_map(config.map)
        self.core = self._new_core()
        self.storage: Storage | None = None  # the journal, once the mission clock is known
        # requests answered at the next flush, after the save: (query, request, reply)
        self.answers: list[tuple[zenoh.Query, TaskLayerRequest, TaskLayerReply]] = []
        self.pool_asked: list[zenoh.Query] = []  # srv/pool: answered at the flush, from what is saved
        period = config.republish_s or float("inf")
        self.pool_up = link.upward(POOL, period)
        self.schedule_up = link.upward(SCHEDULE, period)
        # Whether this peer has ever heard the scheduler's token (set before the
        # watch below, whose first call may come at once): a solve that nothing
        # serves then says whether the scheduler is unheard here (not running, or
        # no link between the two peers: docs/zenoh.md) or heard while its
        # srv/solve is not.
        self.scheduler_heard = False
        link.answer(SERVICE, self.on_request)
        link.answer(POOL_SNAPSHOT, self.on_pool)
        link.receive(STATE, self.on_state)
        link.watch(ROBOT, self.on_robot)
        link.watch(SCHEDULER, self.on_scheduler)

    def start(self, now: float) -> None:
        """Once the mission clock is known: open this mission's journal and take
        back what a previous task layer of the mission left in it."""
        path = journal_path(self.config)
        if path is None:
            log.warning('no journal (journal = "none"): a restart starts with an empty pool')
            return
        assert self.rt.clock is not None
        try:
            journal = Journal(path, self.rt.clock.epoch)
            saved = journal.load()
        except (JournalError, OSError) as exc:
            # Accepting tasks that could not be kept would be lying to their owners,
            # and resuming from a journal that lost some would take back what they were told.
            log.error("cannot use the journal: %s; stopping", exc)
            raise SystemExit(1) from None
        self.storage = Storage(journal, saved)
        if saved is not None:
            self.core.restore(saved, self.rt.now_s())
        log.info("journal %s%s", path, " (restored)" if saved is not None else "")

    def _new_core(self) -> TaskLayer:
        c = self.config
        quotas = Quotas(per_owner=c.quota_per_owner, per_client=c.quota_per_client)
        return TaskLayer(self.map, c.robot, c.options, max_active=c.max_active_tasks, policy=c.policy, quotas=quotas)

    # -- inputs, on the main loop -------------------------------------------
    def on_request(self, request: TaskLayerRequest, query: zenoh.Query) -> None:
        now = self.rt.now_s()
        match request:
            case AddTask(task=task):
                reply: TaskLayerReply = self.core.add(task, now)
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
        self.answers.append((query, request, reply))
        if len(self.answers) < self.config.batch and self.link.pending():
            return  # more are queued: answer them together, after one save
        self._flush(now)

    def on_pool(self, request: GetSnapshot, query: zenoh.Query) -> None:
        """srv/pool: a snapshot, as srv/tasks gives one, for those who may not change the pool."""
        self.pool_asked.append(query)
        self._flush(self.rt.now_s())

    def _answer_pool(self, now: int) -> None:
        asked, self.pool_asked = self.pool_asked, []
        for query in asked:
            self.link.reply(POOL_SNAPSHOT, query, self.core.snapshot(now))

    def on_state(self, state: RobotState, sample: zenoh.Sample) -> None:
        now = self.rt.now_s()
        self.core.on_state(state, now)
        self._flush(now)

    def on_robot(self, present: bool, key: str) -> None:
        now = self.rt.now_s()
        log.info("%s %s", key.rsplit("/", 1)[-1], "is alive" if present else "is gone")
        self.core.on_robot(present, now)
        self._flush(now)

    def on_scheduler(self, present: bool, key: str) -> None:
        now = self.rt.now_s()
        self.scheduler_heard |= present
        log.info("%s %s", key.rsplit("/", 1)[-1], "is alive" if present else "is gone")
        self.core.on_scheduler(present, now)
        self._flush(now)

    def on_solved(self, result: SolveReply | Error) -> None:
        now = self.rt.now_s()
        if isinstance(result, SolveReply):
            self.link.publish(SOLVE_REPLIES, result)
            self.core.on_solve_reply(result, now)
        else:
            log.error("solve failed: %s%s", result.detail, self._unserved(result))
            self.core.on_solve_failed(result)
        self._flush(now)

    def _unserved(self, error: Error) -> str:
        if error.code != "unavailable":
            return ""
        if self.scheduler_heard:
            return " (the scheduler's token is heard here, its srv/solve is not)"
        return " (the scheduler's token was never heard here: it is not running, or no link reaches it)"

    def tick(self, now: float) -> None:
        if self.storage is not None and not self.storage.retry_due():
            return  # saves fail: try again on the next input, or after a while
        self._flush(self.rt.now_s())

    # -- outputs ------------------------------------------------------------
    def _flush(self, now: int) -> None:
        out = self.core.step(now)
        said = out.pool_changed or out.commands or out.solve or out.decisions or self.answers
        if self.storage is not None and said:
            failed = self.storage.save(self.core.saved())  # before anything is said about it
            if failed is not None:
                self._roll_back(failed, now)
                return
        for note in out.notes:
            log.info("%s", note)
        for cmd in out.commands:
            what = (
                f"start {cmd.subtask.id}" if isinstance(cmd, StartSubtask) else f"interrupt {cmd.subtask_id}"
            )
            log.info("command: %s", what)
            self.link.publish(COMMANDS, cmd)
        for event in out.events:
            log.info("event: %s %s (%s)", type(event).__name__.lower(), event.parameter, event.detail)
            self.link.publish(EVENTS, event)
        for decision in out.decisions:
            self.link.publish(DECISIONS, decision)
        if out.pool_changed:
            self.pool_up.offer(self.core.task_pool(now), changed=True)
            self.schedule_up.offer(self.core.pool.kept.schedule, changed=True)
        else:  # the last ones again, when republish_s says (they were said, so saved)
            _again(self.pool_up)
            _again(self.schedule_up)
        if out.solve is not None:
            self._solve(out.solve)
        answers, self.answers = self.answers, []
        for query, _, reply in answers:
            self.link.reply(SERVICE, query, reply)
        self._answer_pool(now)

    def _roll_back(self, failed: str, now: int) -> None:
        """A save failed: nothing of it is said, and nothing of it lingers to be
        said later.  The core goes back to the last save on disk (as a restart
        would; the peers' presence as it is now), the change requests of the
        batch are refused, and what only reads is answered from that core."""
        assert self.storage is not None
        self.core = self.storage.rolled_back(self._new_core(), self.core, now)
        answers, self.answers = self.answers, []
        refused = Rejected(errors=[self.storage.error(failed)])
        changes = 0
        for query, request, _ in answers:
            match request:
                case GetSnapshot():
                    reply: TaskLayerReply = self.core.snapshot(now)
                case GetQuote(task=task):
                    reply = self.core.quote(task, now)
                case _:
                    reply, changes = refused, changes + 1
            self.link.reply(SERVICE, query, reply)
        self._answer_pool(now)
        self.storage.refused(changes)

    # -- the solve client -----------------------------------------------------------
    def _solve(self, request: SolveRequest) -> None:
        # Queries are not recorded: publish both sides for the recorder (replay --check).
        self.link.publish(SOLVE_REQUESTS, request)
        timeout = request.options.time_limit_s + self.config.solve_slack_s
        self.link.ask(SOLVE, request, timeout, self.on_solved)

    def close(self) -> None:
        self._flush(self.rt.now_s())  # answer what is queued: nothing left unanswered
        if self.storage is not None:
            self.storage.journal.close()


def _again(up: Upward[M]) -> None:
    """The last state offered again, when ``republish_s`` says (it was said, so saved)."""
    if up.last is not None and up.due():
        up.offer(up.last)


def main(argv: list[str] | None = None) -> int:
    return run_layer(argv, TaskPeer, "task")


if __name__ == "__main__":
    sys.exit(main())
