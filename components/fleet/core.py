"""The fleet layer's pure core: price a task on each robot, choose one, follow it.

No Zenoh, no clock: the peer (peer.py) asks the robots and calls in here.

- :meth:`Fleet.new_task`  check a request with the catalog and the map, name it
  (``f<n>-<type>``) and decompose it: the task each robot is asked to price;
- :func:`price`          one robot's quote from its two solves (with the task
  and without): the added cost, or why it cannot take the task;
- :func:`rank`           the order to offer the task to the robots: the lowest
  added cost first (``cost``, or ``greedy`` whose costs are insertions into
  each robot's plan: insertion.py), or a seeded shuffle (``random``); the
  last two are baselines;
- :meth:`Fleet.assigned` / :meth:`Fleet.unassigned`  record the outcome, as an
  :class:`Assignment` to publish;
- :meth:`Fleet.take_back`  after a restart: the fleet's tasks in one robot's
  pool (recovery.py), followed again; ids count on past the highest seen;
- :meth:`Fleet.cancel`  the owner's cancel: :class:`Forward` to the robot,
  :class:`Deferred` while the task moves, or an :class:`Error`;
- :meth:`Fleet.on_status`  a robot's status of one of our tasks, turned into
  the fleet's own status; a task its robot gave up (cancelled for a reason
  other than its owner's cancel) while its window is still open comes back
  as a :class:`Move` to offer to the robots that have not given it up yet.

A task moves at most ``max_moves`` times and never back to a robot that gave
it up, so a task nobody can do ends cancelled instead of going round.
"""

from __future__ import annotations

import random
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import msgspec

from opportune.components.domain.catalog import Catalog
from opportune.components.errors import CatalogError
from opportune.components.task.quotas import NO_QUOTAS, Quotas, over_quota
from opportune.components.user.core import Faults, checked_task, reason_of
from opportune.components.user.history import Rejections
from opportune.components.user.once import Once
from opportune.schemas.common import Error
from opportune.schemas.fleet import Assignment, AssignmentAction, Policy, RobotQuote
from opportune.schemas.map import Map
from opportune.schemas.pool import PooledTask, Snapshot, TaskPool
from opportune.schemas.requests import Accepted
from opportune.schemas.schedule import Schedule
from opportune.schemas.solve import CheckFailed, Scheduled, SolveReply, SolverError
from opportune.schemas.status import TaskStatus
from opportune.schemas.task import Task, TaskRequest

from .recovery import RESTART_GAP, Placement, current, given_up_by, number_of, placements

OWNER_CANCEL = "cancelled by its owner"  # the task layer's reason for a cancel without one
EARLY_KEPT = 1000  # statuses of tasks not yet known to be ours (they arrive before the robot's reply)
# What the fleet keeps of tasks over, as a robot's task layer does (task/core.py): the newest 500
# finished ones, with their robots' ids and hand-offs; the rest goes, so a fleet that runs for
# weeks holds (and publishes in its snapshot) what its pool holds, not its history.
FINISHED_KEPT = 500
HANDED_KEPT = 10_000  # hand-off ids (a refused task's too, for Fleet.strays): the newest
OVER = ("done", "cancelled", "rejected")


def price(robot: str, without: SolveReply, with_task: SolveReply, took_s: float = 0.0) -> RobotQuote:
    """The added cost of a task on ``robot``: the objective of its pool with
    the task minus the one without; None (``detail`` says why) when either
    solve has no plan: the robot cannot take the task as its pool stands."""
    unit = with_task.time_unit_s
    if not isinstance(without, Scheduled):
        return RobotQuote(robot=robot, time_unit_s=unit, took_s=took_s,
                          detail=f"its own pool has no plan now ({without.solution_type})")  # fmt: skip
    if not isinstance(with_task, Scheduled):
        errors = with_task.errors if isinstance(with_task, CheckFailed | SolverError) else []
        why = "; ".join(e.detail for e in errors) or with_task.detail
        return RobotQuote(robot=robot, time_unit_s=unit, took_s=took_s, without=without.objective,
                          detail=f"no plan with the task ({with_task.solution_type}{': ' + why if why else ''})")  # fmt: skip
    return RobotQuote(robot=robot, time_unit_s=unit, took_s=took_s, without=without.objective,
                      with_task=with_task.objective, cost=with_task.objective - without.objective)  # fmt: skip


