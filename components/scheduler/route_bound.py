"""A bound that counts the travel between subtasks: a state-space relaxation of the chain.

The exact search's own bounds ("each subtask alone after now", Smith's rule)
see each subtask's least travel in, never the travel the sequence forces
between rooms.  This one does, at every node, for the price of a table
look-up.

The relaxation.  A chain that ended subtask ``j`` at ``t`` with ``k``
subtasks still to do goes on with ``k`` more *visits*: each visit is some
subtask ``i``, timed exactly as the search times it (set off at
``max(es_i, t + gap)``, the travel from ``j``'s end room, the work, the
window's ready time and latest ends, the latest arrival), and costs its end
cost minus a penalty ``lam_i``.  What is relaxed: which subtasks are visited
(any, repeatedly, also ones already placed), but never the same one twice in
a row nor back and forth (``i, j, i``); dependencies and cool-downs (a
relaxation may ignore constraints).  ``V[k][j, t]`` is the least such cost
of ``k`` visits, a backward dynamic programme over (visits left, last, end
time), built once per solve with numpy.

Why it is a lower bound: any completion of the chain visits each subtask
left exactly once, in windows, with times no earlier than the relaxation's
(the cool-downs only delay, and the times rise with the start), so its cost
is at least ``V[k][last, t] + sum(lam_i for i left)``, for any penalties.
The penalties are tuned at the root by a few subgradient steps (a visit
counted twice costs more, one never made less), and are integers, so every
figure is exact.

Too large a table (a long horizon on a large pool) is not built: the search
keeps the bounds it has.
"""

from __future__ import annotations

import copy
import time
from collections.abc import Callable

import numpy as np

from .preprocess import Facts
from .problem import Problem

INF = 1 << 29  # infeasible; sums of two stay within int32
LOWEST = 1 << 26  # no chain of visits may sum below -LOWEST: else a penalty is too large for int32
# the table's cells (lasts x successors x times) above which it is not built
MAX_CELLS = 4_000_000


