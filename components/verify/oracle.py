"""An exact solver for small discretized problems, to check the MIP against.

It enumerates orders depth first (a subtask only after the one it depends
on) and times each complete order exactly.  Nothing here is shared with the
scheduler's timing or heuristic: only the :class:`Problem` data is.

Why a fixed order is easy: its constraints are all ``x_v >= x_u + w`` plus
upper bounds, so the feasible times form a lattice whose least element is
feasible whenever anything is, and it minimizes ``sum p_j e_j`` (p > 0) at
once.  Cool-downs (``e_dep >= e_j - c_j``) point backwards in the order, so a
single forward pass is not enough; :func:`least_times` alternates forward
passes with raising the depended-on ends until nothing moves.

Pruning is safe because every time only rises as constraints are added: a
prefix's forward pass (no cool-downs) is a lower bound on its times in any
completion, and every subtask still to place starts after the prefix ends.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from opportune.components.scheduler.problem import Problem


@dataclass(frozen=True)
class OracleResult:
    cost: int | None  # sum p_j e_j in units; None: infeasible
    order: tuple[int, ...]  # indices into problem.subtasks
    starts: tuple[int, ...]  # per position of ``order``, units from now
    ends: tuple[int, ...]


def least_times(p: Problem, order: Sequence[int]) -> tuple[tuple[int, ...], tuple[int, ...]] | None:
    """The componentwise least (start, end) times of ``order`` (units, per
    position), or None if no times satisfy every constraint."""
    m = len(order)
    pos = {k: r for r, k in enumerate(order)}
    if len(pos) != m:
        return None
    s_lo, s_hi, e_lo, e_hi, dur = [0] * m, [0] * m, [0] * m, [0] * m, [0] * m
    dep: list[int | None] = [None] * m
    for r, k in enumerate(order):
        travel = p.travel_in(order[r - 1] if r else None, k)
        inner = p.inner(k)
        if travel is None or inner is None:
            return None
        o = p.operation[k]
        dur[r] = o + travel + inner
        s_lo[r] = max(p.wmin[k], p.origin_time)
        s_hi[r] = p.wmax[k] - o - inner
        if p.serve_by and p.serve_by[k] is not None:  # arrived by the latest service start
            s_hi[r] = min(s_hi[r], p.serve_by[k] - travel)  # type: ignore[operator]
        e_lo[r] = max(p.wmin[k], _ready(p, k)) + o + inner  # the service waits for its ready time
        e_hi[r] = p.wmax[k]
        i = p.depends[k]
        if i is not None:
            if i not in pos or pos[i] > r:
                return None  # the depended-on subtask must come first
            dep[r] = pos[i]

    s, e = s_lo[:], e_lo[:]
    # Without a positive cycle, a longest path uses each cool-down edge at most
    # once, so m + 1 rounds reach the fixpoint; still rising after that means
    # the cool-downs can never all hold.
    for _ in range(m + 2):
        for r in range(m):  # forward: chain order, dependencies, durations
            if r:
                s[r] = max(s[r], e[r - 1] + p.gap)
            i = dep[r]
            if i is not None:
                s[r] = max(s[r], e[i] + p.gap)
            e[r] = max(e[r], s[r] + dur[r])
        if any(s[r] > s_hi[r] or e[r] > e_hi[r] for r in range(m)):
            return None  # least values already too late: nothing later helps
        raised = False
        for r in range(m):  # backward: a cool-down delays the end it counts from
            i, c = dep[r], p.cooldown[order[r]]
            if i is not None and c is not None and e[i] < e[r] - c:
                e[i] = e[r] - c
                raised = True
        if not raised:
            return tuple(s), tuple(e)
    return None


def _ready(p: Problem, k: int) -> int:
    return p.ready[k] if p.ready else 0


def _arrives_late(p: Problem, k: int, s: int, travel: int) -> bool:
    by = p.serve_by[k] if p.serve_by else None
    return by is not None and s + travel > by


def order_cost(p: Problem, order: Sequence[int], ends: Sequence[int]) -> int:
    return sum(_end_cost(p, k, e) for k, e in zip(order, ends, strict=True))


def _end_cost(p: Problem, k: int, e: int) -> int:
    """``p_k e``, plus ``p_k w_k`` per unit past a soft latest end (``due``)."""
    late = e - p.due[k] if p.late_cost and p.late_cost[k] and e > p.due[k] else 0
    return p.priority[k] * e + (p.priority[k] * p.late_cost[k] * late if late else 0)


def oracle(problem: Problem, max_subtasks: int = 9) -> OracleResult:
    """The least-cost schedule of ``problem`` by exhaustive search (first
    optimal order found in index order on ties)."""
    p = problem
    if p.n > max_subtasks:
        raise ValueError(f"the oracle is for small problems: {p.n} subtasks > {max_subtasks}")
    if p.n == 0:
        return OracleResult(cost=0, order=(), starts=(), ends=())

    order: list[int] = []
    fwd_end: dict[int, int] = {}  # forward-pass end of each placed subtask
    best: list[OracleResult] = []

    def rest_bound(last_end: int) -> int | None:
        """A lower bound on the cost of the unplaced subtasks, or None if one
        of them cannot fit any more: each starts after ``last_end``."""
        total = 0
        for k in range(p.n):
            if k in fwd_end:
                continue
            inner = p.inner(k)
            if inner is None:
                return None
            e = max(p.wmin[k], p.origin_time, last_end + p.gap, _ready(p, k)) + p.operation[k] + inner
            if e > p.wmax[k]:
                return None
            total += _end_cost(p, k, e)
        return total

    def extend(prefix_cost: int) -> None:
        if len(order) == p.n:
            times = least_times(p, order)
            if times is not None:
                c = order_cost(p, order, times[1])
                if not best or c < best[0].cost:  # type: ignore[operator]
                    best[:] = [OracleResult(cost=c, order=tuple(order), starts=times[0], ends=times[1])]
            return
        prev = order[-1] if order else None
        for k in range(p.n):
            i = p.depends[k]
            if k in fwd_end or (i is not None and i not in fwd_end):
                continue
            travel, inner = p.travel_in(prev, k), p.inner(k)
            if travel is None or inner is None:
                continue
            s = max(p.wmin[k], p.origin_time)
            if prev is not None:
                s = max(s, fwd_end[prev] + p.gap)
            if i is not None:
                s = max(s, fwd_end[i] + p.gap)
            e = max(s + travel, _ready(p, k)) + p.operation[k] + inner
            if e > p.wmax[k] or _arrives_late(p, k, s, travel):
                continue
            cost = prefix_cost + _end_cost(p, k, e)
            order.append(k)
            fwd_end[k] = e
            rest = rest_bound(e)
            if rest is not None and (not best or cost + rest < best[0].cost):  # type: ignore[operator]
                extend(cost)
            order.pop()
            del fwd_end[k]

    extend(0)
    return best[0] if best else OracleResult(cost=None, order=(), starts=(), ends=())
