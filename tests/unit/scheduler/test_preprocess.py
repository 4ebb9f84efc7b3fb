"""Preprocessing (components/scheduler/preprocess.py, model.py's rooms): the travel the rooms force is a valid
lower bound, the rooms that must be entered."""

from __future__ import annotations

import pytest

from opportune.components.scheduler.model import entry_rooms
from opportune.components.scheduler.preprocess import derive
from opportune.components.scheduler.search import search
from opportune.components.verify.oracle import oracle
from tests.unit.scheduler.orders import SMALL, problem_of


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


def test_a_delivery_whose_cool_down_is_shorter_than_the_way_says_which_comes_first_and_why(office):
    """The make step must come first (the delivery depends on it); the cool-down bounds the
    make's end by the delivery's, and the delivery's start by the make's: the reason names
    both, what put the make first and the two mission times that cannot meet (it said
    "cannot both fit: each must come first")."""
    from opportune.components.scheduler import plan
    from opportune.schemas.solve import Infeasible
    from opportune.schemas.state import RobotState
    from opportune.schemas.task import Subtask

    def visit(sid: str, at: str, **kw: object) -> Subtask:
        return Subtask(id=sid, task_id="tea", type="Test", owner="tester", start_location=at, end_location=at,
                       earliest_start_s=0, latest_end_s=3600, priority=1, operation_s=120, **kw)  # type: ignore[arg-type]  # fmt: skip

    make = visit("tea.make", "CoffeeMaker")
    give = visit("tea.give", "Lab", depends_on="tea.make", cooldown_s=180)  # the way up is longer than 3 min
    reply = plan([make, give], office, RobotState(location="Home"), 0)
    assert isinstance(reply, Infeasible)
    assert "tea.make must come before tea.give (tea.give depends on it, within a cool-down of 180 s" in reply.detail
    assert "tea.make ends at mission" in reply.detail and "tea.give sets off by mission" in reply.detail