def rank(
    policy: Policy, quotes: Sequence[RobotQuote], candidates: Sequence[str], rng: random.Random
) -> list[str]:
    """The robots to offer the task to, in order.

    ``cost`` and ``greedy`` (whose quotes are insertions, not solves): those
    that quoted a cost, the lowest first (a tie goes to the robot listed
    first); a robot that cannot take it, or did not answer, is not offered it.  ``random``: every candidate in a seeded random order, no
    quote looked at (the baseline)."""
    if policy == "random":
        order = list(candidates)
        rng.shuffle(order)
        return order
    position = {r: k for k, r in enumerate(candidates)}
    priced = [q for q in quotes if q.cost is not None and q.robot in position]
    return [q.robot for q in sorted(priced, key=lambda q: (q.cost, position[q.robot]))]


@dataclass
class FleetTask:
    task_id: str  # the fleet's id
    request: TaskRequest
    task: Task  # as the fleet decomposed it (each robot's has its own ids)
    robot: str | None = None  # the robot doing it now
    robot_task_id: str | None = None  # its id there
    given_up_by: list[str] = field(default_factory=list)  # robots that cancelled it, in order
    status: TaskStatus | None = None  # the fleet's last published status
    owner_cancelled: bool = False
    moving: str = ""  # why it is being moved ("" when it is not)
    moved: str = ""  # why it last moved: the reason its statuses carry until the robot gives one
    client: str | None = None  # who submitted it: each robot's per-client quota counts it
    client_request_id: str | None = None  # the client's request id: each hand-off carries it
    # taken back from a robot read late, after a retry of its client's request id made another
    # task meanwhile (that one's id, or "being placed"): cancelled there, one task for one request
    superseded_by: str = ""


@dataclass(frozen=True)
class Forward:
    """The owner's cancel goes to ``robot``, for its task ``robot_task_id``."""

    robot: str
    robot_task_id: str


@dataclass(frozen=True)
class Deferred:
    """The owner's cancel waits: the task is being moved, it is sent where it lands."""


@dataclass(frozen=True)
class Move:
    """A task its robot gave up, to offer to ``candidates``."""

    task_id: str
    from_robot: str
    reason: str
    candidates: tuple[str, ...]


