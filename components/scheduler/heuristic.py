"""A starting schedule: constructions, a feasibility search, then local search.

Several constructions are tried: the subtasks sorted by latest end, latest
start and earliest start, each timed as it stands; a dispatcher that always
takes the most urgent subtask the robot can still reach in time; and
cheapest insertion under the same three orders, every candidate order timed
exactly.  When none of them is feasible (wide windows in a large pool), the
order that breaks the windows least is mended (:mod:`.feasible`) until it
breaks none, for as long as the caller allows: "no schedule" is the worst
answer a scheduler can give, since the task layer then cancels tasks that
fit.  The best feasible order is then improved by moving one subtask at a
time to its best place until no move helps or the time budget is spent.
The result seeds the search and the MIP; it is never reported as optimal by
itself.
"""

from __future__ import annotations

import time
from dataclasses import replace

from .feasible import Mender
from .preprocess import Facts
from .problem import Problem
from .timing import cost, earliest_times

Start = tuple[list[int], list[int], list[int]]  # order, starts, ends
_LATE_PLACES = 3  # places tried per subtask once the budget is spent
# The start's work is counted, not timed, so that it is the same start on a
# loaded machine as on an idle one, and the same under a longer time limit
# (a longer limit must never end worse).  One unit: one subtask timed in a
# candidate order; about 0.2-0.4 s per million here.  The time budget stays
# as a safety for very short limits.
INSERT_WORK = 250_000
IMPROVE_WORK = 100_000


class Work:
    """A budget of work units with a time deadline behind it."""

    def __init__(self, units: int, deadline: float, abort: float | None = None) -> None:
        self.left = units
        self.deadline = deadline
        self.abort = abort  # past this, a construction gives up: the caller's time limit comes first

    def spend(self, units: int) -> None:
        self.left -= units

    @property
    def spent(self) -> bool:
        return self.left <= 0 or time.perf_counter() > self.deadline

    @property
    def overdue(self) -> bool:
        return self.abort is not None and time.perf_counter() > self.abort


def initial_order(
    p: Problem,
    budget_s: float = 0.25,
    hint: list[int] | None = None,
    repair_s: float | None = None,
    mend: bool = True,
    quick: bool = False,
    improve: bool = True,
) -> Start | None:
    """The best start found within ``budget_s``; ``hint`` is an order to begin
    from (the previous schedule): what it lacks is inserted into it.  When no
    construction is feasible, the repair search goes on for up to
    ``repair_s`` in all (default: ``budget_s``), unless ``mend`` is false.
    ``quick``: only the constructions that time each order once (the hint,
    the three rules, the dispatcher), no insertion, no repair, no improvement:
    what the exact search can start from at once.  ``improve=False``: no moves
    of one subtask at the end (:func:`improve_moves` does them apart: two
    thirds of the start's time on office pools of 30)."""
    t0 = time.perf_counter()
    deadline = t0 + budget_s
    hard = t0 + max(budget_s, repair_s if repair_s is not None else budget_s)
    rules = [
        lambda k: (p.wmax[k], p.wmin[k], k),
        lambda k: (p.wmax[k] - p.min_duration(k), k),
        lambda k: (p.wmin[k], p.wmax[k], k),
    ]
    best: tuple[int, list[int]] | None = None
    work = Work(INSERT_WORK, deadline, abort=t0 + 2 * budget_s)
    if hint:
        kept = [k for k in hint if 0 <= k < p.n]
        order = _insert_all(p, [k for k in range(p.n) if k not in set(kept)], kept, work)
        c = None if order is None else _cost_of(p, order)
        if order is not None and c is not None:
            best = (c, order)
    for rule in rules:
        # The rule's order as it is, timed once (O(n)): with loose windows it is
        # already a schedule, and a large pool may leave no time for insertion.
        plain = _with_dependencies_first(p, sorted(range(p.n), key=rule))
        c = _cost_of(p, plain)
        if c is not None and (best is None or c < best[0]):
            best = (c, plain)
    closest = [_with_dependencies_first(p, sorted(range(p.n), key=rule)) for rule in rules]
    urgent = dispatch(p)
    if urgent is not None:
        c = _cost_of(p, urgent)
        if c is not None and (best is None or c < best[0]):
            best = (c, urgent)
        closest.append(urgent)
    if quick:
        if best is None:
            return None
        times = earliest_times(p, best[1])
        return None if times is None else (best[1], times[0], times[1])
    for rule in rules:
        if work.spent:
            break
        order = _insert_all(p, sorted(range(p.n), key=rule), None, work)
        if order is not None:
            c = _cost_of(p, order)
            if c is not None and (best is None or c < best[0]):
                best = (c, order)
    if best is None:
        if not mend:
            return None
        mended = Mender(p, closest).run(hard)
        c = None if mended is None else _cost_of(p, mended)
        if mended is None or c is None:
            return None
        best = (c, mended)
    if not improve:
        times = earliest_times(p, best[1])
        return None if times is None else (best[1], times[0], times[1])
    order = _improve(p, best[1], Work(IMPROVE_WORK, max(deadline, time.perf_counter() + 0.1 * budget_s)))
    times = earliest_times(p, order)
    return None if times is None else (order, times[0], times[1])


