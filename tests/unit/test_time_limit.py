"""The solver keeps its time limit: a MIP that cannot even be set up in the time
left is not started, and the start found before it is the answer (validated);
without a start, the answer is "no schedule in time", never a late one.

(How long replies take against the limit is measured by ``opportune bench
burst --limits``, not asserted here.)"""

from __future__ import annotations

import pytest

from opportune.components.bench.generate import PoolGenerator
from opportune.components.scheduler import plan
from opportune.components.scheduler import solve as solve_module
from opportune.components.verify.validator import validate
from opportune.schemas.solve import SolveOptions


@pytest.fixture
def pool():
    return PoolGenerator().pool(12, 3)


def test_a_mip_that_cannot_be_set_up_in_time_leaves_the_start_as_the_answer(pool, monkeypatch):
    monkeypatch.setattr(solve_module, "MIP_SETUP_S_PER_PAIR", 1000.0)  # as if the pool were huge
    options = SolveOptions(time_limit_s=1.0, search_share=0.0)  # no search: the MIP would be next
    reply = plan(pool.subtasks, pool.map, pool.state, 0, options)
    assert reply.solution_type == "time_limit_feasible" and reply.method == "heuristic"
    assert "no time for the MIP" in reply.detail
    assert validate(pool.subtasks, pool.map, pool.state, 0, reply.entries) == []


def test_without_a_start_there_is_no_late_answer_but_no_schedule_in_time(pool, monkeypatch):
    monkeypatch.setattr(solve_module, "MIP_SETUP_S_PER_PAIR", 1000.0)
    options = SolveOptions(time_limit_s=1.0, search_share=0.0, warm_start=False)
    reply = plan(pool.subtasks, pool.map, pool.state, 0, options)
    assert reply.solution_type == "time_limit_no_solution" and reply.entries == []
    assert "no time for the MIP" in reply.detail


def test_an_ordinary_pool_still_goes_to_the_mip(pool):
    options = SolveOptions(time_limit_s=5.0, search_share=0.0)
    reply = plan(pool.subtasks, pool.map, pool.state, 0, options)
    assert reply.method == "mip" and reply.solution_type in ("optimal", "gap_reached")
    assert validate(pool.subtasks, pool.map, pool.state, 0, reply.entries) == []