class Fleet:
    def __init__(
        self,
        robots: Sequence[str],
        catalog: Catalog,
        building: Map,
        policy: Policy = "cost",
        max_moves: int = 2,
        quotas: Quotas = NO_QUOTAS,
    ) -> None:
        self.robots = list(robots)
        self.catalog = catalog
        self.map = building
        self.policy = policy
        self.max_moves = max_moves
        self.quotas = quotas  # per owner and per client, over the whole fleet (task/quotas.py)
        self.count = 0
        self.tasks: dict[str, FleetTask] = {}
        self.by_robot: dict[tuple[str, str], str] = {}  # (robot, its task id) -> the fleet's id
        self.early: dict[tuple[str, str], list[TaskStatus]] = {}
        self.history = Rejections()  # the requests the fleet refused, whole: no robot's pool holds them
        self.once: Once[Any] = Once()  # each client's request id: its first answer (user/once.py)
        # Each hand-off to a robot's user layer has a request id of its own (hand_off_id),
        # the same on every retry to that robot: hand-off id -> the fleet's task id
        self.handed: dict[str, str] = {}
        self._over: dict[str, None] = {}  # the tasks over, oldest first
        # After a restart: each task taken back from the robots' pools, its copies there
        self.taken: dict[str, list[Placement]] = {}
        self.highest = 0  # the highest fleet id number the pools held

    def _active(self) -> list[tuple[str, str | None]]:
        """(owner, client) of each of the fleet's tasks not over."""
        over = ("done", "cancelled", "rejected")
        return [(ft.request.owner, ft.client) for ft in self.tasks.values()
                if ft.status is None or ft.status.state not in over]  # fmt: skip

    def hand_off_id(self, fleet: str, task_id: str) -> str:
        """The request id of ``task_id``'s hand-off to the robot it is offered to now: the same
        for every retry there (the robot answers a retry as it did the first), another for a
        move (the next robot)."""
        ft = self.tasks[task_id]
        hand_off = f"{fleet}.{task_id}.{len(ft.given_up_by)}"
        self.handed[hand_off] = task_id
        while len(self.handed) > HANDED_KEPT:
            del self.handed[next(iter(self.handed))]
        return hand_off

    def strays(self, robot: str, pooled: Sequence[PooledTask]) -> list[tuple[str, str]]:
        """Tasks in ``robot``'s pool made by a hand-off of ours that the fleet placed elsewhere
        (the robot did not answer in time, so the task went on to the next robot) or refused:
        ``(its task id there, why)``, to cancel there, so that no task is held twice."""
        out: list[tuple[str, str]] = []
        for p in pooled:
            task_id = self.handed.get(p.task.request_id or "")
            if task_id is None or p.state not in ("accepted", "scheduled", "running"):
                continue
            ft = self.tasks.get(task_id)
            if ft is not None and ft.superseded_by and self.by_robot.get((robot, p.task.id)) == task_id:
                out.append((p.task.id, f"a retry of request id {ft.client_request_id} made {ft.superseded_by} "
                                       f"while the fleet had not read {robot}: one task for one request"))  # fmt: skip
                continue
            if (robot, p.task.id) in self.by_robot:
                continue
            if ft is None:
                out.append((p.task.id, f"the fleet refused {task_id} after {robot} did not answer its hand-off"))
            elif not ft.moving and ft.robot is not None:
                out.append((p.task.id, f"the fleet placed {task_id} on {ft.robot} after {robot} did not answer its hand-off"))
        return out

    # -- after a restart: what the robots hold ------------------------------------
    def take_back(self, fleet: str, robot: str, pooled: Sequence[PooledTask], now: int) -> list[TaskStatus]:
        """A restarted fleet reads ``robot``'s pool: every task there handed off by ``fleet``
        is followed again (its fleet id, owner, robot and id there, state, request), and new
        ids count on past the highest seen (``RESTART_GAP``).  The fleet's statuses of them,
        to publish.  A task the fleet made since it started (not taken back) is left alone:
        a copy of it here is a stray (:meth:`strays`)."""
        statuses: list[TaskStatus] = []
        for placement in placements(fleet, robot, list(pooled)):
            task_id = placement.task_id
            self.highest = max(self.highest, number_of(task_id))
            self.handed.setdefault(placement.hand_off, task_id)
            if task_id in self.tasks and task_id not in self.taken:
                continue
            copies = [c for c in self.taken.get(task_id, []) if c.robot != robot or c.pooled.task.id != placement.pooled.task.id]
            self.taken[task_id] = copies = [*copies, placement]
            statuses += self._follow(task_id, copies, now)
        self.count = max(self.count, self.highest + RESTART_GAP if self.highest else 0)
        return statuses

    def _follow(self, task_id: str, copies: list[Placement], now: int) -> list[TaskStatus]:
        """The fleet's task as its copies in the pools say: where, how far, and its status."""
        now_at = current(copies)
        p = now_at.pooled
        ft = self.tasks.get(task_id)
        if ft is None:
            try:  # as the fleet decomposed it (the robot's has its own ids)
                subtasks = self.catalog.decompose(p.task.request, task_id, self.map, where="request")
                task = Task(id=task_id, request=p.task.request, subtasks=subtasks, accepted_at_s=p.task.accepted_at_s)
            except CatalogError:  # a catalog changed since: the robot's own, under the fleet's id
                task = msgspec.structs.replace(p.task, id=task_id, request_id=None)
            ft = self.tasks[task_id] = FleetTask(task_id=task_id, request=p.task.request, task=task, client=p.task.client,
                                                 client_request_id=p.task.client_request_id)  # fmt: skip
            ft.superseded_by = self._made_since(ft.client_request_id, task_id)
            ft.owner_cancelled = ft.owner_cancelled or bool(ft.superseded_by)  # its cancel is the fleet's: no move
        if ft.robot is not None and ft.robot_task_id is not None:
            self.by_robot.pop((ft.robot, ft.robot_task_id), None)
        ft.robot, ft.robot_task_id = now_at.robot, p.task.id
        ft.given_up_by = given_up_by(copies, now_at)
        if p.state == "cancelled" and p.reason == OWNER_CANCEL:
            ft.owner_cancelled = True
        self.by_robot[(now_at.robot, p.task.id)] = task_id
        if ft.client_request_id is not None and not ft.superseded_by:  # a retry of it: the first answer, the robot of its first hand-off
            first = min(copies, key=lambda c: c.moves)
            self.once.first(ft.client_request_id, ft.request, Accepted(task_id=task_id, robot=first.robot))
        status = TaskStatus(task_id=task_id, state=p.state, t_s=p.since_s,
                            expected_start_s=p.expected_start_s if p.state in ("scheduled", "running") else None,
                            expected_end_s=p.expected_end_s if p.state != "accepted" else None,
                            expected_late_s=p.expected_late_s if p.state in ("scheduled", "running") else 0,
                            reason=p.reason)  # fmt: skip
        statuses = self._publish(ft, status)
        for early in self.early.pop((now_at.robot, p.task.id), []):
            statuses += self.on_status(now_at.robot, early, now)[0]
        return statuses

    def skip_ahead(self) -> None:
        """A robot not read (it did not answer in time): the ids of its tasks are not known, so
        new ones count past the gap even if the pools read held none of the fleet's."""
        self.count = max(self.count, self.highest + RESTART_GAP)

    def _made_since(self, request_id: str | None, task_id: str) -> str:
        """The task a retry of ``request_id`` made since the restart, before this one was read: "" if none."""
        if request_id is None:
            return ""
        if request_id in self.once.in_flight:
            return "another task (being placed)"
        kept = self.once.answers.get(request_id)
        made = kept[1].task_id if kept is not None and isinstance(kept[1], Accepted) else None
        return made if made is not None and made != task_id and made not in self.taken else ""

    # -- a new request ----------------------------------------------------------
    def new_task(self, request: TaskRequest, now: int, client: str | None = None,
                 request_id: str | None = None) -> tuple[str, Task | Faults]:  # fmt: skip
        """The fleet's id of the request, and the task to price, or every fault
        (the same checks as a robot's user layer: the catalog, the map, the window)."""
        self.count += 1
        task_id = f"f{self.count}-{request.type}"
        task = checked_task(self.catalog, self.map, request, task_id, now)
        if isinstance(task, Faults):
            return task_id, task
        full = over_quota(self.quotas, request.owner, client, self._active(), "in this fleet")
        if full is not None:
            return task_id, Faults([full])
        self.tasks[task_id] = FleetTask(task_id=task_id, request=request, task=task, client=client,
                                        client_request_id=request_id)  # fmt: skip
        return task_id, task

    def priced_task(self, task_id: str, now: int) -> Task:
        """The task to price again for a move (from now on)."""
        ft = self.tasks[task_id]
        subtasks = self.catalog.decompose(ft.request, task_id, self.map, where="request")
        return Task(id=task_id, request=ft.request, subtasks=subtasks, accepted_at_s=now)

    def rejected(self, task_id: str, errors: Sequence[Error], now: int, request: TaskRequest) -> list[TaskStatus]:
        """A request the fleet refused (before any robot saw it, or none would take it): its
        status, with the request whole and every fault, and kept in the fleet's history."""
        ft = self.tasks.pop(task_id, None)
        self.history.keep(task_id, request, errors, now)
        status = TaskStatus(task_id=task_id, state="rejected", t_s=now, reason=reason_of(list(errors)),
                            request=request, errors=list(errors))  # fmt: skip
        if ft is not None:
            ft.status = status
        return [status]

    # -- outcomes -----------------------------------------------------------
    def assigned(self, task_id: str, robot: str, robot_task_id: str, quotes: Sequence[RobotQuote], now: int,
                 ) -> tuple[Assignment, list[TaskStatus]]:  # fmt: skip
        """``robot`` accepted the task: the assignment to publish, and the
        fleet's statuses of what that robot already said of it."""
        ft = self.tasks[task_id]
        from_robot, why = (ft.robot, ft.moving) if ft.moving else (None, "")
        action: AssignmentAction = "move" if ft.moving else "assign"
        reason = f"moved from {from_robot}: {why}" if ft.moving else self._why(robot, quotes)
        ft.robot, ft.robot_task_id, ft.moving = robot, robot_task_id, ""
        if action == "move":
            ft.moved = reason
        self.by_robot[(robot, robot_task_id)] = task_id
        statuses: list[TaskStatus] = []
        if ft.owner_cancelled:
            pass  # cancelled while it moved: the peer forwards the cancel, the robot's status follows
        elif action == "move":
            # its owner sees why it starts again, as a status of its own
            statuses += self._publish(
                ft, TaskStatus(task_id=task_id, state="accepted", t_s=now, reason=reason)
            )
        for early in self.early.pop((robot, robot_task_id), []):
            statuses += self.on_status(robot, early, now)[0]
        return self._assignment(ft, action, now, reason, quotes, from_robot), statuses

    def unassigned(self, task_id: str, quotes: Sequence[RobotQuote], why: str, now: int,
                   ) -> tuple[Assignment, list[TaskStatus]]:  # fmt: skip
        """No robot took the task: a new request is rejected, a moved one dropped."""
        ft = self.tasks[task_id]
        if not ft.moving:
            assignment = self._assignment(ft, "reject", now, why, quotes, None)
            return assignment, self.rejected(
                task_id, [Error(code="no_robot", detail=why, where="fleet")], now, ft.request
            )
        from_robot, gave_up = ft.robot, ft.moving
        ft.moving = ""
        reason = f"{gave_up}; no other robot could take it: {why}"
        status = TaskStatus(task_id=task_id, state="cancelled", t_s=now, reason=reason)
        return self._assignment(ft, "drop", now, reason, quotes, from_robot), self._publish(ft, status)

    def _assignment(self, ft: FleetTask, action: AssignmentAction, now: int, reason: str,
                    quotes: Sequence[RobotQuote], from_robot: str | None) -> Assignment:  # fmt: skip
        robot = ft.robot if action in ("assign", "move") else None
        return Assignment(t_s=now, action=action, task_id=ft.task_id, policy=self.policy, request=ft.request,
                          robot=robot, robot_task_id=ft.robot_task_id if robot else None,
                          from_robot=from_robot, reason=reason, quotes=list(quotes))  # fmt: skip

    def _why(self, robot: str, quotes: Sequence[RobotQuote]) -> str:
        if self.policy == "random":
            return f"{robot} drawn at random"
        mine = next((q for q in quotes if q.robot == robot), None)
        how = "inserted into its plan at" if self.policy == "greedy" else "quoted"
        return f"{robot} {how} the lowest added cost ({mine.cost if mine else '?'})"

    # -- statuses from the robots ----------------------------------------------
    def on_status(self, robot: str, status: TaskStatus, now: int) -> tuple[list[TaskStatus], Move | None]:
        """A robot's status of a task: the fleet's statuses to publish, and a
        move to make when the robot gave the task up."""
        task_id = self.by_robot.get((robot, status.task_id))
        if task_id is None:  # not (yet) known as ours: keep it for when the robot's reply comes
            # the newest kept: a robot's statuses of tasks never ours (submitted to it directly)
            # or of ours forgotten must not crowd out those that come just before a reply
            key = (robot, status.task_id)
            if key not in self.early and len(self.early) >= EARLY_KEPT:
                del self.early[next(iter(self.early))]
            self.early.setdefault(key, []).append(status)
            return [], None
        ft = self.tasks[task_id]
        if ft.robot != robot or ft.robot_task_id != status.task_id:
            return [], None  # what a robot that gave it up still says
        mine = msgspec.structs.replace(status, task_id=task_id, reason=status.reason or ft.moved)
        if status.state == "cancelled" and not ft.owner_cancelled and status.reason != OWNER_CANCEL:
            move = self._move(ft, status, now)
            if move is not None:
                return [], move
        return self._publish(ft, mine), None

    def _move(self, ft: FleetTask, status: TaskStatus, now: int) -> Move | None:
        assert ft.robot is not None
        if ft.moving or (ft.status is not None and ft.status.state in OVER):
            return None  # being moved already, or over (a cancel said again: a pool read after a restart)
        ft.given_up_by.append(ft.robot)
        left = tuple(r for r in self.robots if r not in ft.given_up_by)
        if len(ft.given_up_by) > self.max_moves or not left or ft.request.latest_end_s <= now:
            return None  # its window is over, or it has moved enough: the cancel stands
        ft.moving = f"{ft.robot} cancelled it ({status.reason})"
        return Move(task_id=ft.task_id, from_robot=ft.robot, reason=ft.moving, candidates=left)

    def _publish(self, ft: FleetTask, status: TaskStatus) -> list[TaskStatus]:
        before = ft.status
        if before is not None and _same(before, status):
            return []
        ft.status = status
        if status.state in OVER:
            self._over[ft.task_id] = None
            self._forget_old()
        else:  # moved back into play (accepted again on another robot)
            self._over.pop(ft.task_id, None)
        return [status]

    def _forget_old(self) -> None:
        """Past FINISHED_KEPT tasks over, the oldest go, with their robots' ids and hand-offs."""
        while len(self._over) > FINISHED_KEPT:
            task_id = next(iter(self._over))
            del self._over[task_id]
            self.tasks.pop(task_id, None)
            for placed in [k for k, v in self.by_robot.items() if v == task_id]:
                del self.by_robot[placed]
            for hand_off in [k for k, v in self.handed.items() if v == task_id]:
                del self.handed[hand_off]

    def snapshot(self, fleet: str, now: int) -> Snapshot:
        """The fleet's tasks as one pool (``opportune status --robot <fleet>``);
        each robot's own pool and schedule are in its namespace."""
        tasks = [
            PooledTask(task=ft.task, state=ft.status.state if ft.status else "accepted",
                       since_s=ft.status.t_s if ft.status else ft.task.accepted_at_s,
                       expected_start_s=ft.status.expected_start_s if ft.status else None,
                       expected_end_s=ft.status.expected_end_s if ft.status else None,
                       reason=f"{ft.robot or 'no robot'}: {ft.status.reason if ft.status else ''}".rstrip(": "))
            for ft in self.tasks.values()
        ]  # fmt: skip
        return Snapshot(pool=TaskPool(robot=fleet, t_s=now, tasks=tasks), schedule=Schedule(robot=fleet),
                        rejected=self.history.history().rejected)  # fmt: skip

    # -- the owner's cancel ------------------------------------------------------
    def cancel(self, task_id: str) -> Forward | Deferred | Error:
        """Where the owner's cancel goes: forwarded to the robot doing the task,
        deferred while the task is being moved (sent once it lands), or an Error
        when there is nothing to cancel."""
        ft = self.tasks.get(task_id)
        if ft is None:
            return Error(code="unknown_task", detail=f"the fleet has no task {task_id!r}", where="task_id")
        if ft.status is not None and ft.status.state in ("done", "cancelled", "rejected"):
            return Error(
                code="task_over", detail=f"task {task_id!r} is already {ft.status.state}", where="task_id"
            )
        ft.owner_cancelled = True
        if ft.moving or ft.robot is None or ft.robot_task_id is None:
            return Deferred()
        return Forward(ft.robot, ft.robot_task_id)


def _same(a: TaskStatus, b: TaskStatus) -> bool:
    return (a.state, a.expected_start_s, a.expected_end_s, a.reason) == (
        b.state,
        b.expected_start_s,
        b.expected_end_s,
        b.reason,
    )
