"""The exact order search (components/scheduler/search.py) against the MIP, and warm starts.

The search runs beside the MIP (the model of record); where it proves an optimum the two must agree."""

from __future__ import annotations

import msgspec
import pytest

from opportune.components.scheduler import heuristic, neighbourhood
from opportune.components.scheduler.timing import cost, earliest_times
from opportune.components.verify.oracle import oracle
from opportune.schemas.solve import Optimal, SolveOptions
from tests.conftest import scheduled, solve_valid
from tests.unit.scheduler.orders import GEN, SMALL, problem_of

CASES = [(size, seed, kind) for kind in ("office", "wide") for size in (8, 10, 12) for seed in range(3)]
# the wide pools of 12 take seconds each: the slow tier's
MARKED = [pytest.param(*c, marks=pytest.mark.slow, id=f"{c[2]}-{c[0]}-{c[1]}") if c[0] == 12 and c[2] == "wide"
          else pytest.param(*c, id=f"{c[2]}-{c[0]}-{c[1]}") for c in CASES]  # fmt: skip


@pytest.mark.parametrize(("size", "seed", "kind"), SMALL, ids=[f"{k}-{n}-{s}" for n, s, k in SMALL])
def test_a_window_as_wide_as_the_pool_finds_the_exact_optimum(size, seed, kind):
    import time

    _, p = problem_of(size, seed, kind)
    exact = oracle(p)
    start = heuristic.initial_order(p, 1.0)
    assert start is not None and exact.cost is not None
    better = neighbourhood.improve(p, start[0], time.perf_counter() + 30, width=p.n)
    times = earliest_times(p, better)
    assert times is not None and cost(p, better, times[1]) == exact.cost


@pytest.mark.parametrize(("size", "seed", "kind"), MARKED)
def test_search_and_mip_agree(size, seed, kind):
    pool = GEN.pool(size, seed, kind)
    args = (pool.subtasks, pool.map, pool.state, pool.now_s)
    searched = solve_valid(*args, SolveOptions(time_limit_s=60))
    assert isinstance(searched, Optimal) and searched.method == "search"
    mip = solve_valid(*args, SolveOptions(time_limit_s=60, search_share=0))
    assert isinstance(mip, Optimal) and mip.method == "mip"
    assert mip.objective == searched.objective


@pytest.mark.parametrize("seed", range(3))
def test_warm_starts_never_change_the_optimum(seed):
    pool = GEN.pool(10, seed, "wide")
    args = (pool.subtasks, pool.map, pool.state, pool.now_s)
    cold = solve_valid(*args, SolveOptions(time_limit_s=60, search_share=0, warm_start=False))
    warm = solve_valid(*args, SolveOptions(time_limit_s=60, search_share=0, warm_start=True))
    assert isinstance(cold, Optimal) and isinstance(warm, Optimal)
    assert cold.objective == warm.objective


def test_a_previous_schedule_is_a_start_and_changes_no_optimum():
    from opportune.components.scheduler import plan

    pool = GEN.pool(12, 1, "office")
    extra = GEN.pool(2, 7, "office").subtasks
    extra = [
        msgspec.structs.replace(
            s, id=f"new.{s.id}", task_id="new", depends_on=f"new.{s.depends_on}" if s.depends_on else None
        )
        for s in extra
    ]
    first = scheduled(solve_valid(pool.subtasks, pool.map, pool.state, 0))
    hint = [e.subtask_id for e in first.entries]
    both = pool.subtasks + extra
    for share in (0.0, 0.3):
        options = SolveOptions(time_limit_s=60, search_share=share)
        hinted = plan(both, pool.map, pool.state, 0, options, hint=hint)
        fresh = solve_valid(both, pool.map, pool.state, 0, options)
        assert isinstance(hinted, Optimal) and isinstance(fresh, Optimal)
        assert hinted.objective == fresh.objective


@pytest.mark.parametrize(("size", "seed", "kind"), [(9, 2, "wide"), (16, 0, "wide"), (21, 2, "office"), (24, 1, "office")])
def test_a_search_paused_and_resumed_walks_the_same_tree_to_the_same_optimum(size, seed, kind):
    from opportune.components.scheduler.preprocess import derive
    from opportune.components.scheduler.search import ExactSearch, search

    _, p = problem_of(size, seed, kind)
    f = derive(p)
    whole = search(p, f, 60.0)
    paused = ExactSearch(p, f)
    rounds = 0
    while not (part := paused.run(0.0, None)).complete:  # a round of no time: a few hundred nodes at most
        rounds += 1
        assert rounds < 10_000
    assert whole.complete and part.nodes == whole.nodes and part.objective == whole.objective
    if p.n <= 9:
        assert part.objective == oracle(p).cost
    if whole.nodes > 512:
        assert rounds > 0  # it was paused, not run through at once
    # a schedule found elsewhere meanwhile is a bound to beat, never a wrong optimum
    start = heuristic.initial_order(p, 1.0)
    helped = ExactSearch(p, f)
    helped.run(0.0, None)
    while not (last := helped.run(0.0, start)).complete:
        pass
    assert last.objective == whole.objective and last.nodes <= whole.nodes
    assert last.order is not None
    times = earliest_times(p, last.order)
    assert times is not None and cost(p, last.order, times[1]) == last.objective


