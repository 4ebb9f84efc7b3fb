"""The scheduler's steps (components/scheduler/solve.py: ``plan``) against every constraint of the model and every
solution type, on situations whose answer can be worked out by hand; any solve request answered with a
typed reply; the time limit kept; a hot drink that takes exactly its cool-down; large pools.

Every schedule solved here goes through the independent validator (``solve_valid``)."""

from __future__ import annotations

import time
from typing import TypeGuard

import msgspec
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from opportune.components.bench.generate import PoolGenerator
from opportune.components.domain.building import find_map
from opportune.components.domain.catalog import find_catalog
from opportune.components.domain.pool import load_pool
from opportune.components.scheduler import heuristic, mip, neighbourhood, plan, solve, solve_request
from opportune.components.scheduler import solve as solve_module
from opportune.components.user.core import checked_task
from opportune.components.verify.validator import validate
from opportune.schemas.codec import decode, encode
from opportune.schemas.solve import (
    CheckFailed,
    GapReached,
    Infeasible,
    NoSolutionInTime,
    Optimal,
    Scheduled,
    SolveOptions,
    SolveReply,
    SolveRequest,
    SolverError,
    TimeLimitFeasible,
    entries_of,
)
from opportune.schemas.state import Path, RobotState, RunningSubtask
from opportune.schemas.task import Subtask, Task, TaskRequest
from tests.conftest import POOLS, scheduled, solve_pool, solve_valid
from tests.unit.scheduler.orders import GEN

OFFICE = find_map("office")


LOCATIONS = [loc.name for loc in OFFICE.locations]


# -- the pure cores -----------------------------------------------------------
NAMES = st.sampled_from([*LOCATIONS, "Mars", "Alice", "Bob", "Zed", "HotCoffee", "Mail"])


@st.composite
def solve_requests(draw: st.DrawFn) -> SolveRequest:
    n = draw(st.integers(min_value=0, max_value=4))
    ids = [f"s{k}" for k in range(n)]
    subtasks = []
    for sid in ids:
        depends = draw(st.none() | st.sampled_from([*ids, "ghost"]))  # cycles and dangling ones too
        subtasks.append(
            Subtask(
                id=sid, task_id=f"t-{sid}", type="Visit", owner="Alice",
                start_location=draw(NAMES), end_location=draw(NAMES),
                earliest_start_s=draw(st.integers(0, 20_000)), latest_end_s=draw(st.integers(0, 20_000)),
                priority=draw(st.integers(1, 1000)), operation_s=draw(st.integers(1, 5000)),
                cooldown_s=draw(st.none() | st.integers(1, 5000)), depends_on=depends,
            )
        )  # fmt: skip
    return SolveRequest(
        map=OFFICE,
        subtasks=subtasks,
        state=RobotState(location=draw(NAMES)),
        now_s=draw(st.integers(0, 20_000)),
        completed=draw(st.dictionaries(st.sampled_from([*ids, "ghost"]), st.integers(0, 20_000), max_size=2)),
        hint=draw(st.lists(st.sampled_from([*ids, "ghost"]), max_size=3)),
        options=SolveOptions(time_limit_s=0.5, search_share=0.5),
    )


def drink(person: str, start: int = 0, end: int = 3600, priority: int = 9) -> Task:
    request = TaskRequest(type="DeliverDrink", owner=person, earliest_start_s=start, latest_end_s=end,
                          priority=priority, params={"person": person})  # fmt: skip
    task = checked_task(find_catalog(), OFFICE, request, f"t-{person}", start)
    assert isinstance(task, Task), task
    return task


def feasible(reply: SolveReply) -> TypeGuard[Scheduled]:
    return isinstance(reply, Scheduled)


def running(sub: Subtask, started: int, end: int) -> RunningSubtask:
    return RunningSubtask(
        subtask_id=sub.id, started_at_s=started, expected_end_s=end, end_location=sub.end_location
    )


