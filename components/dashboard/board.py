"""Pure: what the dashboard knows, built from what it hears, and what the page gets.

The board keeps, for each robot it watches, the last pool, schedule, state
and pose, the first plan of every subtask (so the Gantt shows plan against
execution) and every reschedule with its likely cause; for the namespace
people address (a robot, or a fleet) the task table; and one feed of events,
decisions and assignments with their causes and the gains compared.  No
Zenoh, no clock, no thread here: the layer hands it typed values with the
robot they came from, and asks it for a snapshot or for what changed.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Annotated, Literal

import msgspec

from opportune.components.domain.layout import Layout
from opportune.components.replay.timeline import ScheduleChanges, pool_causes, stopped_cause, world_text
from opportune.components.runtime.timeofday import MissionDay
from opportune.schemas.common import FEW, MANY, SOME, Error, Name, Seconds, Text
from opportune.schemas.decisions import Decision
from opportune.schemas.events import Event
from opportune.schemas.fleet import Assignment
from opportune.schemas.logs import LogLine
from opportune.schemas.navigation import Pose
from opportune.schemas.pool import PooledTask, Snapshot, TaskPool
from opportune.schemas.schedule import Schedule, ScheduledSubtask
from opportune.schemas.state import Path, RobotState, RunningSubtask
from opportune.schemas.status import RejectedRequest, TaskState, TaskStatus
from opportune.schemas.task import TaskRequest
from opportune.schemas.world import WorldChange

FEED = 300  # the feed keeps the last items only: a page opened late gets these
LOGS = 500  # and the peers' last log lines
RESCHEDULES = 300  # and the last reschedules
# the task table keeps every task not over and the newest of those over, as a pool keeps
# its newest finished tasks (components/task/core.py): a board that runs for weeks stays flat
FINISHED_ROWS = 500
OVER = frozenset({"done", "cancelled", "rejected"})


class TaskRow(msgspec.Struct, frozen=True, kw_only=True):
    """One row of the task table: a task as the people who asked for it know it."""

    id: Name
    type: Name
    owner: Name
    state: TaskState
    priority: int | None = None
    earliest_start_s: Seconds = 0
    latest_end_s: Seconds = 0
    expected_start_s: Seconds | None = None
    expected_end_s: Seconds | None = None
    expected_late_s: Seconds = 0  # past its latest end (a soft window); 0: on time
    reason: Text = ""
    since_s: Seconds = 0
    robot: Name | None = None  # the robot doing it (a fleet's choice)
    robot_task_id: Name | None = None  # its id on that robot, when it differs
    at: Times | None = None  # the same times as times of day (None: the building's day is not known)
    params: Annotated[dict[Name, Name], FEW] = {}  # the parameters as asked
    errors: Annotated[list[Error], MANY] = []  # a rejected request's faults: each code, place and why


class Plan(msgspec.Struct, frozen=True, kw_only=True):
    """A subtask's first planned interval: the plan the execution is compared with."""

    subtask_id: Name
    task_id: Name
    start_s: Seconds
    end_s: Seconds


class RobotLive(msgspec.Struct, frozen=True, kw_only=True):
    """What changes every half second: where the robot is and what it is doing."""

    name: Name
    t_s: Seconds = 0
    location: Name | None = None
    held: Annotated[list[Name], SOME] = []
    blocked: Annotated[list[Path], SOME] = []
    vip: bool = False
    running: RunningSubtask | None = None
    pose: Pose | None = None
    peers: Annotated[list[Name], SOME] = []  # whose liveliness tokens are up


class RobotView(msgspec.Struct, frozen=True, kw_only=True):
    """A robot's plan and its execution, sent when they change (not with every state)."""

    name: Name
    live: RobotLive
    schedule: Schedule | None = None
    first_plans: Annotated[list[Plan], MANY] = []
    executed: Annotated[list[ScheduledSubtask], MANY] = []
    tasks: Annotated[list[TaskRow], MANY] = []  # the robot's own pool


