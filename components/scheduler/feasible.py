"""A feasibility search: window violation first, the objective second.

When no construction fits (wide windows in a large pool, a dense one, a
TSPTW instance), an order that breaks the windows is mended, as the
published heuristics for the travelling salesman problem with time windows
do (the variable neighbourhood search of da Silva and Urrutia, LKH-3's
penalties): an order is scored by its *violation*, the units by which its
forward times overshoot the model (each end past its latest end and each
arrival past its latest service start, then, weighing less than any of
those, each cool-down overshot; the precedences of chains are kept by every
move), and then by its cost; the scores compare lexicographically, so the
objective only decides between orders that break the windows equally.

Moves shift one subtask, or two consecutive ones (a make and its delivery,
a pick-up and its drop), to another place; at an overshot cool-down, the
make step later, and the whole chain put together (each step right after the
one before) at each place near it.  Around a violated place (the
first, else the next few): it earlier, or one before it later ("make
room").  The best move that lowers the score is taken; when none does,
every shift and swap of the subtasks near a violation is tried, then the
moves that reach further, and at a local optimum of all of them the search
breaks out with adaptive weights, as the penalty approach does: those are
:mod:`.detours` (a loose subtask moved to a wait, an ejection chain, the
chain put together, a run of places turned round, an exact reorder of a few places, last a chain put
together in a long wait further back, the breakout's weights and shakes), of which :class:`Mender` is the subclass that scores and times.
The breakout's cadence is kept here (:meth:`Mender.run`): each local optimum
weighs the subtasks still violated one more and the descent goes on from the
same order; every ``_WEIGHINGS``-th one with no lower violation (judged
unweighted; a lower cost at the same violation is the new best but the stall
goes on) the weights go back to one and the best order is shaken, more the
longer the stall.

Each move is timed from its first changed place only (:meth:`Mender._timed_from`,
nine tenths of the search's time, with the timing of one place written out in
it; :meth:`Mender._try` times a candidate once per current order), and stops
as soon as its times meet those of the current order again past the changed
places: the rest is then the same, its violation and cost
already known, but for the cool-downs of the deliveries whose make step's end
changed and, while the waiting counts, of those whose waiting since their make
step did, counted again there.  A dependency never delays a start (it is
placed before, so it ends no later than the subtask before), so only the
dependants with a cool-down read their dependency's end.  Inside the changed
places, the subtasks that follow one another as in the current order (those a
shift passed, the middle of a swap) end as there once the first of them does:
they are taken from it, up to a delivery whose make step comes before them.
So a move costs what it changes, not the pool's size.  Past the changed places and those dependants,
an order running later than the current one, with the same subtasks left,
breaks each of their windows at least as much: it is given up there.  A
subtask is moved earlier only to a few places before the one where the current
times reach its earliest start (any earlier and it waits there, delaying
everything it passed).

A cool-down the forward times overshoot counts only by what delaying its
make step cannot mend: the forward times never delay a make step, the
earliest times do, by up to the time the robot waited in between (for
windows to open) and no more than the forward time slack of the places from
the make step on (Savelsbergh's: how much later each could end within its
window, plus the waiting up to it).  Counted in full, a pool of chains kept
the search on cool-downs that needed no mending for seconds.  The estimate
can still be wrong (two make steps delayed at once): an order it scores zero
goes to :func:`.timing.earliest_times`, and if that refuses it the
deliveries whose delayed make steps broke a window are counted in full from
there on, the rest keep the estimate (after ``_REFINES`` rounds, all are
counted in full).  Counted in full, a cool-down's rank turns with each
stall between below every window and beside them: a make step far before its
delivery can only come nearer through places it makes late for a while.

The search can be resumed (:meth:`Mender.run` with a later deadline goes on
where it stopped), which lets the scheduler give it slices in turn with the
exact search.  An order it returns is a schedule: its violation is zero, or
only cool-downs are overshot and delaying the make steps mends them
(:func:`.timing.earliest_times` decides).
"""

from __future__ import annotations

import bisect
import random
import time
from collections.abc import Sequence

from .detours import FAR, ROOM, TRIED, WIDE, WINDOW, Detours, Steps
from .problem import Problem
from .timing import earliest_times

_NO_ROOM = 1 << 60  # no bound known on how much later a make step may end
# Windows and latest service starts first, cool-downs second: the forward times
# never delay a make step for its drink, so a cool-down they overshoot may
# still be met (earliest_times decides, once no window is broken); counted
# alike, the search spent its time on cool-downs that needed no mending (a
# pool's own planted route scored 26 units "late" so).
_WINDOW = WINDOW  # above any cool-down overshot, at any weight
_BEFORE = 3  # how many places before where its window opens a subtask moved earlier may go
_SHAKES_ON_SLACK = 3  # shakes on cool-downs alone before they are counted in full
# Breakout (the penalty approach's adaptive weights, detours.py): at a local
# optimum each subtask still violated weighs one more, so that the moves trading
# its lateness for its lighter neighbours' become descents; after _WEIGHINGS
# local optima with no new best the weights are reset and the best order is
# shaken, harder the longer the search has stalled.
_WEIGHINGS = 8
_REFINES = 3  # cool-down estimates refuted pair by pair before all are counted in full


