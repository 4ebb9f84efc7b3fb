"""The feasibility search (components/scheduler/feasible.py): an order that breaks windows mended, window
violation first and the objective second; what it returns is a schedule the independent validator accepts."""

from __future__ import annotations

import random
import time

import pytest

from opportune.components.scheduler import heuristic
from opportune.components.scheduler.detours import WINDOW
from opportune.components.scheduler.feasible import Mender
from opportune.components.scheduler.problem import build_problem
from opportune.components.scheduler.timing import earliest_times
from opportune.components.verify.oracle import oracle
from opportune.components.verify.validator import validate
from opportune.schemas.map import Edge, Location, Map
from opportune.schemas.solve import SolveOptions
from opportune.schemas.state import RobotState
from opportune.schemas.task import Subtask
from tests.unit.scheduler.orders import entries_of, problem_of


@pytest.mark.parametrize("seed", range(6))
def test_a_shuffled_order_of_a_wide_pool_is_mended(seed):
    pool, p = problem_of(30, seed, "wide")
    rng = random.Random(seed)
    shuffled = heuristic._with_dependencies_first(p, rng.sample(range(p.n), p.n))
    mender = Mender(p, [shuffled])
    assert mender.score[0] > 0, "a shuffled order of a wide pool of 30 breaks windows"
    mended = mender.run(time.perf_counter() + 30)
    assert mended is not None and sorted(mended) == list(range(p.n))
    assert validate(pool.subtasks, pool.map, pool.state, pool.now_s, entries_of(p, mended)) == []


@pytest.mark.parametrize(("size", "seed"), [(100, 0), (200, 0)])
def test_a_dense_office_pool_that_no_construction_fits_is_mended(size, seed):
    # the generator plants a schedule, so one exists; none of the constructions finds it
    pool, p = problem_of(size, seed, "office")
    assert heuristic.initial_order(p, 1.0, mend=False) is None
    mended = Mender(p, heuristic.closest_orders(p)).run(time.perf_counter() + 60)
    assert mended is not None
    assert validate(pool.subtasks, pool.map, pool.state, pool.now_s, entries_of(p, mended)) == []


@pytest.mark.parametrize("seed", range(4))
def test_it_finds_a_schedule_wherever_the_oracle_does(seed):
    _, p = problem_of(7, seed, "office")
    exact = oracle(p)
    worst = list(reversed(heuristic._with_dependencies_first(p, list(range(p.n)))))
    mended = Mender(p, [heuristic._with_dependencies_first(p, worst)], seed=seed).run(
        time.perf_counter() + 20
    )
    assert (mended is not None) == (exact.cost is not None)
    if mended is not None:
        assert earliest_times(p, mended) is not None


def test_it_resumes_where_it_stopped():
    _, p = problem_of(30, 1, "wide")
    shuffled = heuristic._with_dependencies_first(p, random.Random(1).sample(range(p.n), p.n))
    mender = Mender(p, [shuffled])
    before = mender.score
    assert mender.run(time.perf_counter() - 1) is None  # no time: nothing done, nothing lost
    assert mender.score == before
    assert mender.run(time.perf_counter() + 30) is not None


def test_the_scheduler_returns_a_schedule_for_a_pool_no_construction_fits():
    from opportune.schemas.solve import Scheduled, SolveOptions
    from tests.conftest import solve_valid
    from tests.unit.scheduler.orders import GEN

    pool = GEN.pool(100, 0, "office")  # planted: a schedule exists; no construction finds one
    reply = solve_valid(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions(time_limit_s=3))
    assert isinstance(reply, Scheduled) and reply.first_schedule_s is not None


def _route_problem(kind: str, size: int, seed: int):
    from opportune.components.bench.routes import RouteGenerator
    from opportune.components.scheduler.problem import build_problem
    from opportune.schemas.solve import SolveOptions

    pool = RouteGenerator().pool(size, seed, kind)  # type: ignore[arg-type]
    return pool, build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions())


