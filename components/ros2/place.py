"""A robot's pose on its map, generalized to what the subtask layer understands.

The subtask layer reads poses as "at location X" or "between X and Y,
fraction f of the way" (``schemas/navigation.py``: ``from_location``,
``to_location``, ``fraction``).  A ROS 2 robot says where it is as x, y and
a heading; this module turns the one into the other with the pose table
(:mod:`.poses`):

- while the robot drives a route of locations (:class:`Progress`), its pose
  is projected onto the route's edges, the edge under way and those after
  it: the robot never goes back along its route, and a location counts as
  passed once the pose is on the edge after it.  The fraction stays under 1
  until the location at the edge's end is reached, which only Nav2 says
  (its goal succeeded) or the next edge shows;
- standing still, with no route (:func:`place_of`), the robot is at the
  nearest location within ``arrive_m``, else on the nearest edge of the map,
  counted from its nearer end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .poses import PoseTable

# The fraction at which a location not yet reached is held: the subtask layer
# takes fraction 1 for "at the edge's end" (subtask/generalize.py).
NOT_YET = 0.999
TIE_M = 0.01  # two edges this close to the pose are as near as each other


@dataclass(frozen=True)
class Place:
    from_location: str  # the last location passed
    to_location: str  # the next one (the same one at a location)
    fraction: float = 0.0  # of the way from one to the other
    off_m: float = 0.0  # how far the pose is from the edge it was placed on

    @property
    def at(self) -> str | None:
        """The location the robot is at, if it is at one."""
        return self.from_location if self.from_location == self.to_location else None


def project(table: PoseTable, a: str, b: str, x: float, y: float) -> tuple[float, float]:
    """(fraction along a -> b, distance from the segment) of the point (x, y)."""
    pa, pb = table.of(a), table.of(b)
    dx, dy = pb.x - pa.x, pb.y - pa.y
    length2 = dx * dx + dy * dy
    if length2 == 0.0:  # the check refuses such a table; kept safe all the same
        return 0.0, math.hypot(x - pa.x, y - pa.y)
    t = max(0.0, min(1.0, ((x - pa.x) * dx + (y - pa.y) * dy) / length2))
    return t, math.hypot(x - (pa.x + t * dx), y - (pa.y + t * dy))


@dataclass
class Progress:
    """How far along ``route`` (its locations, in order) the robot has come."""

    table: PoseTable
    route: list[str]
    leg: int = 0  # the edge route[leg] -> route[leg + 1] under way
    lookahead: int = 1_000  # how many edges past ``leg`` a pose may be placed on (0: only the one under way)
    reached: bool = field(default=False, init=False)  # the route's last location reached

    def __post_init__(self) -> None:
        if not self.route:
            raise ValueError("a route has at least one location")
        for name in self.route:
            self.table.of(name)  # a KeyError names a location without a pose

    @property
    def edges(self) -> int:
        return len(self.route) - 1

    @property
    def here(self) -> str:
        """The last location passed."""
        return self.route[min(self.leg, self.edges)]

    def place(self, x: float, y: float) -> Place:
        """Where the pose (x, y) is along the route; moves ``leg`` on when a later edge is nearer."""
        if self.reached or self.edges == 0:
            end = self.route[-1]
            return Place(end, end, 0.0, self.table.distance(end, x, y))
        best: tuple[float, int, float] | None = None  # (off, leg, fraction)
        last = min(self.edges - 1, self.leg + self.lookahead)
        for k in range(self.leg, last + 1):
            t, off = project(self.table, self.route[k], self.route[k + 1], x, y)
            if best is None or off < best[0] - TIE_M or (off <= best[0] + TIE_M and k > best[1]):
                best = (off, k, t)
        assert best is not None
        off, self.leg, t = best
        return Place(self.route[self.leg], self.route[self.leg + 1], round(min(t, NOT_YET), 4), off)

    def reach(self, location: str) -> bool:
        """Nav2 says the robot reached ``location``: the route is passed up to it.
        False when ``location`` is not ahead on the route."""
        ahead = self.route[self.leg + 1 :] if not self.reached else []
        if location not in ahead:
            return False
        self.leg = self.leg + 1 + ahead.index(location)
        self.reached = self.leg >= self.edges
        return True


def place_of(table: PoseTable, x: float, y: float) -> Place:
    """Where a robot with no route is: at the nearest location within ``arrive_m``,
    else on the nearest edge of the map, from its nearer end."""
    name, gap = table.nearest(x, y)
    if gap <= table.arrive_m:
        return Place(name, name, 0.0, gap)
    best: Place | None = None
    for edge in table.building.edges:
        t, off = project(table, edge.a, edge.b, x, y)
        a, b, f = (edge.a, edge.b, t) if t <= 0.5 else (edge.b, edge.a, 1.0 - t)
        if best is None or off < best.off_m - TIE_M:
            best = Place(a, b, round(f, 4), off)
    return best if best is not None and best.off_m < gap else Place(name, name, 0.0, gap)