class RouteBound:
    """``V[k][last, t]``: the least cost of ``k`` more visits after ``last``
    (``n``: the robot's origin) ended at ``t``, with the penalties ``lam``.

    A state is a subtask and an end time within its preprocessed bounds
    (``ee <= t <= le``: no chain ends it elsewhere), or the origin at the root's
    time: one row each, the rows of a subtask side by side."""

    def __init__(
        self, p: Problem, f: Facts, lam: list[int] | None = None, near: list[list[int]] | None = None
    ) -> None:
        """``near``: each subtask's neighbours (as many for each) that a visit
        remembers (ng-routes): a relaxed chain returns to none of them while it
        remembers it, a member remembered as long as the visits after it have it
        among their own neighbours."""
        n = p.n
        self.n = n
        # the penalties start at each subtask's least end cost: close to where the steps end
        self.lam = list(lam) if lam is not None else [p.end_cost(i, f.ee[i]) for i in range(n)]
        g = p.gap
        self.t0 = p.origin_time - g  # the root's chain "ends" here
        self.ee = list(f.ee)
        width = [max(0, f.le[i] - f.ee[i] + 1) for i in range(n)]
        self.width = width
        off = [0] * (n + 1)
        for i in range(n):
            off[i + 1] = off[i] + width[i]
        self.off = off
        near = near if near is not None else [[] for _ in range(n)]
        self.near = near
        depth = len(near[0]) if n else 0
        M = 1 << depth  # memories per state: which of its subtask's neighbours are remembered
        self.M = M
        states = off[n] + 1  # the origin's last
        rows = states * M
        self.rows = rows
        self.origin_row = (states - 1) * M
        state_j = np.repeat(np.arange(n + 1), [*width, 1])
        state_t = np.concatenate([np.arange(f.ee[i], f.le[i] + 1) for i in range(n) if width[i]] + [np.array([self.t0])])
        state_t = state_t.astype(np.int64)
        # travel from each last's end room (the origin last) to each subtask's start
        rooms = [p.end_loc[j] for j in range(n)] + [p.origin]
        tr = np.array([[(-1 if (d := p.dist[a][p.start_loc[i]]) is None else d) for i in range(n)] for a in rooms],
                      dtype=np.int64)[state_j]  # fmt: skip
        es = np.array(f.es, dtype=np.int64)[None, :]
        ls = np.array(f.ls, dtype=np.int64)[None, :]
        ee = np.array(f.ee, dtype=np.int64)[None, :]
        le = np.array(f.le, dtype=np.int64)[None, :]
        work = np.array([p.operation[i] + (p.inner(i) or 0) for i in range(n)], dtype=np.int64)[None, :]
        by = np.array([INF if not p.serve_by or p.serve_by[i] is None else p.serve_by[i] for i in range(n)],
                      dtype=np.int64)[None, :]  # fmt: skip
        # (state, successor): when the successor ends, timed as the search times it, and whether it can
        s = np.maximum(es, state_t[:, None] + g)
        e = np.maximum(s + work + tr, ee)
        ok = (tr >= 0) & (s <= ls) & (s + tr <= by) & (e <= le)
        ok[state_j[:, None] == np.arange(n)[None, :]] = False  # never the same subtask twice in a row
        base = np.array(off[:n], dtype=np.int64)[None, :]
        to = base + e - ee  # the successor's state
        # the memories: from last j remembering m, may i come next, and what does i remember then
        allowed = np.ones((n + 1, M, n), dtype=bool)
        after = np.zeros((n + 1, M, n), dtype=np.int64)
        for j in range(n + 1):
            held = near[j] if j < n else []
            for m in range(M):
                kept = {held[b] for b in range(len(held)) if m >> b & 1}
                for i in range(n):
                    if i in kept:
                        allowed[j, m, i] = False
                    after[j, m, i] = sum(1 << c for c, y in enumerate(near[i]) if y == j or y in kept)
        row_j = np.repeat(state_j, M)
        row_m = np.tile(np.arange(M), states)
        self.row_j = row_j
        sentinel = rows  # a state that is always infeasible
        ok_r = np.repeat(ok, M, axis=0) & allowed[row_j, row_m]
        self.flat = np.where(ok_r, np.repeat(to, M, axis=0) * M + after[row_j, row_m], sentinel).astype(np.int32)
        cost = np.full(states, INF, dtype=np.int64)  # the end cost of each state's subtask at its time
        for i in range(n):
            cost[off[i]:off[i + 1]] = [p.end_cost(i, int(x)) for x in range(f.ee[i], f.le[i] + 1)]
        self.cost = np.append(np.repeat(np.minimum(cost, INF), M), INF)
        self.V: list[list[int]] = []
        self.visits: np.ndarray | None = None
        self.root: int | None = None  # the root's bound with the current penalties (None: not built)

    @staticmethod
    def states(f: Facts) -> int:
        return sum(max(0, le - ee + 1) for ee, le in zip(f.ee, f.le, strict=True)) + 1

    @staticmethod
    def fits(p: Problem, f: Facts) -> bool:
        """Whether the table is small enough to build."""
        return p.n >= 2 and RouteBound.states(f) * p.n <= MAX_CELLS

    def build(self, trace: bool = False) -> int:
        """Build the table with the current penalties; returns the root's bound
        (INF: no chain of every subtask fits even relaxed).  With ``trace``,
        also counts how often the root's best relaxed chain visits each subtask."""
        n, rows = self.n, self.rows
        lam = np.array(self.lam, dtype=np.int64)
        price = self.cost.copy()
        visited = self.row_j < n  # the origin is never visited
        price[:-1][visited] -= lam[self.row_j[visited]]
        if price.min() < -LOWEST // n:
            self.root = None  # penalties this large could wrap around the integers: no bound
            return INF
        price = np.minimum(price, INF).astype(np.int32)
        price[-1] = INF
        flat = self.flat
        lasts = self.row_j[:, None].astype(np.int16)  # subtasks, as a1's (a pool has fewer than 2^15)
        step = price[flat]  # (state, successor): the visit's own price
        b1 = np.zeros(rows + 1, dtype=np.int32)
        b1[-1] = INF
        b2 = b1.copy()
        a1 = np.full(rows + 1, -1, dtype=np.int16)  # each state's best next subtask
        self.V = [[0] * rows]
        levels: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []  # what each level chose from, for ``trace``
        every = np.arange(rows)
        cells = flat.ravel()
        for _ in range(n):
            levels.append((b1, b2, a1))
            vals = step + np.take(b1, flat)  # take: faster than indexing, the same figures
            # after the visit to i, its own best next must not lead back to the last:
            # then its best over the others counts (few cells: each state has one best next)
            back = np.flatnonzero(np.take(a1, flat) == lasts)
            vals.ravel()[back] += np.take(b2 - b1, cells[back])
            first = vals.argmin(axis=1)
            best = vals[every, first]
            vals[every, first] = INF
            second = vals.min(axis=1)
            best = np.minimum(best, INF)
            self.V.append(best.tolist())
            b1 = np.append(best, INF).astype(np.int32)
            b2 = np.append(np.minimum(second, INF), INF).astype(np.int32)
            a1 = np.append(first, -1).astype(np.int16)
        origin = self.origin_row
        root = self.V[n][origin]
        if trace and root < INF // 2:
            # the root's best relaxed chain, choice by choice, as the table made them
            counts = np.zeros(n, dtype=np.int64)
            state, banned = origin, -1
            for k in range(n, 0, -1):
                nb1, nb2, na1 = levels[k - 1]
                cells = flat[state]
                v = step[state].astype(np.int64) + np.where(na1[cells] == self.row_j[state], nb2[cells], nb1[cells])
                if 0 <= banned < n:
                    v[banned] = INF
                nxt = int(v.argmin())
                counts[nxt] += 1
                banned, state = int(self.row_j[state]), int(cells[nxt])
            self.visits = counts
        self.root = root + int(lam.sum()) if root < INF // 2 else INF
        return self.root

    def rest(self, k: int, last: int, t: int, lam_left: int, placed: int = 0) -> int | None:
        """A lower bound on the cost of the ``k`` subtasks left after ``last``
        ended at ``t`` (``lam_left``: their penalties' sum), or None when none fits.
        ``placed``: the chain's subtasks (a bit each), of which ``last``'s
        neighbours are remembered: no completion returns to them."""
        u = t - self.ee[last]
        if not 0 <= u < self.width[last]:
            return -INF  # no chain ends it there: no bound from here (and none needed)
        m = 0
        for b, y in enumerate(self.near[last]):
            if placed >> y & 1:
                m |= 1 << b
        v = self.V[k][(self.off[last] + u) * self.M + m]
        return None if v >= INF // 2 else v + lam_left