@pytest.mark.parametrize(("kind", "seed"), [("chains", 0), ("chains", 1), ("day", 0)])
def test_a_move_scored_from_its_changed_places_scores_as_the_whole_order_timed_again(kind, seed):
    """The incremental score (timed from the first changed place, the rest taken from the
    current order, cool-downs counted less the waiting since their make step) is the score of
    the order timed in full, for random shifts of one subtask or two on pools with cool-downs."""
    _, p = _route_problem(kind, 60, seed)
    mender = Mender(p, heuristic.closest_orders(p))
    rng = random.Random(seed)
    far = (1 << 120, 1 << 120)  # above any score
    checked = 0
    for _ in range(400):
        a = rng.randrange(p.n)
        b = min(p.n - 1, a + rng.randint(0, 1))
        lo, hi = mender._span(mender.order, a, b)
        if hi < lo:
            continue
        q = rng.randint(lo, hi)
        cand, first, last = mender._moved(mender.order, a, b, q)
        if cand == mender.order:
            continue
        scored = mender._try(cand, first, last, far)
        current = list(mender.order)
        mender._adopt(cand)
        assert scored == mender.score, (a, b, q)
        checked += 1
        if rng.random() < 0.5:
            mender._adopt(current)  # go on from either
    assert checked > 200


def test_a_chain_put_together_keeps_its_order_and_is_scored_as_timed_again():
    """The move for a cool-down overshot: the drink's chain, one step right after the other, at
    each place near it; every dependency kept, each scored as the whole order timed again."""
    _, p = _route_problem("chains", 60, 2)
    mender = Mender(p, heuristic.closest_orders(p))
    far = (1 << 120, 1 << 120)  # above any score
    cooled = [k for k in range(p.n) if p.cooldown[k] is not None]
    assert cooled
    tried = 0
    for k in cooled:
        for cand, first, last in mender._compacted(k):
            assert sorted(cand) == list(range(p.n))
            where = {x: r for r, x in enumerate(cand)}
            assert all(p.depends[x] is None or where[p.depends[x]] < where[x] for x in cand)
            assert cand[:first] == mender.order[:first] and cand[last + 1 :] == mender.order[last + 1 :]
            scored = mender._try(cand, first, last, far)
            current = list(mender.order)
            mender._adopt(cand)
            assert scored == mender.score
            mender._adopt(current)
            tried += 1
    assert tried > 20


@pytest.mark.parametrize(("kind", "seed"), [("chains", 1), ("day", 0)])
def test_the_second_generators_pools_of_200_are_mended(kind, seed):
    from opportune.components.scheduler.preprocess import derive

    pool, p = _route_problem(kind, 200, seed)  # the starts the scheduler gives it
    mended = Mender(p, heuristic.closest_orders(p, derive(p))).run(time.perf_counter() + 60)
    assert mended is not None
    assert validate(pool.subtasks, pool.map, pool.state, pool.now_s, entries_of(p, mended)) == []


def _finished(step):
    """What a step of the search (a generator that pauses where it may) returns, run to its end."""
    try:
        while True:
            next(step)
    except StopIteration as done:
        return done.value


def _within(order, cand, first, last):
    """Whether ``cand`` differs from ``order`` only at places ``first..last`` (what _try is told)."""
    return sorted(cand) == sorted(order) and cand[:first] == order[:first] and cand[last + 1 :] == order[last + 1 :]


def _known_order(pool, p):
    index = {s.id: k for k, s in enumerate(p.subtasks)}
    return [index[e.subtask_id] for e in sorted(pool.known, key=lambda e: e.start_s)]


@pytest.mark.parametrize(
    ("kind", "size", "seed"), [("day", 200, 3), ("chains", 200, 4), ("chains", 100, 5), ("chains", 200, 29)]
)
def test_the_local_optima_the_search_stalled_in_are_left(kind, size, seed):
    """Each stayed without a schedule at 10 s before (bench/README.md, issue 28): a single
    window 2 units late among tight neighbours; cool-downs the moves did not mend; and
    chains-200-29 (none in 30 s), whose tight run needed a make and its delivery done in the
    robot's wait before it (test_an_ejection_chain_does_a_small_job_in_the_robots_wait)."""
    from opportune.components.scheduler.preprocess import derive

    pool, p = _route_problem(kind, size, seed)
    mended = Mender(p, heuristic.closest_orders(p, derive(p))).run(time.perf_counter() + 60)
    assert mended is not None
    assert validate(pool.subtasks, pool.map, pool.state, pool.now_s, entries_of(p, mended)) == []


