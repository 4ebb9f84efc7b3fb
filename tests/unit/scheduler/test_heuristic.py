"""The start (components/scheduler/heuristic.py): the same under any time budget given."""

from __future__ import annotations

from opportune.components.scheduler import heuristic
from tests.unit.scheduler.orders import problem_of


def test_the_start_does_not_depend_on_the_time_it_is_given():
    # its work is counted, not timed: the same start under a longer limit
    _, p = problem_of(50, 1, "wide")
    a = heuristic.initial_order(p, 5.0)
    b = heuristic.initial_order(p, 20.0)
    assert a is not None and b is not None and a[0] == b[0]


def test_the_start_without_its_moves_then_the_moves_apart_is_the_same_start():
    # the scheduler runs the exact search between the insertion and the moves of one subtask
    from opportune.components.bench.generate import PoolClass
    from opportune.components.scheduler.timing import cost, earliest_times

    pools: list[tuple[int, int, PoolClass]] = [(30, 0, "office"), (30, 1, "wide")]
    for size, seed, kind in pools:
        _, p = problem_of(size, seed, kind)
        whole = heuristic.initial_order(p, 10.0)
        inserted = heuristic.initial_order(p, 10.0, improve=False)
        assert whole is not None and inserted is not None
        moved = heuristic.improve_moves(p, inserted[0], 10.0)
        assert moved == whole[0]
        times = earliest_times(p, moved)
        assert times is not None and cost(p, moved, times[1]) <= cost(p, inserted[0], inserted[2])