def improve_moves(p: Problem, order: list[int], budget_s: float) -> list[int]:
    """The start's last step alone: moves of one subtask while they help (the
    same work budget as in :func:`initial_order`, within ``budget_s``)."""
    if _cost_of(p, order) is None:
        return order
    return _improve(p, list(order), Work(IMPROVE_WORK, time.perf_counter() + budget_s))


def closest_orders(p: Problem, facts: Facts | None = None) -> list[list[int]]:
    """The constructions' orders whether or not they fit: where a repair starts.
    With the preprocessing's bounds, also by latest start and by the middle of
    the start's bounds (on pools with many chains they break the windows 1.5-3
    times less than the raw windows' rules); with windows on the service start,
    also by latest service start and by ready time."""
    rules = [
        lambda k: (p.wmax[k], p.wmin[k], k),
        lambda k: (p.wmax[k] - p.min_duration(k), k),
        lambda k: (p.wmin[k], p.wmax[k], k),
    ]
    if facts is not None:
        rules += [lambda k: (facts.ls[k], facts.es[k], k), lambda k: (facts.es[k] + facts.ls[k], k)]
    # Windows on the service start (a TSPTW's ready times and deadlines) tell an order the subtasks'
    # own windows do not: by ready time, and by latest service start (as the TSPTW's heuristics
    # start; mostly what the latest ends say already). On gendreau n60w140.002 the order by ready
    # time is the least violating start, and a schedule is found in 0.22 CPU s instead of 3.96.
    if p.serve_by and any(b is not None for b in p.serve_by):
        rules.append(lambda k: (_served_by(p, k), p.ready[k] if p.ready else 0, k))
    if p.ready and any(p.ready):
        rules.append(lambda k: (p.ready[k], _served_by(p, k), k))
    orders = [_with_dependencies_first(p, sorted(range(p.n), key=rule)) for rule in rules]
    urgent = dispatch(p)
    return orders if urgent is None else [*orders, urgent]


def _served_by(p: Problem, k: int) -> int:
    """``k``'s latest service start, or past every window when it has none."""
    by = p.serve_by[k] if p.serve_by else None
    return p.wmax[k] if by is None else by


def dispatch(p: Problem) -> list[int] | None:
    """Build the chain forward: take the most urgent subtask (the least late,
    then the earliest latest start) unless another one fits before it without
    making it late; of those, the one that ends first.  O(n^2): its data in
    plain lists, read once (200 subtasks, 40 000 candidates)."""
    n, g = p.n, p.gap
    dist, sloc, eloc = p.dist, p.start_loc, p.end_loc
    inner = [p.inner(k) for k in range(n)]
    lo = [max(p.wmin[k], p.origin_time) for k in range(n)]
    work = [p.operation[k] + (inner[k] or 0) for k in range(n)]
    floor = [p.earliest_end(k) for k in range(n)]
    by = [p.serve_by[k] if p.serve_by else None for k in range(n)]
    urgency = [(p.due[k] if p.late_cost and p.late_cost[k] else p.wmax[k]) - work[k] for k in range(n)]
    wmax, dep = p.wmax, p.depends
    placed: list[int] = []
    todo = [k for k in range(n) if inner[k] is not None]
    if len(todo) < n:
        return None
    t = p.origin_time - g
    here = p.origin
    ends: dict[int, int] = {}
    while todo:
        keys: dict[int, tuple[int, int, int]] = {}  # k -> (lateness, latest start, end)
        for k in todo:
            i = dep[k]
            if i is not None and i not in ends:
                continue
            travel = dist[here][sloc[k]]
            if travel is None:
                continue
            s = t + g if t + g > lo[k] else lo[k]
            if i is not None and ends[i] + g > s:
                s = ends[i] + g
            e = s + work[k] + travel
            if e < floor[k]:
                e = floor[k]
            late = e - wmax[k] if e > wmax[k] else 0
            b = by[k]
            if b is not None and s + travel > b:
                late += s + travel - b
            keys[k] = (late, urgency[k], e)
        if not keys:
            return None
        u = min(keys, key=keys.__getitem__)
        pick = u
        i = dep[u]
        for j, (late, _, e) in keys.items():
            if j == u or late or e >= keys[pick][2]:
                continue
            tr = dist[eloc[j]][sloc[u]]
            if tr is None:
                continue
            s_u = e + g if e + g > p.wmin[u] else p.wmin[u]
            if i is not None and ends[i] + g > s_u:
                s_u = ends[i] + g
            e_u = max(s_u + work[u] + tr, floor[u])
            if e_u <= wmax[u] and (by[u] is None or s_u + tr <= by[u]):  # type: ignore[operator]
                pick = j
        placed.append(pick)
        todo.remove(pick)
        ends[pick] = keys[pick][2]
        t, here = keys[pick][2], eloc[pick]
    return placed