def test_an_ejection_chain_leaves_what_one_insertion_cannot():
    """day-200-3's trap, planted: the loose subtask at the next one's start location moved away,
    and the one that must go before the run of tight windows put after it.  No shift or swap
    near the late subtask and no single insertion lowers the score; an insertion with the
    displaced subtask moved out of its way does, and the search goes on to a schedule."""
    pool, p = _route_problem("day", 200, 3)
    ids = {s.id: k for k, s in enumerate(p.subtasks)}
    before, loose, after = ids["j98s0"], ids["j111s0"], ids["j127s0"]
    order = [k for k in _known_order(pool, p) if k not in (before, loose)]
    order.insert(order.index(after) + 1, before)
    order.insert(150, loose)
    mender = Mender(p, [order])
    assert mender.score[0] > 0 and mender._violations(2) == [112]
    single: list[tuple[int, int] | None] = []
    chained: list[tuple[int, int] | None] = []
    for cand, chain, first, last in mender._insertions(112):
        assert _within(mender.order, cand, first, last)
        (chained if chain else single).append(mender._try(cand, first, last, mender.score))
    assert single and all(s is None for s in single), "one insertion alone does not mend it"
    assert any(s is not None for s in chained), "an insertion with the displaced subtask moved does"
    assert _finished(mender._step_insert())
    mended = mender.run(time.perf_counter() + 60)
    assert mended is not None
    assert validate(pool.subtasks, pool.map, pool.state, pool.now_s, entries_of(p, mended)) == []


def test_the_forward_slack_counts_a_cool_down_the_waiting_alone_would_not_mend():
    """A drink's make step three places early: the robot waits long enough between it and the
    delivery, but delaying the make step by that much makes a subtask in between end past its
    window.  The waiting alone scores the order as a schedule; with the room of the places in
    between (the forward time slack) it is scored as what it is, and the blamed delivery is that
    drink's; the search mends it."""
    pool, p = _route_problem("chains", 20, 2)
    known = _known_order(pool, p)
    order = known[:5] + known[6:]
    order.insert(2, known[5])
    assert earliest_times(p, order) is None
    mender = Mender(p, [order])
    assert mender.score[0] > 0
    t, prev, idle, waited_only = p.origin_time - p.gap, -1, 0, 0
    end_of, idle_of = [0] * p.n, [0] * p.n
    for k in order:  # timed without the order: the waiting alone
        e, v, idle = mender.timed(k, prev, t, end_of, idle, idle_of)
        end_of[k], idle_of[k], t, prev = e, idle, e, k
        waited_only += v
    assert waited_only == 0
    drink = [j for j in range(p.n) if p.depends[j] == known[5] and p.cooldown[j] is not None]
    assert mender._blamed(order) == drink and mender._blamed(known) == []
    mended = mender.run(time.perf_counter() + 30)
    assert mended is not None
    assert validate(pool.subtasks, pool.map, pool.state, pool.now_s, entries_of(p, mended)) == []


def test_breakout_weighs_the_violated_subtasks_and_the_best_is_judged_unweighted():
    _, p = _route_problem("day", 60, 1)
    shuffled = heuristic._with_dependencies_first(p, random.Random(3).sample(range(p.n), p.n))
    mender = Mender(p, [shuffled])
    late = {k for r, k in enumerate(mender.order) if mender.viol[r]}
    assert late
    raw = mender.raw
    mender._weigh()
    assert all(mender.weight[k] == (2 if k in late else 1) for k in range(p.n))
    assert mender.raw == raw, "the weights change what the moves descend, not the violation"
    assert mender.score[0] > raw[0]
    mender._shake(1)
    assert mender.weight == [1] * p.n


@pytest.mark.parametrize("seed", range(3))
def test_a_window_reordered_exactly_breaks_nothing_in_it(seed):
    """reorder.window_orders on a planted route with eight places shuffled: the planted order
    of those places breaks nothing, so some order is found; each keeps every dependency, the
    places outside the window, and breaks nothing inside it."""
    from opportune.components.scheduler.reorder import window_orders

    pool, p = _route_problem("day", 30, seed)
    known = _known_order(pool, p)
    a, b = 10, 17
    rng = random.Random(seed)
    window, shuffled = known[a : b + 1], []
    while window:  # a random order of the window that keeps its dependencies
        ready = [k for k in window if p.depends[k] not in window]
        shuffled.append(rng.choice(ready))
        window.remove(shuffled[-1])
    order = known[:a] + shuffled + known[b + 1 :]
    found = window_orders(Mender(p, [order]), a, b)
    assert found or shuffled == known[a : b + 1]
    for cand, first, last in found:
        assert (first, last) == (a, b) and cand[:a] == order[:a] and cand[b + 1 :] == order[b + 1 :]
        assert sorted(cand) == list(range(p.n))
        where = {k: r for r, k in enumerate(cand)}
        assert all(p.depends[k] is None or where[p.depends[k]] < where[k] for k in cand)
        check = Mender(p, [cand])
        assert all(check.viol[r] == 0 for r in range(a, b + 1))