def nearest(p: Problem, f: Facts, depth: int) -> list[list[int]]:
    """Each subtask's ``depth`` nearest others, for ``RouteBound(near=...)``: the
    travel there and back, plus how far apart their windows are.  Measured, not
    used by the scheduler (docs/model.md: 3 neighbours closed 0.3-1 point of a
    5-7 % gap at 3-7 times the table's time)."""

    def apart(i: int, y: int) -> int:
        there, back = p.dist[p.end_loc[i]][p.start_loc[y]], p.dist[p.end_loc[y]][p.start_loc[i]]
        gap = max(0, max(f.ee[i], f.ee[y]) - min(f.le[i], f.le[y]))
        return (INF if there is None else there) + (INF if back is None else back) + gap

    return [sorted((y for y in range(p.n) if y != i), key=lambda y: apart(i, y))[:depth] for i in range(p.n)]


# the share of the last step's direction added to the subgradient (0: plain steps).  At 0.5 the
# root bound after 15-20 steps is 0.2-0.8 points nearer the optimum on wide pools of 30 and 50
# (bench/results/issue28-wide50/README.md)
DEFLECT = 0.5


class Tuner:
    """The penalties' subgradient steps at the root, one table each, taken one
    at a time so that the search runs with each better table meanwhile (a pool
    proven early stops the tuning there).  Polyak's step towards ``upper``,
    the best schedule's cost when known, along the subgradient deflected by
    the last direction (:data:`DEFLECT`); the step halves when the bound does
    not rise.  Each table is a new :class:`RouteBound` (the one the search
    holds stays whole)."""

    def __init__(
        self,
        p: Problem,
        f: Facts,
        budget_s: float,
        steps: int = 20,
        lam: list[int] | None = None,
        near: list[list[int]] | None = None,
    ) -> None:
        self.budget_s = budget_s  # of its own time (tables), however long the solve's other steps run between
        self.used = 0.0
        self.last = RouteBound(p, f, lam, near)
        self.best: RouteBound | None = None
        self.steps = steps
        self.mu = 1.0
        self.lam = [float(x) for x in self.last.lam]
        self.took = 0.0  # seconds the last table took
        self.done = False
        self.way: list[float] = []  # the last step's direction

    def first(self) -> RouteBound:
        t1 = time.perf_counter()
        self.last.build(trace=True)
        self.took = time.perf_counter() - t1
        self.used += self.took
        self.best = self.last
        self.done = self.last.root is None or self.last.root >= INF
        return self.last

    def step(self, upper: int | None) -> RouteBound | None:
        """One step; the new table when it raised the root's bound, else None (see ``done``)."""
        assert self.best is not None and self.best.root is not None
        now = time.perf_counter()
        visits = self.last.visits
        best = self.best.root
        if self.steps <= 0 or visits is None or self.used + self.took > self.budget_s or (upper is not None and best >= upper):
            self.done = True
            return None
        self.steps -= 1
        grad = [1 - int(c) for c in visits]
        if not any(grad):  # the relaxed chain visits each subtask once: no penalty can raise it
            self.done = True
            return None
        # deflected: the step goes along the subgradient plus a share of the last step's
        # direction, which damps the zigzag between two relaxed chains (bench/results/issue28-wide50)
        way = [gr + DEFLECT * d for gr, d in zip(grad, self.way, strict=True)] if self.way else [float(g) for g in grad]
        norm = sum(x * x for x in way)
        if norm == 0:
            self.done = True
            return None
        self.way = way
        target = upper if upper is not None else best + max(1, abs(best) // 20)
        size = self.mu * max(1, target - best) / norm
        self.lam = [x + size * gr for x, gr in zip(self.lam, way, strict=True)]
        nxt = copy.copy(self.last)  # the same timing tables, new penalties
        nxt.lam = [round(x) for x in self.lam]
        nxt.build(trace=True)
        self.took = time.perf_counter() - now
        self.used += self.took
        self.last = nxt
        if nxt.root is not None and nxt.root > best:
            self.best = nxt
            return nxt
        self.mu /= 2
        return None


def tuned(
    p: Problem,
    f: Facts,
    upper: int | None,
    budget_s: float,
    steps: int = 20,
    start: list[int] | None = None,
    near: list[list[int]] | None = None,
) -> RouteBound | None:
    """The relaxation after all its steps at once (:class:`Tuner`), at the best
    root bound seen; None when the table is too large."""
    if not RouteBound.fits(p, f):
        return None
    tuner = Tuner(p, f, budget_s, steps, start, near)
    tuner.first()
    while not tuner.done:
        tuner.step(upper)
    return tuner.best


# On: it proves more pools of 30-50 than the search without it, and loses none
# (bench/README.md, "The travel between subtasks"); the A/B runs set it.
ENABLED = True
# pools smaller than this are proven in milliseconds without it: the table would cost more than it saves
ROUTES_FROM = 16
# the exact search runs this share of the solve's time left without it first: a pool
# it proves at once (most office pools) never pays for the table
ROUTES_AFTER_SHARE = 0.03
# the share of the solve's time left that the tables may take in all, and the first one alone.
# 0.25 was tried: on wide pools of 50 all 20 steps then fit and the reply's bound is 0.3-2 points
# nearer, but day-50-0, proven at 7 of 10 s, lost its proof in 2 of 4 runs (the tables' time is the
# search's; bench/results/issue28-wide50/share25-8375240)
ROUTES_SHARE = 0.15
FIRST_SHARE = 0.04
# a table's cells (states x successors) times its levels (the pool's size), per second: on the
# bench's 2-core machine 160-270 M per CPU second (bench/results/issue28-wide50/cells.py: 20 M take
# 0.09-0.13 s), taken at about half that for a loaded machine and the wall clock
CELLS_PER_S = 1.2e8


def later(p: Problem, f: Facts, left: Callable[[], float]) -> tuple[float, Callable[[], Tuner]] | None:
    """For one solve's exact search (``ExactSearch(later=...)``): after how many
    seconds of search it is given the relaxation, and what tunes it; None where
    it does not pay (small pools) or its first table would take too long."""
    if not ENABLED or p.n < ROUTES_FROM or not RouteBound.fits(p, f):
        return None
    if RouteBound.states(f) * p.n * p.n > CELLS_PER_S * FIRST_SHARE * left():
        return None
    return ROUTES_AFTER_SHARE * left(), lambda: Tuner(p, f, ROUTES_SHARE * left())
