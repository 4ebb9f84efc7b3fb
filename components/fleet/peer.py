"""The fleet layer as a layer peer (docs/fleet.md).

- queryable ``opportune/<fleet>/srv/user``: the same :class:`Submit` /
  :class:`Cancel` as a robot's user layer, answered :class:`Accepted`
  ``{task_id, robot}`` or :class:`Rejected`, so ``opportune submit --robot
  <fleet>`` works as it does on one robot (the peer is named ``user``);
- for each new request, every reachable robot is asked its price at once:
  ``srv/tasks`` :class:`GetQuote` (the solve its task layer would send now,
  without the task and with it), then both at once to its ``srv/solve``; every
  question carries what is left of ``quote_timeout_s``, and a robot whose
  price is not back by then is skipped, so a request waits for the slowest
  quote, not the sum.  The request goes to the best robot's ``srv/user`` (the
  next one if it refuses);
- liveliness ``opportune/<robot>/alive/*``: a robot whose scheduler, task or
  user layer is gone (its host's link cut, say) is not asked at all; when it
  is back, its task layer's snapshot tells the fleet what became of its tasks
  meanwhile (statuses published across a cut link are lost);
- subscribers ``opportune/<robot>/data/status/*``: each robot's statuses, turned
  into the fleet's own (``opportune/<fleet>/data/status/<task>``); a task its
  robot gave up is offered to the others the same way;
- publishes ``opportune/<fleet>/data/assignments``: every :class:`Assignment`.

On start (a restart after a crash, say), before it answers any submit or cancel, the fleet
reads every robot's pool (its task layer's snapshot) and takes back the tasks its hand-offs
made there (``Fleet.take_back``): their statuses are published again, and new ids count on
past the highest seen.  Requests that come meanwhile are held, in order, until every robot is
read or ``recover_timeout_s`` has passed; a robot not read by then is read when it comes (its
tokens back, or every few seconds), its tasks taken back then: until then the fleet does not
know them, keeps what that robot says of them for when it does, and answers a cancel of a task
it does not know "unavailable" (try again) rather than "unknown".

Assignments are made one at a time, on one worker thread: each quote sees the
pools as the previous assignment left them.  The core is touched only on the
main loop; the worker sends the questions (``Asker.ask_then``, the one way to
ask, whose answers come back on its own queue) and hands its outcome back.
Each robot's keys are roles of their own (``r1.user``, ``r1.tasks``,
``r1.solve``, ``r1.status``, ``r1.alive``), so the fleet's access-control
rules cover exactly them.
"""

from __future__ import annotations

import functools
import logging
import queue
import random
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Annotated, Any, Literal

import msgspec
import zenoh