@pytest.mark.parametrize(("kind", "seed"), [("chains", 0), ("chains", 3), ("day", 0), ("day", 2)])
def test_a_move_given_up_early_could_not_have_beaten_its_limit(kind, seed):
    """The shortcuts of a candidate's timing (given up once its violation so far passes the
    limit, or where it runs later than the current order past its changed places; the places
    that follow as in the current order and end as there taken from it, in shifts and swaps)
    never change its score nor give up one that beats the limit: against limits just above, at
    and below the order's own score timed in full, _try answers exactly when that score is below
    the limit, and with it."""
    _, p = _route_problem(kind, 80, seed)
    mender = Mender(p, heuristic.closest_orders(p))
    rng = random.Random(seed)
    checked = pruned = 0
    for _ in range(300):
        if rng.random() < 0.3:  # from a weighted order too, and from one mended a little
            mender._weigh()
        a = rng.randrange(p.n)
        b = min(p.n - 1, a + rng.randint(0, 1))
        if rng.random() < 0.3:  # a swap: its middle follows as in the current order
            b = min(p.n - 1, a + rng.randint(2, 12))
            cand = list(mender.order)
            cand[a], cand[b] = cand[b], cand[a]
            if a == b or not mender._precedes(cand, a, b):
                continue
            first, last = a, b
        else:
            lo, hi = mender._span(mender.order, a, b)
            if hi < lo:
                continue
            q = rng.randint(lo, hi)
            cand, first, last = mender._moved(mender.order, a, b, q)
        if cand == mender.order:
            continue
        current = list(mender.order)
        mender._adopt(cand)
        full = mender.score
        mender._adopt(current)
        near = [mender.score, full, (full[0], full[1] + 1), (full[0] + 1, 0), (max(0, full[0] - 1), full[1])]
        for limit in near:
            got = mender._try(cand, first, last, limit)
            assert got == (full if full < limit else None), (a, b, q, limit)
            pruned += got is None
            checked += 1
        if rng.random() < 0.5:
            mender._adopt(cand)
    assert checked > 500 and pruned > 100


@pytest.mark.parametrize(("kind", "seed"), [("chains", 0), ("day", 1)])
def test_a_candidate_offered_again_at_the_same_order_is_answered_without_timing_it_again(kind, seed):
    """The moves offer one order many times at one current order (a shift near a violation is one
    of the wide shifts too); _try times it once and answers again from its score, or from a limit
    it did not beat, as timing it again would; a higher limit than that is timed again, and once
    another order is adopted (or the weights change) nothing kept is used."""
    _, p = _route_problem(kind, 80, seed)
    mender = Mender(p, heuristic.closest_orders(p))
    timed: list[tuple[int, int]] = []
    real = mender._timed_from

    def counted(cand, first, last, limit):
        timed.append(limit)
        return real(cand, first, last, limit)

    mender._timed_from = counted  # type: ignore[method-assign]
    rng = random.Random(seed)
    far = (1 << 120, 1 << 120)  # above any score
    checked = 0
    for _ in range(150):
        if rng.random() < 0.2:
            mender._weigh()  # other weights: what was kept no longer holds
        a = rng.randrange(p.n)
        lo, hi = mender._span(mender.order, a, a)
        if hi < lo:
            continue
        cand, first, last = mender._moved(mender.order, a, a, rng.randint(lo, hi))
        if cand == mender.order:
            continue
        current = list(mender.order)
        mender._adopt(cand)
        full = mender.score  # timed in full
        mender._adopt(current)
        below = (max(0, full[0] - 1), full[1])
        timed.clear()
        assert mender._try(cand, first, last, below) is None
        assert mender._try(cand, first, last, (below[0], below[1] - 1)) is None  # kept: no higher
        assert len(timed) == 1
        got = mender._try(cand, first, last, far)  # a higher limit: timed again, its score kept
        assert got == full and len(timed) == 2
        # offered again with other first and last places around the same change: the same answers
        for limit in (far, full, (full[0], full[1] + 1), mender.score, below):
            assert mender._try(cand, max(0, first - 1), last, limit) == (full if full < limit else None)
        assert len(timed) == 2
        mender._weigh()  # adopted again: the candidate is timed again, with the new weights
        reweighed = mender._try(cand, first, last, far)
        assert len(timed) == 3
        current = list(mender.order)
        mender._adopt(cand)
        assert reweighed == mender.score
        mender._adopt(current)
        checked += 1
    assert checked > 50


