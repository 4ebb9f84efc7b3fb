"""A pool discretized into the scheduler's integer time units.

Times are counted in units of ``time_unit_s`` from ``now_s`` (unit 0).
Rounding is conservative, so that every schedule valid in units is valid in
seconds: earliest starts round up, latest ends down, operation and travel
times up, cool-downs down.

Unit 0 is the moment of solving, except while a subtask runs: then the grid
is laid so that the running subtask's expected end falls on a unit boundary
(unit 0 is up to one unit before the moment of solving; nothing can start
before the running subtask ends, so no schedule starts in the past).  Its
dependants then keep exactly the room the model gives a dependency when
nothing runs (a cool-down of ``c // time_unit_s`` units from its end), and a
pool planned while the robot was idle is planned on the same grid once the
first subtask runs to plan: starting it never loses a unit to rounding.

The robot is a chain's origin: it sets off from ``origin`` (its location, or
the end location of the subtask it is running) at ``origin_time`` (0, or the
expected end of that running subtask plus the transition).

A window on the service start (``earliest_service_s``, ``latest_service_s``)
is kept apart from the window: ``ready`` and ``serve_by`` (units, rounded
conservatively: up and down).  The robot arrives at the start location at
its set-off plus the travel there, waits until ``ready`` if it is early, and
must have arrived by ``serve_by``; so a ready time is a floor on the end
(``e >= ready + o + d(l^s, l^e)``) and a latest service start an upper bound
on the set-off plus the travel in (``s + d(prev, l^s) <= serve_by``).

A subtask that depends on one already done (or running) has no dependency
left in the problem: its window is narrowed instead, exactly: it starts no
sooner than that end plus the transition, and, with a cool-down, it ends no
later than that end plus the cool-down.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from opportune.components.domain.travel import TravelMap
from opportune.schemas.map import Map
from opportune.schemas.solve import SolveOptions
from opportune.schemas.state import RobotState
from opportune.schemas.task import Subtask

from .soft import horizon, soften


def ceil_div(a: int, b: int) -> int:
    return -(-a // b)


@dataclass(frozen=True)
class Problem:
    subtasks: tuple[Subtask, ...]
    locations: tuple[str, ...]  # index -> location name
    dist: tuple[tuple[int | None, ...], ...]  # travel in units; None: unreachable
    start_loc: tuple[int, ...]  # l^s per subtask (location index)
    end_loc: tuple[int, ...]  # l^e
    wmin: tuple[int, ...]  # earliest start, units from now (>= 0)
    wmax: tuple[int, ...]  # latest end, units from now (may be < 0: window passed)
    operation: tuple[int, ...]  # o >= 1
    priority: tuple[int, ...]
    cooldown: tuple[int | None, ...]
    depends: tuple[int | None, ...]  # index of the subtask depended on, in this problem
    origin: int
    origin_time: int
    gap: int  # units from an end to the next start (0: "not before")
    time_unit_s: int
    now_s: int  # the instant of unit 0: the moment of solving, or up to a unit before (a subtask runs)
    # soft windows (soft.py): wmax above is then the hard end; () when every window is hard
    due: tuple[int, ...] = ()  # the soft latest end, units from now
    late_cost: tuple[int, ...] = ()  # per unit late and unit of priority (0: a hard window)
    # the window on the service start, units from now; () when no subtask has one
    ready: tuple[int, ...] = ()  # the service starts no sooner (the robot waits there)
    serve_by: tuple[int | None, ...] = ()  # the robot has arrived by then (None: no bound)

    @property
    def n(self) -> int:
        return len(self.subtasks)

    def inner(self, i: int) -> int | None:
        """d(l^s_i, l^e_i): the travel inside subtask i."""
        return self.dist[self.start_loc[i]][self.end_loc[i]]

    def travel_in(self, prev: int | None, j: int) -> int | None:
        """Travel from the end of ``prev`` (None: the robot's origin) to the start of j."""
        src = self.origin if prev is None else self.end_loc[prev]
        return self.dist[src][self.start_loc[j]]

    def min_duration(self, j: int) -> int:
        return self.operation[j] + (self.inner(j) or 0)

    def earliest_end(self, k: int) -> int:
        """The least end of k in any order: from its earliest start, or from its
        ready time when the service may not start before."""
        ready = self.ready[k] if self.ready else 0
        return max(self.wmin[k], ready) + self.operation[k] + (self.inner(k) or 0)

    def arrives_in_time(self, k: int, s: int, travel: int) -> bool:
        """Whether setting off at s with ``travel`` to go reaches k's start location by its latest service start."""
        if not self.serve_by:
            return True
        by = self.serve_by[k]
        return by is None or s + travel <= by

    def end_cost(self, k: int, e: int) -> int:
        """What subtask k ending at e adds to the objective: ``p_k e``, plus
        ``p_k w_k`` per unit past a soft latest end."""
        if self.late_cost and self.late_cost[k] and e > self.due[k]:
            return self.priority[k] * (e + self.late_cost[k] * (e - self.due[k]))
        return self.priority[k] * e

    def late_units(self, k: int, e: int) -> int:
        return max(0, e - self.due[k]) if self.late_cost and self.late_cost[k] else 0

    def to_seconds(self, t_units: int) -> int:
        return self.now_s + t_units * self.time_unit_s


def build_problem(
    subtasks: Sequence[Subtask],
    building: Map,
    state: RobotState,
    now_s: int,
    options: SolveOptions,
    completed: Mapping[str, int] | None = None,
) -> Problem:
    """Discretize ``subtasks``.  The running subtask (``state.running``) is
    left out: it is fixed first, and the chain starts where it will end.
    ``completed`` maps subtasks already done to their end time (seconds), so
    the cool-down of a dependent still binds."""
    u = options.time_unit_s
    travel = TravelMap(building, [(p.a, p.b) for p in state.blocked_paths])
    done_end = dict(completed or {})
    origin_name = state.location
    origin_time = 0
    running_id = None
    zero_s = now_s  # the instant unit 0 stands for
    if state.running is not None:
        running_id = state.running.subtask_id
        origin_name = state.running.end_location
        end_s = max(now_s, state.running.expected_end_s)
        origin_time = ceil_div(end_s - now_s, u)
        # The grid through the running end: rounding the end up to a unit and
        # a dependant's cool-down down would otherwise lose a unit between them
        # (a coffee whose delivery takes exactly its cool-down, cancelled the
        # moment its make step starts).
        zero_s = end_s - origin_time * u
        done_end[running_id] = end_s
    todo = [s for s in subtasks if s.id != running_id and s.id not in (completed or {})]

    names = sorted({origin_name, *(s.start_location for s in todo), *(s.end_location for s in todo)})
    index = {name: k for k, name in enumerate(names)}

    rows = [travel.row(a) for a in names]  # seconds, by the map's own index
    at = [travel.index[b] for b in names]
    dist = tuple(tuple(None if (d := row[k]) is None else -(-d // u) for k in at) for row in rows)
    position = {s.id: k for k, s in enumerate(todo)}
    gap = ceil_div(options.transition_s, u)
    if running_id is not None:
        origin_time += gap
    wmin = [max(0, ceil_div(s.earliest_start_s - zero_s, u)) for s in todo]
    wmax = [(s.latest_end_s - zero_s) // u for s in todo]
    operation = [max(1, ceil_div(s.operation_s, u)) for s in todo]
    inner = [dist[index[s.start_location]][index[s.end_location]] or 0 for s in todo]
    longest = max((d for row in dist for d in row if d is not None), default=0)
    cooling = [ceil_div(s.cooldown_s or 0, u) for s in todo]
    served = any(s.earliest_service_s is not None or s.latest_service_s is not None for s in todo)
    ready = [max(0, ceil_div(s.earliest_service_s - zero_s, u)) if s.earliest_service_s is not None else 0
             for s in todo]  # fmt: skip
    serve_by = [None if s.latest_service_s is None else (s.latest_service_s - zero_s) // u for s in todo]
    ends_by = horizon(cooling, [max(a, b) for a, b in zip(wmin, ready, strict=True)], operation, inner, longest,
                      origin_time, gap)  # fmt: skip
    due, late_cost = soften(todo, wmax, ends_by, zero_s, u)  # soft windows: wmax becomes the hard end
    for k, s in enumerate(todo):
        done = done_end.get(s.depends_on) if s.depends_on else None
        if done is not None:
            wmin[k] = max(wmin[k], ceil_div(done - zero_s, u) + gap)
            if s.cooldown_s is not None:
                wmax[k] = min(wmax[k], (done + s.cooldown_s - zero_s) // u)
    return Problem(
        subtasks=tuple(todo),
        locations=tuple(names),
        dist=dist,
        start_loc=tuple(index[s.start_location] for s in todo),
        end_loc=tuple(index[s.end_location] for s in todo),
        wmin=tuple(wmin),
        wmax=tuple(wmax),
        operation=tuple(max(1, ceil_div(s.operation_s, u)) for s in todo),
        priority=tuple(s.priority for s in todo),
        cooldown=tuple(None if s.cooldown_s is None else s.cooldown_s // u for s in todo),
        depends=tuple(position.get(s.depends_on) if s.depends_on else None for s in todo),
        origin=index[origin_name],
        origin_time=origin_time,
        gap=gap,
        time_unit_s=u,
        now_s=zero_s,
        due=due,
        late_cost=late_cost,
        ready=tuple(ready) if served else (),
        serve_by=tuple(serve_by) if served else (),
    )
