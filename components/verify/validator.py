"""An independent validator of a schedule, in seconds.

It re-derives every rule from the schemas, not from the scheduler: travel
times are recomputed here (Floyd-Warshall over the open edges), no rounding
to time units is involved, and no module of ``components.scheduler`` or
``components.domain.travel`` is imported.  So a bug in the scheduler's
discretization or timing shows up as a violation instead of being repeated.

The rules (one robot, one chain, in list order, from the robot's origin):

- ``s_j >= w_min_j``, ``s_j >= origin time`` (now; a running subtask's expected end plus the
  transition), ``e_j <= w_max_j``
- ``s_j <= w_max_j - o_j - d(ls_j, le_j)``, ``e_j >= w_min_j + o_j + d(ls_j, le_j)``
- ``s_j >= e_prev + transition`` (not for the first, which follows the origin)
- ``e_j >= s_j + o_j + d(le_prev, ls_j) + d(ls_j, le_j)``: travel is inside j
- a dependency ends (plus transition) before the dependent starts, and the
  dependent ends within its cool-down of that end
- the pool, minus the running and completed subtasks, appears exactly once
- a window on the service start: the robot arrives at ``s_j + d(le_prev, ls_j)``
  no later than ``latest_service_s``, and serves no sooner than
  ``earliest_service_s`` (it waits): ``e_j >= max(arrival, earliest_service_s)
  + o_j + d(ls_j, le_j)``
- a soft window (``late_cost_per_min``) may be passed, up to
  ``latest_end_hard_s`` when given; each entry's ``late_s`` must say by how
  much; the cool-down stays hard
- the objective, when given: ``sum p_j (e_j - now)``, plus for each soft
  window ``p_j w_j L_j`` in units, with ``w_j`` the cost of a unit late
  (``late_cost_per_min`` x unit / 60, rounded up) and ``L_j`` the units past
  the latest end rounded down to a unit (docs/model.md)
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

from opportune.schemas.map import Map
from opportune.schemas.schedule import ScheduledSubtask
from opportune.schemas.solve import Scheduled, SolveReply, entries_of
from opportune.schemas.state import RobotState
from opportune.schemas.task import Subtask

Distance = Callable[[str, str], int | None]


@dataclass(frozen=True)
class Violation:
    code: str  # window_start, window_end, latest_start, earliest_end, order, travel, ...
    subtask_id: str  # "" when not about one subtask
    detail: str  # a sentence with the numbers


def travel_times(building: Map, blocked: Iterable[tuple[str, str]] = ()) -> Distance:
    """``d(a, b)`` in seconds over the map's undirected edges minus ``blocked``;
    None when unreachable or when a name is not on the map."""
    names = [loc.name for loc in building.locations]
    index = {name: k for k, name in enumerate(names)}
    cut = {frozenset(pair) for pair in blocked}
    inf = float("inf")
    n = len(names)
    dist: list[list[float]] = [[0.0 if i == j else inf for j in range(n)] for i in range(n)]
    for edge in building.edges:
        if frozenset((edge.a, edge.b)) in cut or edge.a not in index or edge.b not in index:
            continue
        a, b = index[edge.a], index[edge.b]
        # parallel edges: the fastest one counts
        dist[a][b] = dist[b][a] = min(dist[a][b], edge.travel_s)
    for k in range(n):
        dk = dist[k]
        for i in range(n):
            dik = dist[i][k]
            if dik == inf:
                continue
            # a row at a time (a TSPTW map of 200 customers joined to each other takes 8 M steps)
            dist[i] = [x if x <= dik + y else dik + y for x, y in zip(dist[i], dk, strict=True)]

    def d(a: str, b: str) -> int | None:
        if a not in index or b not in index:
            return None
        x = dist[index[a]][index[b]]
        return None if x == inf else int(x)

    return d


def validate(
    subtasks: Sequence[Subtask],
    building: Map,
    state: RobotState,
    now_s: int,
    entries: Sequence[ScheduledSubtask],
    *,
    transition_s: int = 0,
    completed: Mapping[str, int] | None = None,
    objective: int | None = None,
    time_unit_s: int | None = None,
    objective_from_s: int | None = None,
) -> list[Violation]:
    """Every violation of ``entries`` as the schedule of ``subtasks``; [] if valid.

    ``objective`` is counted in units of ``time_unit_s`` from ``objective_from_s``
    (default ``now_s``): a reply counts from its own ``now_s``, which is up to a
    unit before the moment of solving while a subtask runs (docs/model.md)."""
    d = travel_times(building, [(p.a, p.b) for p in state.blocked_paths])
    out: list[Violation] = []

    def bad(code: str, sid: str, detail: str) -> None:
        out.append(Violation(code, sid, detail))

    # Subtasks that are over or under way end at a known time and are not scheduled.
    done_end: dict[str, int] = dict(completed or {})
    origin_loc, origin_t, free_t = state.location, now_s, now_s
    if state.running is not None:
        origin_loc = state.running.end_location
        origin_t = max(now_s, state.running.expected_end_s)
        done_end[state.running.subtask_id] = origin_t
        free_t = origin_t + transition_s  # the next subtask starts a transition after it, as after any
    pool: dict[str, Subtask] = {}
    for given in subtasks:
        pool.setdefault(given.id, given)

    starts: dict[str, int] = {}  # first occurrence of each scheduled id
    ends: dict[str, int] = {}
    prev_loc, prev_end = origin_loc, None
    for k, entry in enumerate(entries):
        sid, s, e = entry.subtask_id, entry.start_s, entry.end_s
        sub: Subtask | None = pool.get(sid)
        if sid in done_end:
            bad("duplicate", sid, f"entry {k} schedules {sid}, which is already running or completed")
            sub = None  # its window no longer applies
        elif sub is None:
            bad("unknown", sid, f"entry {k} schedules {sid}, which is not in the pool")
        elif sid in ends:
            bad("duplicate", sid, f"entry {k} schedules {sid} a second time")
        else:
            starts[sid], ends[sid] = s, e
        if sub is not None:
            _check_fields(entry, sub, k, bad)

        # The robot's path uses the pool's locations when known: they are the truth.
        ls = sub.start_location if sub else entry.start_location
        le = sub.end_location if sub else entry.end_location
        op = sub.operation_s if sub else 0
        if s < free_t:
            after = f" (the running subtask's end {origin_t} s + transition {transition_s} s)" if free_t != origin_t else ""
            bad("origin", sid, f"starts at {s} s, before the robot is free at {free_t} s{after}")
        if prev_end is not None and s < prev_end + transition_s:
            bad(
                "order",
                sid,
                f"starts at {s} s, before the previous entry's end {prev_end} s + transition {transition_s} s",
            )
        travel, inner = d(prev_loc, ls), d(ls, le)
        for a, b, t in ((prev_loc, ls, travel), (ls, le, inner)):
            if t is None:
                bad("unreachable", sid, f"no open path from {a} to {b}")
        if travel is not None and inner is not None and e < s + op + travel + inner:
            bad(
                "travel",
                sid,
                f"ends at {e} s but needs {s} + operation {op} + travel {travel} ({prev_loc} -> {ls})"
                f" + inner travel {inner} = {s + op + travel + inner} s",
            )
        if sub is not None:
            _check_window(sub, s, e, inner, bad)
            if travel is not None and inner is not None:
                _check_service(sub, s, e, travel, inner, bad)
            late = max(0, e - sub.latest_end_s) if sub.late_cost_per_min is not None else 0
            if entry.late_s != late:  # (a hard window ending late is a window_end already)
                bad("late", sid, f"says it ends {entry.late_s} s late, but it ends at {e} s, latest end {sub.latest_end_s} s")
        prev_loc, prev_end = le, e

    for sub in subtasks:
        if sub.id not in done_end and sub.id not in ends:
            bad("missing", sub.id, f"{sub.id} is in the pool but not scheduled")

    for sid, e_j in ends.items():
        sub = pool[sid]
        if sub.depends_on is None:
            continue
        dep = sub.depends_on
        e_i = done_end.get(dep, ends.get(dep))
        if e_i is None:
            bad("dependency", sid, f"depends on {dep}, which is neither scheduled, running nor completed")
            continue
        if e_i + transition_s > starts[sid]:
            bad(
                "dependency",
                sid,
                f"starts at {starts[sid]} s, before {dep} ends at {e_i} s + transition {transition_s} s",
            )
        if sub.cooldown_s is not None and e_j - e_i > sub.cooldown_s:
            bad(
                "cooldown",
                sid,
                f"ends {e_j - e_i} s after {dep} ends ({e_i} s), cool-down {sub.cooldown_s} s",
            )

    if objective is not None and time_unit_s is not None:
        zero = now_s if objective_from_s is None else objective_from_s
        total = sum(
            (pool[x.subtask_id].priority if x.subtask_id in pool else x.priority) * (x.end_s - zero)
            for x in entries
        )
        # on the reply's grid too: its due units are its latest ends rounded down from ``zero``
        late = sum(_late_units(pool[x.subtask_id], x.end_s, zero, time_unit_s) for x in entries if x.subtask_id in pool)
        if total % time_unit_s != 0:
            bad("objective", "", f"sum p*(e - now) = {total} s is not a multiple of the unit {time_unit_s} s")
        elif total // time_unit_s + late != objective:
            bad(
                "objective",
                "",
                f"objective {objective} != sum p*(e - now) / {time_unit_s} = {total // time_unit_s}"
                + (f" + lateness {late}" if late else ""),
            )
    return out


def _late_units(sub: Subtask, end_s: int, zero_s: int, unit: int) -> int:
    """The objective's lateness term of a soft window, in units of the grid whose unit 0 is ``zero_s``."""
    if not sub.late_cost_per_min:
        return 0
    per_unit = -(-sub.late_cost_per_min * unit // 60)
    late = (end_s - zero_s) // unit - (sub.latest_end_s - zero_s) // unit
    return sub.priority * per_unit * late if late > 0 else 0


def validate_reply(
    subtasks: Sequence[Subtask],
    building: Map,
    state: RobotState,
    now_s: int,
    reply: SolveReply,
    *,
    transition_s: int = 0,
    completed: Mapping[str, int] | None = None,
) -> list[Violation]:
    """:func:`validate` on a reply's entries; its objective is checked when it
    states one for a non-empty schedule (an empty one has nothing to check)."""
    objective = reply.objective if isinstance(reply, Scheduled) and reply.entries else None
    return validate(
        subtasks,
        building,
        state,
        now_s,
        entries_of(reply),
        transition_s=transition_s,
        completed=completed,
        objective=objective,
        time_unit_s=reply.time_unit_s,
        objective_from_s=reply.now_s,
    )


def _check_fields(
    entry: ScheduledSubtask, sub: Subtask, k: int, bad: Callable[[str, str, str], None]
) -> None:
    """The entry must restate the subtask it schedules, field for field."""
    for name, got, want in (
        ("task_id", entry.task_id, sub.task_id),
        ("start_location", entry.start_location, sub.start_location),
        ("end_location", entry.end_location, sub.end_location),
        ("priority", entry.priority, sub.priority),
    ):
        if got != want:
            bad("mismatch", sub.id, f"entry {k} has {name} {got!r}, the subtask has {want!r}")


def _check_service(
    sub: Subtask, s: int, e: int, travel: int, inner: int, bad: Callable[[str, str, str], None]
) -> None:
    """The window on the service start: the robot arrives at ``s + travel``, serves from then or from the
    ready time if later, and must have arrived by the latest service start."""
    arrival = s + travel
    if sub.latest_service_s is not None and arrival > sub.latest_service_s:
        bad("service_late", sub.id,
            f"arrives at {arrival} s (sets off {s} s + travel {travel} s), after its latest service start "
            f"{sub.latest_service_s} s")  # fmt: skip
    if sub.earliest_service_s is not None:
        serve = max(arrival, sub.earliest_service_s)
        if e < serve + sub.operation_s + inner:
            bad("service_early", sub.id,
                f"ends at {e} s, but its service starts at {serve} s at the earliest (earliest service start "
                f"{sub.earliest_service_s} s) + operation {sub.operation_s} + travel {inner} = "
                f"{serve + sub.operation_s + inner} s")  # fmt: skip


def _check_window(
    sub: Subtask, s: int, e: int, inner: int | None, bad: Callable[[str, str, str], None]
) -> None:
    lo, hi, op = sub.earliest_start_s, sub.latest_end_s, sub.operation_s
    soft = sub.late_cost_per_min is not None
    if soft:  # a soft window may be passed, up to its hard end if it has one
        hi = sub.latest_end_hard_s if sub.latest_end_hard_s is not None else max(e, s + op + (inner or 0))
    if s < lo:
        bad("window_start", sub.id, f"starts at {s} s, before its earliest start {lo} s")
    if e > hi:
        what = "hard latest end" if soft else "latest end"
        bad("window_end", sub.id, f"ends at {e} s, after its {what} {hi} s")
    if inner is None:
        return  # already reported as unreachable
    if s > hi - op - inner:
        bad(
            "latest_start",
            sub.id,
            f"starts at {s} s, after latest end {hi} - operation {op} - travel {inner} s",
        )
    if e < lo + op + inner:
        bad(
            "earliest_end",
            sub.id,
            f"ends at {e} s, before earliest start {lo} + operation {op} + travel {inner} s",
        )