class Reschedule(msgspec.Struct, frozen=True, kw_only=True):
    n: int  # numbered in order, the Gantt's markers
    t_s: Seconds
    robot: Name
    cause: Text


FeedKind = Literal["event", "decision", "assignment", "world", "peer"]


class FeedItem(msgspec.Struct, frozen=True, kw_only=True):
    n: int
    t_s: Seconds
    robot: Name
    kind: FeedKind
    title: Text  # what happened, in a line
    detail: Text = ""  # the reason
    causes: Annotated[list[Text], SOME] = []  # the events or invariants behind it
    gains: dict[Text, int] = {}  # alternative -> g, when the repair policy compared them
    task_id: Name | None = None


LogLevelName = Literal["DEBUG", "INFO", "WARNING", "ERROR", "CRITICAL"]
LEVEL_RANK: dict[str, int] = {"DEBUG": 10, "INFO": 20, "WARNING": 30, "ERROR": 40, "CRITICAL": 50}


class LogItem(msgspec.Struct, frozen=True, kw_only=True):
    """A peer's log line (data/log), numbered in the order heard."""

    n: int
    t_s: Seconds
    robot: Name  # the namespace it came from
    peer: Name
    level: LogLevelName
    message: Text
    logger: str = ""
    dropped: int = 0  # lines that peer's rate limit left out before this one


def logs_matching(items: list[LogItem], peer: str = "", level: str = "DEBUG") -> list[LogItem]:
    """The lines of one peer (``peer``, or ``robot/peer``; "" every one), at ``level`` or above."""
    least = LEVEL_RANK.get(level.upper(), 10)
    return [i for i in items if LEVEL_RANK[i.level] >= least and (not peer or peer in (i.peer, f"{i.robot}/{i.peer}"))]


class Clock(msgspec.Struct, frozen=True, kw_only=True):
    """How the page turns mission seconds into the building's time of day."""

    epoch: float  # wall time (s since 1970) of mission time 0
    speed: float  # mission seconds per real second
    day_start_s: float  # the building's time of day at mission time 0, in seconds since midnight
    timezone: str = ""  # the building's time zone (IANA), as the deployment tells it (srv/clock)
    origin: float = 0.0  # the POSIX time mission time 0 stands for; 0: not known

    @property
    def day(self) -> MissionDay | None:
        """The building's day, when the deployment told it."""
        return MissionDay(origin=self.origin, timezone=self.timezone, speed=self.speed) if self.timezone else None


class Times(msgspec.Struct, frozen=True, kw_only=True, omit_defaults=True):
    """A task's times as times of day in the building's zone (ISO 8601, with the offset), beside
    the mission seconds: what an HTTP client reads without knowing the deployment's clock."""

    earliest_start: str | None = None
    latest_end: str | None = None
    expected_start: str | None = None
    expected_end: str | None = None
    since: str | None = None


class View(msgspec.Struct, frozen=True, kw_only=True):
    """Everything the page shows: sent whole when it connects, then in parts."""

    top: Name  # the namespace people address: a robot, or a fleet
    fleet: bool
    clock: Clock
    robots: Annotated[list[RobotView], MANY] = []
    tasks: Annotated[list[TaskRow], MANY] = []
    reschedules: Annotated[list[Reschedule], MANY] = []
    feed: Annotated[list[FeedItem], MANY] = []
    logs: Annotated[list[LogItem], MANY] = []  # the peers' last log lines


class Update(msgspec.Struct, frozen=True, kw_only=True):
    """What changed since the last update: only the parts that did."""

    robots: Annotated[list[RobotView], MANY] = []  # plans that changed
    live: Annotated[list[RobotLive], MANY] = []  # the robots that only moved on
    tasks: Annotated[list[TaskRow], MANY] = []  # rows that changed
    reschedules: Annotated[list[Reschedule], MANY] = []  # new ones
    feed: Annotated[list[FeedItem], MANY] = []  # new items
    logs: Annotated[list[LogItem], MANY] = []  # new log lines


