"""The oracle: known optima, infeasibility, cool-downs that delay an earlier
end, agreement with the independent validator, and with brute force."""

from __future__ import annotations

import itertools
import random

import msgspec
import pytest

from opportune.components.domain.building import find_map
from opportune.components.domain.pool import Pool, load_pool
from opportune.components.scheduler.problem import Problem, build_problem
from opportune.components.verify.oracle import OracleResult, least_times, oracle, order_cost
from opportune.components.verify.validator import validate
from opportune.schemas.map import Map
from opportune.schemas.schedule import ScheduledSubtask
from opportune.schemas.solve import SolveOptions
from opportune.schemas.state import Path as Blocked
from opportune.schemas.state import RobotState, RunningSubtask
from opportune.schemas.task import Subtask
from tests.conftest import ROOT

COFFEE = ROOT / "deploy" / "pools" / "coffee.toml"


OFFICE: Map = find_map("office")


PLACES = [loc.name for loc in OFFICE.locations]


@pytest.fixture(scope="module")
def pool() -> Pool:
    return load_pool(COFFEE)


def problem_of(pool: Pool, **kw: object) -> Problem:
    subtasks = kw.pop("subtasks", pool.subtasks)
    state = kw.pop("state", pool.state)
    return build_problem(subtasks, pool.map, state, pool.now_s, pool.options, **kw)  # type: ignore[arg-type]


def ids(p: Problem, order: tuple[int, ...]) -> list[str]:
    return [p.subtasks[k].id for k in order]


def to_entries(p: Problem, r: OracleResult) -> list[ScheduledSubtask]:
    """The oracle's schedule in seconds: start_s = now_s + units * time_unit_s."""
    return [
        ScheduledSubtask(
            subtask_id=p.subtasks[k].id,
            task_id=p.subtasks[k].task_id,
            start_s=p.now_s + s * p.time_unit_s,
            end_s=p.now_s + e * p.time_unit_s,
            start_location=p.subtasks[k].start_location,
            end_location=p.subtasks[k].end_location,
            priority=p.priority[k],
        )
        for k, s, e in zip(r.order, r.starts, r.ends, strict=True)
    ]


def random_subtasks(rng: random.Random, n: int) -> list[Subtask]:
    """Random subtasks on the office map; a dependent often may not start until
    well after the subtask it depends on, so cool-downs bind."""
    subs: list[Subtask] = []
    for k in range(n):
        start = rng.choice(PLACES)
        end = start if rng.random() < 0.6 else rng.choice(PLACES)
        dep = rng.randrange(k) if k and rng.random() < 0.5 else None
        lo = rng.randrange(0, 1500, 30)
        if dep is not None:
            lo = subs[dep].earliest_start_s + rng.randrange(0, 1800, 60)
        subs.append(
            Subtask(
                id=f"s{k}",
                task_id=f"t{k}",
                type="Visit",
                owner="test",
                start_location=start,
                end_location=end,
                earliest_start_s=lo,
                latest_end_s=lo + rng.randrange(600, 4800, 30),
                priority=rng.randint(1, 10),
                operation_s=rng.randrange(30, 300, 15),
                depends_on=None if dep is None else f"s{dep}",
                cooldown_s=rng.randrange(300, 1500, 60) if dep is not None and rng.random() < 0.7 else None,
            )
        )
    return subs


def delayed_end(p: Problem, r: OracleResult) -> bool:
    """Does some end lie after the earliest its own start allows?  Only a
    cool-down (a backward constraint) can cause that in a least solution."""
    prev = None
    for k, s, e in zip(r.order, r.starts, r.ends, strict=True):
        own = p.operation[k] + (p.inner(k) or 0)
        if e > max(s + own + (p.travel_in(prev, k) or 0), p.wmin[k] + own):
            return True
        prev = k
    return False


def brute_force(p: Problem) -> int | None:
    """Every permutation timed by least_times: no pruning, no dependency filter."""
    costs = [
        order_cost(p, order, times[1])
        for order in itertools.permutations(range(p.n))
        if (times := least_times(p, order)) is not None
    ]
    return min(costs, default=None)


def test_coffee_optimum(pool: Pool) -> None:
    p = problem_of(pool)
    r = oracle(p)
    assert r.cost == 210
    assert ids(p, r.order) == ["coffee.make", "coffee.deliver"]
    assert (r.starts, r.ends) == ((0, 8), (8, 13))


def test_coffee_schedule_passes_the_validator(pool: Pool) -> None:
    p = problem_of(pool)
    r = oracle(p)
    entries = to_entries(p, r)
    assert [(x.start_s, x.end_s) for x in entries] == [(0, 480), (480, 780)]
    assert (
        validate(pool.subtasks, pool.map, pool.state, pool.now_s, entries, objective=r.cost, time_unit_s=60)
        == []
    )


def test_running_subtask_delays_the_chain(pool: Pool) -> None:
    run = RunningSubtask(subtask_id="other.visit", started_at_s=0, expected_end_s=120, end_location="Kitchen")
    p = problem_of(pool, state=msgspec.structs.replace(pool.state, running=run))
    r = oracle(p)
    assert (r.cost, r.starts, r.ends) == (210, (2, 8), (8, 13))


