"""Detours: the moves the feasibility search takes where its descent is stuck.

The feasibility search (:mod:`.feasible`) descends by moves near a violation:
a subtask earlier, one before it later, a make step nearer its delivery, and,
at a local optimum of those, every shift and swap near it.  Where none of them
lowers the score the robot's route needs a detour of a different kind, tried
here in turn:

- *a loose subtask to a wait*: one before the violation whose window leaves it
  room, moved past it to just before a place where the robot waits longest
  (its detour absorbed by the waiting) or to the end;
- *the chain put together*: a drink's chain (its make step, what depends on it)
  one step right after the other, at each place near it, when the subtasks
  between them overshoot its cool-down;
- *an ejection chain*: a subtask put where the robot last waited before the
  violation (those that end the subtask after the wait soonest first, then of
  least detour), with the steps of its chain that come after the wait (a make
  and its delivery done in the wait), alone or with one of the subtasks near
  the wait moved out of its way;
- *a run turned round*: up to ``_REVERSE`` places before the violation (ending at
  most two past it) visited the other way round.  Where travel is symmetric, as
  in the public TSPTW sets, a run of the right places in the wrong direction
  costs the same travel as the right one, and no shift or swap turns it round
  one place at a time without breaking more on the way (Dumas n150w60.003
  stalled 13 CPU s on two such runs; bench/results/issue28-tsptw-full/reverse);
- *the places up to it reordered exactly* (:mod:`.reorder`);
- last, at a stall of all of those, *a chain put together further back*: the
  chains of the cool-downs overshot near the violation (beside a broken window,
  those within ``WIDE`` places of it) also just before the robot's longest
  waits up to ``3 * ROOM`` places before their first step (:meth:`Detours._step_back`);
- and once per stall of the violation, where a window is truly broken, *an
  exchange*: a subtask of the run before it put in the place of a loose one
  further back, that one moved to a long wait after the violation, with the
  best shift near the violation after it (:meth:`Detours._step_exchange`);

and at a local optimum of all of them the *breakout*: each subtask still
violated weighs one more (the penalty approach's adaptive weights), or, every
few stalls, the weights back to one and the best order shaken.

:class:`Detours` is the feasibility search's part that does this; it reads the
search's state and scores each candidate with the search's own timing, which
:class:`.feasible.Mender` (its subclass) provides.
"""

from __future__ import annotations

import random
from collections.abc import Generator, Iterable, Iterator
from typing import TYPE_CHECKING

from .problem import Problem
from .reorder import window_orders

WINDOW = 1 << 48  # a window unit broken, in the search's scores (feasible._WINDOW)
FAR = 10**7  # travel where there is no path: an order using it is as late as can be
ROOM = 12  # how many places before a violation are tried for "make room", or as loose ones
TRIED = 4  # violations tried in turn before the order is shaken
WIDE = 8  # at a local optimum: shifts and swaps of subtasks this near a violation, this far
_NEAR = 6  # how far a shake moves a subtask, and how far before its first step a chain is put together
_WAITS = 6  # the places after a violation waited at longest, where a loose subtask is tried
_INSERTS = 8  # the subtasks of least detour tried where the robot last waited
_AFTER = 2  # the subtasks from the wait on that an ejection chain may move out of the way too
_BLOCK = 3  # the most steps of a chain an ejection chain puts in the robot's wait at once
_REORDER = 10  # the places up to a violation reordered exactly (reorder.py)
# Breakout: each subtask still violated weighs one more at a local optimum, up to
# _HEAVIEST, so that the moves trading its lateness for its lighter neighbours'
# become descents
_HEAVIEST = 64
_EXCHANGES = 6  # the best exchanges followed by a shift (_step_exchange)
_REVERSE = 12  # the longest run of places a reversal turns round (_step_reverse)

Found = tuple[tuple[int, int], list[int]] | None  # the best candidate so far: (its score, its order)
# A step of the search: it yields where it may pause (the caller checks the time there and
# resumes it later) and returns whether it took a move
Steps = Generator[None, None, bool]