from opportune.components.domain.building import find_map
from opportune.components.domain.catalog import find_catalog
from opportune.components.runtime.wire import SUBMIT_FIELDS, older_peer_refused
from opportune.components.task.quotas import Quotas
from opportune.components.user.core import Faults
from opportune.components.user.once import Again, Waits
from opportune.layer import (
    Layer,
    LayerConfig,
    Link,
    Use,
    answers,
    asks,
    publishes,
    run_layer,
    subscribes,
    watches,
)
from opportune.schemas import topics
from opportune.schemas.common import Error
from opportune.schemas.fleet import Assignment, Policy, RobotQuote
from opportune.schemas.keys import Keys, chunk
from opportune.schemas.names import NAME_MAX
from opportune.schemas.pool import Snapshot
from opportune.schemas.records import Liveliness
from opportune.schemas.requests import (
    Accepted,
    Cancel,
    GetHistory,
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
from opportune.schemas.version import EARLIER

from .core import Deferred, Fleet, Forward, Move, price, rank

log = logging.getLogger("opportune.fleet")

# its own roles, typed by their topics: mypy checks each handler and what it sends against them
SERVICE = answers(topics.USER_SERVICE)  # above: submit, cancel, history, for the whole fleet
SNAPSHOT = answers(topics.TASK_SERVICE)  # snapshot: the fleet's pool
POOL_SNAPSHOT = answers(topics.POOL_SERVICE)  # pool: the same, for those who may only read
STATUS = publishes(topics.STATUS)  # up: each fleet task's status
ASSIGNMENTS = publishes(topics.ASSIGNMENTS)  # assignments: each placement, with its quotes
REFUSED = publishes(topics.REFUSED)  # refused: what did not decode (Link.refused publishes it)


@dataclass(frozen=True)
class RobotRoles:
    """What the fleet does in one robot's namespace: roles ``<robot>.user``, ``.tasks``,
    ``.solve``, ``.status``, ``.alive``.  Each robot's are uses of their own (the link finds
    a role by its use), typed by their topics like the fleet's own roles."""

    user: Use[UserRequest, UserReply]
    tasks: Use[TaskLayerRequest, TaskLayerReply]
    solve: Use[SolveRequest, SolveReply]
    status: Use[TaskStatus, None]
    alive: Use[Liveliness, None]

    def named(self, robot: str) -> dict[str, Use]:
        """The roles by their names on the link."""
        return {f"{robot}.{suffix}": use for suffix, use in vars(self).items()}


@functools.cache
def robot_roles(robot: str) -> RobotRoles:
    """``robot``'s roles: the same uses for the config that declares them and the peer that uses them."""
    return RobotRoles(user=asks(topics.USER_SERVICE), tasks=asks(topics.TASK_SERVICE),
                      solve=asks(topics.SOLVE_SERVICE), status=subscribes(topics.STATUS), alive=watches())  # fmt: skip

NEEDED = frozenset({"scheduler", "task", "user"})  # a robot's layers a quote and a submit go to
# what a pricing asked: the robot's quote, then its pool solved without the task and with it
Asked = Literal["quote", "without", "with"]
UNSURE_READ_S = 5.0  # how often the pool of a robot that did not answer a hand-off is read, until it comes


class FleetConfig(LayerConfig, kw_only=True, forbid_unknown_fields=True):
    # their namespaces: each a chunk of its keys (no ':', which a Name allows), checked below
    robots: Annotated[list[Annotated[str, msgspec.Meta(min_length=1, max_length=NAME_MAX)]],
                      msgspec.Meta(min_length=1, max_length=64)]  # fmt: skip
    map: str = "office"
    catalog: str = "default"
    policy: Policy = "cost"
    seed: int = 0  # of the random policy's draws
    max_moves: Annotated[int, msgspec.Meta(ge=0, le=64)] = 2  # how often one task may change robots
    # one robot's whole quote: its task layer's answer and both solves
    quote_timeout_s: Annotated[float, msgspec.Meta(gt=0, le=600)] = 15.0
    submit_timeout_s: Annotated[float, msgspec.Meta(gt=0, le=60)] = 5.0
    # How often a hand-off to one robot is sent when it gets no answer (the same request id each
    # time: the robot answers a retry as it did the first) before the next robot is offered it.
    submit_attempts: Annotated[int, msgspec.Meta(ge=1, le=10)] = 3
    # Tasks not over one owner, or one client, may hold in the whole fleet (0: no quota); each
    # robot's task layer may have its own, per robot.
    quota_per_owner: Annotated[int, msgspec.Meta(ge=0, le=100_000)] = 0
    quota_per_client: Annotated[int, msgspec.Meta(ge=0, le=100_000)] = 0
    # the solver options of the quotes; None: each robot's own (its task layer's)
    quote_options: SolveOptions | None = None
    # ... or only their gap: an added cost is the difference of two objectives, and
    # a 5 % gap on each is more than the differences between robots (bench fleet:
    # exact quotes ended the ten-robot stream lower, with more done); None: the robots'
    quote_gap: Annotated[float, msgspec.Meta(ge=0, le=1)] | None = 0.0
    # How long a starting fleet holds submits and cancels while it reads its robots' pools
    # (it takes back the tasks it handed them); a robot not read by then is read when it comes.
    recover_timeout_s: Annotated[float, msgspec.Meta(gt=0, le=600)] = 10.0
    ROLES = {
        "above": SERVICE,
        "snapshot": SNAPSHOT,
        "pool": POOL_SNAPSHOT,
        "up": STATUS,
        "assignments": ASSIGNMENTS,
        "refused": REFUSED,
    }

    def __post_init__(self) -> None:
        super().__post_init__()
        for k, robot in enumerate(self.robots):  # the rule of every key (and of a deployment file's names)
            chunk(robot, f"robots[{k}]: robot")  # a ValueError: msgspec says it as the config's

    def roles(self) -> dict[str, tuple[Use, str]]:
        """The fleet's own roles, and each robot's: ``<robot>.user``, ``.tasks``, ``.solve``, ``.status``, ``.alive``."""
        own = super().roles()
        for robot in self.robots:
            keys = Keys(robot)
            own.update({name: (use, use.default(keys)) for name, use in robot_roles(robot).named(robot).items()})
        return own


Config = FleetConfig


@dataclass
class Job:
    task_id: str
    task: Task
    candidates: tuple[str, ...]
    query: zenoh.Query | None = None  # a new request's caller, answered when it is placed
    move: Move | None = None
    submit: Submit | None = None  # the client's submit (its request id: every retry that waits is answered too)
    hand_off: str | None = None  # the request id of the hand-off to the robots (Fleet.hand_off_id)
    client_request_id: str | None = None  # the client's, carried by the hand-off (a restarted fleet reads it back)


@dataclass
class Pricing:
    """One robot's quote under way: its task layer's answer, then its two solves."""

    robot: str
    started: float
    quote: Quote | None = None
    replies: dict[str, SolveReply] = field(default_factory=dict)
    asked_s: float = 0.0  # how long its task layer took to answer
    result: RobotQuote | None = None


class FleetPeer(Layer):
    Config = FleetConfig

    def __init__(self, link: Link, config: FleetConfig) -> None:
        super().__init__(link, config)
        if config.robot in config.robots:
            raise ValueError(f"the fleet's own namespace {config.robot!r} is not one of its robots (robots)")
        self.rt = link.rt
        quotas = Quotas(per_owner=config.quota_per_owner, per_client=config.quota_per_client)
        self.core = Fleet(config.robots, find_catalog(config.catalog), find_map(config.map),
                          config.policy, config.max_moves, quotas)  # fmt: skip
        self.rng = random.Random(config.seed)  # the worker's alone
        self.jobs: queue.Queue[Job | None] = queue.Queue()
        self.present: dict[str, set[str]] = {r: set() for r in config.robots}  # the main loop's
        self.reachable: frozenset[str] = frozenset()  # replaced whole by the main loop, read by the worker
        self.cancels = ThreadPoolExecutor(max_workers=1, thread_name_prefix="cancel")
        self.robot_roles = {robot: robot_roles(robot) for robot in config.robots}
        for roles in self.robot_roles.values():  # declared here, once: the worker and the main loop both ask
            for use in (roles.user, roles.tasks, roles.solve):
                link.asker(use)
        self.worker = threading.Thread(target=self._work, name="assign", daemon=True)
        self.worker.start()
        link.answer(SERVICE, self._request, refuse=lambda e: Rejected(errors=[e]))
        link.answer(SNAPSHOT, self._snapshot, refuse=lambda e: Rejected(errors=[e]))
        link.answer(POOL_SNAPSHOT, lambda request, query: self.core.snapshot(self.rt.config.robot, self.rt.now_s()))
        for robot, roles in self.robot_roles.items():
            link.receive(roles.status, functools.partial(self._robot_status, robot))
            link.watch(roles.alive, functools.partial(self._alive, robot))
        self.placed = link.inbox(self._placed)  # the worker's outcomes
        self.unsure_of = link.inbox(self._unsure)  # robots that did not answer a hand-off
        self.unsure: set[str] = set()  # robots that did not answer a hand-off: their pools are read until one comes
        self.next_read = 0.0  # monotonic time of the next read of their pools
        # Taking back what the robots hold (a restarted fleet knows nothing of its tasks):
        self.unread: set[str] = set(config.robots)  # robots whose pools were not read since the start
        self.reading: set[str] = set()  # robots whose pools are being read
        self.held: list[tuple[UserRequest, zenoh.Query]] = []  # submits and cancels until they are read
        self.recovered = False
        self.recover_until = time.monotonic() + config.recover_timeout_s
        self.next_recover = 0.0

    # -- the main loop ------------------------------------------------------------
    def _robot_status(self, robot: str, status: TaskStatus, sample: zenoh.Sample) -> None:
        self._status(robot, status)

    def _status(self, robot: str, status: TaskStatus) -> None:
        now = self.rt.now_s()
        statuses, move = self.core.on_status(robot, status, now)
        self._publish(statuses)
        if move is not None:
            log.info("%s: %s; offered to %s", move.task_id, move.reason, ", ".join(move.candidates))
            self.jobs.put(Job(task_id=move.task_id, task=self.core.priced_task(move.task_id, now),
                              candidates=move.candidates, move=move,
                              hand_off=self.core.hand_off_id(self.rt.config.robot, move.task_id),
                              client_request_id=self.core.tasks[move.task_id].client_request_id))  # fmt: skip

    def _alive(self, robot: str, up: bool, key: str) -> None:
        """A token of one of the robot's layers came or went: is the robot reachable?"""
        peer = key.rsplit("/", 1)[-1]
        layers = self.present[robot]
        (layers.add if up else layers.discard)(peer)
        was = robot in self.reachable
        reachable = layers >= NEEDED
        if reachable == was:
            return
        self.reachable = self.reachable | {robot} if reachable else self.reachable - {robot}
        log.info("%s is %s", robot, "reachable" if reachable else f"not reachable ({peer} gone)")
        if reachable and (robot in self.unsure or robot in self.unread or any(r == robot for r, _ in self.core.by_robot)):
            # back: what became of our tasks there meanwhile is in its pool
            self._read(robot)

    def _read(self, robot: str) -> None:
        """Ask for ``robot``'s pool (its task layer's snapshot), unless it is being asked already."""
        if robot in self.reading:
            return
        self.reading.add(robot)
        self.link.ask(self.robot_roles[robot].tasks, GetSnapshot(), self.config.submit_timeout_s,
                      functools.partial(self._read_back, robot))  # fmt: skip

    def _read_back(self, robot: str, answer: Any) -> None:
        self.reading.discard(robot)
        self._caught_up(robot, answer)

    def _recover(self) -> None:
        """Starting: read every robot's pool, every second, until all are read or the time is up."""
        if time.monotonic() >= self.next_recover:
            self.next_recover = time.monotonic() + 1.0
            for robot in sorted(self.unread):
                self._read(robot)
        if time.monotonic() >= self.recover_until:
            log.warning("%s not read within recover_timeout_s (%.0f s): their tasks are taken back when they come",
                        ", ".join(sorted(self.unread)), self.config.recover_timeout_s)  # fmt: skip
            self._recovered()

    def _recovered(self) -> None:
        """Every robot read (or the time is up): answer what waited, in order."""
        self.recovered = True
        if self.unread:  # their tasks' ids are not known: new ones past the gap
            self.core.skip_ahead()
        log.info("took back %d tasks from the robots' pools; new ids from f%d", len(self.core.taken), self.core.count + 1)
        held, self.held = self.held, []
        for request, query in held:
            reply = self._request(request, query)
            if reply is not None:
                self.link.reply(SERVICE, query, reply)

    def tick(self, now: float) -> None:
        if not self.recovered:
            self._recover()
        # a robot that did not answer may still hold its tokens (a frozen layer): read its pool
        # again every few seconds, until it comes, as well as when the robot is reachable again
        # (a robot not read since the start, too: its tasks are taken back when it answers)
        later = self.unsure | (self.unread if self.recovered else set())
        if later and time.monotonic() >= self.next_read:
            self.next_read = time.monotonic() + UNSURE_READ_S
            for robot in sorted(later):
                self._read(robot)

    def _unsure(self, robot: str) -> None:
        """A robot did not answer a hand-off, which went on to the next robot: read its pool
        (now, and again once it is reachable), to cancel there what it took meanwhile."""
        self.unsure.add(robot)
        self.next_read = time.monotonic() + UNSURE_READ_S
        self.link.ask(self.robot_roles[robot].tasks, GetSnapshot(), self.config.submit_timeout_s,
                      functools.partial(self._caught_up, robot))  # fmt: skip

    def _caught_up(self, robot: str, answer: Any) -> None:
        if not isinstance(answer, Snapshot):
            log.warning("%s is back, but its pool did not come: %s", robot, answer)
            return
        self.unsure.discard(robot)
        if robot in self.unread:  # the first read since the start: the fleet's tasks there are taken back
            self.unread.discard(robot)
            statuses = self.core.take_back(self.rt.config.robot, robot, answer.pool.tasks, self.rt.now_s())
            log.info("%s read: %d of its tasks taken back (%d statuses)", robot,
                     sum(1 for c in self.core.taken.values() for p in c if p.robot == robot), len(statuses))  # fmt: skip
            self._publish(statuses)
            if not self.unread and not self.recovered:
                self._recovered()
        for robot_task_id, why in self.core.strays(robot, answer.pool.tasks):
            # held twice otherwise: the robot took a hand-off it did not answer in time
            log.warning("%s holds %s, which it did not answer for: cancelling it there (%s)", robot, robot_task_id, why)
            self.cancels.submit(self.link.ask_now, self.robot_roles[robot].user,
                                Cancel(task_id=robot_task_id, reason=why), self.config.submit_timeout_s)  # fmt: skip
        ours = [p for p in answer.pool.tasks if (robot, p.task.id) in self.core.by_robot]
        log.info("%s is back: %d of our tasks there, their states from its pool (%s)", robot, len(ours),
                 ", ".join(f"{p.task.id} {p.state}" for p in ours))  # fmt: skip
        for pooled in ours:
            status = TaskStatus(task_id=pooled.task.id, state=pooled.state, t_s=pooled.since_s,
                                expected_start_s=pooled.expected_start_s, expected_end_s=pooled.expected_end_s,
                                reason=pooled.reason)  # fmt: skip
            self._status(robot, status)

    def _snapshot(self, request: TaskLayerRequest, query: zenoh.Query) -> TaskLayerReply:
        if isinstance(request, GetSnapshot):
            return self.core.snapshot(self.rt.config.robot, self.rt.now_s())
        return Rejected(errors=[Error(code="not_served", where=self.link.key(SNAPSHOT),
                                      detail="the fleet answers snapshots here; submit on srv/user")])  # fmt: skip

    def _request(self, request: UserRequest, query: zenoh.Query) -> UserReply | None:
        now = self.rt.now_s()
        if not self.recovered and isinstance(request, Submit | Cancel):
            self.held.append((request, query))  # answered once the robots' pools are read
            return None
        if isinstance(request, Cancel):
            return self._cancel(request, query)
        if isinstance(request, GetHistory):  # the requests it refused, whole
            return self.core.history.history()
        assert isinstance(request, Submit)
        match self.core.once.arrive(request.request_id, request.request, query):
            case Again(answer=answer):  # a retry of a request id: its first answer, nothing made
                return answer
            case Waits():
                return None  # answered with the first, when it is placed
        task_id, task = self.core.new_task(request.request, now, request.client, request.request_id)
        if isinstance(task, Faults):
            log.info("rejected %s for %s: %s", request.request.type, request.request.owner,
                     "; ".join(e.detail for e in task))  # fmt: skip
            self._publish(self.core.rejected(task_id, task, now, request.request))
            rejected = Rejected(errors=list(task), task_id=task_id)
            for waiting in self.core.once.answered(request.request_id, rejected, query):
                if waiting is not query:
                    self.link.reply(SERVICE, waiting, rejected)
            return rejected
        self.jobs.put(Job(task_id=task_id, task=task, candidates=tuple(self.config.robots), query=query,
                          submit=request, hand_off=self.core.hand_off_id(self.rt.config.robot, task_id),
                          client_request_id=request.request_id))  # fmt: skip
        return None  # answered when the task is placed

    def _cancel(self, request: Cancel, query: zenoh.Query) -> UserReply | None:
        match self.core.cancel(request.task_id):
            case Error(code="unknown_task") if self.unread:  # it may be on a robot not read since the start
                return Rejected(errors=[Error(code="unavailable", where="task_id",
                                              detail=f"the fleet has no task {request.task_id!r} yet: it has not read "
                                                     f"{', '.join(sorted(self.unread))} since it started; try again")])  # fmt: skip
            case Error() as error:
                return Rejected(errors=[error])
            case Deferred():
                return Accepted(task_id=request.task_id)  # being moved: cancelled where it lands
            case Forward(robot=robot, robot_task_id=robot_task_id):
                pass

        def answered(answer: Any) -> None:
            reply = (Rejected(errors=[answer]) if isinstance(answer, Error)
                     else Accepted(task_id=request.task_id, robot=robot) if isinstance(answer, Accepted)
                     else answer)  # fmt: skip
            self.link.reply(SERVICE, query, reply)

        self.link.ask(self.robot_roles[robot].user, Cancel(task_id=robot_task_id, reason=request.reason),
                      self.config.submit_timeout_s, answered)  # fmt: skip
        return None  # answered when the robot has

    def _placed(self, outcome: tuple[Job, str | None, str, list[RobotQuote]]) -> None:
        """The worker's outcome: the robot that took the job's task (and its id
        there), or None and why not."""
        now = self.rt.now_s()
        job, robot, said, quotes = outcome
        if robot is not None:
            assignment, statuses = self.core.assigned(job.task_id, robot, said, quotes, now)
        else:
            assignment, statuses = self.core.unassigned(job.task_id, quotes, said, now)
        self._announce(assignment)
        self._publish(statuses)
        if job.query is not None:
            reply: Accepted | Rejected = (
                Accepted(task_id=job.task_id, robot=robot)
                if robot is not None
                else Rejected(
                    errors=[Error(code="no_robot", detail=said, where="fleet")], task_id=job.task_id
                )
            )
            rid = job.submit.request_id if job.submit is not None else None
            for waiting in self.core.once.answered(rid, reply, job.query):  # and every retry that waited
                self.link.reply(SERVICE, waiting, reply)
            job.query = None  # a query is final once its last reference goes: the caller waits for that
        ft = self.core.tasks.get(job.task_id)
        if robot is not None and ft is not None and ft.owner_cancelled:  # cancelled while it moved
            self.cancels.submit(self.link.ask_now, self.robot_roles[robot].user,
                                Cancel(task_id=said, reason="cancelled by its owner"), self.config.submit_timeout_s)  # fmt: skip

    # -- outputs ------------------------------------------------------------------
    def _announce(self, a: Assignment) -> None:
        quoted = ", ".join(f"{q.robot}: {q.cost if q.cost is not None else q.detail}" for q in a.quotes)
        log.info("%s %s -> %s (%s)%s", a.action, a.task_id, a.robot or "nobody", a.reason,
                 f"; quotes {quoted}" if quoted else "")  # fmt: skip
        self.link.publish(ASSIGNMENTS, a)

    def _publish(self, statuses: list[TaskStatus]) -> None:
        for status in statuses:
            self.link.publish(STATUS, status, status.task_id)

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
            self.placed.post(outcome)
            del job, outcome  # the main loop holds the query now (see _placed)

    def _place(self, job: Job) -> tuple[Job, str | None, str, list[RobotQuote]]:
        start = time.monotonic()
        reachable = self.reachable
        away = [RobotQuote(robot=r, detail="not reachable: a layer of it is gone (its token)")
                for r in job.candidates if r not in reachable]  # fmt: skip
        candidates = tuple(r for r in job.candidates if r in reachable)
        quotes: list[RobotQuote] = []
        if self.config.policy in ("cost", "greedy"):
            quotes = self._quotes(job.task, candidates)
        priced_s = time.monotonic() - start
        order = rank(self.config.policy, quotes, candidates, self.rng)
        quotes = sorted(quotes + away, key=lambda q: job.candidates.index(q.robot))
        refused = [f"{q.robot}: {q.detail}" for q in quotes if q.cost is None]
        ft_client = job.submit.client if job.submit is not None else None
        submit = Submit(request=job.task.request, request_id=job.hand_off, client=ft_client,
                        client_request_id=job.client_request_id)  # fmt: skip
        for robot in order:
            answer = self._hand_off(robot, submit)
            if isinstance(answer, Accepted):
                slowest = max(quotes, key=lambda q: q.took_s, default=None)
                log.info("%s placed in %.3f s: quotes %.3f s (slowest %s, %.3f s), %s's submit %.3f s",
                         job.task_id, time.monotonic() - start, priced_s, slowest.robot if slowest else "-",
                         slowest.took_s if slowest else 0.0, robot, time.monotonic() - start - priced_s)  # fmt: skip
                return job, robot, answer.task_id, quotes
            detail = (
                answer.detail if isinstance(answer, Error) else "; ".join(e.detail for e in answer.errors)
            )
            refused.append(f"{robot} refused it: {detail}")
        return job, None, "; ".join(refused) or "no robot to offer it to", quotes

    def _hand_off(self, robot: str, submit: Submit) -> Any:
        """The submit to ``robot``'s user layer, sent again (the same request id) while it gets
        no answer, at most ``submit_attempts`` times.  Still none: the robot may hold the task
        (its answer was lost), so its pool is read once it answers (``_unsure``), to cancel
        there what the next robot then holds."""
        answer: Any = None
        for attempt in range(1, self.config.submit_attempts + 1):
            answer = self.link.ask_now(self.robot_roles[robot].user, submit, self.config.submit_timeout_s)
            if older_peer_refused(answer, SUBMIT_FIELDS):  # a 0.2.0 robot: it knows no request id
                log.warning("%s is of Opportune %s: handed %s without a request id", robot, EARLIER, submit.request_id)
                return self.link.ask_now(self.robot_roles[robot].user, Submit(request=submit.request),
                                         self.config.submit_timeout_s)  # fmt: skip
            if not (isinstance(answer, Error) and answer.code == "no_answer"):
                return answer
            log.warning("%s did not answer the hand-off %s (attempt %d of %d)", robot, submit.request_id,
                        attempt, self.config.submit_attempts)  # fmt: skip
        self.unsure_of.post(robot)
        return answer

    def _quotes(self, task: Task, robots: tuple[str, ...]) -> list[RobotQuote]:
        """Every robot's price at once, each within ``quote_timeout_s`` of now.

        The questions go out without waiting (``ask_then``); their answers land
        on one queue that this worker reads, so the asking of one robot never
        waits on another's, and the time is the slowest robot's, not the sum."""
        start = time.monotonic()
        deadline = start + self.config.quote_timeout_s
        answers: queue.Queue[tuple[str, Asked, Any]] = queue.Queue()
        pricing = {r: Pricing(robot=r, started=start) for r in robots}
        for robot in robots:
            self.link.asker(self.robot_roles[robot].tasks).ask_then(
                GetQuote(task=task), self.config.quote_timeout_s, functools.partial(_hand, answers, robot, "quote"))  # fmt: skip
        left = len(robots)
        while left:
            try:  # every question has its deadline: this wait is only a safety net
                robot, what, answer = answers.get(timeout=max(0.0, deadline - time.monotonic()) + 1.0)
            except queue.Empty:
                break
            p = pricing[robot]
            if p.result is not None:
                continue
            p.result = self._step(p, what, answer, deadline, answers)
            if p.result is not None:
                left -= 1
        for p in pricing.values():
            if p.result is None:
                p.result = RobotQuote(robot=p.robot, detail="no quote within quote_timeout_s",
                                      took_s=time.monotonic() - start)  # fmt: skip
        if pricing:  # where a pricing's time goes: the task layers' answers, then the solves
            asked = sorted(p.asked_s for p in pricing.values())
            whole = sorted(p.result.took_s for p in pricing.values() if p.result is not None)
            log.info("%s priced by %d robots in %.3f s: task layers answered in %.3f s (median) to %.3f s, "
                     "whole quotes %.3f s (median) to %.3f s", task.id, len(pricing), time.monotonic() - start,
                     asked[len(asked) // 2], asked[-1], whole[len(whole) // 2], whole[-1])  # fmt: skip
        return [pricing[r].result for r in robots]  # type: ignore[misc]

    def _step(self, p: Pricing, what: Asked, answer: Any, deadline: float,
              answers: queue.Queue[tuple[str, Asked, Any]]) -> RobotQuote | None:  # fmt: skip
        """One answer of a robot's quote: its price once it is complete, else None (more to come)."""
        took = time.monotonic() - p.started
        if what == "quote":
            if not isinstance(answer, Quote):
                why = (answer.detail if isinstance(answer, Error)
                       else "; ".join(e.detail for e in answer.errors) if isinstance(answer, Rejected)
                       else f"unexpected {type(answer).__name__}")  # fmt: skip
                return RobotQuote(robot=p.robot, detail=f"no quote: {why}", took_s=took)
            p.quote, p.asked_s = answer, took
            if self.config.policy == "greedy":  # no solve: inserted into the robot's plan
                from .insertion import insertion_quote  # the scheduler's timing: only this baseline loads it

                return insertion_quote(p.robot, answer, took_s=time.monotonic() - p.started)
            left = deadline - time.monotonic()
            if left <= 0:
                return RobotQuote(robot=p.robot, detail="no solve: the quote's time ran out", took_s=took)
            solves: tuple[tuple[Asked, SolveRequest], ...] = (("without", answer.without), ("with", answer.with_task))
            for which, request in solves:
                request = self._quoted(request)
                self.link.asker(self.robot_roles[p.robot].solve).ask_then(
                    request, left, functools.partial(_hand, answers, p.robot, which))  # fmt: skip
            return None
        if not isinstance(answer, SolveReply):
            why = answer.detail if isinstance(answer, Error) else f"unexpected {type(answer).__name__}"
            return RobotQuote(robot=p.robot, detail=f"no solve: {why}", took_s=took)
        p.replies[what] = answer
        if len(p.replies) < 2:
            return None
        return price(p.robot, p.replies["without"], p.replies["with"], took_s=took)

    def _quoted(self, request: SolveRequest) -> SolveRequest:
        """A quote's solve, with the fleet's options (or gap) instead of the robot's."""
        if self.config.quote_options is not None:
            return msgspec.structs.replace(request, options=self.config.quote_options)
        if self.config.quote_gap is not None:
            options = msgspec.structs.replace(request.options, gap=self.config.quote_gap)
            return msgspec.structs.replace(request, options=options)
        return request

    def close(self) -> None:
        self.jobs.put(None)
        self.cancels.shutdown(wait=False, cancel_futures=True)


def _hand(answers: queue.Queue[tuple[str, Asked, Any]], robot: str, what: Asked, answer: Any) -> None:
    """An answer to one of a pricing's questions, onto the worker's queue (a Zenoh thread calls it)."""
    answers.put((robot, what, answer))


def main(argv: list[str] | None = None) -> int:
    return run_layer(argv, FleetPeer, "fleet")


if __name__ == "__main__":
    sys.exit(main())