def timed(row: TaskRow, day: MissionDay | None) -> TaskRow:
    """The row with its times said as times of day too (as it leaves the board)."""
    if day is None:
        return row

    def iso(mission_s: int | None) -> str | None:
        return None if mission_s is None else day.at(mission_s).isoformat()

    at = Times(
        earliest_start=iso(row.earliest_start_s),
        latest_end=iso(row.latest_end_s) if row.latest_end_s else None,
        expected_start=iso(row.expected_start_s),
        expected_end=iso(row.expected_end_s),
        since=iso(row.since_s),
    )
    return msgspec.structs.replace(row, at=at)


def row_of(p: PooledTask, robot: str | None) -> TaskRow:
    r = p.task.request
    priority = r.priority if r.priority is not None else (p.task.subtasks[0].priority if p.task.subtasks else None)
    return TaskRow(
        id=p.task.id,
        type=r.type,
        owner=r.owner,
        state=p.state,
        priority=priority,
        earliest_start_s=r.earliest_start_s,
        latest_end_s=r.latest_end_s,
        expected_start_s=p.expected_start_s,
        expected_end_s=p.expected_end_s,
        expected_late_s=p.expected_late_s if p.state in ("scheduled", "running") else 0,
        reason=p.reason,
        since_s=p.since_s,
        robot=robot,
        params=dict(r.params),
    )


def row_of_rejected(task_id: str, request: TaskRequest, errors: list[Error], t_s: int) -> TaskRow:
    """A request refused before any pool held it, as asked: its type, owner, window and
    parameters, and each fault with its code and place."""
    return TaskRow(
        id=task_id,
        type=request.type,
        owner=request.owner,
        state="rejected",
        priority=request.priority,
        earliest_start_s=request.earliest_start_s,
        latest_end_s=request.latest_end_s,
        reason="; ".join(f"{e.where}: {e.detail}" if e.where else e.detail for e in errors),
        since_s=t_s,
        params=dict(request.params),
        errors=list(errors),
    )


@dataclass
class _Robot:
    name: str
    pool: TaskPool | None = None
    schedule: Schedule | None = None
    state: RobotState | None = None
    pose: Pose | None = None
    first_plans: dict[str, Plan] = field(default_factory=dict)
    changes: ScheduleChanges = field(default_factory=ScheduleChanges)
    known: dict[str, str] = field(default_factory=dict)  # task id -> its state in the last pool
    peers: set[str] = field(default_factory=set)

    def live(self) -> RobotLive:
        s = self.state
        return RobotLive(
            name=self.name,
            t_s=max(s.t_s if s else 0, self.pool.t_s if self.pool else 0),
            location=s.location if s else None,
            held=list(s.held_objects) if s else [],
            blocked=list(s.blocked_paths) if s else [],
            vip=s.vip_present if s else False,
            running=s.running if s else None,
            pose=self.pose,
            peers=sorted(self.peers),
        )

    def view(self) -> RobotView:
        return RobotView(
            name=self.name,
            live=self.live(),
            schedule=self.schedule,
            first_plans=list(self.first_plans.values()),
            executed=list(self.pool.executed) if self.pool else [],
            tasks=[row_of(p, self.name) for p in self.pool.tasks] if self.pool else [],
        )