def test_completed_dependency_bounds_the_end(pool: Pool) -> None:
    p = problem_of(pool, completed={"coffee.make": 0})
    r = oracle(p)
    assert ids(p, r.order) == ["coffee.deliver"] and r.cost == 10 * 4  # Home -> Office101 3 + 1
    # made 10 minutes before now: a 6-minute cool-down has already passed
    later = build_problem(pool.subtasks, pool.map, pool.state, 600, pool.options, {"coffee.make": 0})
    assert oracle(later).cost is None and least_times(later, [0]) is None


def test_shortest_first_when_priorities_equal() -> None:
    # Both at the dock, long one listed first: the search meets long-short
    # (cost 2 + 3) first, and must not prune short-long (1 + 3), whose lower
    # bound is exactly its cost.
    subs = [
        Subtask(
            id=name,
            task_id=name,
            type="Visit",
            owner="test",
            start_location="Home",
            end_location="Home",
            earliest_start_s=0,
            latest_end_s=3600,
            priority=1,
            operation_s=op,
        )
        for name, op in (("long", 120), ("short", 60))
    ]
    p = build_problem(subs, OFFICE, RobotState(location="Home"), 0, SolveOptions())
    r = oracle(p)
    assert (ids(p, r.order), r.ends, r.cost) == (["short", "long"], (1, 3), 4)


def test_window_too_small_is_infeasible(pool: Pool) -> None:
    subs = [msgspec.structs.replace(s, latest_end_s=420) for s in pool.subtasks]  # make needs 480 s
    assert oracle(problem_of(pool, subtasks=subs)) == OracleResult(cost=None, order=(), starts=(), ends=())


def test_blocked_path_is_infeasible(pool: Pool) -> None:
    state = msgspec.structs.replace(pool.state, blocked_paths=[Blocked(a="Kitchen", b="Corridor1")])
    assert oracle(problem_of(pool, state=state)).cost is None


def test_cooldown_delays_the_first_end(pool: Pool) -> None:
    # The hand-over cannot start before 20 min; the coffee must then be made at
    # most 6 min before it is handed over (25 min), so make ends at 19, not 8.
    subs = [
        msgspec.structs.replace(
            s, latest_end_s=3600, earliest_start_s=1200 if s.id == "coffee.deliver" else 0
        )
        for s in pool.subtasks
    ]
    p = problem_of(pool, subtasks=subs)
    r = oracle(p)
    assert ids(p, r.order) == ["coffee.make", "coffee.deliver"]
    assert (r.starts, r.ends, r.cost) == ((0, 20), (19, 25), 10 * 19 + 10 * 25)
    entries = to_entries(p, r)
    assert validate(subs, pool.map, pool.state, pool.now_s, entries) == []
    # the naive forward pass (make ends as soon as it can, at 8) breaks the cool-down
    naive = [msgspec.structs.replace(entries[0], end_s=480), entries[1]]
    found = validate(subs, pool.map, pool.state, pool.now_s, naive)
    assert [v.code for v in found] == ["cooldown"]


def test_cooldown_that_can_never_hold(pool: Pool) -> None:
    # deliver must wait 20 min, but make cannot end after 10 min: cool-down breaks
    subs = [
        msgspec.structs.replace(
            s,
            latest_end_s=600 if s.id == "coffee.make" else 3600,
            earliest_start_s=1200 if s.id == "coffee.deliver" else 0,
        )
        for s in pool.subtasks
    ]
    p = problem_of(pool, subtasks=subs)
    assert least_times(p, [0, 1]) is None and oracle(p).cost is None


def test_order_against_dependency_is_infeasible(pool: Pool) -> None:
    p = problem_of(pool)
    assert least_times(p, [1, 0]) is None  # deliver before make
    assert least_times(p, [0, 0]) is None  # not an order


def test_too_big_is_refused(pool: Pool) -> None:
    with pytest.raises(ValueError):
        oracle(problem_of(pool), max_subtasks=1)


@pytest.mark.parametrize("gap_s", [0, 60])
def test_random_problems_agree_with_brute_force_and_validator(gap_s: int) -> None:
    rng = random.Random(20240 + gap_s)
    options = SolveOptions(time_unit_s=60, transition_s=gap_s)
    feasible = infeasible = delayed = 0
    for _ in range(40):
        subs = random_subtasks(rng, rng.randint(1, 5))
        now_s = rng.choice([0, 120])
        state = RobotState(location=rng.choice(PLACES))
        p = build_problem(subs, OFFICE, state, now_s, options)
        r = oracle(p)
        assert r.cost == brute_force(p)
        if r.cost is None:
            infeasible += 1
            continue
        feasible += 1
        delayed += delayed_end(p, r)
        assert sorted(r.order) == list(range(p.n))
        assert least_times(p, r.order) == (r.starts, r.ends) and order_cost(p, r.order, r.ends) == r.cost
        found = validate(
            subs, OFFICE, state, now_s, to_entries(p, r), transition_s=gap_s, objective=r.cost, time_unit_s=60
        )
        assert found == []
    # feasible and infeasible cases were both met, and cool-downs that delay an end
    assert feasible >= 10 and infeasible >= 3 and delayed >= 1
