"""The earliest times of a fixed order of subtasks, exactly.

For a fixed order every constraint of the model is a difference constraint
(``x_v >= x_u + w``) plus an upper bound, so the feasible times form a
lattice whose least element minimizes every start and end at once, and so
any objective with positive weights.  It is found by relaxing the
constraints to their fixpoint (Bellman-Ford); a cool-down is an edge
backwards (``e_make >= e_deliver - c``), which is why one forward pass is not
enough: a make step may have to be delayed so the drink is still hot.

Used to turn the solver's chain into canonical times and to time heuristic
orders.  The validator and the oracle in :mod:`opportune.components.verify`
do not use this module.
"""

from __future__ import annotations

from collections.abc import Sequence

from .problem import Problem


def earliest_times(p: Problem, order: Sequence[int]) -> tuple[list[int], list[int]] | None:
    """Least start and end times (units) of ``order``, or None if it is infeasible.

    A forward pass gives the least times without the cool-downs; a cool-down
    that is broken raises the make step's end to what it requires, and the
    pass is redone from there.  Each round only raises times, starting below
    the least solution, so the rounds climb to it (or past a bound: then no
    time for this order works).
    """
    m = len(order)
    pos = {k: r for r, k in enumerate(order)}
    if len(pos) != m:
        return None
    dur: list[int] = []
    floor_s: list[int] = []
    floor_e: list[int] = []  # the least end: from the earliest start, or the ready time
    prev: int | None = None
    for r, k in enumerate(order):
        travel = p.travel_in(prev, k)
        inner = p.inner(k)
        i = p.depends[k]
        if travel is None or inner is None or (i is not None and (i not in pos or pos[i] > r)):
            return None
        dur.append(p.operation[k] + inner + travel)
        floor_s.append(max(p.wmin[k], p.origin_time))
        floor_e.append(p.earliest_end(k))
        prev = k
    pairs: list[tuple[int, int, int]] = []  # (the depended on's rank, the dependant's, its cool-down)
    for r, k in enumerate(order):
        i, c = p.depends[k], p.cooldown[k]
        if i is not None and c is not None:
            pairs.append((pos[i], r, c))
    raised = [0] * m  # least ends the cool-downs demand so far
    starts, ends = [0] * m, [0] * m
    first = 0
    for _ in range(2 * m + 2):
        for r in range(first, m):
            k = order[r]
            s = floor_s[r] if r == 0 else max(floor_s[r], ends[r - 1] + p.gap)
            i = p.depends[k]
            if i is not None:
                s = max(s, ends[pos[i]] + p.gap)
            e = max(s + dur[r], floor_e[r], raised[r])
            if e > p.wmax[k] or s > p.wmax[k] - p.operation[k] - (p.inner(k) or 0):
                return None
            if not p.arrives_in_time(k, s, dur[r] - p.operation[k] - (p.inner(k) or 0)):
                return None  # set-offs only rise: it will never arrive in time
            starts[r], ends[r] = s, e
        first = m
        for a, b, c in pairs:
            if ends[b] - ends[a] > c:
                raised[a] = ends[b] - c
                first = min(first, a)
        if first == m:
            return starts, ends
    return None


def cost(p: Problem, order: Sequence[int], ends: Sequence[int]) -> int:
    return sum(p.end_cost(k, e) for k, e in zip(order, ends, strict=True))
