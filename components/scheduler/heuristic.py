"""A quick starting schedule: cheapest insertion in deadline order.

Subtasks are taken by latest end (then earliest start) and each is inserted
where it adds the least cost, every candidate order timed exactly.  The
result seeds the MIP as a start; it is never reported as optimal.
"""

from __future__ import annotations

from .problem import Problem
from .timing import cost, earliest_times


def initial_order(p: Problem) -> tuple[list[int], list[int], list[int]] | None:
    order: list[int] = []
    for k in sorted(range(p.n), key=lambda k: (p.wmax[k], p.wmin[k], k)):
        best: tuple[int, list[int]] | None = None
        first = _after_dependency(p, order, k)
        dependents = [r for r, j in enumerate(order) if p.depends[j] == k]
        last = min(dependents) if dependents else len(order)
        for pos in range(first, last + 1):
            cand = order[:pos] + [k] + order[pos:]
            times = earliest_times_partial(p, cand)
            if times is not None:
                c = cost(p, cand, times[1])
                if best is None or c < best[0]:
                    best = (c, cand)
        if best is None:
            return None
        order = best[1]
    times = earliest_times(p, order)
    return None if times is None else (order, times[0], times[1])


def _after_dependency(p: Problem, order: list[int], k: int) -> int:
    i = p.depends[k]
    return order.index(i) + 1 if i is not None and i in order else 0


def earliest_times_partial(p: Problem, order: list[int]) -> tuple[list[int], list[int]] | None:
    """Time a partial order: a dependency not yet inserted is ignored."""
    missing = [k for k in order if p.depends[k] is not None and p.depends[k] not in order]
    if not missing:
        return earliest_times(p, order)
    from dataclasses import replace

    deps = list(p.depends)
    for k in missing:
        deps[k] = None
    return earliest_times(replace(p, depends=tuple(deps)), order)