@pytest.mark.parametrize(("size", "seed", "kind"), [(16, 0, "wide"), (24, 1, "office")])
def test_a_search_given_a_proven_bound_ends_when_its_best_reaches_it(size, seed, kind):
    from opportune.components.scheduler.preprocess import derive
    from opportune.components.scheduler.search import ExactSearch, search

    _, p = problem_of(size, seed, kind)
    f = derive(p)
    whole = search(p, f, 60.0)
    assert whole.complete and whole.objective is not None
    at_bound = ExactSearch(p, f, enough=whole.objective).run(60.0, None)
    assert at_bound.complete and at_bound.objective == whole.objective and at_bound.nodes < whole.nodes
    below = ExactSearch(p, f, enough=whole.objective - 1).run(60.0, None)  # never reached: the whole walk
    assert below.complete and below.objective == whole.objective and below.nodes == whole.nodes
    start = heuristic.initial_order(p, 1.0)
    assert start is not None
    known = ExactSearch(p, f, enough=cost(p, start[0], start[2])).run(60.0, start)  # a start at the bound: done
    assert known.complete and known.nodes == 0 and known.order == start[0]


# the second generator's chains (many drinks with cool-downs) and the first's pools with drinks
COLD = [("chains", n, s) for n in (7, 8, 9) for s in range(8)] + [("day", 9, s) for s in range(4)] + [
    ("wide", n, s) for n in (8, 9) for s in range(3)]  # fmt: skip


def test_a_search_that_drops_chains_whose_drink_would_be_cold_proves_the_oracles_optimum(monkeypatch):
    """A chain that holds a make whose drink can no longer arrive hot (the chain
    from the make on already takes longer than the cool-down, or the make would
    have to end after its window) is dropped with its whole subtree: the
    optimum stays the oracle's, and the check does drop chains (fewer nodes)."""
    from opportune.components.bench.routes import RouteGenerator
    from opportune.components.scheduler import search as exact_search
    from opportune.components.scheduler.preprocess import derive
    from opportune.components.scheduler.problem import build_problem
    from opportune.components.verify.validator import validate

    routes = RouteGenerator()
    nodes = {True: 0, False: 0}
    for kind, size, seed in COLD:
        pool = routes.pool(size, seed, kind) if kind != "wide" else GEN.pool(size, seed, kind)  # type: ignore[arg-type]
        p = build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions())
        f = derive(p)
        exact = oracle(p)
        for check in (True, False):
            monkeypatch.setattr(exact_search, "COLD_CHECK", check)
            found = exact_search.search(p, f, 60.0)
            assert found.complete and found.objective == exact.cost, (kind, size, seed, check)
            nodes[check] += found.nodes
            if found.order is not None:
                times = earliest_times(p, found.order)
                assert times is not None and cost(p, found.order, times[1]) == exact.cost
                from tests.unit.scheduler.orders import entries_of

                entries = entries_of(p, found.order)
                assert validate(pool.subtasks, pool.map, pool.state, pool.now_s, entries) == []
    assert nodes[True] < nodes[False], nodes


def test_a_dominance_front_answers_as_the_list_of_every_chain_kept_would():
    """The front kept per (room, set): sorted lists and a binary search, the
    same answers as a plain list of the chains none dominates, whatever comes."""
    import random

    from opportune.components.scheduler.search import dominated, remember

    rng = random.Random(28)
    for _ in range(200):
        front: tuple[list[int], list[int]] = ([], [])
        plain: list[tuple[int, int]] = []
        for _ in range(rng.randint(1, 40)):
            t, c = rng.randint(0, 30), rng.randint(0, 30)
            expect = any(t2 <= t and c2 <= c for t2, c2 in plain)
            assert dominated(front, t, c) == expect
            if not expect:
                remember(front, t, c)
                plain = [(t2, c2) for t2, c2 in plain if not (t <= t2 and c <= c2)] + [(t, c)]
            assert sorted(zip(*front, strict=True)) == sorted(plain)
            assert front[0] == sorted(front[0]) and front[1] == sorted(front[1], reverse=True)
