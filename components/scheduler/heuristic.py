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

    def __init__(self, units: int, deadline: float) -> None:
        self.left = units
        self.deadline = deadline

    def spend(self, units: int) -> None:
        self.left -= units

    @property
    def spent(self) -> bool:
        return self.left <= 0 or time.perf_counter() > self.deadline


def initial_order(
    p: Problem,
    budget_s: float = 0.25,
    hint: list[int] | None = None,
    repair_s: float | None = None,
    mend: bool = True,
    quick: bool = False,
) -> Start | None:
    """The best start found within ``budget_s``; ``hint`` is an order to begin
    from (the previous schedule): what it lacks is inserted into it.  When no
    construction is feasible, the repair search goes on for up to
    ``repair_s`` in all (default: ``budget_s``), unless ``mend`` is false.
    ``quick``: only the constructions that time each order once (the hint,
    the three rules, the dispatcher), no insertion, no repair, no improvement:
    what the exact search can start from at once."""
    t0 = time.perf_counter()
    deadline = t0 + budget_s
    hard = t0 + max(budget_s, repair_s if repair_s is not None else budget_s)
    rules = [
        lambda k: (p.wmax[k], p.wmin[k], k),
        lambda k: (p.wmax[k] - p.min_duration(k), k),
        lambda k: (p.wmin[k], p.wmax[k], k),
    ]
    best: tuple[int, list[int]] | None = None
    work = Work(INSERT_WORK, deadline)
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
    order = _improve(p, best[1], Work(IMPROVE_WORK, max(deadline, time.perf_counter() + 0.1 * budget_s)))
    times = earliest_times(p, order)
    return None if times is None else (order, times[0], times[1])


def closest_orders(p: Problem) -> list[list[int]]:
    """The constructions' orders whether or not they fit: where a repair starts."""
    rules = [
        lambda k: (p.wmax[k], p.wmin[k], k),
        lambda k: (p.wmax[k] - p.min_duration(k), k),
        lambda k: (p.wmin[k], p.wmax[k], k),
    ]
    orders = [_with_dependencies_first(p, sorted(range(p.n), key=rule)) for rule in rules]
    urgent = dispatch(p)
    return orders if urgent is None else [*orders, urgent]


def dispatch(p: Problem) -> list[int] | None:
    """Build the chain forward: take the most urgent subtask (the least late,
    then the earliest latest start) unless another one fits before it without
    making it late; of those, the one that ends first."""
    placed: list[int] = []
    done: set[int] = set()
    t = p.origin_time - p.gap
    prev: int | None = None
    ends: dict[int, int] = {}
    while len(placed) < p.n:
        keys: dict[int, tuple[int, int, int]] = {}  # k -> (lateness, latest start, end)
        for k in range(p.n):
            i = p.depends[k]
            if k in done or (i is not None and i not in done):
                continue
            travel, inner = p.travel_in(prev, k), p.inner(k)
            if travel is None or inner is None:
                continue
            s = max(p.wmin[k], p.origin_time, t + p.gap, ends[i] + p.gap if i is not None else 0)
            e = max(s + p.operation[k] + travel + inner, p.earliest_end(k))
            late = max(0, e - p.wmax[k])
            if not p.arrives_in_time(k, s, travel):
                late += s + travel - (p.serve_by[k] or 0)
            due = p.due[k] if p.late_cost and p.late_cost[k] else p.wmax[k]  # a soft window: urgent by its due time
            keys[k] = (late, due - p.operation[k] - inner, e)
        if not keys:
            return None
        u = min(keys, key=lambda k: keys[k])
        pick = u
        for j, (late, _, e) in keys.items():
            if j == u or late or e >= keys[pick][2]:
                continue
            tr = p.travel_in(j, u)
            if tr is None:
                continue
            i = p.depends[u]
            s_u = max(p.wmin[u], e + p.gap, ends[i] + p.gap if i is not None else 0)
            e_u = max(s_u + p.operation[u] + tr + (p.inner(u) or 0), p.earliest_end(u))
            if e_u <= p.wmax[u] and p.arrives_in_time(u, s_u, tr):
                pick = j
        placed.append(pick)
        done.add(pick)
        ends[pick] = keys[pick][2]
        t, prev = keys[pick][2], pick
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
