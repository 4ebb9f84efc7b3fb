"""An exact reordering of a few consecutive places, for the feasibility search.

At a local optimum of the feasibility search (:mod:`.feasible`) a violation
often needs several subtasks before it reordered at once: a late subtask at
the end of a run of tight windows, where each single shift or swap makes
another one late.  The dynamic programme of Dumas et al. (1995) for the
travelling salesman problem with time windows solves exactly that for a
few places: over the subsets of the window's subtasks, each partial order
that breaks nothing is kept by (its subtasks, its last one) with its least
end, a later end with the same subtasks and the same last one being no
better for what follows.  Every complete order of the window that breaks
nothing is then a candidate, one per last subtask, and the feasibility search
scores each with the rest of the order, as any of its moves.

The partial orders are timed as the search times an order (its forward times,
cool-downs less the waiting since their make step), so a window that breaks
nothing here breaks nothing there.  The dominance on the least end is exact
for windows; with a cool-down whose make step is in the window it is a
heuristic (a later make step might have kept the drink hot), which a move
may be: the search's scoring decides.
"""

from __future__ import annotations

from typing import Protocol

from .problem import Problem


class Mender(Protocol):
    """What this reads of the feasibility search's state (:class:`.feasible.Mender`), named here
    so that the modules do not import each other: its public timing of one place,
    :meth:`.feasible.Mender.timed`, and the current order's times."""

    p: Problem
    gap: int
    order: list[int]  # by place
    ends: list[int]  # by place
    dep: list[int | None]  # by subtask
    end_of: list[int]  # by subtask
    idle_of: list[int]  # by subtask

    def timed(self, k: int, prev: int, t: int, end_of: list[int], idle: int, idle_of: list[int],
             seq: list[int] | None = None, r: int = 0) -> tuple[int, int, int]: ...  # fmt: skip


# the partial orders extended at most, per window: a window of 12 tight places
# takes a few hundred; one of loose places could take 12 * 2^12
_MOST_STEPS = 20_000


def window_orders(m: Mender, a: int, b: int) -> list[tuple[list[int], int, int]]:
    """The orders of ``m.order`` with places ``a..b`` reordered so that none of them
    breaks a window or overshoots a cool-down, each the least end of its last subtask;
    as (order, first changed place, last changed place)."""
    order = m.order
    block = order[a : b + 1]
    w = len(block)
    if w < 2:
        return []
    at = {k: i for i, k in enumerate(block)}
    needs = [0] * w  # the window's subtasks each one depends on, as a mask
    for i, k in enumerate(block):
        d = m.dep[k]
        if d is not None and d in at:
            needs[i] = 1 << at[d]
    t0 = m.ends[a - 1] if a else m.p.origin_time - m.gap
    prev0 = order[a - 1] if a else -1
    idle0 = m.idle_of[prev0] if a else 0
    end_of, idle_of = m.end_of[:], m.idle_of[:]  # the window's own set before each timing
    one = m.timed
    # (mask, last) -> (end, waiting so far, the order so far, their ends, their waiting)
    layer: dict[tuple[int, int], tuple[int, int, tuple[int, ...], tuple[int, ...], tuple[int, ...]]]
    layer = {(0, -1): (t0, idle0, (), (), ())}
    steps = 0
    for _ in range(w):
        nxt: dict[tuple[int, int], tuple[int, int, tuple[int, ...], tuple[int, ...], tuple[int, ...]]] = {}
        for (mask, last), (t, idle, path, ends, idles) in layer.items():
            prev = block[last] if last >= 0 else prev0
            for i in range(w):
                if mask >> i & 1 or needs[i] & ~mask:
                    continue
                steps += 1
                if steps > _MOST_STEPS:
                    return []
                k = block[i]
                d = m.dep[k]
                if d is not None and d in at:
                    q = path.index(at[d])
                    end_of[d], idle_of[d] = ends[q], idles[q]
                e, v, idle2 = one(k, prev, t, end_of, idle, idle_of)
                if v:
                    continue
                key = (mask | 1 << i, i)
                old = nxt.get(key)
                if old is None or e < old[0] or (e == old[0] and idle2 > old[1]):
                    nxt[key] = (e, idle2, (*path, i), (*ends, e), (*idles, idle2))
        layer = nxt
        if not layer:
            return []
    out = []
    for (_, _), (_, _, path, _, _) in sorted(layer.items(), key=lambda x: x[1][0]):
        cand = order[:a] + [block[i] for i in path] + order[b + 1 :]
        if cand != order:
            out.append((cand, a, b))
    return out