@pytest.mark.parametrize(("kind", "size", "seed"), [("day", 100, 0), ("chains", 100, 1), ("wide", 30, 2)])
def test_the_search_in_slices_goes_the_way_it_goes_in_one_run(kind, size, seed):
    """The scheduler gives the search slices in turn with the exact search; a step stopped at a
    slice's end takes nothing of what it had tried and tries it all again when resumed, so the
    order found is the one a single run finds (a slice's end chose moves before)."""
    if kind == "wide":
        pool, p = problem_of(size, seed, "wide")
        starts = [heuristic._with_dependencies_first(p, random.Random(seed).sample(range(p.n), p.n))]
    else:
        from opportune.components.scheduler.preprocess import derive

        pool, p = _route_problem(kind, size, seed)
        starts = heuristic.closest_orders(p, derive(p))
    whole = Mender(p, starts).run(time.perf_counter() + 60)
    assert whole is not None
    sliced, slices = Mender(p, starts), 0
    found = None
    while found is None and slices < 100_000:
        found = sliced.run(time.perf_counter() + 0.0005)
        slices += 1
    assert slices > 3, "the slices were short enough to stop steps"
    assert found == whole
    assert validate(pool.subtasks, pool.map, pool.state, pool.now_s, entries_of(p, found)) == []


def test_an_ejection_chain_does_a_small_job_in_the_robots_wait():
    """chains-200-29's trap, by hand: a tight visit the robot reaches 2 units late from where it
    waits for it, and a make (in the kitchen) and its delivery (next to the visit) that fit in
    that wait and leave the robot next door.  The make alone in the wait leaves its drink
    cooling until the delivery at the end; the delivery cannot go before its make: only the two
    put in the wait together, one right after the other, mend it."""
    where = ["Dock", "Kitchen", "Near", "Target", "Other"]
    building = Map(name="wait", locations=[Location(name=x) for x in where], edges=[
        Edge(a="Dock", b="Kitchen", travel_s=60), Edge(a="Kitchen", b="Near", travel_s=120),
        Edge(a="Near", b="Target", travel_s=60), Edge(a="Dock", b="Target", travel_s=180),
        Edge(a="Target", b="Other", travel_s=180),
    ])  # fmt: skip

    def job(sid: str, room: str, start: int = 0, end: int = 7200, **kw: object) -> Subtask:
        return Subtask(id=sid, task_id=f"t-{sid}", type="Visit", owner="Alice", start_location=room,
                       end_location=room, earliest_start_s=start, latest_end_s=end, priority=1,
                       operation_s=60, **kw)  # type: ignore[arg-type]  # fmt: skip

    subtasks = [
        job("first", "Dock", end=120),  # done at once, then the robot waits for "visit" to open
        job("visit", "Target", start=600, end=720),  # 3 units from the dock, 1 from "Near"
        *(job(f"other{i}", "Other") for i in range(3)),
        job("make", "Kitchen"),
        job("deliver", "Near", depends_on="make", cooldown_s=180),
    ]
    state = RobotState(location="Dock")
    p = build_problem(subtasks, building, state, 0, SolveOptions())
    ids = [s.id for s in p.subtasks]
    k = {sid: ids.index(sid) for sid in ids}
    start = [k[x] for x in ("first", "visit", "other0", "other1", "other2", "make", "deliver")]
    mender = Mender(p, [start])
    assert mender.order == start and mender._violations(2) == [1], "the visit is late from the dock"
    tried: dict[tuple[int, ...], tuple[int, int] | None] = {}
    for cand, _, first, last in mender._insertions(1):
        assert _within(mender.order, cand, first, last)
        tried[tuple(cand)] = mender._try(cand, first, last, mender.score)
    together = (k["first"], k["make"], k["deliver"], k["visit"], k["other0"], k["other1"], k["other2"])
    mends = tried.get(together)
    assert mends is not None and mends[0] == 0, "the pair in the wait mends it"
    make_alone = (k["first"], k["make"], k["visit"], k["other0"], k["other1"], k["other2"], k["deliver"])
    assert tried.get(make_alone) is None, "the make alone in the wait does not lower the score"
    assert _finished(mender._step_insert()) and mender.order == list(together)
    mended = mender.run(time.perf_counter() + 10)
    assert mended is not None
    assert validate(subtasks, building, state, 0, entries_of(p, mended)) == []


