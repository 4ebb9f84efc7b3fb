"""The start's repair search (components/scheduler/repair.py): an order that breaks windows mended."""

from __future__ import annotations

import random

import pytest

from opportune.components.scheduler import heuristic
from opportune.components.scheduler.repair import repair, violation
from opportune.components.verify.validator import validate
from tests.unit.scheduler.orders import entries_of, problem_of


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