class Mender(Detours):
    """A resumable feasibility search over orders of ``p``, from the least violating of ``orders``."""

    def __init__(self, p: Problem, orders: Sequence[list[int]], seed: int = 0) -> None:
        self.p = p
        n = p.n
        self.n = n
        self.rng = random.Random(seed)
        self.gap = p.gap
        self.lo = [max(p.wmin[k], p.origin_time) for k in range(n)]
        self.work = [p.operation[k] + (p.inner(k) or 0) for k in range(n)]
        self.floor = [p.earliest_end(k) for k in range(n)]
        self.hi = list(p.wmax)
        self.by = [FAR * 4 if by is None else by for by in (p.serve_by or (None,) * n)]
        self.dep = list(p.depends)
        self.cool = list(p.cooldown)
        self.prio = list(p.priority)
        self.weight = [1] * n  # each subtask's violation counts this many times (breakout)
        self.soft = bool(p.late_cost)
        # by subtask: the travel from the end of one to the start of another (p.travel_in,
        # read from the rows of the distances at once: 40 000 calls at 200 subtasks)
        self.travel = [[FAR if (d := row[s]) is None else d for s in p.start_loc] for row in
                       (p.dist[e] for e in p.end_loc)]  # fmt: skip
        self.from_origin = [FAR if (d := p.dist[p.origin][s]) is None else d for s in p.start_loc]
        self.spec = [
            (self.lo[k], self.work[k], self.floor[k], self.hi[k], self.by[k], self.dep[k], self.cool[k])
            for k in range(n)
        ]
        self.dependents: list[list[int]] = [[] for _ in range(n)]
        for j in range(n):
            d = self.dep[j]
            if d is not None:
                self.dependents[d].append(j)
        # the dependants whose time depends on their dependency's end: only through a cool-down
        # (a dependency placed before ends no later than the subtask before, so it never delays
        # a start: ends do not fall along an order); what a move's timing must reach
        self.cooling: list[list[int]] = [[j for j in js if self.cool[j] is not None] for js in self.dependents]
        self.pos = [0] * n
        self.ends = [0] * n  # by place
        self.end_of = [0] * n  # by subtask
        # the waiting before each subtask's place, summed from the start (by subtask): a
        # make step may be delayed by the waiting between it and its delivery at no cost
        self.idle_of = [0] * n
        self.cooled = [(j, d) for j, d in enumerate(self.dep) if d is not None and self.cool[j] is not None]
        self.slack = bool(self.cooled)
        # while the waiting estimate counts, a cool-down overshot weighs less than any
        # window broken; counted in full, as much: a make step far before its delivery
        # can only come nearer through places whose windows it breaks for a while
        self.cool_rank = 1
        # the deliveries whose estimate proved wrong (their make step, delayed by the
        # earliest times, broke a window in between): counted in full, at cool_rank
        self.full = [False] * n
        self.any_full = False
        self.refines = 0
        self.viol = [0] * n
        # by place: how much later the subtask there could end with its window kept, plus
        # the waiting so far; the least of it from a make step's place on, less the waiting
        # up to the make step, is how much later the make step can end without any subtask
        # from it on ending past its window (Savelsbergh's forward time slack)
        self.room = [0] * n
        self.rooms = _Table([])
        # scratch of :meth:`_try`: the candidate's rooms by place, and each subtask's place in it
        self._room_at = [0] * n
        self._place = [0] * n
        # by the places where a candidate differs from the current order: its score (True), or
        # a limit it did not beat (False); emptied whenever the current order is adopted
        self._known: dict[tuple[int, ...], tuple[bool, tuple[int, int]]] = {}
        # by place: where a delivery's make step is (n where none cools); the make steps' places
        self.make_at = [n] * n
        self.makes: list[int] = []
        self.spanning: list[
            int
        ] = []  # by place: how many cooled pairs have the make before, the delivery there or after
        self.costs = [0] * n
        self.suffix_v = [0] * (n + 1)  # sums over the places from r on
        self.suffix_c = [0] * (n + 1)
        self.suffix_w = [0] * (n + 1)  # of the windows' part alone
        self.order: list[int] = []
        self.score = (0, 0)  # (weighted violation, cost): what the moves descend
        self.raw = (0, 0)  # (violation, cost) unweighted: what the best is judged by
        self.stuck = 0  # local optima since the best's violation was last lowered
        self.paused: Steps | None = None  # the moves tried in turn, paused at the deadline
        self.shakes = 0
        self.lowered = 0
        self.exchanged = -1
        starts = [list(o) for o in orders if len(o) == n and len(set(o)) == n] or [list(range(n))]
        scored = []
        for o in starts:
            self._adopt(o)
            scored.append((self.score, o))
        scored.sort(key=lambda x: x[0])
        self._adopt(scored[0][1])
        self.best = (self.raw, list(self.order))

    # -- timing ---------------------------------------------------------------

    def _adopt(self, order: list[int]) -> None:
        """Make ``order`` the current one, timed in full."""
        self.order = order
        self._known = {}  # what _try knows of candidates, for this order and these weights only
        for r, k in enumerate(order):
            self.pos[k] = r
        n = self.n
        ends, viol, costs, end_of, idle_of = self.ends, self.viol, self.costs, self.end_of, self.idle_of
        t = self.p.origin_time - self.gap
        prev = -1
        idle = 0
        room, hi, pos = self.room, self.hi, self.pos
        for r, k in enumerate(order):
            e, v, idle = self.timed(k, prev, t, end_of, idle, idle_of, order, r)
            ends[r], viol[r], end_of[k], idle_of[k] = e, v, e, idle
            costs[r] = self.p.end_cost(k, e) if self.soft else self.prio[k] * e
            room[r] = (hi[k] - e if hi[k] > e else 0) + idle
            t, prev = e, k
        if self.cooled:
            self.rooms = _Table(room)
            spanning = [0] * (n + 2)
            for j, d in self.cooled:
                spanning[pos[d] + 1] += 1
                spanning[pos[j] + 1] -= 1
            for r in range(1, n + 1):
                spanning[r] += spanning[r - 1]
            self.spanning = spanning
            make_at, makes = self.make_at, []
            for r in range(n):
                make_at[r] = n
            for j, d in self.cooled:
                make_at[pos[j]] = pos[d]
                makes.append(pos[d])
            self.makes = sorted(set(makes))
        weight = self.weight
        self.raw = (sum(viol[r] // weight[k] for r, k in enumerate(order)), 0)
        sv = sc = sw = 0
        for r in range(n - 1, -1, -1):
            v = viol[r]
            sv += v
            sc += costs[r]
            sw += v - v % _WINDOW
            self.suffix_v[r], self.suffix_c[r], self.suffix_w[r] = sv, sc, sw
        self.suffix_v[n] = self.suffix_c[n] = self.suffix_w[n] = 0
        self.score = (self.suffix_v[0], self.suffix_c[0])
        self.raw = (self.raw[0], self.suffix_c[0])

    def timed(self, k: int, prev: int, t: int, end_of: list[int], idle: int,
             idle_of: list[int], seq: list[int] | None = None, r: int = 0) -> tuple[int, int, int]:  # fmt: skip
        """The end, violation and waiting so far of k after a chain ending at t (at ``prev``;
        -1: the origin) with ``idle`` waited before; ``end_of`` and ``idle_of``: the ends and
        waiting of the subtasks placed before it; ``seq``: the order timed, k at place ``r``
        (for the room of a cool-down's make step; without, its waiting alone counts)."""
        lo, work, floor, hi, by, d, c = self.spec[k]  # one look-up: this runs for every place timed
        gap = self.gap
        s = t + gap
        if s < lo:
            s = lo
        wait = s - t - gap  # for its window to open: a delay before it is absorbed here
        de = 0
        if d is not None:
            de = end_of[d]
            if de + gap > s:
                s = de + gap
                wait = 0  # for its dependency: a delay of that one is not absorbed
        a = s + (self.from_origin[k] if prev < 0 else self.travel[prev][k])
        e = a + work
        if e < floor:
            wait += floor - e
            e = floor
        idle += wait
        v = 0
        if e > hi:
            v += e - hi
        if a > by:
            v += a - by
        v *= _WINDOW  # a window broken weighs more than any cool-down overshot
        if d is not None and c is not None and e - de > c:
            over = e - de - c
            if self.slack and not self.full[k]:
                # the make step can end later by what was waited since (its window allowing):
                # the forward times never delay it, the earliest times will (run() checks)
                room = idle - idle_of[d]
                if room > 0 and seq is not None:
                    room = min(room, self._room_back(seq, r, d, end_of, idle_of) - idle_of[d])
                over -= max(0, room)
                if over > 0:
                    v += over
            else:
                v += over * self.cool_rank
        return e, v * self.weight[k], idle

    def _room_back(self, seq: list[int], r: int, d: int, end_of: list[int], idle_of: list[int]) -> int:
        """The least room (:attr:`room`) over the places of ``seq`` from the make step ``d``
        to the one before place ``r``: scanned back, as a cool-down is seldom overshot."""
        hi = self.hi
        least = _NO_ROOM
        q = r - 1
        while q >= 0:
            x = seq[q]
            g = hi[x] - end_of[x]
            g = (g if g > 0 else 0) + idle_of[x]
            if g < least:
                least = g
            if x == d:
                break
            q -= 1
        return least

    def _try(self, cand: list[int], first: int, last: int, limit: tuple[int, int]) -> tuple[int, int] | None:
        """The score of ``cand``, which differs from the current order only at places
        ``first..last``; None when it cannot beat ``limit``.

        A candidate is timed once per current order (:meth:`_timed_from`): the moves offer
        the same order again and again (a shift near a violation is also one of the wide
        shifts, a swap of neighbours a shift by one; on pools of 200 one candidate in six or
        seven), so its score, or the limit it did not beat, is kept, by the places where it
        differs from the current order, until another order is adopted (:meth:`_adopt`).
        Kept or timed, the answer is the same."""
        order = self.order
        f, g = first, last
        while f < g and cand[f] == order[f]:
            f += 1
        while g > f and cand[g] == order[g]:
            g -= 1
        key = (f, *cand[f : g + 1])
        known = self._known.get(key)
        if known is not None:
            exact, score = known
            if exact:
                return score if score < limit else None
            if limit <= score:
                return None  # it did not beat a higher limit
        got = self._timed_from(cand, first, last, limit)
        self._known[key] = (True, got) if got is not None else (False, limit)
        return got

    def _timed_from(self, cand: list[int], first: int, last: int,
                    limit: tuple[int, int]) -> tuple[int, int] | None:  # fmt: skip
        """The score of ``cand``, which differs from the current order only at places
        ``first..last``; None when it cannot beat ``limit`` (it stops once it is sure).

        The hot path of the search (nine tenths of its time): :meth:`timed` is written out
        here, the same arithmetic, so that a place costs no call; and the room of a cool-down's
        make step is the least of the current order's rooms before ``first`` (the sparse
        table) and of the candidate's own from there, kept by place as they are timed."""
        pos, cur, dependents = self.pos, self.ends, self.cooling
        end_of = self.end_of[:]  # by subtask: the current order's, so what comes before ``first`` holds
        idle_of = self.idle_of[:]
        n = self.n
        # past the changed places, at equal times, the rest is the current order's but for
        # the cool-downs of the dependants of a subtask whose end changed (``pending``),
        # counted again there; past ``stop`` (the last of them) it is the current order's
        # in full, and a candidate that runs later there breaks each window at least as much
        # (the changed places hold the subtasks they held, in another order: their make steps
        # are found among the current order's, and only once the timing gets past them, as
        # most candidates are given up before)
        pending: list[int] = []
        stop = last + 1
        makes, order = self.makes, self.order
        counted = False  # whether ``pending`` holds the changed places' dependants yet
        v_sum = self.suffix_v[0] - self.suffix_v[first]
        c_sum = self.suffix_c[0] - self.suffix_c[first]
        bound = limit[0]
        t = cur[first - 1] if first else self.p.origin_time - self.gap
        idle = idle_of[cand[first - 1]] if first else 0
        soft, prio, end_cost, suffix_w = self.soft, self.prio, self.p.end_cost, self.suffix_w
        spec, gap, travel, from_origin, weight = self.spec, self.gap, self.travel, self.from_origin, self.weight
        slack, full, cool_rank, rooms = self.slack, self.full, self.cool_rank, self.rooms
        room_at, place = self._room_at, self._place  # by place from ``first`` on; by subtask, timed here
        row = travel[cand[first - 1]] if first else from_origin  # the travel from the subtask before
        make_at, suffix_v, suffix_c = self.make_at, self.suffix_v, self.suffix_c
        W = _WINDOW  # noqa: N806 (a local: this loop reads it at every place)
        r = first
        while r < n:
            if r > last + 1:
                if not counted:
                    counted = True
                    for i in range(bisect.bisect_left(makes, first), bisect.bisect_right(makes, last)):
                        for j in dependents[order[makes[i]]]:
                            pending.append(j)
                            if pos[j] > stop:
                                stop = pos[j]
                if t == cur[r - 1]:
                    v_sum += self.suffix_v[r]
                    c_sum += self.suffix_c[r]
                    if slack and self.spanning[r]:
                        v_sum += self._reslacked(first, r, idle - self.idle_of[cand[r - 1]], end_of, idle_of)
                    if pending and r <= stop:
                        v_sum += self._recooled(pending, r, end_of)
                    break
                # later than the current order, with the same subtasks left and their
                # dependencies' ends as they are: every window it breaks is broken as much
                if r > stop and t > cur[r - 1] and v_sum + suffix_w[r] > bound:
                    return None
            k = cand[r]
            # -- timed(k, prev, t, end_of, idle, idle_of, cand, r), written out; its
            # dependency's end is read only for a cool-down (it never delays a start) --
            lo, work, floor, hi, by, d, c = spec[k]
            s = t + gap
            if s < lo:
                s = lo
            wait = s - t - gap
            a = s + row[k]
            e = a + work
            if e < floor:
                wait += floor - e
                e = floor
            idle += wait
            v = ((e - hi if e > hi else 0) + (a - by if a > by else 0)) * W if e > hi or a > by else 0
            if c is not None and d is not None and e - end_of[d] > c:
                over = e - end_of[d] - c
                if slack and not full[k]:
                    room = idle - idle_of[d]
                    if room > 0:
                        q = pos[d]
                        if q < first:
                            least = rooms.least(q, first - 1)
                            if r > first:
                                least = min(least, min(room_at[first:r]))
                        else:
                            least = min(room_at[place[d] : r], default=_NO_ROOM)
                        room = min(room, least - idle_of[d])
                    over -= max(0, room)
                    if over > 0:
                        v += over
                else:
                    v += over * cool_rank
            if v:
                v *= weight[k]
            # -- end of timed --
            end_of[k], idle_of[k] = e, idle
            if slack:
                room_at[r] = (hi - e if hi > e else 0) + idle
                place[k] = r
            if r > last and e != cur[r]:
                for j in dependents[k]:
                    pending.append(j)
                    if pos[j] > stop:
                        stop = pos[j]
            v_sum += v
            if v_sum > bound:
                return None  # worse already: violations only add up
            c_sum += end_cost(k, e) if soft else prio[k] * e
            t, row = e, travel[k]
            r += 1
            if r <= last and e == cur[pos[k]]:
                # k ends as in the current order, and the subtasks after it there follow it here
                # too (those a shift passed, the middle of a swap): they end as there, with what
                # they break and cost, up to the first that follows another, or a delivery whose
                # make step comes before them (its cool-down counted anew)
                off = pos[k] + 1 - r
                base, x, end = r + off, r, min(last + 1, n - off)
                while x < end and cand[x] == order[x + off] and make_at[x + off] >= base:
                    x += 1
                if x > r:
                    delta = idle - self.idle_of[k]  # the waiting up to them, more than there
                    if slack:
                        room_at[r:x] = [g + delta for g in self.room[base : x + off]]
                        makes = self.makes
                        for i in range(bisect.bisect_left(makes, base), bisect.bisect_left(makes, x + off)):
                            d = order[makes[i]]  # for its delivery after them: its waiting and place here
                            idle_of[d], place[d] = self.idle_of[d] + delta, makes[i] - off
                    v_sum += suffix_v[base] - suffix_v[x + off]
                    if v_sum > bound:
                        return None
                    c_sum += suffix_c[base] - suffix_c[x + off]
                    k = order[x - 1 + off]
                    t, row, idle = cur[x - 1 + off], travel[k], self.idle_of[k] + delta
                    r = x
        if (v_sum, c_sum) < limit:
            return (v_sum, c_sum)
        return None

    def _recooled(self, pending: list[int], r: int, end_of: list[int]) -> int:
        """What the cool-downs counted in full of the ``pending`` deliveries from place ``r``
        on count more (or less) in a candidate whose times from there are the current
        order's but whose make steps' ends (``end_of``, the candidate's) changed; those
        counted less the waiting, :meth:`_reslacked` counts again."""
        pos, ends, dep, cool, full, weight = self.pos, self.ends, self.dep, self.cool, self.full, self.weight
        old_end, slack = self.end_of, self.slack
        change = 0
        for j in pending:
            q = pos[j]
            if q < r or (slack and not full[j]):
                continue
            d = dep[j]
            new = ends[q] - end_of[d] - cool[j]  # type: ignore[index, operator]
            old = ends[q] - old_end[d] - cool[j]  # type: ignore[index, operator]
            change += weight[j] * self.cool_rank * ((new if new > 0 else 0) - (old if old > 0 else 0))
        return change

    def _reslacked(self, first: int, r: int, delta: int, end_of: list[int], idle_of: list[int]) -> int:
        """What the cool-downs of the deliveries from place ``r`` on count more (or less) in
        the candidate :meth:`_try` timed from place ``first`` to ``r - 1``, whose times from
        there are the current order's but whose waiting so far differs by ``delta``
        (``end_of``, ``idle_of``: the candidate's, up to place ``r``)."""
        pos, ends, viol, cool, rooms, room_at, place = (self.pos, self.ends, self.viol, self.cool, self.rooms,
                                                        self._room_at, self._place)  # fmt: skip
        change = 0
        for j, d in self.cooled:
            q = pos[j]
            if q < r or pos[d] >= r or self.full[j]:
                continue  # timed already, or both of the pair after r: their waiting in between is the same
            # the make step's end as the current order's: a dependant of a changed end is timed before r
            de = end_of[d]
            over = ends[q] - de - cool[j]  # type: ignore[operator]
            if over <= 0:
                change -= viol[q] % _WINDOW  # its make step's end changed: met now
                continue
            room = self.idle_of[j] + delta - idle_of[d]
            if room > 0:
                # the candidate's rooms up to r (the current order's before ``first``), and
                # from r on the current order's, each with the waiting's change
                if pos[d] < first:
                    back = rooms.least(pos[d], first - 1)
                    if r > first:
                        back = min(back, min(room_at[first:r]))
                else:
                    back = min(room_at[place[d] : r], default=_NO_ROOM)
                least = min(back, rooms.least(r, q - 1) + delta)
                room = min(room, least - idle_of[d])
            now = max(0, over - max(0, room)) * self.weight[j]
            change += now - viol[q] % _WINDOW
        return change

    def viol_prefix(self, r: int) -> int:
        return self.suffix_v[0] - self.suffix_v[r]

    def cost_prefix(self, r: int) -> int:
        return self.suffix_c[0] - self.suffix_c[r]

    # -- moves ----------------------------------------------------------------

    def _span(self, order: list[int], a: int, b: int) -> tuple[int, int]:
        """Where the block ``order[a..b]`` may go (as its first place, in the order
        without it): after what it depends on, before what depends on it."""
        block = order[a : b + 1]
        inside = set(block)
        lo, hi = 0, self.n - len(block)
        for k in block:
            d = self.dep[k]
            if d is not None and d not in inside:
                q = self.pos[d]
                lo = max(lo, q + 1 if q < a else q - len(block) + 1)
            for j in self.dependents[k]:
                if j not in inside:
                    q = self.pos[j]
                    hi = min(hi, q if q < a else q - len(block))
        return lo, hi

    def _moved(self, order: list[int], a: int, b: int, q: int) -> tuple[list[int], int, int]:
        """``order`` with the block at ``a..b`` moved to start at ``q`` (in the order
        without it), and the first and last changed places."""
        cand = order[:]  # one copy: only the places between the block's two places change
        size = b - a + 1
        if q < a:
            cand[q : b + 1] = order[a : b + 1] + order[q:a]
        elif q > a:
            cand[a : q + size] = order[b + 1 : q + size] + order[a : b + 1]
        return cand, min(a, q), max(b, q + size - 1)

    def _first_violation(self) -> int:
        for r in range(self.n):
            if self.viol[r]:
                return r
        return self.n

    def _violations(self, most: int) -> list[int]:
        """The first ``most`` violated places, each the first of its run of late
        ones: where a window is broken, else where a cool-down is overshot."""
        for floor in (_WINDOW, 1):
            out: list[int] = []
            for r in range(self.n):
                if self.viol[r] >= floor and (r == 0 or self.viol[r - 1] < floor):
                    out.append(r)
                    if len(out) == most:
                        break
            if out:
                return out
        return []

    def _step(self) -> Steps:
        """Take the best move around a violation that lowers the score, trying the
        first few violations in turn; False if none does."""
        for r in self._violations(TRIED):
            yield
            if (yield from self._step_at(r)):
                return True
        return False

    def _step_at(self, r: int) -> Steps:
        """Take the best move around the violation at place r that lowers the score; False if none does."""
        order = self.order
        found: tuple[tuple[int, int], list[int]] | None = None
        limit = self.score
        moves: list[tuple[int, int, int]] = []  # (block start, block end, its new place)
        for length in (1, 2):  # it, or it with its neighbour, earlier
            for a in (r, r - 1) if length == 2 else (r,):
                b = a + length - 1
                if a < 0 or b >= self.n:
                    continue
                lo, hi = self._span(order, a, b)
                # earlier than where the current times reach its earliest start, it would only
                # wait there and delay every subtask it passed: a few places of slack for travel
                lo = max(lo, bisect.bisect_left(self.ends, self.lo[order[a]], 0, a) - _BEFORE)
                moves += [(a, b, q) for q in range(lo, min(a, hi + 1))]
        room = sorted(range(max(0, r - 3 * ROOM), r), key=lambda q: -self.hi[order[q]])[:ROOM]
        for a in sorted({*range(max(0, r - 4), r), *room}):  # one before it, later: make room
            lo, hi = self._span(order, a, a)
            moves += [(a, a, q) for q in range(max(lo, r), min(hi, r + 2) + 1)]
        k = order[r]
        d = self.dep[k]
        overshot = self._overshot(r)
        if overshot and d is not None:  # overshot: k closes a cool-down, so it has its make step d
            # a cool-down overshot: its make step later, nearer its delivery
            a = self.pos[d]
            lo, hi = self._span(order, a, a)
            moves += [(a, a, q) for q in range(max(lo, a + 1), min(hi, r - 1) + 1)]
        for count, (a, b, q) in enumerate(moves):
            if count & 31 == 31:
                yield  # where the search may pause (run)
            cand, first, last = self._moved(order, a, b, q)
            if first == last and cand[first] == order[first]:
                continue
            score = self._try(cand, first, last, limit)
            if score is not None:
                found, limit = (score, cand), score
        if overshot:
            for cand, first, last in self._compacted(k):
                score = self._try(cand, first, last, limit)
                if score is not None:
                    found, limit = (score, cand), score
        if found is None:
            return False
        self._adopt(found[1])
        return True

    def _overshot(self, r: int) -> bool:
        """Whether the subtask at place r overshoots its cool-down: what the waiting since its
        make step does not absorb while that estimate counts, else by the forward times."""
        k = self.order[r]
        if self.slack and not self.full[k]:
            return bool(self.viol[r] % _WINDOW)
        d, c = self.dep[k], self.cool[k]
        return d is not None and c is not None and self.ends[r] - self.end_of[d] > c

    def _step_wide(self) -> Steps:
        """At a local optimum of the moves around a violation: every shift of a
        subtask near a violation by up to ``WIDE`` places, and every swap of two
        subtasks there (a swap mends what two shifts cannot do one at a time);
        the best that lowers the score is taken."""
        order, n = self.order, self.n
        found: tuple[tuple[int, int], list[int]] | None = None
        limit = self.score
        count = 0
        for r in self._violations(2):
            near = range(max(0, r - WIDE), min(n, r + WIDE + 1))
            for a in near:
                lo, hi = self._span(order, a, a)
                for q in range(max(lo, a - WIDE), min(hi, a + WIDE) + 1):
                    if q == a:
                        continue
                    count += 1
                    if count & 31 == 0:
                        yield  # where the search may pause (run)
                    cand, first, last = self._moved(order, a, a, q)
                    score = self._try(cand, first, last, limit)
                    if score is not None:
                        found, limit = (score, cand), score
                for b in range(a + 1, min(n, a + WIDE + 1)):
                    cand = list(order)
                    cand[a], cand[b] = cand[b], cand[a]
                    if not self._precedes(cand, a, b):
                        continue
                    count += 1
                    score = self._try(cand, a, b, limit)
                    if score is not None:
                        found, limit = (score, cand), score
        return self._take(found)

    def _take(self, found: tuple[tuple[int, int], list[int]] | None) -> bool:
        if found is None:
            return False
        self._adopt(found[1])
        return True

    def _precedes(self, cand: list[int], first: int, last: int) -> bool:
        """Whether ``cand`` (the current order but at ``first..last``) keeps every dependency's order."""
        where = {cand[r]: r for r in range(first, last + 1)}
        for r in range(first, last + 1):
            k = cand[r]
            d = self.dep[k]
            if d is not None and where.get(d, self.pos[d]) > r:
                return False
            for j in self.dependents[k]:
                if where.get(j, self.pos[j]) < r:
                    return False
        return True

    def _descend(self) -> Steps:
        """The moves in turn, from those near a violation to the detours; True once one lowers
        the score (and is taken), False at a local optimum of all of them."""
        # the chain put together further back last: offered at every descent, it took steps
        # the near moves would have taken (bench/results/issue28-heldout/stuck/at-stall.md)
        steps = (self._step, self._step_wide, self._step_far, self._step_insert, self._step_reverse, self._step_reorder, self._step_back, self._step_exchange)
        for step in steps:
            if (yield from step()):
                return True
        return False

    def _turn_cool_rank(self) -> None:
        """The cool-downs counted in full: below the windows, or beside them (the breakout's turn)."""
        self.cool_rank = 1 if self.cool_rank == _WINDOW else _WINDOW

    def _keep(self) -> None:
        """A better order is the best; only a lower violation ends the stall: a cost lowered
        at the same violation set the shakes' size and the weighings' cadence back while the
        violation stayed where it was (day-200-54: shakes grown to 7 began again at 2)."""
        if self.raw < self.best[0]:
            if self.raw[0] < self.best[0][0]:
                self.lowered += 1
                self.stuck = 0
            self.best = (self.raw, list(self.order))

    def run(self, deadline: float) -> list[int] | None:
        """Search until a schedule or the deadline; resumable."""
        while True:
            if self.score[0] == 0 and not self.slack:
                return list(self.order)
            if self.score[0] == 0 or ((not self.slack or self.any_full) and self._cool_only()):
                if earliest_times(self.p, self.order) is not None:
                    return list(self.order)
                if self.score[0] == 0:
                    self._refine(self.order)
                    continue
            if time.perf_counter() >= deadline:
                return None
            # the moves pause at the deadline and go on from there when resumed, so the
            # search goes the same way in slices as in one run (a slice's end chose its
            # moves before: one pool of 200 found its schedule in one run and not in the other)
            steps = self.paused or self._descend()
            self.paused = None
            try:
                while True:
                    next(steps)
                    if time.perf_counter() > deadline:
                        self.paused = steps
                        return None
            except StopIteration as done:
                moved = done.value
            if moved:
                self._keep()
                continue
            self.stuck += 1
            if self.slack and self.best[0][0] < _WINDOW:
                # stuck on cool-downs alone: the waiting estimate may be short where the
                # earliest times are not, or long; they decide, and after a few local
                # optima the cool-downs are counted in full
                if earliest_times(self.p, self.best[1]) is not None:
                    return list(self.best[1])
                if self.stuck >= _SHAKES_ON_SLACK:
                    self._refine(self.best[1])
                    continue
                self._shake(1 + min(self.stuck, 4))  # the estimate is near: shakes found it so
                continue
            if self.stuck % _WEIGHINGS == 0:
                self._shake(1 + min(self.stuck // _WEIGHINGS, 9))  # more, the longer the stall
            else:
                self._weigh()

    def _refine(self, order: list[int]) -> None:
        """The waiting did not mend the cool-downs of ``order``: the deliveries whose make
        steps, delayed by the earliest times, broke a window between them are counted in
        full from here on, as the search began; when none is found new, or after
        ``_REFINES`` rounds, every cool-down is."""
        blamed = [j for j in self._blamed(order) if not self.full[j]]
        self.refines += 1
        if self.slack and blamed and self.refines <= _REFINES:
            for j in blamed:
                self.full[j] = True
            self.any_full = True
        else:
            self.slack = False
        self.cool_rank = 1  # below the windows first, as while the estimate counted
        self.weight = [1] * self.n
        best = order if self.score[0] == 0 else self.best[1]  # the refuted one, else the best
        self._adopt(list(best))
        self.best = (self.raw, list(self.order))
        self.stuck = 0
        self.lowered += 1

    def _blamed(self, order: list[int]) -> list[int]:
        """The deliveries of ``order`` whose make steps the earliest times delay (as
        :func:`.timing.earliest_times` does) across the first window they then break,
        or every one delayed if none spans it; none if the order is a schedule."""
        n = self.n
        pos = [0] * n
        for r, k in enumerate(order):
            pos[k] = r
        pairs = [(pos[d], pos[j], self.cool[j], j) for j, d in self.cooled]
        raised, ends = [0] * n, [0] * n
        lifted: set[int] = set()
        first = 0
        for _ in range(2 * n + 2):
            t = ends[first - 1] if first else self.p.origin_time - self.gap
            prev = order[first - 1] if first else -1
            for r in range(first, n):
                k = order[r]
                s = max(self.lo[k], t + self.gap)
                d = self.dep[k]
                if d is not None:
                    s = max(s, ends[pos[d]] + self.gap)
                travel = self.from_origin[k] if prev < 0 else self.travel[prev][k]
                e = max(s + travel + self.work[k], self.floor[k], raised[r])
                if e > self.hi[k] or s + travel > self.by[k]:
                    spans = [j for a, b, _, j in pairs if j in lifted and a <= r <= b]
                    return spans or sorted(lifted)
                ends[r] = e
                t, prev = e, k
            first = n
            for a, b, c, j in pairs:
                if ends[b] - ends[a] > c:  # type: ignore[operator]
                    raised[a] = ends[b] - c  # type: ignore[operator]
                    first = min(first, a)
                    lifted.add(j)
            if first == n:
                return []
        return sorted(lifted)

    def _cool_only(self) -> bool:
        """Whether only cool-downs are overshot (delaying a make may mend them)."""
        p = self.p
        for r, k in enumerate(self.order):
            if self.viol[r] and (self.ends[r] > self.hi[k] or self.dep[k] is None or p.cooldown[k] is None):
                return False
        return True


class _Table:
    """Least of ``values[a..b]`` in O(1), after O(n log n) (a sparse table)."""

    def __init__(self, values: list[int]) -> None:
        self.rows = [list(values)]
        width = 1
        while 2 * width <= len(values):
            row = self.rows[-1]
            self.rows.append([min(row[i], row[i + width]) for i in range(len(values) - 2 * width + 1)])
            width *= 2

    def least(self, a: int, b: int) -> int:
        if b < a:
            return _NO_ROOM
        level = (b - a + 1).bit_length() - 1
        row = self.rows[level]
        return min(row[a], row[b - (1 << level) + 1])