# Small pools: drinks (some exact), and tasks that only fit in a window of a few units.
POOL_TASKS = st.lists(
    st.tuples(
        st.sampled_from(["Bob", "Heidi", "Alice", "Carol", "goto"]),
        st.integers(0, 900),  # earliest start
        st.integers(600, 2400),  # window length
        st.integers(1, 10),  # priority
        st.sampled_from(["Kitchen", "Lobby", "Office101", "MailRoom"]),
    ),
    min_size=1,
    max_size=3,
)


MIN = 60


HOME = RobotState(location="Home")


def sub(sid: str, at: str, w: tuple[int, int], op: int = 1, prio: int = 1, **kw) -> Subtask:
    """A subtask with times in minutes."""
    end = kw.pop("end", at)
    for key in ("cooldown_s",):
        if key in kw and kw[key] is not None:
            kw[key] = kw[key] * MIN
    return Subtask(
        id=sid, task_id=kw.pop("task", sid.split(".")[0]), type="Test", owner="tester",
        start_location=at, end_location=end, earliest_start_s=w[0] * MIN, latest_end_s=w[1] * MIN,
        priority=prio, operation_s=op * MIN, **kw,
    )  # fmt: skip


def times(reply) -> dict[str, tuple[int, int]]:
    return {e.subtask_id: (e.start_s // MIN, e.end_s // MIN) for e in reply.entries}


def order(reply) -> list[str]:
    return [e.subtask_id for e in reply.entries]




@pytest.fixture
def pool():
    return PoolGenerator().pool(12, 3)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(request=solve_requests())
def test_the_scheduler_answers_any_solve_request_with_a_typed_reply(request):
    reply = solve_request(request)
    assert isinstance(reply, SolveReply)
    if isinstance(reply, CheckFailed):
        assert reply.errors and all(e.code for e in reply.errors)
    decode(encode(reply), SolveReply)  # and the reply itself is valid on the wire


# -- the running subtask's rounding --------------------------------------------------
@pytest.mark.parametrize(
    "person", ["Bob", "Heidi"]
)  # 300 s from the coffee maker + 60 s = the 6-minute cool-down
@pytest.mark.parametrize("t0", [0, 1, 17, 30, 59, 61, 119])
@pytest.mark.parametrize("into", [0, 1, 13, 59, 60, 150, 299])
def test_a_drink_that_takes_exactly_its_cooldown_fits_while_its_make_step_runs(person, t0, into):
    task = drink(person, start=t0)
    make, deliver = task.subtasks
    at_maker = RobotState(location="CoffeeMaker")
    waiting = solve_valid(task.subtasks, OFFICE, at_maker, t0)  # make waits: nothing runs
    assert feasible(waiting)
    planned_end = next(e.end_s for e in waiting.entries if e.subtask_id == make.id)
    # make runs as planned; the layer solves again ``into`` seconds after it started
    state = msgspec.structs.replace(at_maker, running=running(make, t0, planned_end))
    now = t0 + into
    under_way = solve_valid(task.subtasks, OFFICE, state, now)
    assert feasible(under_way), under_way.detail  # as the waiting one is
    (entry,) = under_way.entries
    assert (
        entry.subtask_id == deliver.id and entry.start_s == planned_end and entry.end_s == planned_end + 360
    )


def test_the_grid_follows_the_running_end_and_the_objective_counts_from_it():
    task = drink("Bob")
    make, _ = task.subtasks
    state = RobotState(location="CoffeeMaker", running=running(make, 0, 307))
    reply = scheduled(solve_valid(task.subtasks, OFFICE, state, 100))
    assert reply.now_s == 307 - 4 * 60  # unit 0, up to one unit before now: 307 s is on the grid
    assert reply.objective == 9 * ((667 - reply.now_s) // 60)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(tasks=POOL_TASKS, t0=st.integers(0, 3000), unit=st.sampled_from([60, 60, 30, 45]),
       cooldown=st.integers(300, 900), into=st.floats(0, 1))  # fmt: skip
def test_starting_a_subtask_never_turns_a_feasible_pool_infeasible(tasks, t0, unit, cooldown, into):
    """Solve with the robot idle; start the first subtask as planned (it runs to
    plan: it ends when planned); solve again at any second while it runs: a
    plan still exists."""
    subtasks: list[Subtask] = []
    for k, (who, start, span, priority, room) in enumerate(tasks):
        if who == "goto":
            request = TaskRequest(type="GoTo", owner="x", earliest_start_s=t0 + start,
                                  latest_end_s=t0 + start + span, priority=priority, params={"room": room})  # fmt: skip
        else:
            request = TaskRequest(type="DeliverDrink", owner=who, earliest_start_s=t0 + start,
                                  latest_end_s=t0 + start + span, priority=priority, params={"person": who})  # fmt: skip
        made = find_catalog().decompose(request, f"t{k}", OFFICE)
        subtasks += [msgspec.structs.replace(s, cooldown_s=cooldown) if s.cooldown_s else s for s in made]
    options = SolveOptions(time_unit_s=unit, time_limit_s=5.0)
    idle = RobotState(location="Home")
    first = solve_valid(subtasks, OFFICE, idle, t0, options)
    if not feasible(first):
        return
    head = first.entries[0]
    sub = next(s for s in subtasks if s.id == head.subtask_id)
    now = head.start_s + int(into * (head.end_s - head.start_s - 1))
    state = msgspec.structs.replace(idle, running=running(sub, head.start_s, head.end_s))
    again = solve_valid(subtasks, OFFICE, state, now, options)
    assert feasible(again), again


@pytest.mark.slow
@pytest.mark.parametrize(("size", "kind"), [(100, "wide"), (200, "wide")])
def test_a_large_pool_gets_a_schedule(size, kind):
    pool = GEN.pool(size, 3, kind)
    reply = solve_valid(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions(time_limit_s=4))
    assert isinstance(reply, TimeLimitFeasible) and len(reply.entries) == size
    assert reply.method in ("heuristic", "neighbourhood", "search")


def test_earliest_start_makes_the_robot_wait(office):
    r = solve_valid([sub("a", "Home", (10, 30), op=2)], office, HOME)
    assert isinstance(r, Optimal)
    assert times(r) == {"a": (10, 12)}


def test_travel_from_the_origin_happens_inside_the_first_subtask(office):
    # Home -> Corridor1 -> Elevator1 -> Elevator2 -> Corridor2 -> Lab: 1+1+2+1+2 = 7 min
    r = solve_valid([sub("a", "Lab", (0, 60), op=3)], office, HOME)
    assert times(r) == {"a": (0, 10)}


def test_travel_between_start_and_end_location_is_inside_the_subtask(office):
    # an escort from the Lobby to Office101: Lobby -> Corridor1 -> Office101 = 4 min inside it
    r = solve_valid([sub("a", "Lobby", (0, 60), op=1, end="Office101")], office, HOME)
    # Home -> Lobby 3 min, then 1 min operation and 4 min walking
    assert times(r) == {"a": (0, 8)}


def test_the_robot_starts_where_it_is(office):
    r = solve_valid([sub("a", "Lab", (0, 60), op=3)], office, RobotState(location="Lab"))
    assert times(r) == {"a": (0, 3)}


def test_latest_end_forces_an_order_priority_would_not_choose(office):
    # b is worth far more and close by, but a's deadline only holds if a goes first
    a = sub("a", "Kitchen", (0, 3), op=1, prio=1)
    b = sub("b", "Home", (0, 60), op=1, prio=10)
    r = solve_valid([a, b], office, HOME)
    assert order(r) == ["a", "b"]
    assert times(r) == {"a": (0, 3), "b": (3, 6)}


def test_priority_decides_when_windows_allow_either_order(office):
    a = sub("a", "Office101", (0, 60), op=2, prio=1)
    b = sub("b", "Office102", (0, 60), op=2, prio=9)
    r = solve_valid([a, b], office, HOME)
    assert order(r) == ["b", "a"]


def test_a_dependency_orders_the_subtasks(office):
    # drop is worth more and could go first, but it depends on the pick-up
    pick = sub("t.pick", "MailRoom", (0, 60), op=1, prio=1)
    drop = sub("t.drop", "Home", (0, 60), op=1, prio=50, depends_on="t.pick")
    r = solve_valid([drop, pick], office, HOME)
    assert order(r) == ["t.pick", "t.drop"]
    t = times(r)
    assert t["t.pick"][1] <= t["t.drop"][0]


def test_a_cooldown_delays_the_make_step(office):
    # the hand-over cannot start before minute 20 and must end within 6 min of
    # the coffee being made, so the coffee is made late, not as early as it could be
    make = sub("c.make", "CoffeeMaker", (0, 60), op=5, prio=1)
    hand = sub("c.give", "Office101", (20, 60), op=1, prio=1, depends_on="c.make", cooldown_s=6)
    r = solve_valid([make, hand], office, HOME)
    t = times(r)
    assert t["c.give"][0] == 20
    assert t["c.give"][1] - t["c.make"][1] <= 6
    assert t["c.make"][1] > 8  # a forward pass would end it at 3 + 5 = 8


def test_a_cooldown_too_short_for_the_trip_is_infeasible(office):
    # CoffeeMaker -> Office103 is 6 min, + 1 min hand-over > 5 min cool-down
    make = sub("c.make", "CoffeeMaker", (0, 60), op=5)
    hand = sub("c.give", "Office103", (0, 60), op=1, depends_on="c.make", cooldown_s=5)
    r = solve_valid([make, hand], office, HOME)
    assert isinstance(r, Infeasible)


def test_a_running_subtask_is_fixed_first(office):
    running = RunningSubtask(
        subtask_id="busy", started_at_s=0, expected_end_s=5 * MIN, end_location="Office101"
    )
    state = RobotState(location="Corridor1", running=running)
    r = solve_valid([sub("a", "Office101", (0, 60), op=2)], office, state)
    assert times(r) == {"a": (5, 7)}


def test_the_cooldown_of_a_completed_dependency_still_binds(office):
    hand = sub("c.give", "Office101", (0, 60), op=1, depends_on="c.make", cooldown_s=4)
    robot = RobotState(location="CoffeeMaker")
    # made at minute 0; the trip takes 4 min + 1 min hand-over: 5 > 4
    assert isinstance(plan([hand], office, robot, 0, completed={"c.make": 0}), Infeasible)
    relaxed = msgspec.structs.replace(hand, cooldown_s=6 * MIN)
    r = solve_valid([relaxed], office, robot, 0, completed={"c.make": 0})
    assert times(r) == {"c.give": (0, 5)}


def test_a_blocked_path_changes_travel_times(office):
    lab = [sub("a", "Lab", (0, 60), op=1)]
    assert times(solve_valid(lab, office, HOME)) == {"a": (0, 8)}
    blocked = RobotState(location="Home", blocked_paths=[Path(a="Elevator2", b="Elevator1")])
    # by the stairs: Home -> Corridor1 1, stairs 6, Corridor2 -> Lab 2
    assert times(solve_valid(lab, office, blocked)) == {"a": (0, 10)}


def test_a_transition_time_separates_consecutive_subtasks(office):
    a = sub("a", "Home", (0, 60), op=2, prio=2)
    b = sub("b", "Home", (0, 60), op=2, prio=1)
    assert times(solve_valid([a, b], office, HOME)) == {"a": (0, 2), "b": (2, 4)}
    opts = SolveOptions(transition_s=60)
    assert times(solve_valid([a, b], office, HOME, options=opts)) == {"a": (0, 2), "b": (3, 5)}


def test_times_are_counted_from_now(office):
    r = scheduled(solve_valid([sub("a", "Home", (0, 600), op=2)], office, HOME, now_s=7200))
    assert times(r) == {"a": (120, 122)}
    assert r.objective == 2  # ends two units after now


def test_the_time_unit_is_a_setting(office):
    # 90 s of operation is two minutes at a 60 s step, and exactly 90 s at a 30 s step
    s = Subtask(
        id="a", task_id="a", type="Test", owner="o", start_location="Home", end_location="Home",
        earliest_start_s=0, latest_end_s=600, priority=1, operation_s=90,
    )  # fmt: skip
    assert scheduled(solve_valid([s], office, HOME)).entries[0].end_s == 120
    assert scheduled(solve_valid([s], office, HOME, options=SolveOptions(time_unit_s=30))).entries[0].end_s == 90


@pytest.mark.slow
def test_the_morning_pool_search_and_mip_agree():
    # the slides' formulation needs about 20 s to prove this one: the oracle
    # tests compare it on smaller pools; here the search and the MIP meet
    pool = load_pool(POOLS / "morning.toml")
    searched = solve_pool(pool, SolveOptions(time_limit_s=60))
    mip = solve_pool(pool, SolveOptions(time_limit_s=60, search_share=0))
    assert isinstance(searched, Optimal) and isinstance(mip, Optimal)
    assert (searched.method, mip.method) == ("search", "mip")
    assert searched.objective == mip.objective == 1449


def test_the_slides_hot_coffee(coffee):
    r = solve_pool(coffee)
    assert isinstance(r, Optimal)
    # make: 3 min to the CoffeeMaker + 5 min; deliver: 4 min to Office101 + 1 min
    assert times(r) == {"coffee.make": (0, 8), "coffee.deliver": (8, 13)}
    assert r.objective == 10 * 8 + 10 * 13


def test_proven_infeasible():
    r = solve_pool(load_pool(POOLS / "infeasible.toml"))
    assert isinstance(r, Infeasible)
    assert entries_of(r) == []


def test_check_failed_names_the_subtask_and_the_numbers(office):
    r = plan([sub("tight", "Lab", (0, 60), op=3), sub("small", "Home", (10, 12), op=5)], office, HOME, 0)
    assert isinstance(r, CheckFailed)
    assert [(e.code, e.where) for e in r.errors] == [("window_too_small", "subtask small")]
    # said in seconds and mission times (people read it as a cancellation's reason), never in units
    assert r.errors[0].detail == (
        "the window is too small: from its earliest start, mission 10:00, operation 300 s + travel 0 s "
        "end at mission 15:00, after its latest end, mission 12:00 (the scheduler counts in steps of 60 s)"
    )


def test_check_failed_on_a_cooldown_shorter_than_the_subtask(office):
    make = sub("c.make", "CoffeeMaker", (0, 60), op=5)
    walk = sub("c.walk", "Lobby", (0, 60), op=2, end="Office101", depends_on="c.make", cooldown_s=3)
    r = plan([make, walk], office, HOME, 0)
    assert isinstance(r, CheckFailed)
    assert r.errors[0].code == "cooldown_too_short" and r.errors[0].where == "subtask c.walk"


def test_check_failed_on_a_window_already_passed(office):
    r = plan([sub("late", "Home", (0, 10), op=2)], office, HOME, now_s=9 * MIN)
    assert isinstance(r, CheckFailed)
    assert r.errors[0].code == "window_passed"


@pytest.mark.slow  # it waits for its time limit
def test_time_limit_with_a_solution():
    # the MIP alone, on a pool it cannot prove in a second (nor in ten)
    pool = PoolGenerator().pool(30, 0, "wide")
    r = solve_valid(pool.subtasks, pool.map, pool.state, 0, SolveOptions(time_limit_s=3.0, search_share=0))
    # the reply is the better of the MIP's incumbent and the start it was given
    assert isinstance(r, TimeLimitFeasible) and r.method in ("mip", "heuristic")
    assert r.entries and r.gap is not None and r.gap > 0


def test_time_limit_without_a_solution():
    pool = PoolGenerator().pool(50, 0, "wide")
    r = plan(
        pool.subtasks,
        pool.map,
        pool.state,
        0,
        SolveOptions(time_limit_s=0.2, warm_start=False, search_share=0),
    )
    assert isinstance(r, NoSolutionInTime)
    assert entries_of(r) == []


def test_minimum_gap_reached():
    pool = PoolGenerator().pool(15, 0, "wide")
    r = solve_valid(
        pool.subtasks, pool.map, pool.state, 0, SolveOptions(gap=0.99, time_limit_s=30, search_share=0)
    )
    assert isinstance(r, GapReached)
    assert r.gap is not None and 0 < r.gap <= 0.99


def test_a_solver_failure_is_an_outcome_not_a_crash(office, monkeypatch):
    def broken(*_args, **_kw):
        raise RuntimeError("HiGHS exploded")

    monkeypatch.setattr(mip, "build", broken)
    r = plan([sub("a", "Home", (0, 60))], office, HOME, 0, SolveOptions(search_share=0))
    assert isinstance(r, SolverError)
    assert "HiGHS exploded" in r.detail


def test_an_empty_pool_is_trivially_optimal(office):
    r = plan([], office, HOME, 0)
    assert isinstance(r, Optimal) and r.objective == 0 and entries_of(r) == []


def test_a_transition_follows_the_running_subtask_and_a_fixed_dependency(office):
    running = RunningSubtask(
        subtask_id="c.make", started_at_s=0, expected_end_s=8 * MIN, end_location="CoffeeMaker"
    )
    state = RobotState(location="CoffeeMaker", running=running)
    hand = sub("c.give", "Office101", (0, 60), op=1, depends_on="c.make", cooldown_s=7)
    r = solve_valid([hand], office, state, 0, SolveOptions(transition_s=60))
    # free at 8 + 1 transition, 4 min to Office101 and 1 min hand-over: 9..14, 6 min after the make
    assert times(r) == {"c.give": (9, 14)}
    tight = msgspec.structs.replace(hand, cooldown_s=5 * MIN)
    assert isinstance(plan([tight], office, state, 0, SolveOptions(transition_s=60)), Infeasible)


def test_a_failure_in_the_search_is_an_outcome_too(office, monkeypatch):
    def broken(*_args, **_kw):
        raise RecursionError("too deep")

    monkeypatch.setattr(solve, "search", broken)
    r = plan([sub("a", "Home", (0, 60))], office, HOME, 0)
    assert isinstance(r, SolverError) and "too deep" in r.detail


def test_a_solve_request_passes_its_hint_on(monkeypatch):
    from opportune.components.scheduler import solve_request
    from opportune.schemas.solve import SolveRequest

    seen = []
    real = heuristic.initial_order

    def spy(p, budget_s=0.25, hint=None, **kw):
        seen.append([p.subtasks[k].id for k in hint or []])
        return real(p, budget_s, hint, **kw)

    monkeypatch.setattr(heuristic, "initial_order", spy)
    pool = GEN.pool(6, 0, "office")
    order = [s.id for s in reversed(pool.subtasks)]
    reply = solve_request(SolveRequest(map=pool.map, subtasks=pool.subtasks, state=pool.state, now_s=0, hint=order))
    assert isinstance(reply, Optimal)
    assert seen == [order]


def test_a_mip_that_cannot_be_set_up_in_time_leaves_the_start_as_the_answer(pool, monkeypatch):
    monkeypatch.setattr(solve_module, "MIP_SETUP_S_PER_PAIR", 1000.0)  # as if the pool were huge
    options = SolveOptions(time_limit_s=1.0, search_share=0.0)  # no search: the MIP would be next
    reply = plan(pool.subtasks, pool.map, pool.state, 0, options)
    assert isinstance(reply, TimeLimitFeasible) and reply.method == "heuristic"
    assert "no time for the MIP" in reply.detail
    assert validate(pool.subtasks, pool.map, pool.state, 0, reply.entries) == []


def test_without_a_start_there_is_no_late_answer_but_no_schedule_in_time(pool, monkeypatch):
    monkeypatch.setattr(solve_module, "MIP_SETUP_S_PER_PAIR", 1000.0)
    options = SolveOptions(time_limit_s=1.0, search_share=0.0, warm_start=False)
    reply = plan(pool.subtasks, pool.map, pool.state, 0, options)
    assert isinstance(reply, NoSolutionInTime) and entries_of(reply) == []
    assert "no time for the MIP" in reply.detail


def test_an_ordinary_pool_still_goes_to_the_mip(pool):
    options = SolveOptions(time_limit_s=5.0, search_share=0.0)
    reply = plan(pool.subtasks, pool.map, pool.state, 0, options)
    assert reply.method == "mip" and isinstance(reply, Optimal | GapReached)
    assert validate(pool.subtasks, pool.map, pool.state, 0, reply.entries) == []


@pytest.mark.slow  # it waits for most of its time limit
def test_a_solve_whose_searches_end_before_the_limit_says_so(monkeypatch):
    # the neighbourhood search at a local optimum of every window (as it comes, on some large
    # pools, at long limits): the reply comes early, and its detail says why, not "time limit" alone
    calls: list[int] = []

    def at_a_local_optimum(p, order, deadline, **kwargs):
        calls.append(len(order))
        return list(order)

    monkeypatch.setattr(neighbourhood, "improve", at_a_local_optimum)
    pool = PoolGenerator().pool(50, 1, "wide", feasible=True)
    reply = plan(pool.subtasks, pool.map, pool.state, 0, SolveOptions(time_limit_s=4.0))
    assert len(calls) == 2  # the first local optimum, then the wider windows
    assert isinstance(reply, TimeLimitFeasible), reply
    assert reply.detail.startswith("the searches ended at "), reply.detail
    assert ("of the 4 s limit: the neighbourhood search found no better order of any window it tries; "
            "the MIP is skipped") in reply.detail
    assert reply.build_time_s + reply.solve_time_s < 4.0 - solve_module.EARLY_END_S
    assert validate(pool.subtasks, pool.map, pool.state, 0, reply.entries) == []


def test_the_mip_keeps_a_bound_proven_before_it_when_its_own_would_end_lower(monkeypatch):
    """At 16 subtasks both the route bound (from 16) and the MIP (to 16) run: the search's floor,
    raised by the route bound, was dropped when the MIP ran, and a reply out of time carried
    HiGHS's own bound, lower (6 849 against 7 311 here, 1 s). The floor is now HiGHS's cut and
    the reply's bound; HiGHS stands in here, ending at once with a bound below it."""
    from opportune.components.scheduler.preprocess import derive
    from opportune.components.scheduler.problem import build_problem
    from opportune.components.scheduler.route_bound import tuned

    pool = PoolGenerator().pool(16, 0, "wide", feasible=True)
    options = SolveOptions(time_limit_s=1.0)
    p = build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, options)
    facts = derive(p)
    routes = tuned(p, facts, None, 1e9)
    assert routes is not None and routes.root is not None
    floor = int(routes.root)
    assert floor > solve_module._root_bound(p, facts)  # the travel between rooms raises it
    cuts: list[int | None] = []

    def highs(*args: object, lower_bound: int | None = None, **kwargs: object) -> mip.MipOutcome:
        cuts.append(lower_bound)
        return mip.MipOutcome(status="time_limit", order=None, bound=floor - 500.0, build_time_s=0.0, solve_time_s=0.5)

    monkeypatch.setattr(solve_module, "run_mip", highs)
    start = solve_module._Best(p)
    start.offer(heuristic.dispatch(p), "heuristic")
    t0 = time.perf_counter()
    reply = solve_module._solve_mip(p, options, facts, start, t0, t0 + 1.0, floor)
    assert cuts == [floor]  # HiGHS is given it
    assert isinstance(reply, TimeLimitFeasible) and reply.bound == floor, reply
    assert validate(pool.subtasks, pool.map, pool.state, pool.now_s, reply.entries) == []
    assert reply.objective >= floor


def test_a_mip_that_stops_with_an_error_is_said_as_such_beside_the_searches_schedule(monkeypatch):
    """HiGHS ending with an unexpected status while a schedule is known: the reply kept the
    schedule (right) and said "the MIP found nothing better in 10 s", as if the limit had come."""
    pool = load_pool(POOLS / "coffee.toml")
    failed = mip.MipOutcome(status="error: HiGHS ended with kSolveError", order=None, bound=None,
                            build_time_s=0.01, solve_time_s=0.2)  # fmt: skip
    monkeypatch.setattr(solve_module, "run_mip", lambda *args, **kwargs: failed)
    monkeypatch.setattr(solve_module, "_mip_can_pay_off", lambda p: True)
    options = SolveOptions(time_limit_s=2.0, search_share=0.0)  # the MIP alone, after the start's heuristics
    reply = solve_valid(pool.subtasks, pool.map, pool.state, pool.now_s, options)
    assert isinstance(reply, TimeLimitFeasible), reply
    said = "the MIP stopped after 0.2 s (error: HiGHS ended with kSolveError): the best found before it"
    assert reply.detail.startswith(said), reply.detail