# chains-100-61's best order where the search stalled for 4 CPU s before (seed 0, at its first shake):
# one window broken (j31s1, 1 unit late) and the drink-like chain j9 spread through the tight stretch
_STALLED_100_61 = """
j20s0 j20s1 j16s0 j20s2 j30s0 j30s1 j16s1 j35s0 j35s1 j35s2 j35s3 j34s0 j28s0 j28s1 j13s0 j25s0
j13s1 j25s1 j25s2 j8s0 j8s1 j12s0 j12s1 j1s0 j1s1 j4s0 j4s1 j4s2 j18s0 j18s1 j23s0 j23s1 j23s2
j29s0 j29s1 j15s0 j15s1 j15s2 j15s3 j17s0 j17s1 j33s0 j29s2 j21s0 j21s1 j7s0 j10s0 j36s0 j36s1
j33s1 j24s0 j5s0 j5s1 j10s1 j32s0 j37s0 j37s1 j19s0 j19s1 j6s0 j10s2 j6s1 j22s0 j22s1 j28s2
j27s0 j27s1 j27s2 j22s2 j5s2 j24s1 j11s0 j3s0 j11s1 j26s0 j0s0 j3s1 j26s1 j0s1 j9s0 j31s0 j36s2
j38s0 j31s1 j7s1 j9s1 j7s2 j8s2 j7s3 j14s0 j32s1 j32s2 j14s1 j32s3 j18s2 j14s2 j2s0 j14s3 j0s2
j9s2
"""


def test_a_chain_spread_through_a_tight_stretch_is_put_together_in_a_wait_further_back_at_a_stall():
    """chains-100-61 (bench/results/issue28-heldout/chains-100-61.md): while a window is broken
    the search looks at windows only, and the chain whose Prepare (j9s1) sits in the tight
    stretch after it, overshooting its cool-down, was never put together; its place is the
    robot's wait before j27s0, 14 places before the chain's first step, out of the near moves'
    reach.  At the stall (no other move lowers the score) the search puts it there (the
    cool-downs' score lowers, the window stays) before any breakout, and goes on to a schedule
    without a shake."""
    pool, p = _route_problem("chains", 100, 61)
    ids = {s.id: k for k, s in enumerate(p.subtasks)}
    order = [ids[x] for x in _STALLED_100_61.split()]
    mender = Mender(p, [order])
    window = 1 << 48
    late = mender._violations(4)
    assert [p.subtasks[mender.order[r]].id for r in late] == ["j31s1"] and mender.raw[0] // window == 1
    chain = [ids["j9s0"], ids["j9s1"], ids["j9s2"]]
    assert mender.pos[chain[0]] - mender.pos[ids["j27s0"]] > 12, "further back than the near moves go"
    others = (mender._step, mender._step_wide, mender._step_far, mender._step_insert, mender._step_reorder)
    for _ in range(20):  # the other moves to their local optimum (a sideways step or two, the cost lower)
        if not any(_finished(step()) for step in others):
            break
    else:
        raise AssertionError("no stall of the other moves")
    assert mender.raw[0] // window == 1 and [p.subtasks[mender.order[r]].id for r in mender._violations(4)] == ["j31s1"]
    assert mender.pos[chain[1]] - mender.pos[chain[0]] > 3, "the chain still spread at the stall"
    before, weights = mender.raw, list(mender.weight)
    assert _finished(mender._descend()), "the stall's own move lowers it, before any breakout"
    assert mender.weight == weights and mender.shakes == 0
    assert mender.raw < before and mender.raw[0] // window == 1, "the cool-downs lowered, the window kept"
    at = mender.pos[chain[0]]
    assert [mender.pos[k] for k in chain] == [at, at + 1, at + 2] and mender.order[at + 3] == ids["j27s0"]
    mended = mender.run(time.perf_counter() + 30)
    assert mended is not None and mender.shakes == 0
    assert validate(pool.subtasks, pool.map, pool.state, pool.now_s, entries_of(p, mended)) == []