class Board:
    """The dashboard's knowledge; every ``take_*`` marks what it changed for :meth:`update`."""

    def __init__(self, top: str, robots: list[str], clock: Clock, map_layout: Layout | None = None) -> None:
        self.top = top
        self.fleet = bool(robots) and robots != [top]
        self.clock = clock
        self.layout = map_layout
        self.robots: dict[str, _Robot] = {r: _Robot(r) for r in (robots or [top])}
        self.tasks: dict[str, TaskRow] = {}  # the top namespace's tasks, by the id people know
        self.reschedules: deque[Reschedule] = deque(maxlen=RESCHEDULES)
        self._reschedules = 0
        self.feed: deque[FeedItem] = deque(maxlen=FEED)
        self._over: dict[str, None] = {}  # the rows of tasks over, oldest first
        self._items = 0
        self._dirty_robots: set[str] = set()  # plans changed: the whole view goes
        self._moved: set[str] = set()  # only the live part changed
        self._dirty_tasks: set[str] = set()
        self._new_reschedules: list[Reschedule] = []
        self._new_feed: list[FeedItem] = []
        self.logs: deque[LogItem] = deque(maxlen=LOGS)
        self._log_lines = 0
        self._new_logs: list[LogItem] = []
        self._by_robot_id: dict[tuple[str, str], str] = {}  # (robot, its task id) -> the fleet's id

    # -- what it hears -------------------------------------------------------
    def robot(self, name: str) -> _Robot | None:
        """A watched robot (a namespace heard on a wildcard key joins the board)."""
        if name == self.top and self.fleet:
            return None  # the fleet's namespace has no robot of its own
        if name not in self.robots:
            self.robots[name] = _Robot(name)
        return self.robots[name]

    def take_pool(self, name: str, pool: TaskPool) -> None:
        r = self.robot(name)
        if r is None:
            return
        for cause in pool_causes(r.known, pool):
            r.changes.note(cause)
        # what the robot's pool no longer holds is forgotten: its tasks' states, their first plans
        held = {p.task.id for p in pool.tasks}
        r.known = {t: state for t, state in r.known.items() if t in held}
        r.first_plans = {s: plan for s, plan in r.first_plans.items() if plan.task_id in held}
        r.pool = pool
        self._dirty_robots.add(name)
        if not self.fleet:
            for p in pool.tasks:
                self._set_task(row_of(p, name))
        else:  # a fleet task's expected times come from its robot's pool
            for p in pool.tasks:
                fid = self._by_robot_id.get((name, p.task.id))
                if fid is not None and fid in self.tasks and p.state not in ("done", "cancelled"):
                    row = self.tasks[fid]
                    self._set_task(
                        msgspec.structs.replace(
                            row, expected_start_s=p.expected_start_s, expected_end_s=p.expected_end_s,
                            expected_late_s=p.expected_late_s,
                        )
                    )

    def take_schedule(self, name: str, schedule: Schedule) -> None:
        r = self.robot(name)
        if r is None:
            return
        for e in schedule.entries:
            if e.subtask_id not in r.first_plans:
                r.first_plans[e.subtask_id] = Plan(
                    subtask_id=e.subtask_id, task_id=e.task_id, start_s=e.start_s, end_s=e.end_s
                )
        cause = r.changes.schedule(schedule)
        if cause is not None and (r.schedule is not None or r.first_plans):
            self._reschedules += 1
            note = Reschedule(
                n=self._reschedules,
                t_s=schedule.computed_at_s,
                robot=name,
                cause=cause or "(cause not heard)",
            )
            self.reschedules.append(note)
            self._new_reschedules.append(note)
        r.schedule = schedule
        self._dirty_robots.add(name)

    def take_state(self, name: str, state: RobotState) -> None:
        r = self.robot(name)
        if r is None:
            return
        before = r.state
        if before is None or before.finished != state.finished:
            cause = stopped_cause(state)
            if cause:
                r.changes.note(cause)
        r.state = state
        self._moved.add(name)

    def take_pose(self, name: str, pose: Pose) -> None:
        r = self.robot(name)
        if r is not None:
            r.pose = pose
            self._moved.add(name)

    def take_event(self, name: str, event: Event) -> None:
        kind = "opportunity" if type(event).__name__ == "Opportunity" else "failure"
        whom = event.task_id if event.scope == "specific" else ", ".join(event.tasks) or "no task"
        self._add_feed(
            FeedItem(
                n=0,
                t_s=event.t_s,
                robot=name,
                kind="event",
                title=f"{kind} on {event.parameter} ({event.scope}) for {whom}",
                detail=event.detail,
                task_id=event.task_id,
            )
        )

    def take_decision(self, name: str, d: Decision) -> None:
        r = self.robot(name)
        if r is not None and d.reason:
            r.changes.note(d.reason)
        causes = [f"{type(e).__name__.lower()} {e.parameter}" + (f": {e.detail}" if e.detail else "") for e in d.events]
        causes += [f"invariant {i}" for i in d.invariants if not any(i in c for c in causes)]
        what = d.action + (f" {d.task_id}" if d.task_id else "") + (f" ({d.subtask_id})" if d.subtask_id else "")
        if d.step:
            what += f" [{d.step.replace('_', ' ')}]"
        self._add_feed(
            FeedItem(
                n=0,
                t_s=d.t_s,
                robot=name,
                kind="decision",
                title=what,
                detail=d.reason,
                causes=causes,
                gains=dict(d.gains),
                task_id=d.task_id,
            )
        )

    def take_world(self, name: str, change: WorldChange) -> None:
        r = self.robot(name)
        text = world_text(change)
        if r is not None:
            r.changes.note(text)
        self._add_feed(FeedItem(n=0, t_s=change.t_s, robot=name, kind="world", title=text))

    def take_status(self, name: str, status: TaskStatus) -> None:
        """A task's status on the top namespace (the user layer's, or the fleet's)."""
        if name != self.top:
            return
        row = self.tasks.get(status.task_id)
        if status.state == "rejected" and status.request is not None:  # refused: no pool will tell more
            old = row
            row = row_of_rejected(status.task_id, status.request, list(status.errors), status.t_s)
            if old is not None:  # a fleet's: the robots it asked
                row = msgspec.structs.replace(row, robot=old.robot, robot_task_id=old.robot_task_id)
            self._set_task(row)
            return
        if row is None:  # heard before its pool or its assignment: what the status says
            row = TaskRow(id=status.task_id, type="?", owner="?", state=status.state)
        self._set_task(
            msgspec.structs.replace(
                row,
                state=status.state,
                since_s=status.t_s,
                expected_start_s=status.expected_start_s,
                expected_end_s=status.expected_end_s,
                expected_late_s=status.expected_late_s,
                reason=status.reason,
            )
        )

    def take_log(self, name: str, line: LogLine) -> None:
        """A peer's log line, from any namespace watched (a fleet's robots and its own)."""
        self._log_lines += 1
        item = LogItem(n=self._log_lines, t_s=line.t_s, robot=name, peer=line.peer,
                       level=line.level, message=line.message, logger=line.logger, dropped=line.dropped)  # fmt: skip
        self.logs.append(item)
        self._new_logs.append(item)

    def take_assignment(self, a: Assignment) -> None:
        r = a.request
        row = self.tasks.get(a.task_id) or TaskRow(id=a.task_id, type=r.type, owner=r.owner, state="accepted")
        self._set_task(
            msgspec.structs.replace(
                row,
                type=r.type,
                owner=r.owner,
                priority=r.priority if r.priority is not None else row.priority,
                earliest_start_s=r.earliest_start_s,
                latest_end_s=r.latest_end_s,
                robot=a.robot or row.robot,
                robot_task_id=a.robot_task_id or row.robot_task_id,
            )
        )
        if a.robot and a.robot_task_id:
            self._by_robot_id[(a.robot, a.robot_task_id)] = a.task_id
        quotes = [
            f"{q.robot}: {q.cost}" if q.cost is not None else f"{q.robot}: cannot ({q.detail})" for q in a.quotes
        ]
        to = f" to {a.robot}" if a.robot else ""
        frm = f" from {a.from_robot}" if a.from_robot else ""
        self._add_feed(
            FeedItem(
                n=0,
                t_s=a.t_s,
                robot=self.top,
                kind="assignment",
                title=f"{a.action} {a.task_id}{frm}{to}",
                detail=a.reason,
                causes=quotes,
                task_id=a.task_id,
            )
        )

    def take_alive(self, name: str, peer: str, present: bool, t_s: int) -> None:
        r = self.robots.get(name)
        if r is None and not (name == self.top and self.fleet):
            r = self.robot(name)
        if r is not None:
            was = peer in r.peers
            (r.peers.add if present else r.peers.discard)(peer)
            self._moved.add(name)
            if was and not present:
                self._add_feed(FeedItem(n=0, t_s=t_s, robot=name, kind="peer", title=f"{name}/{peer} went away"))

    def take_history(self, name: str, rejected: list[RejectedRequest]) -> None:
        """The requests the top namespace's user layer (or fleet) refused, whole: a page opened
        late shows them as they were asked (no pool holds them, so no snapshot has them)."""
        if name != self.top:
            return
        for kept in rejected:
            if kept.task_id is None:
                continue  # no id a row could be known by (its status was never published either)
            old = self.tasks.get(kept.task_id)
            if old is None or old.state == "rejected":
                self._set_task(row_of_rejected(kept.task_id, kept.request, list(kept.errors), kept.t_s))

    def take_snapshot(self, name: str, snap: Snapshot) -> None:
        """A robot's (or the fleet's) answer on srv/tasks: the state at once, for a page opened late."""
        if snap.rejected:
            self.take_history(name, list(snap.rejected))
        if name == self.top and self.fleet:
            for p in snap.pool.tasks:
                robot, _, _ = p.reason.partition(":")
                old = self.tasks.get(p.task.id)
                row = row_of(p, old.robot if old and old.robot else (robot or None))
                if old is not None:
                    row = msgspec.structs.replace(row, robot_task_id=old.robot_task_id)
                self._set_task(row)
            return
        self.take_pool(name, snap.pool)
        if snap.schedule.entries or self.robots[name].schedule is None:
            self.take_schedule(name, snap.schedule)
        if snap.state is not None:
            self.take_state(name, snap.state)

    def _set_task(self, row: TaskRow) -> None:
        if self.tasks.get(row.id) != row:
            self.tasks[row.id] = row
            self._dirty_tasks.add(row.id)
        self._over.pop(row.id, None)
        if row.state in OVER:
            self._over[row.id] = None  # the newest at the end
            while len(self._over) > FINISHED_ROWS:
                self._forget(next(iter(self._over)))

    def _forget(self, task_id: str) -> None:
        """The oldest row of a task over leaves the table (a page keeps what it was shown)."""
        del self._over[task_id]
        row = self.tasks.pop(task_id, None)
        self._dirty_tasks.discard(task_id)
        if row is not None and row.robot and row.robot_task_id:
            self._by_robot_id.pop((row.robot, row.robot_task_id), None)

    def _add_feed(self, item: FeedItem) -> None:
        self._items += 1
        item = msgspec.structs.replace(item, n=self._items)
        self.feed.append(item)
        self._new_feed.append(item)

    # -- what the page gets ----------------------------------------------------
    def view(self) -> View:
        return View(
            top=self.top,
            fleet=self.fleet,
            clock=self.clock,
            robots=[r.view() for r in self.robots.values()],
            tasks=[timed(row, self.clock.day) for row in self.tasks.values()],
            reschedules=list(self.reschedules),
            feed=list(self.feed),
            logs=list(self.logs),
        )

    def update(self) -> Update | None:
        """What changed since the last call (None: nothing), and forget it."""
        if not (self._dirty_robots or self._moved or self._dirty_tasks or self._new_reschedules or self._new_feed
                or self._new_logs):  # fmt: skip
            return None
        out = Update(
            robots=[self.robots[n].view() for n in sorted(self._dirty_robots) if n in self.robots],
            live=[self.robots[n].live() for n in sorted(self._moved - self._dirty_robots) if n in self.robots],
            tasks=[timed(self.tasks[t], self.clock.day) for t in sorted(self._dirty_tasks)],
            reschedules=self._new_reschedules,
            feed=self._new_feed,
            logs=self._new_logs,
        )
        self._dirty_robots, self._moved, self._dirty_tasks = set(), set(), set()
        self._new_reschedules, self._new_feed, self._new_logs = [], [], []
        return out

    def task(self, task_id: str) -> TaskRow | None:
        return self.tasks.get(task_id)
