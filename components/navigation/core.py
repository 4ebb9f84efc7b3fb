"""The navigation layer's pure core: a robot moving along the map's edges.

It takes goals (:class:`NavGoal`) and moves towards them along a shortest
open path, edge by edge, in small steps of mission time, saying where it is
as a :class:`Pose`: at a location, or a fraction of the way along an edge.
Stopped between two locations, it sets off again towards whichever end of
the edge makes the new route shorter.

No clock and no Zenoh: every method takes the mission time ``now`` and
returns the poses to publish, in order.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from opportune.components.domain.travel import TravelMap
from opportune.schemas.map import Map
from opportune.schemas.navigation import NavCommand, NavGoal, NavStop, Pose, PoseStatus


@dataclass
class Navigator:
    building: Map
    robot: str
    here: str | None = None  # the last location passed (None: not known until a goal says)
    step_s: float = 5.0  # at most this much mission time between two poses while moving
    now: float = 0.0
    next: str | None = None  # the location the robot is heading to on its edge
    edge_s: float = 0.0  # the current edge's travel time
    along_s: float = 0.0  # how far along it, in seconds of travel
    route: list[str] = field(default_factory=list)  # the locations after ``next``
    goal: NavGoal | None = None
    status: PoseStatus = "idle"
    detail: str = ""
    last_pose_s: float = -1e9

    def __post_init__(self) -> None:
        self.names = {loc.name for loc in self.building.locations}
        if self.here is not None and self.here not in self.names:
            raise ValueError(f"start location {self.here!r} is not in map {self.building.name}")

    # -- commands -------------------------------------------------------------
    def command(self, cmd: NavCommand, now: float) -> list[Pose]:
        poses = self.advance(now)
        if isinstance(cmd, NavStop):
            if self.goal is not None and cmd.goal_id == self.goal.goal_id and self.status == "moving":
                self.route, self.status, self.detail = [], "stopped", "stopped by the layer above"
                if self.next is not None and self.along_s == 0.0:
                    self.next = None  # still at the location: it never left
                poses.append(self.pose())
            return poses
        return poses + self._go(cmd)

    def _go(self, goal: NavGoal) -> list[Pose]:
        unknown = [x for x in (goal.start, goal.to) if x not in self.names]
        if unknown:
            self.goal, self.status = goal, "failed"
            self.detail = f"unknown location {', '.join(unknown)} in map {self.building.name}"
            return [self.pose()]
        if self.here is None or (self.next is None and self.here != goal.start):
            # Where the layer above says the robot is, when this layer cannot know
            # better: it has just attached, or it stands at a location.
            self.here, self.next, self.along_s = goal.start, None, 0.0
        self.goal, self.detail = goal, ""
        travel = TravelMap(self.building, [(p.a, p.b) for p in goal.avoid])
        if not self._plan(travel, goal.to):
            self.status, self.route = "failed", []
            self.detail = f"no open path from {self.here} to {goal.to}"
        elif self.next is None:
            self.status = "arrived"  # already there
        else:
            self.status = "moving"
        self.last_pose_s = self.now
        return [self.pose()]

    def _plan(self, travel: TravelMap, to: str) -> bool:
        """Set ``next`` and ``route`` towards ``to``; False when no open path reaches it."""
        assert self.here is not None
        if self.next is not None:  # between two locations: on to ``next``, or back to ``here``
            ahead = travel.d(self.next, to)
            back = travel.d(self.here, to)
            options = []
            if ahead is not None:
                options.append((self.edge_s - self.along_s + ahead, "ahead"))
            if back is not None:
                options.append((self.along_s + back, "back"))
            if not options:
                return False
            if min(options)[1] == "back":
                self.here, self.next = self.next, self.here
                self.along_s = self.edge_s - self.along_s
            self.route = _path(travel, self.next, to)[1:]
            return True
        if travel.d(self.here, to) is None:
            return False
        path = _path(travel, self.here, to)
        self.route = path[1:]
        self._next_edge()
        return True

    def _next_edge(self) -> None:
        if not self.route:
            self.next, self.edge_s, self.along_s = None, 0.0, 0.0
            return
        assert self.here is not None
        self.next = self.route.pop(0)
        self.edge_s, self.along_s = float(_edge_s(self.building, self.here, self.next)), 0.0

    # -- time -----------------------------------------------------------------
    def advance(self, now: float) -> list[Pose]:
        """Move on to ``now``: a pose at each location passed, and one on the way every ``step_s``."""
        poses: list[Pose] = []
        while self.status == "moving" and self.next is not None and self.now < now:
            remaining = self.edge_s - self.along_s
            if self.now + remaining > now:
                self.along_s += now - self.now
                self.now = now
                break
            self.now += remaining
            self.here = self.next
            self._next_edge()
            if self.next is None:
                self.status = "arrived"
            poses.append(self.pose())
            self.last_pose_s = self.now
        self.now = max(self.now, now)
        if self.status == "moving" and self.now - self.last_pose_s >= self.step_s:
            poses.append(self.pose())
            self.last_pose_s = self.now
        return poses

    def pose(self) -> Pose:
        here = self.here or self.building.locations[0].name
        on_edge = self.next is not None and self.edge_s > 0
        return Pose(
            robot=self.robot,
            t_s=round(self.now, 3),
            from_location=here,
            to_location=self.next if on_edge and self.next else here,
            fraction=round(min(1.0, self.along_s / self.edge_s), 4) if on_edge else 0.0,
            goal_id=self.goal.goal_id if self.goal else None,
            goal=self.goal.to if self.goal else None,
            status=self.status,
            detail=self.detail,
        )


def _edge_s(building: Map, a: str, b: str) -> int:
    return min(e.travel_s for e in building.edges if {e.a, e.b} == {a, b})


def _path(travel: TravelMap, start: str, to: str) -> list[str]:
    path = travel.path(start, to)
    assert path is not None  # the caller checked that ``to`` is reachable
    return path
