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