# day-200-54's best order where the search stalls on every seed (at its first shake): j2s0 and
# j143s0 late (5 window units), j43s0 done inside the tight run, five subtasks with the whole day
# for a window at the route's start (bench/results/issue28-heldout/day54/day-200-54.md)
_STALLED_200_54 = """
j144s0 j65s0 j85s0 j85s1 j115s0 j68s0 j58s0 j21s0 j17s0 j140s0 j54s0 j129s0 j108s0 j43s0 j75s0 j75s1
j112s0 j2s0 j143s0 j13s0 j134s0 j26s0 j37s0 j123s0 j37s1 j37s2 j142s0 j146s0 j100s0 j34s0 j62s0
j52s0 j63s0 j27s0 j73s0 j33s0 j148s0 j148s1 j49s0 j117s0 j49s1 j77s0 j77s1 j64s0 j1s0 j70s0 j70s1
j23s0 j116s0 j136s0 j82s0 j59s0 j25s0 j95s0 j6s0 j41s0 j151s0 j150s0 j7s0 j120s0 j7s1 j11s0 j10s0
j89s0 j111s0 j111s1 j5s0 j18s0 j107s0 j38s0 j141s0 j22s0 j22s1 j102s0 j102s1 j91s0 j91s1 j31s0 j84s0
j16s0 j128s0 j147s0 j132s0 j149s0 j35s0 j57s0 j57s1 j125s0 j115s1 j87s0 j113s0 j0s0 j46s0 j51s0
j138s0 j50s0 j50s1 j80s0 j30s0 j14s0 j19s0 j3s0 j103s0 j97s0 j97s1 j8s0 j121s0 j132s1 j15s0 j71s0
j133s0 j74s0 j110s0 j127s0 j127s1 j44s0 j139s0 j29s0 j96s0 j96s1 j67s0 j67s1 j83s0 j76s0 j128s1
j118s0 j118s1 j72s0 j66s0 j124s0 j106s0 j45s0 j42s0 j23s1 j40s0 j109s0 j139s1 j92s0 j81s0 j40s1
j55s0 j106s1 j80s1 j137s0 j38s1 j78s0 j38s2 j122s0 j56s0 j38s3 j47s0 j105s0 j98s0 j4s0 j79s0 j32s0
j32s1 j20s0 j12s0 j86s0 j133s1 j36s0 j36s1 j114s0 j114s1 j114s2 j72s1 j88s0 j88s1 j61s0 j61s1 j104s0
j60s0 j130s0 j145s0 j135s0 j42s1 j131s0 j28s0 j94s0 j28s1 j119s0 j131s1 j68s1 j94s1 j99s0 j24s0
j53s0 j101s0 j9s0 j48s0 j93s0 j39s0 j69s0 j90s0 j116s1 j82s1 j126s0 j147s1 j45s1
"""


def test_a_lower_cost_at_the_same_violation_is_the_best_but_does_not_end_the_stall():
    """At day-200-54's stall a shift lowers the cost and keeps the violation (j62s0 one place
    later): the order is the new best, but the stall goes on (the shakes' size and the
    weighings' cadence with it), as the violation did not move; a lower violation ends it."""
    pool, p = _route_problem("day", 200, 54)
    ids = {s.id: k for k, s in enumerate(p.subtasks)}
    order = [ids[x] for x in _STALLED_200_54.split()]
    mender = Mender(p, [order])
    stalled = mender.raw
    assert mender.pos[ids["j62s0"]] == 30
    cheaper, _, _ = mender._moved(order, 30, 30, 31)
    mender.stuck = 13
    mender._adopt(cheaper)
    assert mender.raw[0] == stalled[0] and mender.raw[1] < stalled[1]
    mender._keep()
    assert mender.best == (mender.raw, cheaper)
    assert mender.stuck == 13, "the violation stayed: still the same stall"
    mender._adopt(_known_order(pool, p))
    assert mender.raw[0] < stalled[0]
    mender._keep()
    assert mender.stuck == 0 and mender.best[1] == _known_order(pool, p)


