"""Soft time windows in the scheduler (components/scheduler/soft.py): a latest end that may be passed, at a cost
per minute late; the MIP and the exact search reach the oracle's optimum with them."""

from __future__ import annotations

import random

import msgspec
import pytest

from opportune.components.bench.generate import PoolClass, PoolGenerator
from opportune.components.domain.building import find_map
from opportune.components.domain.catalog import find_catalog
from opportune.components.scheduler import plan
from opportune.components.scheduler.problem import build_problem
from opportune.components.verify.oracle import oracle
from opportune.schemas.solve import Infeasible, Optimal, SolveOptions
from opportune.schemas.state import RobotState
from opportune.schemas.task import Subtask, TaskRequest
from tests.conftest import scheduled, solve_valid

GEN = PoolGenerator()


MIN = 60


HOME = RobotState(location="Home")


def soften(subtasks: list[Subtask], seed: int) -> list[Subtask]:
    """Make about half the tasks soft: their latest end moves much earlier (so
    keeping it is often impossible), their old latest end becomes the hard end
    (so the planted schedule still fits), at a random cost per minute late."""
    rng = random.Random(seed)
    tasks = sorted({s.task_id for s in subtasks})
    soft = {t: rng.randint(1, 5) for t in tasks if rng.random() < 0.6}
    out = []
    for s in subtasks:
        if s.task_id not in soft:
            out.append(s)
            continue
        span = s.latest_end_s - s.earliest_start_s
        early = s.earliest_start_s + max(MIN, span // 4 // MIN * MIN)
        out.append(
            msgspec.structs.replace(
                s, latest_end_s=early, late_cost_per_min=soft[s.task_id], latest_end_hard_s=s.latest_end_s
            )
        )
    return out


KINDS: tuple[PoolClass, ...] = ("office", "wide")
CASES = [(size, seed, kind) for kind in KINDS for size in (3, 4, 5, 6, 7) for seed in range(4)]


def sub(sid, loc, window, op=1, **kw):
    return Subtask(
        id=sid,
        task_id=sid.split(".")[0],
        type="Visit",
        owner="Alice",
        start_location=loc,
        end_location=loc,
        earliest_start_s=window[0] * MIN,
        latest_end_s=window[1] * MIN,
        priority=kw.pop("priority", 1),
        operation_s=op * MIN,
        **kw,
    )


@pytest.fixture
def office():
    return find_map("office")


@pytest.mark.parametrize(("size", "seed", "kind"), CASES, ids=[f"{k}-{n}-{s}" for n, s, k in CASES])
def test_the_mip_and_the_search_reach_the_oracle_with_soft_windows(size, seed, kind):
    pool = GEN.pool(size, seed, kind)
    subtasks = soften(pool.subtasks, seed)
    exact = oracle(build_problem(subtasks, pool.map, pool.state, pool.now_s, SolveOptions()))
    assert exact.cost is not None, "the hard ends are the planted windows: a schedule exists"
    for options in (
        SolveOptions(time_limit_s=60),  # the exact search
        SolveOptions(time_limit_s=60, search_share=0),  # the MIP alone
        SolveOptions(time_limit_s=60, model="paper"),  # the slides' formulation
    ):
        reply = solve_valid(subtasks, pool.map, pool.state, pool.now_s, options)
        assert isinstance(reply, Optimal), options
        assert reply.objective == exact.cost, options


def test_enough_soft_cases_are_late():
    late = 0
    for size, seed, kind in CASES:
        pool = GEN.pool(size, seed, kind)
        subtasks = soften(pool.subtasks, seed)
        reply = scheduled(plan(subtasks, pool.map, pool.state, pool.now_s, SolveOptions(time_limit_s=60)))
        late += any(e.late_s > 0 for e in reply.entries)
    assert late >= len(CASES) // 4, "the comparison should cover pools that end late"


def test_a_soft_window_is_passed_when_that_costs_less_and_the_reply_says_by_how_much(office):
    # two 10-minute visits in the same room, both due by minute 12: one must be late
    urgent = sub("a.v", "Home", (0, 12), op=10, priority=5)
    patient = sub("b.v", "Home", (0, 12), op=10, priority=1, late_cost_per_min=1)
    reply = solve_valid([urgent, patient], office, HOME, 0)
    assert isinstance(reply, Optimal)
    ends = {e.subtask_id: (e.end_s // MIN, e.late_s // MIN) for e in reply.entries}
    assert ends == {"a.v": (10, 0), "b.v": (20, 8)}
    assert reply.objective == 5 * 10 + 1 * 20 + 1 * 1 * 8
    # hard, the same pool has no schedule at all
    hard = msgspec.structs.replace(patient, late_cost_per_min=None)
    assert isinstance(plan([urgent, hard], office, HOME, 0), Infeasible)


def test_a_soft_window_is_never_passed_beyond_its_hard_end(office):
    urgent = sub("a.v", "Home", (0, 12), op=10, priority=5)
    capped = sub("b.v", "Home", (0, 12), op=10, late_cost_per_min=1, latest_end_hard_s=18 * MIN)
    assert isinstance(plan([urgent, capped], office, HOME, 0), Infeasible)


def test_lateness_is_weighed_by_priority_and_cost(office):
    # the dearer lateness goes first, even at a lower priority
    cheap = sub("a.v", "Home", (0, 10), op=10, priority=3, late_cost_per_min=1)
    dear = sub("b.v", "Home", (0, 10), op=10, priority=1, late_cost_per_min=10)
    reply = scheduled(solve_valid([cheap, dear], office, HOME, 0))
    assert [e.subtask_id for e in reply.entries] == ["b.v", "a.v"]


def test_a_hot_drinks_cool_down_stays_hard_under_a_soft_window(office):
    catalog = find_catalog()
    request = TaskRequest(
        type="DeliverDrink", owner="Alice", latest_end_s=8 * MIN, late_cost_per_min=1, params={"person": "Alice"}
    )
    make, deliver = catalog.decompose(request, "c", office)
    assert deliver.cooldown_s == 360 and deliver.late_cost_per_min == 1
    reply = scheduled(solve_valid([make, deliver], office, HOME, 0))
    times = {e.subtask_id: e.end_s for e in reply.entries}
    assert times["c.deliver"] - times["c.make"] <= deliver.cooldown_s
    assert any(e.late_s > 0 for e in reply.entries), "8 minutes cannot hold a 5-minute make and the delivery"


def test_a_soft_window_passed_while_a_subtask_runs_is_counted_on_the_reply_s_grid(office):
    """While a subtask runs the reply's unit 0 is its end less whole units (here 70 s for a
    solve at 100 s, the running subtask ending at 130 s), and the lateness is counted on that
    grid. The validator counted it from the moment of solving instead: one unit short, and it
    refused a right reply ("objective 5 != ... = 3 + lateness 1")."""
    from opportune.schemas.state import RunningSubtask

    state = RobotState(location="Home", running=RunningSubtask(
        subtask_id="r.v", started_at_s=40, expected_end_s=130, end_location="Home"))  # fmt: skip
    late = Subtask(id="b.v", task_id="b", type="Visit", owner="Alice", start_location="Home", end_location="Home",
                   earliest_start_s=0, latest_end_s=170, priority=1, operation_s=120, late_cost_per_min=1)  # fmt: skip
    reply = solve_valid([late], office, state, 100)
    assert isinstance(reply, Optimal) and reply.now_s == 70, reply
    (entry,) = reply.entries
    assert entry.end_s == 250 and entry.late_s == 80  # 130 + 120, after its latest end 170
