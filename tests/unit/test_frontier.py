"""The scheduler's frontier: wide windows and large pools (issue 17).

- the repair search turns an order that breaks windows into a schedule;
- the neighbourhood search never makes a schedule worse, and a window as
  wide as the pool finds the exact optimum (checked against the oracle);
- the travel the rooms force is a valid lower bound (never above the
  oracle's optimum), and the MIP with it as cuts still reaches the optimum;
- the start is the same under any time budget (its work is counted), so a
  longer limit starts from the same schedule;
- a large pool gets a schedule, and every schedule passes the validator.

How fast (50 subtasks within 1 s, 200 within 2 s, the proof rates) is
measured by ``opportune bench solve``, not asserted here.
"""

from __future__ import annotations

import random

import pytest

from opportune.components.scheduler import heuristic, neighbourhood
from opportune.components.scheduler.model import entry_rooms
from opportune.components.scheduler.preprocess import derive
from opportune.components.scheduler.repair import repair, violation
from opportune.components.scheduler.search import search
from opportune.components.scheduler.timing import cost, earliest_times
from opportune.components.verify.oracle import oracle
from opportune.components.verify.validator import validate
from opportune.schemas.solve import SolveOptions
from tests.conftest import solve_valid
from tests.unit.scheduler.orders import GEN, SMALL, entries_of, problem_of


@pytest.mark.parametrize("seed", range(6))
def test_the_repair_search_mends_an_order_that_breaks_windows(seed):
    pool, p = problem_of(30, seed, "wide")
    rng = random.Random(seed)
    shuffled = heuristic._with_dependencies_first(p, rng.sample(range(p.n), p.n))
    assert violation(p, shuffled)[0] > 0, "a shuffled order of a wide pool of 30 breaks windows"
    import time

    mended = repair(p, shuffled, time.perf_counter() + 30)
    assert mended is not None and sorted(mended) == list(range(p.n))
    assert validate(pool.subtasks, pool.map, pool.state, pool.now_s, entries_of(p, mended)) == []


@pytest.mark.parametrize(("size", "seed", "kind"), SMALL, ids=[f"{k}-{n}-{s}" for n, s, k in SMALL])
def test_a_window_as_wide_as_the_pool_finds_the_exact_optimum(size, seed, kind):
    import time

    _, p = problem_of(size, seed, kind)
    exact = oracle(p)
    start = heuristic.initial_order(p, 1.0)
    assert start is not None and exact.cost is not None
    better = neighbourhood.improve(p, start[0], time.perf_counter() + 30, width=p.n)
    times = earliest_times(p, better)
    assert times is not None and cost(p, better, times[1]) == exact.cost


@pytest.mark.parametrize(("size", "seed"), [(50, 0), (50, 3), (100, 1)])
def test_the_neighbourhood_search_never_makes_a_schedule_worse(size, seed):
    import time

    pool, p = problem_of(size, seed, "wide")
    start = heuristic.initial_order(p, 1.0)
    assert start is not None
    before = cost(p, start[0], start[2])
    better = neighbourhood.improve(p, start[0], time.perf_counter() + 1.0)
    times = earliest_times(p, better)
    assert times is not None and cost(p, better, times[1]) <= before
    assert validate(pool.subtasks, pool.map, pool.state, pool.now_s, entries_of(p, better)) == []


@pytest.mark.parametrize(("size", "seed", "kind"), SMALL, ids=[f"{k}-{n}-{s}" for n, s, k in SMALL])
def test_the_travel_the_rooms_force_bounds_the_optimum_from_below(size, seed, kind):
    _, p = problem_of(size, seed, kind)
    exact = oracle(p)
    root = search(p, derive(p), 0.0, None, use_entries=True, root_only=True)
    assert root.bound is not None and exact.cost is not None
    assert root.bound <= exact.cost
    # and with the bound inside the search, it still proves the same optimum
    full = search(p, derive(p), 30.0, None, use_entries=True)
    assert full.complete and full.objective == exact.cost


def test_rooms_that_must_be_entered_exclude_the_robots_room_and_escort_ends():
    _, p = problem_of(20, 2, "office")
    rooms = entry_rooms(p)
    assert p.origin not in rooms
    for j in range(p.n):
        if p.start_loc[j] != p.end_loc[j]:
            assert p.end_loc[j] not in rooms
    assert rooms, "a pool of 20 visits rooms the robot is not in"


def test_the_start_does_not_depend_on_the_time_it_is_given():
    # its work is counted, not timed: the same start under a longer limit
    _, p = problem_of(50, 1, "wide")
    a = heuristic.initial_order(p, 5.0)
    b = heuristic.initial_order(p, 20.0)
    assert a is not None and b is not None and a[0] == b[0]


@pytest.mark.parametrize(("size", "kind"), [(100, "wide"), (200, "wide")])
def test_a_large_pool_gets_a_schedule(size, kind):
    pool = GEN.pool(size, 3, kind)
    reply = solve_valid(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions(time_limit_s=4))
    assert reply.solution_type == "time_limit_feasible" and len(reply.entries) == size
    assert reply.method in ("heuristic", "neighbourhood", "search")
