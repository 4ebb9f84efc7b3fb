"""A simulated robot on the map: the subtask layer's pure core.

It executes one :class:`StartSubtask` at a time the way the MIP counts time:
travel from where it is to the subtask's start location along the shortest
open path, do the operation (``operation_s``), then travel to the end location
(an escort walks the person there).  It moves node by node and chooses the
next hop at each node, so a path blocked meanwhile is routed around; when no
path is left it stops and reports the subtask as failed.  An interrupt stops
it at once, at the last location it reached.

No clock: every method takes the mission time ``now``.  ``advance(now)``
moves the simulation on and says whether the generalized state changed.
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass, field

from opportune.schemas.commands import InterruptSubtask, StartSubtask
from opportune.schemas.map import Map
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
    phase: str = "to_start"  # to_start -> operate -> to_end
    hop: tuple[str, float] | None = None  # (next location, arrival time)
    operate_until: float = 0.0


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
            case UnblockPath(a=a, b=b):
                self.blocked.discard(frozenset((a, b)))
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
            if job.hop is not None:
                node, arrival = job.hop
                if arrival > now:
                    break
                self.location, job.hop = node, None
                changed = True
                self._step(arrival)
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
            hop = next_hop(self.building, self.blocked, self.location, goal)
            if hop is None:
                self._finish("failed", t, f"no open path from {self.location} to {goal}")
            else:
                job.hop = (hop[0], t + hop[1])
            return
        if job.phase == "to_start":
            job.phase, job.operate_until = "operate", t + sub.operation_s
            return
        if job.phase == "to_end":
            self._finish("done", t)

    def _finish(self, outcome: str, t: float, detail: str = "") -> None:
        job = self.job
        assert job is not None
        sub = job.subtask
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
            blocked_paths=[Path(a=a, b=b) for a, b in sorted(tuple(sorted(p)) for p in self.blocked)],
            vip_present=self.vip_present,
            running=running,
            finished=self.finished,
        )
