"""A simulated robot on the map: the subtask layer's pure core.

It executes one :class:`StartSubtask` at a time the way the MIP counts time:
travel from where it is to the subtask's start location along the shortest
open path, do the operation (``operation_s``), then travel to the end location
(an escort walks the person there).  A subtask with a window on its service
start (``earliest_service_s``: "at reception, not before 10:00") that arrives
early waits at its start location until then, as the schedule counts it, before
the operation begins.  It moves node by node and chooses the
next hop at each node, so a path blocked meanwhile is routed around; when no
path is left it stops and reports the subtask as failed.  An interrupt stops
it at once, at the last location it reached.

A navigation layer below it (``components/navigation``) can do the moving:
while one is present (:meth:`SimRobot.set_navigation`, from its liveliness
token), each move from a location to a subtask's start or end location goes
down as a :class:`NavGoal` (in :attr:`SimRobot.outbox`) instead of being
simulated, from the next location reached on, and the poses that come back
are generalized to "at location X" (:meth:`SimRobot.on_pose`).  When the
navigation layer goes away in the middle of a move, the simulation takes the
move over from the last location a pose reported and the subtask goes on,
if the deployment lets it (``takeover``, the default for a simulated robot).
For a real robot it must not (it would report moves that never happened):
with ``takeover`` off the subtask fails, saying why, and a move with no
navigation layer up fails at once instead of being simulated.

The layer below may do operations too (``operations_below``: subtask types,
a ROS 2 robot's services, components/ros2): such a subtask's operation goes
down as a :class:`StartOperation` once the robot is at its start location,
and the subtask waits for its :class:`OperationResult` (a failure fails the
subtask with the reason) instead of timing ``operation_s``.  The layer below
going away meanwhile fails it too, or, with ``takeover``, the rest of the
operation is timed here.

No clock: every method takes the mission time ``now``.  ``advance(now)``
moves the simulation on and says whether the generalized state changed.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass, field

import msgspec

from opportune.schemas.commands import InterruptSubtask, StartSubtask
from opportune.schemas.map import Map
from opportune.schemas.navigation import NavCommand, NavGoal, NavStop, Pose
from opportune.schemas.operations import OperationCommand, OperationResult, StartOperation, StopOperation
from opportune.schemas.state import FinishedSubtask, Path, RobotState, RunningSubtask
from opportune.schemas.task import Subtask
from opportune.schemas.world import (
    BlockPath,
    ObjectLost,
    PersonSeen,
    UnblockPath,
    VipArrives,
    VipLeaves,
    WorldChange,
)

# What a subtask type does to the objects the robot holds, when it is done.
TAKES = {"MakeHotDrink", "PickUp"}
GIVES = {"HandOverDrink", "DropOff"}


def next_hop(building: Map, blocked: set[frozenset[str]], here: str, goal: str) -> tuple[str, int] | None:
    """The first step (next location, its travel time) of a shortest open path, None if none."""
    if here == goal:
        return None
    graph: dict[str, list[tuple[str, int]]] = {}
    for e in building.edges:
        if frozenset((e.a, e.b)) in blocked:
            continue
        graph.setdefault(e.a, []).append((e.b, e.travel_s))
        graph.setdefault(e.b, []).append((e.a, e.travel_s))
    # Dijkstra from the goal, so the best neighbour of ``here`` is read off directly.
    dist = {goal: 0}
    heap = [(0, goal)]
    while heap:
        d, u = heapq.heappop(heap)
        if d > dist.get(u, d):
            continue
        for v, w in graph.get(u, []):
            if d + w < dist.get(v, d + w + 1):
                dist[v] = d + w
                heapq.heappush(heap, (d + w, v))
    options = [(w + dist[v], v, w) for v, w in graph.get(here, []) if v in dist]
    if not options:
        return None
    _, v, w = min(options)
    return v, w


@dataclass
class Job:
    """The subtask under way and where in it the robot is."""

    subtask: Subtask
    started_s: float
    expected_end_s: int
    phase: str = "to_start"  # to_start -> (wait ->) operate (or operate_below) -> to_end
    hop: tuple[str, float] | None = None  # (next location, arrival time)
    operate_until: float = 0.0
    nav_goal: NavGoal | None = None  # the move handed to the navigation layer, if any
    nav_started_s: float = 0.0  # when it was handed down
    op: StartOperation | None = None  # the operation handed to the layer below, if any


@dataclass
class SimRobot:
    building: Map
    robot: str
    location: str
    held: list[str] = field(default_factory=list)
    people_seen: dict[str, str] = field(default_factory=dict)
    blocked: set[frozenset[str]] = field(default_factory=set)
    vip_present: bool = False
    job: Job | None = None
    finished: FinishedSubtask | None = None
    now: float = 0.0
    navigation: bool = False  # a navigation layer below does the moving
    outbox: list[NavCommand | OperationCommand] = field(default_factory=list)  # for the layer below, to send
    goals_sent: int = 0
    # The simulation may move the robot when no navigation layer is up, and take a move
    # over when the layer goes mid-move (a simulated robot); off for a real robot.
    takeover: bool = True
    operations_below: frozenset[str] = frozenset()  # subtask types whose operation the layer below does
    ops_sent: int = 0

    # -- commands from the task layer ---------------------------------------
    def start(self, cmd: StartSubtask, now: float) -> list[str]:
        """Begin a subtask; returns problems (empty when it started)."""
        self.advance(now)
        if self.job is not None and self.job.subtask.id == cmd.subtask.id:
            return []  # a repeated command (the task layer thought it lost): already under way
        if self.job is not None:
            return [f"busy with {self.job.subtask.id}; interrupt it first"]
        known = {loc.name for loc in self.building.locations}
        missing = [x for x in (cmd.subtask.start_location, cmd.subtask.end_location) if x not in known]
        if missing:
            return [f"unknown location {', '.join(missing)} in map {self.building.name}"]
        self.job = Job(subtask=cmd.subtask, started_s=now, expected_end_s=cmd.expected_end_s)
        self._step(now)
        return []

    def interrupt(self, cmd: InterruptSubtask, now: float) -> bool:
        self.advance(now)
        if self.job is None or self.job.subtask.id != cmd.subtask_id:
            return False
        # It stops where it is: the last location it reached.
        self._finish("interrupted", now, cmd.reason or "interrupted")
        return True

    # -- the world ----------------------------------------------------------
    def apply(self, change: WorldChange, now: float) -> None:
        self.advance(now)
        match change:
            case BlockPath(a=a, b=b):
                self.blocked.add(frozenset((a, b)))
                self._reroute(now)
            case UnblockPath(a=a, b=b):
                self.blocked.discard(frozenset((a, b)))
                self._reroute(now)
            case VipArrives(person=p, at=at):
                self.vip_present = True
                self.people_seen[p] = at
            case VipLeaves(person=p):
                self.vip_present = False
                self.people_seen.pop(p, None)
            case ObjectLost(object=o):
                if o in self.held:
                    self.held.remove(o)
            case PersonSeen(person=p, location=loc):
                self.people_seen[p] = loc

    # -- time ---------------------------------------------------------------
    def advance(self, now: float) -> bool:
        """Move the simulation to ``now``; True if the generalized state changed
        (a location reached, a phase done, the subtask finished)."""
        self.now = max(self.now, now)
        changed = False
        while self.job is not None:
            job = self.job
            if job.nav_goal is not None or job.op is not None:
                break  # the layer below moves it, or operates: its poses or its result say when it is done
            if job.hop is not None:
                node, arrival = job.hop
                if arrival > now:
                    break
                self.location, job.hop = node, None
                changed = True
                self._step(arrival)
            elif job.phase == "wait":
                if job.operate_until > now:
                    break
                job.phase = "to_start"  # arrived, and now the service may start
                self._step(job.operate_until)
            elif job.phase == "operate":
                if job.operate_until > now:
                    break
                job.phase = "to_end"
                changed = True
                self._step(job.operate_until)
            else:
                break  # _step finished or failed it
        return changed

    def _step(self, t: float) -> None:
        """Choose what comes next at time ``t``, with the robot at a location."""
        job = self.job
        assert job is not None
        sub = job.subtask
        goal = sub.start_location if job.phase == "to_start" else sub.end_location
        if job.phase in ("to_start", "to_end") and self.location != goal:
            if self.navigation:
                self._hand_down(job, goal, t)
                return
            if not self.takeover:
                self._finish("failed", t, f"no navigation layer is up to move the robot to {goal} (this "
                                          "deployment does not let the simulation move a real robot: takeover = false)")  # fmt: skip
                return
            hop = next_hop(self.building, self.blocked, self.location, goal)
            if hop is None:
                self._finish("failed", t, f"no open path from {self.location} to {goal}")
            else:
                job.hop = (hop[0], t + hop[1])
            return
        if job.phase == "to_start":
            ready = sub.earliest_service_s
            if ready is not None and t < ready:
                # arrived early: the service starts no sooner (the person is not there yet)
                job.phase, job.operate_until = "wait", ready
                return
            if sub.type in self.operations_below and sub.operation_s > 0:
                if self.navigation:
                    self._operate_below(job, t)
                    return
                if not self.takeover:
                    self._finish("failed", t, f"no layer below is up to do the {sub.type} operation "
                                              "(takeover = false)")  # fmt: skip
                    return
            job.phase, job.operate_until = "operate", t + sub.operation_s
            return
        if job.phase == "to_end":
            self._finish("done", t)

    # -- the navigation layer below -------------------------------------------
    def set_navigation(self, present: bool, now: float) -> bool:
        """A navigation layer appeared or went away; True if the state changed."""
        self.advance(now)
        self.navigation = present
        job = self.job
        if present or job is None or (job.nav_goal is None and job.op is None):
            return False
        if job.op is not None:
            op, job.op = job.op, None
            if not self.takeover:
                self._finish("failed", now, f"the layer below went away during the {op.operation} operation "
                                            "(takeover = false: the simulation does not stand in for it)")  # fmt: skip
                return True
            # the rest of the operation is timed here
            job.phase = "operate"
            job.operate_until = max(now, op.t_s + job.subtask.operation_s)
            return True
        goal, job.nav_goal = job.nav_goal, None
        if not self.takeover:
            assert goal is not None
            self._finish("failed", now, f"the navigation layer went away during the move to {goal.to}, last "
                                        f"reported at {self.location} (takeover = false: the simulation does not "
                                        "take a real robot's move over)")  # fmt: skip
            return True
        # It went away during a move: simulate the rest from the last location it reported.
        self._step(now)
        return True

    def on_operation(self, result: OperationResult, now: float) -> bool:
        """The layer below says how an operation ended; True if the state changed."""
        self.advance(now)
        job = self.job
        if job is None or job.op is None or result.op_id != job.op.op_id:
            return False  # a stopped operation's late result, or another's
        op, job.op = job.op, None
        if result.outcome == "failed":
            self._finish("failed", now, f"{op.operation} failed: {result.detail or 'the layer below said so'}")
            return True
        job.phase = "to_end"
        self._step(min(now, max(result.t_s, op.t_s)))
        self.advance(now)
        return True

    def _operate_below(self, job: Job, t: float) -> None:
        self.ops_sent += 1
        sub = job.subtask
        job.phase = "operate_below"
        job.op = StartOperation(op_id=f"o{self.ops_sent}", t_s=max(0.0, t), subtask_id=sub.id, operation=sub.type,
                                location=self.location, object=sub.object, person=sub.person)  # fmt: skip
        self.outbox.append(job.op)

    def on_pose(self, pose: Pose, now: float) -> bool:
        """A pose from the navigation layer; True if the generalized state changed.

        Only poses of the move under way count: the simulation is the
        authority for everything else (a late pose of a stopped move)."""
        from .generalize import location_of

        self.advance(now)
        job = self.job
        if job is None or job.nav_goal is None or pose.goal_id != job.nav_goal.goal_id:
            return False
        if location_of(pose) not in {loc.name for loc in self.building.locations}:
            return False
        changed = location_of(pose) != self.location
        self.location = location_of(pose)
        if pose.status == "failed":
            job.nav_goal = None
            self._finish("failed", now, pose.detail or f"navigation failed on the way to {pose.goal}")
            return True
        if pose.status == "arrived" and self.location == job.nav_goal.to:
            job.nav_goal = None
            # The operation starts when the robot arrived, not when the pose was
            # heard (a tick later); never before the move was handed down.
            self._step(min(now, max(pose.t_s, job.started_s, job.nav_started_s)))
            self.advance(now)
            return True
        return changed

    def _hand_down(self, job: Job, goal: str, t: float) -> None:
        self.goals_sent += 1
        job.hop = None
        job.nav_goal = NavGoal(
            goal_id=f"g{self.goals_sent}", t_s=max(0.0, t), start=self.location, to=goal, avoid=self._avoid()
        )
        job.nav_started_s = t
        self.outbox.append(job.nav_goal)

    def _reroute(self, now: float) -> None:
        """A path changed during a handed-down move: the same goal again, with the paths to avoid."""
        job = self.job
        if job is not None and job.nav_goal is not None:
            job.nav_goal = msgspec.structs.replace(
                job.nav_goal, t_s=now, start=self.location, avoid=self._avoid()
            )
            self.outbox.append(job.nav_goal)

    def _avoid(self) -> list[Path]:
        return [Path(a=a, b=b) for a, b in sorted(tuple(sorted(p)) for p in self.blocked)]

    def take_outbox(self) -> list[NavCommand | OperationCommand]:
        out, self.outbox = self.outbox, []
        return out

    def _finish(self, outcome: str, t: float, detail: str = "") -> None:
        job = self.job
        assert job is not None
        sub = job.subtask
        if job.nav_goal is not None:  # interrupted while the navigation layer moves it
            self.outbox.append(NavStop(goal_id=job.nav_goal.goal_id, t_s=max(0.0, t)))
            job.nav_goal = None
        if job.op is not None:  # interrupted while the layer below operates
            self.outbox.append(StopOperation(op_id=job.op.op_id, t_s=max(0.0, t)))
            job.op = None
        if outcome == "done" and sub.object:
            if sub.type in TAKES and sub.object not in self.held:
                self.held.append(sub.object)
            elif sub.type in GIVES and sub.object in self.held:
                self.held.remove(sub.object)
        self.finished = FinishedSubtask(subtask_id=sub.id, outcome=outcome, t_s=int(t), detail=detail)  # type: ignore[arg-type]
        self.job = None

    # -- the generalized state ----------------------------------------------
    def state(self, now: float) -> RobotState:
        running = None
        if self.job is not None:
            job = self.job
            span = max(1.0, job.expected_end_s - job.started_s)
            running = RunningSubtask(
                subtask_id=job.subtask.id,
                started_at_s=int(job.started_s),
                expected_end_s=max(job.expected_end_s, int(now)),
                end_location=job.subtask.end_location,
                progress=round(min(1.0, max(0.0, (now - job.started_s) / span)), 3),
            )
        return RobotState(
            robot=self.robot,
            t_s=int(now),
            location=self.location,
            held_objects=list(self.held),
            people_seen=dict(self.people_seen),
            blocked_paths=self._avoid(),
            vip_present=self.vip_present,
            running=running,
            finished=self.finished,
        )
