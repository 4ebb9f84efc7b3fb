"""An exact search over orders, run beside the MIP.

A depth-first branch and bound that builds the chain from the robot's
origin one subtask at a time, pruning by:

- the forced orders and bounds of :mod:`.preprocess`;
- deadlines: every subtask left must still be able to start after the
  chain's current end;
- a lower bound: the cost so far plus, for what is left, the larger of the
  relaxations (each subtask alone after now; Smith's rule on the least
  durations; and, once given, the route bound of :mod:`.route_bound`, a
  table look-up that counts the travel between subtasks);
- cool-downs: a chain that holds a make whose drink can no longer arrive
  hot is dropped with its subtree.  The chain from the make to the drink
  is at least its tight length (each subtask's work, travel and the gap,
  without waits; what is placed, then the drink's least), and delaying the
  make delays that whole stretch as much, so when that length exceeds the
  cool-down no timing fixes it; nor when the make would have to end after
  its latest end;
- dominance: two chains over the same set of subtasks that end with the
  same one, neither with a drink still cooling (a cool-down whose second
  subtask is not placed yet), are compared by end time and cost; the
  worse one cannot lead anywhere the better cannot.  Without an open
  cool-down nothing placed later can move what is placed, so the future
  of such a chain depends only on (set, last, end time).

A chain that closes a cool-down that binds, and that passes the check
above, is re-timed exactly (``retime``, the same fixpoint as
:func:`.timing.earliest_times`): the make step may wait.

It either finishes, proving its best order optimal (or the pool
infeasible), or stops at its budget and hands its best order to the MIP as
a start.  Tests check it against the MIP and the oracle.
"""

from __future__ import annotations

import time
from bisect import bisect_left, bisect_right
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from operator import itemgetter
from typing import Any

from .preprocess import Facts, least_travel_in
from .problem import Problem
from .route_bound import INF, RouteBound, Tuner
from .timing import cost

HALF = INF // 2  # a route bound's figure from here on: none fits

# The forced-entry bound costs about as much as the rest of a node: it is
# asked only where a prune saves a large subtree, with this many subtasks left.
_ENTRIES_FROM = 8
# Drop a chain once a drink whose make it holds can no longer arrive hot
# (``cold`` in :func:`_prepared`).  On: the same optimum at a fraction of the
# nodes on pools with cool-downs (bench/README.md, "The exact search's speed");
# the tests and the A/B runs set it off to compare.
COLD_CHECK = True


@dataclass(frozen=True)
class SearchResult:
    complete: bool  # True: the search space was exhausted (best is optimal, or none exists)
    order: list[int] | None
    starts: list[int]
    ends: list[int]
    objective: int | None
    nodes: int
    bound: int | None = None  # a lower bound on every schedule: the root's (``root_only``), else the search's floor


Start = tuple[list[int], list[int], list[int]]  # a known schedule: order, starts, ends

# A dominance front: the (end, cost) pairs of the chains over one set that end
# in one room, none worse than another in both; as two lists, the ends rising
# and so the costs falling.
Front = tuple[list[int], list[int]]


def dominated(front: Front, t: int, c: int) -> bool:
    """Whether a chain of the front ends no later than ``t`` and costs no more than ``c``."""
    x = bisect_right(front[0], t)  # of the chains ending no later, the last costs least
    return x > 0 and front[1][x - 1] <= c


def remember(front: Front, t: int, c: int) -> None:
    """Add (t, c), which none of the front dominates; those it dominates
    (ending no earlier and costing no less) go."""
    ts, cs = front
    x = bisect_left(ts, t)  # from here on the chains end no earlier
    y = x
    while y < len(ts) and cs[y] >= c:
        y += 1
    ts[x:y] = [t]
    cs[x:y] = [c]


def search(
    p: Problem,
    f: Facts,
    budget_s: float,
    start: Start | None = None,
    use_entries: bool = False,
    root_only: bool = False,
    routes: RouteBound | None = None,
) -> SearchResult:
    """Search for ``budget_s`` at most; ``start`` (order, starts, ends) is a
    known schedule to beat: if nothing better exists, it is the optimum.
    ``routes``: the relaxation that counts the travel between subtasks, asked at every node."""
    return ExactSearch(p, f, use_entries, root_only, routes=routes).run(budget_s, start)


