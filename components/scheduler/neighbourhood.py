"""A neighbourhood search for large pools: fix most of the chain, solve a window exactly.

For 50-300 subtasks neither the exact search nor the MIP can cover the
whole pool in seconds, but a few consecutive subtasks of a good chain can be
reordered exactly: everything before the window stays as it is, every
order of the window's subtasks is tried by a small branch and bound, and
each complete order is timed with what follows it, so a window never wins
by pushing the rest late.  Windows slide along the chain, overlapping by
half, and the sweep repeats while it improves and the budget lasts.

Timing: the forward times (each subtask as soon as its predecessor, its
dependency and its window allow) are least for an order; a cool-down they
overshoot is mended by delaying the make (:func:`.timing.earliest_times`),
which only raises times.  So the forward cost is a lower bound for pruning,
and equal to the exact cost whenever it breaks nothing.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

from .problem import Problem
from .timing import cost, earliest_times


def _forward(
    p: Problem,
    order: Sequence[int],
    pos: dict[int, int],
    first: int,
    ends: list[int],
    until: int | None = None,
) -> tuple[int, bool]:
    """Forward times of ``order[first:until]`` into ``ends`` (the ends before
    ``first`` as given; ``pos``: where each subtask placed so far stands);
    returns (their cost, whether they break nothing)."""
    last = len(order) if until is None else until
    t = ends[first - 1] if first else p.origin_time - p.gap
    prev = order[first - 1] if first else None
    total, ok = 0, True
    for r in range(first, last):
        k = order[r]
        travel = p.travel_in(prev, k)
        s = max(p.wmin[k], p.origin_time, t + p.gap)
        i = p.depends[k]
        if i is not None:
            s = max(s, ends[pos[i]] + p.gap)
        e = max(s + p.operation[k] + (travel if travel is not None else 10**6) + (p.inner(k) or 0),
                p.earliest_end(k))  # fmt: skip
        if travel is None or e > p.wmax[k] or not p.arrives_in_time(k, s, travel):
            ok = False
        c = p.cooldown[k]
        if i is not None and c is not None and e - ends[pos[i]] > c:
            ok = False
        ends[r] = e
        total += p.end_cost(k, e)
        t, prev = e, k
    return total, ok


def _arrives_late(p: Problem, order: Sequence[int], r: int, ends: list[int]) -> bool:
    """Whether ``order[r]`` sets off so late (after its predecessor's end) that it misses its latest service
    start: set-offs only rise as the prefix changes, so nothing after it mends that."""
    if not p.serve_by or p.serve_by[order[r]] is None:
        return False
    prev = order[r - 1] if r else None
    s = max(p.wmin[order[r]], p.origin_time, (ends[r - 1] if r else p.origin_time - p.gap) + p.gap)
    travel = p.travel_in(prev, order[r])
    return travel is not None and not p.arrives_in_time(order[r], s, travel)


def improve(
    p: Problem,
    order: list[int],
    deadline: float,
    width: int | None = None,
    widen: bool = True,
    enough: int | None = None,
) -> list[int]:
    """``order`` improved window by window until no window helps or the deadline.

    With ``widen``, a sweep that finds nothing at one width is repeated with
    a wider window and shifted starts (a window one wider has about ``width``
    times as many orders), up to three steps wider; any improvement goes back
    to the first width.  Without, it stops at the first local optimum.
    It stops at once when its best costs no more than ``enough`` (a lower
    bound: the best is then optimal, and searching on proves nothing more).
    """
    n = len(order)
    if n < 3:
        return order
    w0 = min(width or (8 if n <= 60 else 7 if n <= 120 else 6), n)
    best = list(order)
    times = earliest_times(p, best)
    if times is None:
        return best
    best_cost = cost(p, best, times[1])
    w = w0
    while w <= min(n, w0 + (3 if widen else 0)) and time.perf_counter() < deadline:
        improved = False
        step = max(1, w // 2)
        shift = (w - w0) * step // 4
        for r in range(shift % step, n - 1, step):
            if time.perf_counter() > deadline or (enough is not None and best_cost <= enough):
                return best
            found = _best_window(p, best, r, min(w, n - r), best_cost, deadline)
            if found is not None:
                best, best_cost = found
                improved = True
        w = w0 if improved else w + 1
    return best


def _best_window(
    p: Problem, order: list[int], r: int, w: int, incumbent: int, deadline: float
) -> tuple[list[int], int] | None:
    """The best reordering of ``order[r:r+w]`` if it beats ``incumbent``."""
    n = len(order)
    ends = [0] * n
    pos = {k: q for q, k in enumerate(order)}
    prefix_cost, prefix_ok = _forward(p, order, pos, 0, ends, r)
    window = order[r : r + w]
    inside = set(window)
    # a make in the window whose drink comes later keeps a cool-down open:
    # while it is open, two partial orders cannot be compared
    cooled = {
        k: [j for j in range(p.n) if p.depends[j] == k and p.cooldown[j] is not None] for k in window
    }
    suffix_floor = sum(p.priority[k] * p.earliest_end(k) for k in order[r + w :])
    floor = {k: p.priority[k] * p.earliest_end(k) for k in window}
    found: list[tuple[list[int], int]] = []
    best = [incumbent]
    cand = list(order)
    seen: dict[tuple[int, int], list[tuple[int, int]]] = {}
    steps = [0]
    late = [False]

    def visit(depth: int, used: int, partial: int, rest_floor: int, clean: bool) -> None:
        steps[0] += 1
        if steps[0] & 127 == 0 and time.perf_counter() > deadline:
            late[0] = True
        if late[0]:
            return
        if depth == w:
            total, ok = _forward(p, cand, pos, r + w, ends)
            total += prefix_cost + partial
            if total >= best[0]:
                return
            if not (ok and clean):
                times = earliest_times(p, cand)
                if times is None:
                    return
                total = cost(p, cand, times[1])
                if total >= best[0]:
                    return
            best[0] = total
            found[:] = [(list(cand), total)]
            return
        for b, k in enumerate(window):
            if used >> b & 1:
                continue
            i = p.depends[k]
            if i is not None and i in inside and not used >> window.index(i) & 1:
                continue
            cand[r + depth] = k
            pos[k] = r + depth
            added, ok = _forward(p, cand, pos, r + depth, ends, r + depth + 1)
            if not ok and (ends[r + depth] > p.wmax[k] or _arrives_late(p, cand, r + depth, ends)):
                continue  # too late already: only rises from here
            c = partial + added
            new_floor = rest_floor - floor[k]
            if prefix_cost + c + new_floor + suffix_floor >= best[0]:
                continue
            mask = used | 1 << b
            placed = {window[x] for x in range(w) if mask >> x & 1}
            if not any(j not in placed for x in placed for j in cooled[x]):
                key = (mask, k)
                te = ends[r + depth]
                front = seen.setdefault(key, [])
                if any(t2 <= te and c2 <= c for t2, c2 in front):
                    continue
                front.append((te, c))
            visit(depth + 1, mask, c, new_floor, clean and ok)

    visit(0, 0, 0, sum(floor.values()), prefix_ok)
    for q, k in enumerate(order):  # leave ``pos`` as the caller's order had it
        pos[k] = q
    return found[0] if found else None
