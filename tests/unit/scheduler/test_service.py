"""The window on the service start (``earliest_service_s``, ``latest_service_s``): the robot may arrive
early and wait, and must have arrived by the latest service start.  In the problem, the checks, the
search, the MIP and the oracle; a pool without one is solved as before; every schedule solved here
goes through the independent validator (``solve_valid``)."""

from __future__ import annotations

import random

import msgspec
import pytest

from opportune.components.domain.building import find_map
from opportune.components.domain.subtasks import check_subtasks
from opportune.components.scheduler import heuristic, plan
from opportune.components.scheduler.problem import build_problem
from opportune.components.scheduler.timing import cost, earliest_times
from opportune.components.verify.oracle import oracle
from opportune.schemas.solve import CheckFailed, Infeasible, Optimal, Scheduled, SolveOptions
from opportune.schemas.state import RobotState
from opportune.schemas.task import Subtask
from tests.conftest import solve_valid
from tests.unit.scheduler.orders import GEN

OFFICE = find_map("office")
HOME = RobotState(location="Home")
EXACT = SolveOptions(time_limit_s=10, time_unit_s=1)


def visit(sid: str, where: str, start: int = 0, end: int = 7200, op: int = 60, **kw: object) -> Subtask:
    return Subtask(id=sid, task_id=f"t-{sid}", type="Visit", owner="Alice", start_location=where,
                   end_location=where, earliest_start_s=start, latest_end_s=end, priority=1, operation_s=op,
                   **kw)  # type: ignore[arg-type]  # fmt: skip


def test_a_pool_without_a_service_window_is_the_problem_it_was():
    pool = GEN.pool(8, 0, "wide")
    p = build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions())
    assert p.ready == () and p.serve_by == ()
    assert all(p.earliest_end(k) == p.wmin[k] + p.min_duration(k) for k in range(p.n))


def test_the_robot_arrives_early_and_waits_for_the_ready_time():
    # Home -> Corridor1 -> Lobby -> Reception: 240 s; the service may not start before 1000 s
    sub = visit("reception", "Reception", earliest_service_s=1000)
    reply = solve_valid([sub], OFFICE, HOME, 0, EXACT)
    assert isinstance(reply, Optimal)
    (entry,) = reply.entries
    assert entry.start_s == 0 and entry.end_s == 1000 + 60  # set off at once, wait there, serve at 1000
    assert reply.objective == 1060


def test_a_latest_service_start_decides_the_order():
    # Home -> Office101 180 s, Home -> Lab 420 s; the lab one must be served by 450 s, so it goes first though the
    # office one is nearer and would otherwise come first (the lab's end counts more).
    near = visit("near", "Office101")
    far = visit("far", "Lab", latest_service_s=450)
    free = solve_valid([near, visit("far", "Lab")], OFFICE, HOME, 0, EXACT)
    assert isinstance(free, Optimal) and [e.subtask_id for e in free.entries] == ["near", "far"]
    bound = solve_valid([near, far], OFFICE, HOME, 0, EXACT)
    assert isinstance(bound, Optimal) and [e.subtask_id for e in bound.entries] == ["far", "near"]
    mip = solve_valid([near, far], OFFICE, HOME, 0, msgspec.structs.replace(EXACT, search_share=0))
    assert isinstance(mip, Optimal) and mip.method == "mip" and mip.objective == bound.objective


def test_no_order_meets_two_latest_service_starts_far_apart():
    a = visit("a", "Lab", latest_service_s=500)
    b = visit("b", "Reception", latest_service_s=300)
    reply = solve_valid([a, b], OFFICE, HOME, 0, EXACT)
    assert isinstance(reply, Infeasible)
    mip = solve_valid([a, b], OFFICE, HOME, 0, msgspec.structs.replace(EXACT, search_share=0))
    assert isinstance(mip, Infeasible)


def test_a_service_window_that_is_no_window_is_refused_with_its_place():
    errors = check_subtasks([visit("a", "Lab", earliest_service_s=900, latest_service_s=600),
                             visit("b", "Lab", start=1000, latest_service_s=600)], OFFICE)  # fmt: skip
    assert {(e.code, e.where) for e in errors} == {
        ("reversed_service_window", "subtasks[0] (a).latest_service_s"),
        ("service_before_window", "subtasks[1] (b).latest_service_s"),
    }
    reply = plan([visit("a", "Lab", end=1000, earliest_service_s=990)], OFFICE, HOME, 0, EXACT)
    assert isinstance(reply, CheckFailed) and reply.errors[0].code == "window_too_small"
    assert "earliest service start" in reply.errors[0].detail
    late = plan([visit("a", "Lab", latest_service_s=100)], OFFICE, HOME, 200, EXACT)
    assert isinstance(late, CheckFailed) and late.errors[0].code == "service_window_passed"


