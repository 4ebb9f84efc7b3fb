"""The neighbourhood search (components/scheduler/neighbourhood.py): it never makes a schedule worse."""

from __future__ import annotations

import pytest

from opportune.components.scheduler import heuristic, neighbourhood
from opportune.components.scheduler.timing import cost, earliest_times
from opportune.components.verify.validator import validate
from tests.unit.scheduler.orders import entries_of, problem_of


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