class ExactSearch:
    """The search, resumable: each :meth:`run` goes on from where the last one
    stopped, with the best schedule known by then.

    A round that stops at its budget keeps its place in the tree and
    everything it learned (the dominance fronts, its best order): the
    scheduler gives the search several rounds between other steps, and a
    search started afresh each round redid the rounds before, so a pool that
    needs 7 s of search was not proven in 10 s given in three rounds.  A
    schedule found meanwhile by another step is only a tighter bound: the
    pruning stays valid (it drops what cannot beat the best), so the
    resumed search still proves its best optimal when it ends.
    """

    run: Callable[[float, Start | None], SearchResult]  # (budget s, a schedule to beat) -> where it stands

    def __init__(
        self,
        p: Problem,
        f: Facts,
        use_entries: bool = False,
        root_only: bool = False,
        enough: int | None = None,
        routes: RouteBound | None = None,
        later: Later | None = None,
    ) -> None:
        """``enough``: a lower bound proven elsewhere (the root's, with the travel
        the order forces); a schedule that costs no more is optimal, and the
        search ends there, complete, instead of walking the rest of the tree.
        ``routes``: the relaxation that counts the travel between subtasks
        (:mod:`.route_bound`), asked at every node; its root bound is one more
        ``enough``.  ``later``: (seconds, make) -- once the search has run that
        long without settling the pool, ``make()`` gives it a :class:`.route_bound.Tuner`,
        whose tables it takes from then on, a step of the tuning between stretches of
        search as long: a pool proven at once never pays for them, one proven soon
        after pays for a few."""
        self.run = _prepared(p, f, use_entries, root_only, enough, routes, later)


# (seconds of search, a maker of the relaxation's tuning)
Later = tuple[float, Callable[[], Tuner]]


