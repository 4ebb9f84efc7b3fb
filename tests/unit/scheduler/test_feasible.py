"""The feasibility search (components/scheduler/feasible.py): an order that breaks windows mended, window
violation first and the objective second; what it returns is a schedule the independent validator accepts."""

from __future__ import annotations

import random
import time

import pytest

from opportune.components.scheduler import heuristic
from opportune.components.scheduler.feasible import Mender
from opportune.components.scheduler.timing import earliest_times
from opportune.components.verify.oracle import oracle
from opportune.components.verify.validator import validate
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
    mended = Mender(p, [heuristic._with_dependencies_first(p, worst)], seed=seed).run(time.perf_counter() + 20)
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
