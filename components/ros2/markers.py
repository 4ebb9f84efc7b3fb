"""The plan as markers for RViz and Foxglove on the ROS side, described without ROS.

:func:`plan_markers` turns what the task layer publishes (the schedule, the
robot's state) into :class:`MarkerSpec` values that :mod:`.node` makes a
``visualization_msgs/msg/MarkerArray`` of, in the pose table's frame:

- ``locations``: a sphere at each location's pose, ``labels`` its name;
- ``route``: a line along the map's open edges through the locations the
  schedule will take the robot to, in order, from where it is;
- ``running``: a cylinder where the running subtask happens, and its id and
  type above it;
- ``stops``: the subtasks still to run, numbered in order above their locations.
"""

from __future__ import annotations

from dataclasses import dataclass

from opportune.components.domain.travel import TravelMap
from opportune.schemas.schedule import Schedule
from opportune.schemas.state import RobotState

from .poses import PoseTable

Rgba = tuple[float, float, float, float]
GREY: Rgba = (0.6, 0.6, 0.6, 0.8)
WHITE: Rgba = (1.0, 1.0, 1.0, 1.0)
BLUE: Rgba = (0.2, 0.5, 1.0, 0.9)
ORANGE: Rgba = (1.0, 0.55, 0.0, 0.9)


@dataclass(frozen=True)
class MarkerSpec:
    ns: str
    id: int
    kind: str  # sphere, text, line, arrow, cylinder
    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    color: Rgba = GREY
    text: str = ""
    points: tuple[tuple[float, float, float], ...] = ()


def plan_markers(table: PoseTable, schedule: Schedule | None, state: RobotState | None) -> list[MarkerSpec]:
    out: list[MarkerSpec] = []
    for k, (name, p) in enumerate(sorted(table.poses.items())):
        out.append(MarkerSpec("locations", k, "sphere", p.x, p.y, 0.0, (0.6, 0.6, 0.6), GREY))
        out.append(MarkerSpec("labels", k, "text", p.x, p.y, 1.2, (0.0, 0.0, 0.8), WHITE, name))
    stops = [] if schedule is None else schedule.entries
    route = _route(table, state, [(e.start_location, e.end_location) for e in stops])
    if len(route) > 1:
        points = tuple((table.of(n).x, table.of(n).y, 0.1) for n in route)
        out.append(MarkerSpec("route", 0, "line", scale=(0.3, 0.0, 0.0), color=BLUE, points=points))
    running = state.running if state is not None else None
    for k, entry in enumerate(stops):
        where = table.of(entry.start_location)
        if running is not None and entry.subtask_id == running.subtask_id:
            out.append(MarkerSpec("running", 0, "cylinder", where.x, where.y, 0.5, (1.5, 1.5, 1.0), ORANGE))
            out.append(MarkerSpec("running", 1, "text", where.x, where.y, 2.2, (0.0, 0.0, 0.9), ORANGE,
                                  f"now: {entry.subtask_id}"))  # fmt: skip
        else:
            out.append(MarkerSpec("stops", k, "text", where.x, where.y, 1.8 + 0.6 * (k % 3), (0.0, 0.0, 0.7), BLUE,
                                  f"{k + 1}. {entry.subtask_id}"))  # fmt: skip
    return out


def _route(table: PoseTable, state: RobotState | None, legs: list[tuple[str, str]]) -> list[str]:
    """The locations the robot passes, from where it is through every stop, along open edges."""
    if state is None or state.location not in table.poses:
        return []
    travel = TravelMap(table.building, [(p.a, p.b) for p in state.blocked_paths])
    route = [state.location]
    for start, end in legs:
        for stop in (start, end):
            path = travel.path(route[-1], stop) if stop in table.poses else None
            if path is None:
                return route  # the rest cannot be drawn (a stop cut off)
            route += path[1:]
    return route