class Detours:
    """The moves at a local optimum and the breakout, over the state of :class:`.feasible.Mender`."""

    p: Problem
    n: int
    rng: random.Random
    gap: int
    order: list[int]  # by place
    ends: list[int]  # by place
    viol: list[int]  # by place
    pos: list[int]  # by subtask
    end_of: list[int]  # by subtask
    idle_of: list[int]  # by subtask: the waiting before its place, summed from the start
    dep: list[int | None]
    dependents: list[list[int]]
    lo: list[int]
    hi: list[int]
    by: list[int]
    lowered: int  # how many times the best's violation was lowered (feasible.Mender._keep)
    exchanged: int  # the value of ``lowered`` when the exchange was last tried
    work: list[int]
    floor: list[int]  # by subtask: its least end (its window opening, or its ready time)
    weight: list[int]
    slack: bool
    any_full: bool
    shakes: int
    score: tuple[int, int]
    raw: tuple[int, int]
    best: tuple[tuple[int, int], list[int]]

    if TYPE_CHECKING:  # the search's own, in feasible.Mender

        def timed(self, k: int, prev: int, t: int, end_of: list[int], idle: int, idle_of: list[int],
                  seq: list[int] | None = None, r: int = 0) -> tuple[int, int, int]: ...  # fmt: skip

        def _adopt(self, order: list[int]) -> None: ...

        def _try(self, cand: list[int], first: int, last: int, limit: tuple[int, int]) -> tuple[int, int] | None: ...

        def _span(self, order: list[int], a: int, b: int) -> tuple[int, int]: ...

        def _moved(self, order: list[int], a: int, b: int, q: int) -> tuple[list[int], int, int]: ...

        def _violations(self, most: int) -> list[int]: ...

        def _take(self, found: Found) -> bool: ...

        def _turn_cool_rank(self) -> None: ...

        def _overshot(self, r: int) -> bool: ...

        def _precedes(self, cand: list[int], first: int, last: int) -> bool: ...


    def _compacted(self, k: int, back: bool = False) -> list[tuple[list[int], int, int]]:
        """The chain of ``k`` (what it depends on, back to the first, and what depends on
        those) put together, one step right after the other, at each place from a few
        before its first step to where its last one is: a drink made and handed over at
        once, when the subtasks between them overshoot its cool-down; with ``back``, also
        just before the ``_WAITS`` places further back (up to ``3 * ROOM`` before its first
        step) where the robot waits longest."""
        root = k
        while self.dep[root] is not None:
            root = self.dep[root]  # type: ignore[assignment]
        chain, todo = [], [root]
        while todo:
            x = todo.pop()
            chain.append(x)
            todo.extend(self.dependents[x])
        if len(chain) < 2:
            return []
        chain.sort(key=lambda x: self.pos[x])
        inside = set(chain)
        rest = [x for x in self.order if x not in inside]
        a, b = self.pos[chain[0]], self.pos[chain[-1]]
        places = set(range(max(0, a - 2 * _NEAR), min(len(rest), b - len(chain) + 1) + 1))
        if back:
            order, idle_of = self.order, self.idle_of
            further = range(max(1, a - 3 * ROOM), max(1, a - 2 * _NEAR))
            places.update(sorted(further, key=lambda x: idle_of[order[x - 1]] - idle_of[order[x]])[:_WAITS])
        out = []
        for q in sorted(places):
            cand = rest[:q] + chain + rest[q:]
            out.append((cand, min(a, q), max(b, q + len(chain) - 1)))
        return out

    def _step_far(self) -> Steps:
        """At a local optimum of the moves near a violation: a loose subtask before it
        moved past it, to just before one of the places where the robot waits longest
        (its detour absorbed there) or to the end; and the violated subtask's chain put
        together near it (:meth:`_compacted`), its make step and delivery as one block."""
        return (yield from self._best_of(self._far_moves()))

    def _far_moves(self) -> Iterator[tuple[list[int], int, int]]:
        """:meth:`_step_far`'s candidates, at each of the first two violations."""
        order, n, ends, hi, idle_of = self.order, self.n, self.ends, self.hi, self.idle_of
        for r in self._violations(2):
            waits = sorted(range(r + 1, n), key=lambda q: idle_of[order[q - 1]] - idle_of[order[q]])[:_WAITS]
            loose = sorted(range(max(0, r - 3 * ROOM), r), key=lambda a: ends[a] - hi[order[a]])[:ROOM]
            for a in loose:
                lo, top = self._span(order, a, a)
                for q in [*waits, n]:
                    if lo <= q - 1 <= top:  # before what depends on it, after what it depends on
                        yield self._moved(order, a, a, q - 1)
            k = order[r]
            if self.dep[k] is not None or self.dependents[k]:
                yield from self._compacted(k)

    def _best_of(self, candidates: Iterable[tuple[list[int], int, int]]) -> Steps:
        """The best of ``candidates`` (each an order and its first and last changed places)
        that lowers the score, taken; a pause every 16 candidates (what every move does)."""
        found: Found = None
        limit = self.score
        for count, (cand, first, last) in enumerate(candidates, 1):
            if count & 15 == 0:
                yield  # where the search may pause (run)
            score = self._try(cand, first, last, limit)
            if score is not None:
                found, limit = (score, cand), score
        return self._take(found)

    def _step_back(self) -> Steps:
        """At a stall (no other move lowers the score: before the breakout's weights or a
        shake): the chains of the cool-downs overshot within ``WIDE`` places of a violation
        (its own, and while a window is broken, those beside it, which the moves near a
        broken window never look at) put together near them or in one of the robot's long
        waits further back (:meth:`_compacted` with ``back``).  A chain spread through a
        tight stretch fits, done at once, in a wait no step reaches (chains-100-61: the wait
        14 places before its first step).  Offered at every descent, it took steps the near
        moves would have taken and led other pools' cool-downs into worse basins
        (bench/results/issue28-heldout/c61/); offered here, it only replaces a breakout."""
        return (yield from self._best_of(self._chains_back()))

    def _chains_back(self) -> Iterator[tuple[list[int], int, int]]:
        """:meth:`_step_back`'s candidates: each overshot chain near a violation, once."""
        order, n = self.order, self.n
        seen: set[int] = set()
        for r in self._violations(2):
            near = range(max(0, r - WIDE), min(n, r + WIDE + 1)) if self.viol[r] >= WINDOW else (r,)
            for x in near:
                k = order[x]
                if k in seen or not self._overshot(x):
                    continue
                seen.add(k)
                yield from self._compacted(k, back=True)

    def _step_exchange(self) -> Steps:
        """At a stall with a window broken and the weights at one: a subtask of the run before
        the violation put in the place of a loose subtask further back, that one moved to one of
        the robot's longest waits after the violation (or the end); the best few of those
        exchanges, each alone or with the best shift near the violation after it, taken if
        together they lower the score (day-200-54: neither lowers it alone).  Tried once per
        stall of the violation (until the best's violation is lowered again): offered at each
        breakout round's first local optimum, it cost time on pools near their limit where it
        found nothing (bench/results/issue28-heldout/stall-viol/README.md)."""
        order, n, ends, hi = self.order, self.n, self.ends, self.hi
        found: Found = None
        limit = self.score
        if max(self.weight) > 1 or self.exchanged == self.lowered:
            return False
        self.exchanged = self.lowered  # once per stall of the violation: it costs where it finds nothing
        idle_of, dep, dependents = self.idle_of, self.dep, self.dependents
        every = (1 << 62, 1 << 62)
        count = 0
        for r in self._violations(1):
            k = order[r]
            if not (ends[r] > hi[k] or ends[r] - self.work[k] > self.by[k]):
                continue
            waits = sorted(range(r + 1, n), key=lambda q: idle_of[order[q - 1]] - idle_of[order[q]])[:_WAITS]
            start = max(0, r - 3 * ROOM)
            loose = sorted(range(start, r), key=lambda a: ends[a] - hi[order[a]])[:ROOM]
            stage = []
            for xp in range(max(start, r - WIDE), r):
                x = order[xp]
                if dep[x] is not None or dependents[x]:
                    continue
                for a in loose:
                    y = order[a]
                    if a >= xp or dep[y] is not None or dependents[y] or self.lo[x] > ends[a]:
                        continue
                    pair = None
                    for w in [*waits, n]:
                        cand = list(order)
                        cand[a] = x
                        del cand[xp]
                        cand.insert(w - 1, y)
                        last = min(n - 1, w)
                        count += 1
                        if count & 15 == 0:
                            yield  # where the search may pause (run)
                        score = self._try(cand, a, last, every)
                        if score is not None and (pair is None or score < pair[0]):
                            pair = (score, cand, a, last)  # the best wait for y, per exchange
                    if pair is not None:
                        stage.append(pair)
            stage.sort(key=lambda c: c[0])
            for score0, cand0, f0, l0 in stage[:_EXCHANGES]:
                if score0 < limit:
                    found, limit = (score0, cand0), score0
                where = {z: i for i, z in enumerate(cand0)}
                for b in range(max(0, r - WIDE), min(n, r + WIDE + 1)):
                    z = cand0[b]
                    # z to place q of the order without it: after its dependency, before its dependants
                    low, high = 0, n - 1
                    dz = dep[z]
                    if dz is not None:
                        i = where[dz]
                        low = (i if i < b else i - 1) + 1
                    for j in dependents[z]:
                        i = where[j]
                        high = min(high, i if i < b else i - 1)
                    rest = cand0[:b] + cand0[b + 1 :]
                    for q in range(max(low, b - WIDE), min(high, b + WIDE) + 1):
                        if q == b:
                            continue
                        c2 = rest[:q] + [z] + rest[q:]
                        count += 1
                        if count & 15 == 0:
                            yield  # where the search may pause (run)
                        score = self._try(c2, min(f0, b, q), max(l0, b, q), limit)
                        if score is not None:
                            found, limit = (score, c2), score
        return self._take(found)

    def _tight_run(self, r: int) -> range:
        """The places from where the robot last waited before place r (at most ``WIDE``
        back) to r: saving time anywhere in them ends r sooner, before them it is waited off."""
        order, idle_of = self.order, self.idle_of
        s = r
        while s > 0 and r - s < WIDE and idle_of[order[s]] == idle_of[order[s - 1]]:
            s -= 1
        return range(s, r + 1)

    def _step_insert(self) -> Steps:
        """At a local optimum of the moves near a violation: the best of
        :meth:`_insertions` at the first two violations that lowers the score."""
        insertions = ((cand, first, last) for r in self._violations(2) for cand, _, first, last in self._insertions(r))
        return (yield from self._best_of(insertions))

    def _insertions(self, r: int) -> Iterator[tuple[list[int], bool, int, int]]:
        """An ejection chain of two for the violation at place r: a subtask from anywhere in
        the order put before the place where the robot last waited before it, of those the
        ``_INSERTS`` that end that place's subtask soonest (:meth:`_next_end`), then of least
        detour there (the travel to it and its own time, then on to that place's subtask, less
        the travel it replaces); with the steps it depends on that come after the wait, one
        right after the other (:meth:`_with_steps_before`); alone or with one of the three
        subtasks before the wait or the ``_AFTER`` from it on moved up to ``WIDE`` places out
        of its way (then True), each with the first and last places where it differs from the
        order.  A subtask where
        the next one starts has the robot there when that one may set off, sparing it its
        travel; the one it displaces often fits a little earlier (a day pool of 200 stayed
        2 units late without it, from every start)."""
        order, n, p = self.order, self.n, self.p
        dist, sloc, eloc = p.dist, p.start_loc, p.end_loc
        q = self._tight_run(r)[0]
        nxt = order[q]
        here = eloc[order[q - 1]] if q else p.origin
        t = self.ends[q - 1] if q else p.origin_time
        direct = far(dist[here][sloc[nxt]])
        detours = []
        for x in range(n):
            if self.pos[x] in (q - 1, q) or self.lo[x] > self.ends[q] or self.hi[x] < t:
                continue
            block = self._with_steps_before(x, q)
            if block is None:
                continue
            there = far(dist[here][sloc[block[0]]]) + far(dist[eloc[x]][sloc[nxt]])
            for i, y in enumerate(block):
                there += self.work[y] + (far(dist[eloc[block[i - 1]]][sloc[y]]) if i else 0)
            detours.append((self._next_end(block, q), there - direct, x, block))
        detours.sort(key=lambda d: d[:3])
        for _, _, x, block in detours[:_INSERTS]:
            if len(block) > 1:
                # the steps it depends on that come after the wait go with it, one right after
                # the other: a small job done in the robot's wait (chains-200-29 waited for a
                # make and its delivery ending where the next tight window starts)
                inside = set(block)
                rest = [y for y in order if y not in inside]
                at = rest.index(nxt)
                one = rest[:at] + block + rest[at:]
                first, last = at, max(self.pos[y] for y in block)
            else:
                a = self.pos[x]
                lo, hi = self._span(order, a, a)
                at = q - 1 if a < q else q
                if not lo <= at <= hi:
                    continue
                one, first, last = self._moved(order, a, a, at)
            yield one, False, first, last
            where = {k: i for i, k in enumerate(one)}
            for y in order[max(0, q - 3) : q + _AFTER]:
                if y in block:
                    continue
                i = where[y]
                rest = one[:i] + one[i + 1 :]
                low, high = self._room_in(rest, where, i, y)
                for j in range(max(low, i - WIDE), min(high, i + WIDE) + 1):
                    if j != i:
                        yield rest[:j] + [y] + rest[j:], True, min(first, i, j), max(last, i, j)

    def _next_end(self, block: list[int], q: int) -> int:
        """When the subtask at place ``q`` would end with ``block`` done just before it
        (their windows' openings and the travel counted, not their ends): the insertions
        that end it soonest come first, the robot brought nearer it in its wait before
        all (the least detour alone kept choosing what leaves the robot where it was)."""
        order, p, gap = self.order, self.p, self.gap
        t = self.ends[q - 1] if q else p.origin_time - gap
        prev = order[q - 1] if q else None
        for k in (*block, order[q]):
            s = max(self.lo[k], t + gap)
            travel = p.travel_in(prev, k)
            t = max(s + far(travel) + self.work[k], self.floor[k])
            prev = k
        return t

    def _with_steps_before(self, x: int, q: int) -> list[int] | None:
        """``x`` and the steps it depends on that are not placed before place ``q`` (its chain
        back to a step placed before, first to last): what must move with it to just before
        ``q``; None when that is more than ``_BLOCK`` steps."""
        block = [x]
        d = self.dep[x]
        while d is not None and self.pos[d] >= q:
            if len(block) == _BLOCK or self.pos[d] == q:
                return None
            block.append(d)
            d = self.dep[d]
        block.reverse()
        return block

    def _room_in(self, rest: list[int], where: dict[int, int], i: int, y: int) -> tuple[int, int]:
        """Where ``y`` may go in ``rest`` (an order without it, where it stood at ``i``;
        ``where``: the places in the order with it): after its dependency, before its dependants."""
        lo, hi = 0, len(rest)
        d = self.dep[y]
        if d is not None:
            lo = where[d] + 1 if where[d] < i else where[d]
        for j in self.dependents[y]:
            hi = min(hi, where[j] if where[j] < i else where[j] - 1)
        return lo, hi

    def _step_reverse(self) -> Steps:
        """At a local optimum of every shift: a run of places before a violation (ending up
        to two past it) done the other way round, each of up to ``_REVERSE`` places that
        keeps its chains' order; the best that lowers the score is taken."""
        return (yield from self._best_of(self._reversals()))

    def _reversals(self) -> Iterator[tuple[list[int], int, int]]:
        """:meth:`_step_reverse`'s candidates, each run turned round at places ``a..b``."""
        order, n = self.order, self.n
        for r in self._violations(2):
            for a in range(max(0, r - 2 * _REVERSE), r + 1):
                for b in range(a + 2, min(n, a + _REVERSE, r + 3)):
                    cand = order[:a] + order[b : a - 1 if a else None : -1] + order[b + 1 :]
                    if self._precedes(cand, a, b):
                        yield cand, a, b

    def _step_reorder(self) -> Steps:
        """At a local optimum of every shift: the places up to a violation (and two past
        it) reordered exactly so that none of them breaks anything (:mod:`.reorder`); the
        best of those orders that lowers the score is taken."""
        found: Found = None
        limit = self.score
        for r in self._violations(2):
            for b in (r, r + 2):
                b = min(b, self.n - 1)
                a = max(0, b - _REORDER + 1)
                yield
                for cand, first, last in window_orders(self, a, b):
                    score = self._try(cand, first, last, limit)
                    if score is not None:
                        found, limit = (score, cand), score
        return self._take(found)

    def _weigh(self) -> None:
        """Breakout: each subtask violated at this local optimum weighs one more, and the
        order is scored again (the descent goes on from it, not from the best)."""
        for r, k in enumerate(self.order):
            if self.viol[r] and self.weight[k] < _HEAVIEST:
                self.weight[k] += 1
        self._adopt(self.order)

    def _shake(self, size: int) -> None:
        """The weights back to one and, from the best order, ``size`` short random shifts
        near its violations: far or long shifts make every later subtask late, and the
        descent would spend its time undoing them.  The cool-downs' rank
        turns too (when any is counted in full)."""
        self.shakes += 1
        self.weight = [1] * self.n
        if not self.slack or self.any_full:
            # the cool-downs' rank alternates, one stall in two: below the windows
            # the search mends a chain whose overshoot waiting would absorb without
            # breaking windows for it; beside them it brings a make step far from its
            # delivery nearer through places it makes late for a while
            self._turn_cool_rank()
            self._adopt(list(self.best[1]))
            self.best = (self.raw, list(self.order))
        self._adopt(list(self.best[1]))
        for _ in range(size):
            late = self._violations(TRIED) or [self.rng.randrange(self.n)]
            r = self.rng.choice(late)
            a = min(self.n - 1, max(0, r + self.rng.randint(-_NEAR, 1)))
            lo, hi = self._span(self.order, a, a)
            q = min(hi, max(lo, a + self.rng.randint(-_NEAR, _NEAR)))
            if hi < lo or q == a:
                continue
            cand, _, _ = self._moved(self.order, a, a, q)
            self._adopt(cand)


def far(t: int | None) -> int:
    return FAR if t is None else t
