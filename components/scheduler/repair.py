"""A repair search for orders that break windows: the start's last resort.

When no construction gives a feasible order (wide windows in a large pool
defeat the greedy rules: each choice looks fine until the last subtasks no
longer fit), the best order so far is repaired.  Its *violation* is how far
its forward times overshoot what the model allows, summed in units: each
subtask's end past its latest end, its arrival past its latest service
start, and each cool-down overshot.  Moves of one
subtask (the first one late, earlier; or one before it, later) are tried and
the best that lowers the violation is kept; when none does, a seeded random
move shakes the order.  It stops at a violation of zero (the forward times
are then a schedule) or at the deadline.

The forward times wait for nothing a later subtask needs (a make step is not
delayed for its drink), so a zero violation is a schedule as it stands; an
order with only cool-downs overshot may still be feasible with the make
delayed, which :func:`.timing.earliest_times` decides.
"""

from __future__ import annotations

import random
import time
from collections.abc import Sequence

from .problem import Problem
from .timing import earliest_times


def violation(p: Problem, order: Sequence[int]) -> tuple[int, int]:
    """(total violation in units, the first position that is late, or len(order))."""
    pos = {k: r for r, k in enumerate(order)}
    ends = [0] * len(order)
    t = p.origin_time - p.gap
    prev: int | None = None
    total = 0
    first = len(order)
    for r, k in enumerate(order):
        travel = p.travel_in(prev, k)
        inner = p.inner(k)
        if travel is None or inner is None:
            return 10**9, r
        s = max(p.wmin[k], p.origin_time, t + p.gap)
        i = p.depends[k]
        if i is not None:
            if pos.get(i, len(order)) > r:
                return 10**9, r
            s = max(s, ends[pos[i]] + p.gap)
        e = max(s + p.operation[k] + travel + inner, p.earliest_end(k))
        late = max(0, e - p.wmax[k])
        if p.serve_by and p.serve_by[k] is not None:
            late += max(0, s + travel - p.serve_by[k])  # arrived after its latest service start
        c = p.cooldown[k]
        if i is not None and c is not None:
            late += max(0, e - ends[pos[i]] - c)
        if late and first == len(order):
            first = r
        total += late
        ends[r] = e
        t = e
        prev = k
    return total, first


def _movable(p: Problem, order: list[int], k: int) -> range:
    """The places k may take in ``order`` (k removed): after what it depends on, before its dependents."""
    i = p.depends[k]
    lo = order.index(i) + 1 if i is not None and i in order else 0
    dependents = [r for r, j in enumerate(order) if p.depends[j] == k]
    return range(lo, (min(dependents) if dependents else len(order)) + 1)


def repair_any(p: Problem, orders: Sequence[list[int]], deadline: float) -> list[int] | None:
    """Repair the least violating of ``orders`` first, then the others, each in
    turn for a doubling slice of time, until one is mended or the deadline."""
    todo = sorted((list(o) for o in orders), key=lambda o: violation(p, o)[0])
    slice_s = 0.05
    while todo and time.perf_counter() < deadline:
        for k, order in enumerate(todo):
            end = min(deadline, time.perf_counter() + slice_s)
            mended = repair(p, order, end, seed=k)
            if mended is not None:
                return mended
        slice_s *= 2
    return None


def repair(p: Problem, order: list[int], deadline: float, seed: int = 0) -> list[int] | None:
    """An order with no violation, from ``order``, or None when the deadline comes first."""
    rng = random.Random(seed)
    best = list(order)
    score, late = violation(p, best)
    stuck = 0
    while score > 0 and time.perf_counter() < deadline:
        if late >= len(best) and earliest_times(p, best) is not None:
            return best  # only a cool-down overshot, and delaying the make mends it
        candidates: list[tuple[int, int]] = []  # (subtask, its new place)
        k = best[late] if late < len(best) else best[-1]
        rest = [j for j in best if j != k]
        candidates += [(k, q) for q in _movable(p, rest, k) if q < late]
        # or make room: move one of those before it that could wait most (the
        # latest of their latest ends) to just after it
        before = sorted(range(late), key=lambda r: -p.wmax[best[r]])[:12]
        for r in sorted({*range(max(0, late - 4), late), *before}):
            j = best[r]
            rest_j = [x for x in best if x != j]
            candidates += [(j, q) for q in _movable(p, rest_j, j) if late <= q <= late + 2]
        found: tuple[int, list[int], int] | None = None
        for j, q in candidates:
            rest_j = [x for x in best if x != j]
            cand = rest_j[:q] + [j] + rest_j[q:]
            v, first = violation(p, cand)
            if v < score and (found is None or v < found[0]):
                found = (v, cand, first)
            if time.perf_counter() > deadline:
                break
        if found is not None:
            score, best, late = found
            stuck = 0
            continue
        # no move of one subtask helps: shake the order and go on from there
        stuck += 1
        shaken = list(best)
        for _ in range(1 + min(stuck, 4)):
            j = shaken[rng.randrange(len(shaken))]
            rest_j = [x for x in shaken if x != j]
            places = _movable(p, rest_j, j)
            q = rng.choice(list(places))
            shaken = rest_j[:q] + [j] + rest_j[q:]
        v, first = violation(p, shaken)
        if v <= score * (1 + 0.05 * min(stuck, 10)):
            score, best, late = v, shaken, first
    if score == 0:
        return best
    return None
