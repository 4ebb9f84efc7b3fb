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
    """Least start and end times (units) of ``order``, or None if it is infeasible."""
    m = len(order)
    pos = {k: r for r, k in enumerate(order)}
    if len(pos) != m:
        return None
    lo = [0] * (2 * m)  # node 2r: start of order[r]; 2r+1: its end
    hi = [0] * (2 * m)
    edges: list[tuple[int, int, int]] = []
    prev: int | None = None
    for r, k in enumerate(order):
        travel = p.travel_in(prev, k)
        inner = p.inner(k)
        if travel is None or inner is None:
            return None
        dur = p.operation[k] + inner + travel
        lo[2 * r] = max(p.wmin[k], p.origin_time)
        hi[2 * r] = p.wmax[k] - p.operation[k] - inner
        lo[2 * r + 1] = p.wmin[k] + p.operation[k] + inner
        hi[2 * r + 1] = p.wmax[k]
        edges.append((2 * r, 2 * r + 1, dur))
        if prev is not None:
            edges.append((2 * r - 1, 2 * r, p.gap))
        i = p.depends[k]
        if i is not None:
            if i not in pos or pos[i] > r:
                return None
            edges.append((2 * pos[i] + 1, 2 * r, p.gap))
            c = p.cooldown[k]
            if c is not None:
                edges.append((2 * r + 1, 2 * pos[i] + 1, -c))
        prev = k
    x = lo[:]
    if any(a > b for a, b in zip(x, hi, strict=True)):
        return None
    # Without a positive cycle a longest path has at most 2m edges, so 2m + 1
    # rounds reach the fixpoint; still rising then means the cool-downs and
    # the chain contradict each other.
    for _ in range(2 * m + 1):
        changed = False
        for u, v, w in edges:
            if x[u] + w > x[v]:
                x[v] = x[u] + w
                if x[v] > hi[v]:
                    return None
                changed = True
        if not changed:
            return [x[2 * r] for r in range(m)], [x[2 * r + 1] for r in range(m)]
    return None


def cost(p: Problem, order: Sequence[int], ends: Sequence[int]) -> int:
    return sum(p.priority[k] * e for k, e in zip(order, ends, strict=True))