def test_a_tight_subtask_takes_a_loose_ones_place_at_the_start_when_the_search_is_stuck():
    """day-200-54: no single move lowers the stalled order; j43s0 (window [9, 125]) put in the place of
    j65s0 (the whole day for a window, at place 1), that one in a wait after the violation, makes it
    later (7 window units), and j112s0 moved back before j75s0 then keeps every window.  The search,
    stuck, tries the exchange with the best shift after it, and goes on to a schedule with no shake."""
    pool, p = _route_problem("day", 200, 54)
    ids = {s.id: k for k, s in enumerate(p.subtasks)}
    order = [ids[x] for x in _STALLED_200_54.split()]
    mender = Mender(p, [order])
    window = 1 << 48
    assert [p.subtasks[mender.order[r]].id for r in mender._violations(4)] == ["j2s0"]
    assert mender.raw[0] // window == 5
    for step in (mender._step, mender._step_wide, mender._step_far, mender._step_insert, mender._step_reorder,
                 mender._step_back):  # fmt: skip
        assert not _finished(step()), f"{step.__name__}: a stall, no other move lowers the score"
    assert mender.order == order
    assert _finished(mender._descend()), "the exchange and a shift after it lower the score"
    assert mender.raw[0] < window, "every window kept"
    assert mender.pos[ids["j43s0"]] == 1 and mender.pos[ids["j65s0"]] > 17
    mended = mender.run(time.perf_counter() + 30)
    assert mended is not None and mender.shakes == 0
    assert validate(pool.subtasks, pool.map, pool.state, pool.now_s, entries_of(p, mended)) == []


# the feasibility search's order on Dumas n150w60.003 after four descents from the closest
# orders: 130 window units late.  Before reversals were offered the exact reorder took it to
# 104 units, where the search stayed for 13 CPU s and 15 shakes (main at 467a091)
_AT_130_N150W60_003 = """
c90 c86 c127 c10 c94 c113 c88 c49 c96 c143 c27 c24 c74 c123 c126 c104 c137 c67 c38 c44 c30 c19
c36 c65 c63 c142 c72 c129 c148 c66 c40 c21 c37 c31 c83 c73 c46 c107 c125 c120 c147 c131 c59 c135
c145 c115 c102 c71 c16 c110 c17 c57 c138 c111 c48 c109 c132 c81 c61 c78 c34 c2 c99 c87 c45 c25
c136 c47 c55 c4 c29 c128 c85 c50 c133 c6 c101 c97 c130 c121 c134 c13 c52 c82 c18 c53 c108 c42
c22 c56 c141 c33 c64 c75 c146 c12 c5 c117 c92 c14 c80 c26 c28 c41 c54 c69 c8 c23 c11 c60 c35
c106 c76 c144 c32 c58 c116 c79 c9 c70 c3 c15 c51 c98 c118 c122 c95 c68 c149 c100 c124 c114 c93
c105 c112 c39 c20 c7 c84 c140 c91 c119 c89 c103 c62 c1 c77 c139 c150 c43
"""


def test_a_run_of_places_the_wrong_way_round_is_reversed_when_no_shift_mends_it():
    """Dumas n150w60.003 (a TSPTW instance, symmetric travel): at this order no shift, wide or
    far shift, insertion, chain moved back or exchange lowers the score; the exact reorder
    of ten places does, less than one run of places turned round, after which the search
    goes on to a schedule with no shake."""
    from opportune.components.bench import tsptw

    inst = tsptw.load(tsptw.DATA / "dumas-full" / "n150w60.003.tsptw.gz")
    pool = tsptw.convert(inst).pool
    p = build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions(time_limit_s=10))
    ids = {s.id: k for k, s in enumerate(p.subtasks)}
    order = [ids[x] for x in _AT_130_N150W60_003.split()]

    def late(mender: Mender) -> int:  # the window units broken (the score's high part)
        return mender.raw[0] // WINDOW

    for name in ("_step", "_step_wide", "_step_far", "_step_insert", "_step_back", "_step_exchange"):
        mender = Mender(p, [order])
        assert late(mender) == 130
        assert not _finished(getattr(mender, name)()), f"{name}: no such move lowers the score here"
        assert mender.order == order
    reordered = Mender(p, [order])
    assert _finished(reordered._step_reorder())
    mender = Mender(p, [order])
    assert _finished(mender._step_reverse()), "a run reversed lowers the score"
    assert late(mender) < late(reordered) < 130
    changed = [r for r in range(p.n) if mender.order[r] != order[r]]
    first, last = changed[0], changed[-1]
    assert mender.order[first : last + 1] == order[first : last + 1][::-1], "one run, the other way round"
    mended = mender.run(time.perf_counter() + 30)
    assert mended is not None and mender.shakes == 0
    assert validate(pool.subtasks, pool.map, pool.state, pool.now_s, entries_of(p, mended)) == []
