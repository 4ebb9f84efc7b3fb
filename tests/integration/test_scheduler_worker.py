"""The scheduler's worker processes (components/scheduler/worker.py) keep its time limit for any request it
accepts (issue 14): an overrunning solve stopped at its deadline with the best schedule found, none by
then said so, one that outgrows its memory failing alone."""

from __future__ import annotations

import math
import time

import pytest

from opportune.components.bench.limits_bench import grid, visits
from opportune.components.domain.building import find_map
from opportune.components.scheduler.worker import context, solve_before
from opportune.components.verify.validator import validate_reply
from opportune.schemas.map import Map
from opportune.schemas.solve import (
    Infeasible,
    NoSolutionInTime,
    Optimal,
    SolveOptions,
    SolveRequest,
    SolverError,
    TimeLimitFeasible,
    entries_of,
)
from opportune.schemas.state import RobotState
from opportune.schemas.task import Subtask

pytestmark = pytest.mark.slow  # every test here starts processes

OFFICE = find_map("office")


def request(building: Map, subtasks: list[Subtask], limit: float) -> SolveRequest:
    start = building.locations[0].name
    return SolveRequest(request_id="big", map=building, subtasks=subtasks, state=RobotState(location=start),
                        now_s=0, options=SolveOptions(time_limit_s=limit))  # fmt: skip


def test_an_overrunning_solve_is_stopped_at_its_deadline_with_the_best_schedule_found():
    # A deadline well before the solver's own time limit: whatever the solver does with
    # 400 subtasks and 30 s, it is stopped at 6 s, after its heuristic's start (a second
    # or so in, on a loaded machine).
    r = request(OFFICE, visits(OFFICE, 400), 30)
    reply = solve_before(r, time.monotonic() + 6, context("fork"), 3072)
    assert isinstance(reply, TimeLimitFeasible) and reply.method == "heuristic"
    assert "stopped" in reply.detail and reply.request_id == "big"
    assert len(reply.entries) == 400
    assert validate_reply(r.subtasks, r.map, r.state, r.now_s, reply) == []


def test_a_solve_with_no_schedule_by_its_deadline_says_so():
    tight = visits(OFFICE, 1000, latest=(3_600, 86_400))  # far more visits than a day holds
    reply = solve_before(request(OFFICE, tight, 1), time.monotonic() + 1.5, context("fork"), 3072)
    assert isinstance(reply, NoSolutionInTime | Infeasible)
    assert not entries_of(reply)


def test_a_solve_that_outgrows_its_memory_fails_alone():
    r = request(grid(50), visits(grid(50), 20), 30)  # 2500 locations: two travel matrices of 6.25 M entries
    reply = solve_before(r, time.monotonic() + 30.5, context("fork"), 160)
    assert isinstance(reply, SolverError) and reply.errors[0].code == "out_of_memory"
    assert "160 MB" in reply.detail


@pytest.mark.parametrize("kind", ["fork", "forkserver"])
def test_an_ordinary_solve_in_a_worker_is_the_solvers_own_reply(kind):
    from opportune.components.domain.pool import load_pool
    from tests.conftest import POOLS

    pool = load_pool(POOLS / "coffee.toml")
    r = SolveRequest(request_id="coffee", map=pool.map, subtasks=pool.subtasks, state=pool.state,
                     now_s=pool.now_s, options=pool.options)  # fmt: skip
    reply = solve_before(r, time.monotonic() + pool.options.time_limit_s + 1, context(kind), 3072)
    assert isinstance(reply, Optimal) and reply.objective == 210 and reply.request_id == "coffee"
    assert validate_reply(r.subtasks, r.map, r.state, r.now_s, reply) == []
    assert math.isfinite(reply.solve_time_s)
