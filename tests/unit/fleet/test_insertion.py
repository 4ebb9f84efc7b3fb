"""The greedy-insertion baseline's price (components/fleet/insertion.py): no solve, the robot's plan kept in order."""

from __future__ import annotations

import msgspec

from opportune.components.domain.catalog import find_catalog
from opportune.components.fleet.core import Fleet, price
from opportune.components.scheduler import solve_request
from opportune.components.subtask.robot import SimRobot
from opportune.components.task.core import TaskLayer
from opportune.schemas.fleet import RobotQuote
from opportune.schemas.requests import Accepted, Quote
from opportune.schemas.task import Task, TaskRequest
from tests.unit.cores import OPTIONS, World

STARTS = {"r1": "Home", "r2": "Lab", "r3": "MailRoom"}


def goto(room: str, owner: str = "Ann", end: int = 3600, priority: int = 1) -> TaskRequest:
    return TaskRequest(type="GoTo", owner=owner, latest_end_s=end, priority=priority, params={"room": room})


def robot_world(office, name: str) -> World:
    w = World(office)
    w.task = TaskLayer(office, name, OPTIONS)
    w.robot = SimRobot(office, name, STARTS[name])
    w.task.on_state(w.robot.state(0), 0)
    return w


def quote_on(world: World, name: str, task) -> RobotQuote:
    """What the fleet peer does over Zenoh: the task layer's quote, both solved."""
    quote = world.task.quote(task, world.now)
    assert isinstance(quote, Quote), quote
    return price(name, solve_request(quote.without), solve_request(quote.with_task))


# -- the greedy-insertion baseline -------------------------------------------------
def test_greedy_insertion_prices_a_task_into_the_robots_plan_without_a_solve(office):
    """The plan the robot holds stays in its order; the task goes where it adds
    least; the price is never below the optimum's (a solve may reorder)."""
    from opportune.components.fleet.insertion import insertion_quote
    from opportune.components.scheduler.problem import build_problem
    from opportune.components.scheduler.timing import cost, earliest_times

    w = robot_world(office, "r1")
    fleet = Fleet(["r1"], find_catalog(), office)
    for request in (goto("Lab", end=5400, priority=2), goto("MailRoom", end=5400, priority=5)):
        _, task = fleet.new_task(request, w.now)
        assert isinstance(task, Task), task
        assert isinstance(w.task.add(task, w.now), Accepted)
    w.run(30)  # scheduled: the next quote carries the schedule's order as its hint
    _, note = fleet.new_task(goto("Office101", end=5400, priority=3), w.now)
    assert isinstance(note, Task), note
    quote = w.task.quote(note, w.now)
    assert isinstance(quote, Quote) and quote.without.hint
    greedy = insertion_quote("r1", quote)
    exact = quote_on(w, "r1", note)
    assert greedy.cost is not None and exact.cost is not None and greedy.cost >= exact.cost
    # the same figure by hand: the hint's order timed, then every place for the new subtask tried
    p0, p1 = (build_problem(r.subtasks, r.map, r.state, r.now_s, r.options, r.completed)
              for r in (quote.without, quote.with_task))  # fmt: skip
    kept0 = [next(k for k, s in enumerate(p0.subtasks) if s.id == h) for h in quote.without.hint if
             any(s.id == h for s in p0.subtasks)]  # fmt: skip
    times0 = earliest_times(p0, kept0)
    assert times0 is not None, "the hint's own order is feasible"
    base = cost(p0, kept0, times0[1])
    ids = [p0.subtasks[k].id for k in kept0]
    kept1 = [next(k for k, s in enumerate(p1.subtasks) if s.id == i) for i in ids]
    new = next(k for k, s in enumerate(p1.subtasks) if s.id not in ids)
    tries = [kept1[:pos] + [new] + kept1[pos:] for pos in range(len(kept1) + 1)]
    timed = [(order, earliest_times(p1, order)) for order in tries]
    best = min(cost(p1, order, t[1]) for order, t in timed if t is not None)
    assert (greedy.without, greedy.with_task, greedy.cost) == (base, best, best - base)


def test_greedy_insertion_says_why_a_task_does_not_fit(office):
    from opportune.components.fleet.insertion import insertion_quote

    w = robot_world(office, "r1")
    fleet = Fleet(["r1"], find_catalog(), office)
    _, far = fleet.new_task(goto("Lab", end=3600), w.now)
    assert isinstance(far, Task), far
    quote = w.task.quote(far, w.now)
    assert isinstance(quote, Quote)
    # the window shut before the robot could reach the Lab (the quote's own request, narrowed)
    narrow = [msgspec.structs.replace(s, latest_end_s=w.now + 60) if s.id.startswith(far.id) else s
              for s in quote.with_task.subtasks]  # fmt: skip
    tight = msgspec.structs.replace(
        quote, with_task=msgspec.structs.replace(quote.with_task, subtasks=narrow)
    )
    none = insertion_quote("r1", tight)
    assert none.cost is None and "no place for the task" in none.detail and none.without == 0