def _prepared(
    p: Problem,
    f: Facts,
    use_entries: bool,
    root_only: bool,
    enough: int | None = None,
    routes: RouteBound | None = None,
    later: Later | None = None,
) -> Callable[[float, Start | None], SearchResult]:
    """The search's tables and state, and the function that runs it for a budget from a start."""
    n = p.n
    g = p.gap
    deadline = [0.0]  # the current round's
    dur = [p.min_duration(j) for j in range(n)]
    dist, starts_at = p.dist, p.start_loc
    travel = [[row[starts_at[j]] for j in range(n)] for row in (dist[p.end_loc[i]] for i in range(n))]
    from_origin = [dist[p.origin][starts_at[j]] for j in range(n)]
    least_in = f.least_in if len(f.least_in) == n else [least_travel_in(p, j) for j in range(n)]
    need = [0] * n  # bitmask of what must already be placed before j
    for i in range(n):
        for j in f.before[i]:
            need[j] |= 1 << i
    cooled_by = [-1] * n  # j closes the cool-down of cooled_by[j]
    opens = [0] * n  # bitmask of dependents with a cool-down on i
    for j in range(n):
        dep = p.depends[j]
        if dep is not None and p.cooldown[j] is not None:
            cooled_by[j] = dep
            opens[dep] |= 1 << j
    smith = sorted(range(n), key=lambda j: (dur[j] + least_in[j] + g) / p.priority[j])
    full = (1 << n) - 1
    best: list[Any] = [None, None, [], []]  # cost, order, starts, ends
    # (end location, set) -> the front of (end, cost) pairs none of which is
    # worse in both: the ends rising, the costs falling (two lists)
    seen: dict[int, Front] = {}
    nodes = 0
    # how often the clock is read: a node costs O(n^2) (every child's bound), so
    # on a large pool 256 nodes overran a limit by half a second
    every = 255 if n <= 20 else 15 if n <= 60 else 0

    op = p.operation
    inner = [p.inner(j) or 0 for j in range(n)]
    base = [g + dur[j] + least_in[j] for j in range(n)]  # the least a subtask adds to the chain
    ee, le, ls, prio = f.ee, f.le, f.ls, p.priority
    soft, end_cost = bool(p.late_cost), p.end_cost  # soft windows: lateness costs too

    # Travel that the order forces: a room where some subtask left starts, and
    # that no subtask left reaches by its own travel (an escort ending there),
    # must be entered from another room by the first subtask done there.
    sloc, eloc = p.start_loc, p.end_loc
    entered_inside = [sloc[j] != eloc[j] for j in range(n)]
    nearest_from = [  # only the forced entries ask (use_entries): L^2 log L to sort
        sorted((d, a) for a, d in ((a, p.dist[a][b]) for a in range(len(p.locations))) if d is not None and a != b)
        for b in range(len(p.locations))
    ] if use_entries and not root_only else []  # the root asks once: a plain minimum is enough there

    def entry_cost(mask: int, last: int | None) -> int | None:
        """The least the forced entries add to the "alone" bound, or None when
        some room can no longer be entered in time."""
        here = p.origin if last is None else eloc[last]
        sources = {here}
        reached = set()
        for j in range(n):
            if not mask >> j & 1:
                sources.add(eloc[j])
                if entered_inside[j]:
                    reached.add(eloc[j])
        extra: dict[int, int | None] = {}  # room -> the least its first subtask adds (None: none fits)
        t = ends_at[0]
        for j in range(n):
            if mask >> j & 1:
                continue
            room = sloc[j]
            if room == here or room in reached or extra.get(room, 1) == 0:
                continue
            if nearest_from:
                tau = next((d for d, a in nearest_from[room] if a in sources), None)
            else:
                near = [d for a in sources if a != room and (d := p.dist[a][room]) is not None]
                tau = min(near) if near else None
            if tau is None or tau <= least_in[j]:
                extra[room] = 0  # j may enter it at no more than its bound counts already
                continue
            e0 = t + base[j] if t + base[j] > ee[j] else ee[j]
            e1 = max(e0, t + g + dur[j] + tau, f.es[j] + dur[j] + tau)
            if e1 > le[j]:
                extra.setdefault(room, None)
                continue
            add = end_cost(j, e1) - end_cost(j, e0)
            old = extra.get(room)
            extra[room] = add if old is None else min(old, add)
        total = 0
        for v in extra.values():
            if v is None:
                return None
            total += v
        return total

    ends_at = [0]

    # each subtask's figures for lower_rest's walk: (subtask, base, least end,
    # the latest chain end at which it still fits (min(le - base, ls - gap);
    # below any when its window is empty), priority)
    fits_to = [min(le[j] - base[j], ls[j] - g) if ee[j] <= le[j] else -INF for j in range(n)]
    figures = [(j, base[j], ee[j], fits_to[j], prio[j]) for j in range(n)]
    work = [op[j] + inner[j] for j in range(n)]  # a subtask's own time, but the travel there
    no_limit = INF * INF

    def lower_rest(left: list[tuple[int, int, int, int, int]], skip: int, t: int, limit: int = no_limit) -> int | None:
        """A lower bound on the cost of what is left (``left``: its :data:`figures`
        in Smith's order, but ``skip``) after a chain ending at t, or None when
        something left can no longer fit its window: the larger of "each alone
        after t" and Smith's chain from t.  Stops early, with a partial bound of
        at least ``limit``, once that is reached: the caller prunes either way."""
        alone = chained = 0
        clock = t
        if soft:  # lateness costs: the end cost is not linear in the end
            for j, b, e0, fit, pj in left:
                if j == skip:
                    continue
                if t > fit:
                    return None
                e = t + b
                alone += end_cost(j, e if e > e0 else e0)
                clock += b
                chained += pj * clock
                if alone >= limit or chained >= limit:
                    break
            return alone if alone > chained else chained
        for j, b, e0, fit, pj in left:
            if j == skip:
                continue
            if t > fit:
                return None
            e = t + b
            if e < e0:
                e = e0
            alone += pj * e
            clock += b
            chained += pj * clock
            if alone >= limit or chained >= limit:
                break
        return alone if alone > chained else chained

    def alone_of(mask: int, t: int) -> int:
        total = 0
        for j in range(n):
            if not mask >> j & 1:
                b = base[j]
                total += end_cost(j, t + b if t + b > ee[j] else ee[j])
        return total

    def with_entries(mask: int, t: int, last: int | None, alone_at_least: int) -> int | None:
        """The bound with the forced entries added (costlier: asked only when
        the plain bound does not prune)."""
        ends_at[0] = t
        more = entry_cost(mask, last)
        return None if more is None else alone_at_least + more

    es, cool = f.es, p.cooldown
    # the latest arrival at each start location (a latest service start), or None
    by = list(p.serve_by) if p.serve_by else [None] * n

    def retime(
        order: list[int], starts: list[int], ends: list[int], a: int, need: int
    ) -> tuple[list[int], list[int]] | None:
        """Raise the end at position ``a`` to ``need`` and carry it forward,
        raising further makes as their cool-downs require: from times that are
        least but for the broken cool-down, this climbs to the least times."""
        m = len(order)
        pairs = [  # (position of the make, position of the drink, cool-down)
            (posn[cooled_by[k]], r, cool[k])
            for r, k in enumerate(order)
            if cooled_by[k] >= 0
        ]
        raised = {a: need}
        first = a
        for _ in range(2 * m + 2):
            prev_end = ends[first - 1] if first else 0
            for r in range(first, m):
                k = order[r]
                if r == 0:
                    s, tr = es[k], from_origin[k]
                else:
                    s, tr = (es[k] if es[k] > prev_end + g else prev_end + g), travel[order[r - 1]][k]
                e = s + op[k] + tr + inner[k]  # type: ignore[operator]
                if e < ee[k]:
                    e = ee[k]
                up = raised.get(r)
                if up is not None and e < up:
                    e = up
                if e > le[k] or s > ls[k]:
                    return None
                b = by[k]
                if b is not None and s + tr > b:  # type: ignore[operator]
                    return None
                starts[r], ends[r] = s, e
                prev_end = e
            first = m
            for ai, r, c in pairs:
                if ends[r] - ends[ai] > c:  # type: ignore[operator]
                    raised[ai] = ends[r] - c  # type: ignore[operator]
                    if ai < first:
                        first = ai
            if first == m:
                return starts, ends
        return None

    posn = [-1] * n  # where each placed subtask stands in the chain being built
    settled = [False]  # the best costs no more than ``enough``: it is optimal, the walk ends
    floor = [enough]  # ``enough``, raised by the relaxation's root bound once it is there
    held: list[RouteBound | None] = [None]  # the relaxation, once there
    version = [0]  # how often it changed: a node's penalties left are summed afresh when it did
    spent = [0.0, 0.0]  # seconds searched in the rounds before this one; this round's start

    def attach(rb: RouteBound | None) -> None:
        if rb is None or rb.root is None:
            return
        held[0] = rb
        version[0] += 1
        if rb.root < INF and (floor[0] is None or rb.root > floor[0]):
            floor[0] = rb.root
            settled[0] = best[0] is not None and best[0] <= rb.root

    attach(routes)
    pending = [later]
    tuning: list[Tuner | None] = [None]
    next_step = [0.0]  # when the tuning's next step is due

    def tune(now: float) -> None:
        """The relaxation's first table once its time has come, then a step of its tuning when one is due."""
        if pending[0] is not None and spent[0] + now - spent[1] >= pending[0][0]:
            tuner = pending[0][1]()
            pending[0] = None
            tuning[0] = tuner
            attach(tuner.first())
        elif tuning[0] is not None and now >= next_step[0]:
            tuner = tuning[0]
            attach(tuner.step(best[0]))
            if tuner.done:
                tuning[0] = None
        else:
            return
        # as long again of search before the next step: the tuning takes half the time at most
        next_step[0] = time.perf_counter() + (tuning[0].took if tuning[0] is not None else 0.0)

    check_cold = COLD_CHECK

    def cold(still: int, tight: list[int], at: int, e: int, j: int) -> bool:
        """Whether a drink whose make is placed (``still``: their bits) can no
        longer arrive hot once ``j`` ends the chain at ``e``, the chain's tight
        length (its durations, travel and gaps, without waits) then ``at``:
        every completion puts at least the drink's own least length after it,
        the chain from the make on cannot shrink, and the make may be delayed
        to its latest end but no further."""
        while still:
            low = still & -still
            still ^= low
            k = low.bit_length() - 1
            i, c, b = cooled_by[k], cool[k], base[k]
            if e + b - c > le[i] or (at - tight[posn[i]] if i != j else 0) + b > c:  # type: ignore[operator]
                return True
        return False

    def visit(
        order: list[int],
        starts: list[int],
        ends: list[int],
        tight: list[int],
        free: list[int],
        left: list[tuple[int, int, int, int, int]],
        mask: int,
        so_far: int,
        open_mask: int,
        lam_left: int,
        ver: int,
    ) -> Iterator[None]:
        """The subtree below a chain; it yields (pauses) when the round's time is up.
        ``free``: what is not placed, by index (the children's order among equal
        bounds); ``left``: the same, as :data:`figures` in Smith's order."""
        nonlocal nodes
        nodes += 1
        if nodes & every == 0:
            now = time.perf_counter()
            if pending[0] is not None or tuning[0] is not None:
                tune(now)
            if now > deadline[0]:
                yield  # resumed by the next round, right here
        if settled[0]:
            return
        if mask == full:
            if best[0] is None or so_far < best[0]:
                best[:] = [so_far, order[:], starts[:], ends[:]]
                settled[0] = floor[0] is not None and so_far <= floor[0]
            return
        rb = held[0]
        ask = rb.rest if rb is not None else None
        lam = rb.lam if rb is not None else zeros
        if ver != version[0]:  # the relaxation came (or changed) since the parent summed its penalties
            lam_left, ver = sum(lam[i] for i in range(n) if not mask >> i & 1), version[0]
        last = order[-1] if order else None
        t = ends[-1] if order else p.origin_time - g
        at = tight[-1] if order else 0
        # the route bound's row for the children's visits left, looked up here when no neighbours are remembered
        row = rb.V[n - len(order) - 1] if rb is not None and rb.M == 1 and ask is not None else None
        if row is not None:
            assert rb is not None
            rb_ee, rb_width, rb_off = rb.ee, rb.width, rb.off
        upper = no_limit if best[0] is None else best[0]  # no leaf is reached while the children are made
        notyet = full ^ mask
        tg = t + g
        trow = from_origin if last is None else travel[last]
        children = []
        for j in free:
            if need[j] & notyet:
                continue
            tr = trow[j]
            if tr is None:
                continue
            s = es[j] if es[j] > tg else tg
            b = by[j]
            if b is not None and s + tr > b:
                continue  # it would arrive after its latest service start
            w = work[j] + tr
            e = s + w
            if e < ee[j]:  # a ready time, or a later dependent's cool-down, demands a later end
                e = ee[j]
            if e > le[j]:
                continue
            new_tight = at + g + w
            new_open = (open_mask | opens[j]) & ~(1 << j)
            if new_open and check_cold and cold(new_open, tight, new_tight, e, j):
                continue  # a drink still to come can no longer arrive hot
            i = cooled_by[j]
            if i >= 0 and e - ends[posn[i]] > cool[j]:  # type: ignore[operator]
                # the drink would be cold: re-time the chain, delaying the make,
                # unless the make cannot end that late at all, or the chain from
                # the make to the drink takes longer than the cool-down however
                # it is timed (a later make delays the drink as much)
                if e - cool[j] > le[i] or (check_cold and new_tight - tight[posn[i]] > cool[j]):  # type: ignore[operator]
                    continue
                new_order = [*order, j]
                timed = retime(new_order, [*starts, s], [*ends, e], posn[i], e - cool[j])  # type: ignore[operator]
                if timed is None:
                    continue
                new_starts, new_ends = timed
                c = cost(p, new_order, new_ends)
                te = new_ends[-1]
            else:
                new_order = None  # the lists are made only for the children that survive
                c = so_far + (prio[j] * e if not soft else end_cost(j, e))
                te = e
            new_mask = mask | 1 << j
            routed = 0
            lam_rest = lam_left - lam[j]
            if row is not None:  # a table look-up, first: it prunes most children
                u = te - rb_ee[j]
                if 0 <= u < rb_width[j]:
                    v = row[rb_off[j] + u]
                    if v >= HALF or c + v + lam_rest >= upper:
                        continue
                    routed = v + lam_rest
                else:
                    routed = -INF  # no chain ends it there: no bound from here (and none needed)
            elif ask is not None:
                r = ask(n - len(order) - 1, j, te, lam_rest, new_mask)
                if r is None or c + r >= upper:
                    continue
                routed = r
            key = -1
            if not new_open:
                # dominance after the route bound (a look-up that prunes most), before the
                # walk of what is left.  The future depends on where the robot is, not on
                # what it did last: the key is (end room, set)
                key = eloc[j] << n | new_mask
                front = seen.get(key)
                if front is not None and dominated(front, te, c):
                    continue
            rest = lower_rest(left, j, te, upper - c)
            if rest is None:
                continue
            if rest < routed:
                rest = routed
            if c + rest >= upper:
                continue
            if use_entries and upper < no_limit and n - len(order) - 1 >= _ENTRIES_FROM:
                plain = alone_of(new_mask, te)
                more = with_entries(new_mask, te, j, plain)
                if more is None or c + more >= upper:
                    continue
                rest = max(rest, more)
            if key >= 0:
                if (front := seen.get(key)) is None:
                    seen[key] = ([te], [c])
                else:
                    remember(front, te, c)
            if new_order is None:
                new_order, new_starts, new_ends = [*order, j], [*starts, s], [*ends, e]
            children.append((c + rest, new_order, new_starts, new_ends, [*tight, new_tight], new_mask, c, new_open,
                             lam_rest))  # fmt: skip
        children.sort(key=itemgetter(0))
        for bound, o, st, en, ti, mk, c, still_open, still_lam in children:
            if best[0] is not None and bound >= best[0]:
                break
            j = o[-1]
            posn[j] = len(o) - 1
            still_free = free.copy()
            still_free.remove(j)
            still_left = left.copy()
            still_left.remove(figures[j])
            yield from visit(o, st, en, ti, still_free, still_left, mk, c, still_open, still_lam, ver)
            posn[o[-1]] = -1

    if root_only:

        def root(budget_s: float, start: Start | None) -> SearchResult:
            t_root = p.origin_time - g
            rest = lower_rest([figures[j] for j in smith], -1, t_root)
            if rest is not None:
                more = with_entries(0, t_root, None, alone_of(0, t_root))
                rest = None if more is None else max(rest, more)
            return SearchResult(False, None, [], [], None, 0, bound=rest)

        return root
    zeros = [0] * n
    tree = visit([], [], [], [], list(range(n)), [figures[j] for j in smith], 0, 0, 0, 0, -1)
    done = [False]

    def run(budget_s: float, start: Start | None = None) -> SearchResult:
        spent[1] = time.perf_counter()
        deadline[0] = spent[1] + budget_s
        if start is not None:
            c = cost(p, start[0], start[2])
            if best[0] is None or c < best[0]:  # a tighter bound from elsewhere: more is pruned from here on
                best[:] = [c, list(start[0]), list(start[1]), list(start[2])]
                settled[0] = floor[0] is not None and c <= floor[0]
        if not done[0] and not settled[0]:
            try:
                next(tree)
            except StopIteration:
                done[0] = True
        spent[0] += time.perf_counter() - spent[1]
        done[0] = done[0] or settled[0]
        cost_, order, starts, ends = best
        found = order is not None
        return SearchResult(
            complete=done[0],
            order=list(order) if found else None,
            starts=list(starts),
            ends=list(ends),
            objective=cost_ if found else None,
            nodes=nodes,
            bound=floor[0],
        )

    return run