def _with_service_windows(subtasks: list[Subtask], seed: int) -> list[Subtask]:
    """Service windows drawn inside each window: some ready times, some latest service starts."""
    rng = random.Random(seed)
    out = []
    for s in subtasks:
        span = s.latest_end_s - s.earliest_start_s
        ready = s.earliest_start_s + rng.randrange(span // 2) if rng.random() < 0.5 else None
        by = None
        if rng.random() < 0.4:
            by = max(ready or 0, s.earliest_start_s) + rng.randrange(max(1, span // 2), span + 1)
        out.append(msgspec.structs.replace(s, earliest_service_s=ready, latest_service_s=by))
    return out


CASES = [(size, seed, kind) for kind in ("office", "wide") for size in (5, 6, 7) for seed in range(4)]


@pytest.mark.parametrize(("size", "seed", "kind"), CASES, ids=[f"{k}-{n}-{s}" for n, s, k in CASES])
def test_search_mip_and_oracle_agree_with_service_windows(size, seed, kind):
    pool = GEN.pool(size, seed, kind)
    subtasks = _with_service_windows(pool.subtasks, seed)
    options = SolveOptions(time_limit_s=20)
    p = build_problem(subtasks, pool.map, pool.state, pool.now_s, options)
    exact = oracle(p)
    args = (subtasks, pool.map, pool.state, pool.now_s)
    searched = solve_valid(*args, options)
    mip = solve_valid(*args, msgspec.structs.replace(options, search_share=0))
    if exact.cost is None:
        assert not isinstance(searched, Scheduled) and not isinstance(mip, Scheduled)
        return
    assert isinstance(searched, Optimal) and searched.objective == exact.cost
    assert isinstance(mip, Optimal) and mip.objective == exact.cost
    # the scheduler's own timing of the oracle's order agrees with the oracle's
    times = earliest_times(p, list(exact.order))
    assert times is not None and cost(p, list(exact.order), times[1]) == exact.cost


def test_the_start_meets_service_windows_or_says_none():
    pool = GEN.pool(30, 1, "office")
    subtasks = _with_service_windows(pool.subtasks, 1)
    p = build_problem(subtasks, pool.map, pool.state, pool.now_s, SolveOptions())
    found = heuristic.initial_order(p, 1.0, repair_s=2.0)
    if found is not None:
        assert earliest_times(p, found[0]) is not None


def test_the_reply_says_when_its_first_schedule_was_found():
    pool = GEN.pool(10, 0, "office")
    reply = solve_valid(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions(time_limit_s=5))
    assert isinstance(reply, Scheduled) and reply.first_schedule_s is not None
    assert 0 <= reply.first_schedule_s <= reply.build_time_s + reply.solve_time_s + 1e-3


def test_a_persons_not_before_in_a_request_is_kept_by_the_schedule_and_the_robot(office, monkeypatch):
    """A visitor at the lobby, not before 1000 s: the request's service window reaches the
    escort's meeting, every schedule the task layer is given passes the validator, and the robot,
    there long before, waits and meets the visitor at 1000 s (the 60 s meeting done at 1060 s)."""
    from opportune.components.scheduler import solve_request
    from opportune.components.verify.validator import validate_reply
    from opportune.schemas.requests import Accepted
    from opportune.schemas.solve import SolveRequest
    from opportune.schemas.state import FinishedSubtask
    from opportune.schemas.task import TaskRequest
    from tests.unit import cores

    replies = []

    def checked(request: SolveRequest):
        reply = solve_request(request)
        if isinstance(reply, Scheduled) and reply.entries:
            assert validate_reply(request.subtasks, request.map, request.state, request.now_s, reply,
                                  completed=request.completed) == []  # fmt: skip
        replies.append(reply)
        return reply

    monkeypatch.setattr(cores, "solve_request", checked)
    world = cores.World(office)
    visitor = TaskRequest(type="Escort", owner="Heidi", latest_end_s=3000, earliest_service_s=1000,
                          params={"person": "Bob", "from": "Lobby", "to": "Lab"})  # fmt: skip
    assert isinstance(world.submit(visitor), Accepted)
    finished: list[FinishedSubtask] = []
    while world.now < 2000:
        world.run(world.now + 1)
        done = world.robot.finished
        if done is not None and done not in finished:
            finished.append(done)
    assert replies and any(isinstance(r, Scheduled) for r in replies)
    meet = next(f for f in finished if f.subtask_id.endswith(".meet"))
    assert (meet.outcome, meet.t_s) == ("done", 1060)
    assert world.robot.location == "Lab" and any(f.subtask_id.endswith(".walk") and f.outcome == "done" for f in finished)


def test_the_repair_starts_from_the_ready_times_too():
    # every window on the subtask the same: the service windows alone tell an order, and the ready times
    # another than the latest service starts (which the latest ends already follow)
    places = ["Lab", "Office101", "Reception", "Kitchen", "Office102"]
    ready = [1200, 0, 2400, 600, 1800]
    subs = [visit(f"v{i}", where, earliest_service_s=r, latest_service_s=6000 - 300 * i)
            for i, (where, r) in enumerate(zip(places, ready, strict=True))]  # fmt: skip
    p = build_problem(subs, OFFICE, HOME, 0, SolveOptions())
    starts = heuristic.closest_orders(p)
    by_ready = sorted(range(p.n), key=lambda k: p.ready[k])
    assert by_ready == [1, 3, 0, 4, 2]
    assert by_ready in starts
    assert sorted(range(p.n), key=lambda k: p.serve_by[k] or 0) in starts