def _with_dependencies_first(p: Problem, order: list[int]) -> list[int]:
    """``order`` with each subtask moved after the one it depends on, if it came before."""
    placed: set[int] = set()
    out: list[int] = []

    def place(k: int) -> None:
        if k in placed:
            return
        i = p.depends[k]
        if i is not None:
            place(i)
        placed.add(k)
        out.append(k)

    for k in order:
        place(k)
    return out


def _cost_of(p: Problem, order: list[int]) -> int | None:
    times = earliest_times(p, order)
    return None if times is None else cost(p, order, times[1])


def _positions(p: Problem, order: list[int], k: int) -> range:
    """Where k may go: after what it depends on, before what depends on it."""
    i = p.depends[k]
    first = order.index(i) + 1 if i is not None and i in order else 0
    dependents = [r for r, j in enumerate(order) if p.depends[j] == k]
    last = min(dependents) if dependents else len(order)
    return range(first, last + 1)


def _insert_all(
    p: Problem, sequence: list[int], order: list[int] | None = None, work: Work | None = None
) -> list[int] | None:
    """Insert each subtask where it adds the least.  Trying every place costs
    O(n) timings of O(n) each per subtask: once the work is spent (a large
    pool) the rest only try the last few places, so a start is ready in time."""
    order = list(order or [])
    for k in sequence:
        best: tuple[int, list[int]] | None = None
        places = _positions(p, order, k)
        if work is not None and work.spent:
            if work.overdue:  # even the last few places each take too long (a pool of 200: 1.5 s)
                return None
            places = places[-_LATE_PLACES:]
        for pos in places:
            cand = order[:pos] + [k] + order[pos:]
            if work is not None:
                work.spend(len(cand))
            times = _partial_times(p, cand)
            if times is not None:
                c = cost(p, cand, times[1])
                if best is None or c < best[0]:
                    best = (c, cand)
        if best is None:
            return None
        order = best[1]
    return order


def _improve(p: Problem, order: list[int], work: Work) -> list[int]:
    current = _cost_of(p, order)
    assert current is not None
    improved = True
    while improved and not work.spent:
        improved = False
        for k in list(order):
            rest = [j for j in order if j != k]
            for pos in _positions(p, rest, k):
                cand = rest[:pos] + [k] + rest[pos:]
                if cand == order:
                    continue
                if work.spent:  # within a subtask's places too: on a pool of 150 they took 0.4 s
                    break
                work.spend(len(cand))
                c = _cost_of(p, cand)
                if c is not None and c < current:
                    order, current, improved = cand, c, True
                    break
            if work.spent:
                break
    return order


def _partial_times(p: Problem, order: list[int]) -> tuple[list[int], list[int]] | None:
    """Time a partial order: a dependency not yet inserted is ignored."""
    inside = set(order)
    missing = [k for k in order if p.depends[k] is not None and p.depends[k] not in inside]
    if not missing:
        return earliest_times(p, order)
    deps = list(p.depends)
    for k in missing:
        deps[k] = None
    return earliest_times(replace(p, depends=tuple(deps)), order)
