"""The MIP (components/scheduler/mip.py) against the exact oracle on random small pools.

Both formulations must reach the oracle's optimum and be proven optimal, and every schedule must
pass the validator."""

from __future__ import annotations

import pytest

from opportune.components.bench.generate import PoolGenerator
from opportune.components.scheduler.problem import build_problem
from opportune.components.verify.oracle import oracle
from opportune.schemas.solve import Infeasible, Optimal, SolveOptions
from tests.conftest import solve_valid

CASES = [
    (size, seed, kind) for kind in ("office", "wide") for size in (2, 3, 4, 5, 6, 7) for seed in range(5)
]


GEN = PoolGenerator()


@pytest.mark.parametrize(("size", "seed", "kind"), CASES, ids=[f"{k}-{n}-{s}" for n, s, k in CASES])
def test_the_mip_reaches_the_exact_optimum(size, seed, kind):
    pool = GEN.pool(size, seed, kind)
    options = SolveOptions(time_limit_s=60)
    exact = oracle(build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, options))
    assert exact.cost is not None, "the generator plants a feasible schedule"
    for model in ("opportune", "paper"):
        reply = solve_valid(
            pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions(model=model, time_limit_s=60)
        )
        assert isinstance(reply, Optimal), model
        assert reply.objective == exact.cost, model


def test_enough_cases_are_compared():
    assert len(CASES) >= 50


def test_blind_windows_agree_on_feasibility_too():
    # windows drawn without planting, in a short horizon: some pools have no schedule
    from opportune.components.scheduler.checks import precheck

    outcomes = []
    for seed in range(16):
        pool = GEN.pool(5, seed, "office", feasible=False, horizon_min=40)
        options = SolveOptions(time_limit_s=60)
        problem = build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, options)
        if precheck(problem):
            continue
        exact = oracle(problem)
        reply = solve_valid(pool.subtasks, pool.map, pool.state, pool.now_s, options)
        if exact.cost is None:
            assert isinstance(reply, Infeasible), seed
        else:
            assert isinstance(reply, Optimal) and reply.objective == exact.cost, seed
        outcomes.append(exact.cost is None)
    assert any(outcomes) and not all(outcomes), "the draw should mix feasible and infeasible pools"
