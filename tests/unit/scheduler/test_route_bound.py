"""The bound that counts the travel between subtasks (components/scheduler/route_bound.py).

It must never exceed the exact optimum (the oracle's), at the root or at any
node a search reaches, for any penalties; and the exact search using it at
every node must prove the oracle's optimum, each schedule accepted by the
independent validator."""

from __future__ import annotations

import random
from collections.abc import Iterator

import msgspec
import pytest

from opportune.components.scheduler import route_bound
from opportune.components.scheduler.preprocess import Facts, derive
from opportune.components.scheduler.problem import Problem, build_problem
from opportune.components.scheduler.route_bound import INF, RouteBound, Tuner, nearest, tuned
from opportune.components.scheduler.search import search
from opportune.components.scheduler.timing import cost, earliest_times
from opportune.components.verify.oracle import oracle
from opportune.components.verify.validator import validate
from opportune.schemas.solve import Optimal, SolveOptions
from opportune.schemas.task import Subtask
from tests.conftest import solve_valid
from tests.unit.scheduler.orders import GEN, KINDS, entries_of
from tests.unit.scheduler.test_service import _with_service_windows
from tests.unit.scheduler.test_soft import soften

# (kind, size, seed, variant): plain pools, with service windows, with soft windows, with a transition
CASES = [(kind, size, seed, variant) for kind in KINDS for size in (4, 5, 6, 7, 8) for seed in range(4)
         for variant in ("plain", "served", "soft", "gap")]  # fmt: skip


def _pool(kind: str, size: int, seed: int, variant: str) -> tuple[list[Subtask], SolveOptions]:
    pool = GEN.pool(size, seed, kind)  # type: ignore[arg-type]
    subtasks = list(pool.subtasks)
    options = SolveOptions(time_limit_s=30)
    if variant == "served":
        subtasks = _with_service_windows(subtasks, seed)
    elif variant == "soft":
        subtasks = soften(subtasks, seed)
    elif variant == "gap":
        options = msgspec.structs.replace(options, transition_s=60)
    return subtasks, options


def _problem(kind: str, size: int, seed: int, variant: str) -> Problem:
    pool = GEN.pool(size, seed, kind)  # type: ignore[arg-type]
    subtasks, options = _pool(kind, size, seed, variant)
    return build_problem(subtasks, pool.map, pool.state, pool.now_s, options)


def _penalties(p: Problem, f: Facts, optimum: int) -> Iterator[list[int]]:
    """None at all, the default start, tuned towards the optimum, and random ones: the bound holds for any."""
    yield [0] * p.n
    yield RouteBound(p, f).lam
    tuned_ = tuned(p, f, optimum, 5.0)
    assert tuned_ is not None
    yield tuned_.lam
    rng = random.Random(p.n * 7919 + optimum)
    for _ in range(2):
        yield [rng.randint(-2000, 4000) for _ in range(p.n)]


@pytest.mark.parametrize(("kind", "size", "seed", "variant"), CASES, ids=["-".join(map(str, c)) for c in CASES])
def test_the_bound_never_exceeds_the_optimum_at_any_prefix_of_an_optimal_order(kind, size, seed, variant):
    p = _problem(kind, size, seed, variant)
    f = derive(p)
    exact = oracle(p)
    if f.infeasible or not RouteBound.fits(p, f):
        pytest.skip("no table: the preprocessing settles it, or it is too large")
    if exact.cost is None:
        # no schedule: the relaxation may see it or not, but the search with it must find none
        found = search(p, f, 30.0, routes=tuned(p, f, None, 5.0))
        assert found.complete and found.order is None
        return
    order = list(exact.order)
    near = nearest(p, f, 2)  # with neighbours remembered (ng-routes) too
    for lam, remembered in [(lam, None) for lam in _penalties(p, f, exact.cost)] + [(None, near)]:
        rb = RouteBound(p, f, lam, remembered)
        lam = rb.lam
        root = rb.build()
        assert root < INF and root <= exact.cost, (lam, root, exact.cost)
        # a node on the optimum's path: the search times its chain forward (no later
        # cool-down yet), never later than the optimum does
        for m in range(1, p.n):
            prefix = order[:m]
            times = earliest_times(p, prefix)
            assert times is not None
            so_far = cost(p, prefix, times[1])
            left = sum(lam[i] for i in order[m:])
            placed = sum(1 << i for i in prefix)
            rest = rb.rest(p.n - m, prefix[-1], times[1][-1], left, placed)
            assert rest is not None and so_far + rest <= exact.cost, (m, so_far, rest, exact.cost)


@pytest.mark.parametrize(("kind", "size", "seed", "variant"), CASES, ids=["-".join(map(str, c)) for c in CASES])
def test_the_search_with_the_bound_proves_the_oracles_optimum(kind, size, seed, variant):
    pool = GEN.pool(size, seed, kind)
    subtasks, options = _pool(kind, size, seed, variant)
    p = build_problem(subtasks, pool.map, pool.state, pool.now_s, options)
    f = derive(p)
    exact = oracle(p)
    if f.infeasible or not RouteBound.fits(p, f):
        pytest.skip("no table: the preprocessing settles it, or it is too large")
    for near in (None, nearest(p, f, 2)) if variant == "plain" else (None,):
        rb = tuned(p, f, exact.cost, 5.0, near=near)
        assert rb is not None
        found = search(p, f, 30.0, routes=rb)
        assert found.complete and found.objective == exact.cost
        if found.order is not None:
            entries = entries_of(p, found.order)
            assert validate(subtasks, pool.map, pool.state, pool.now_s, entries, transition_s=options.transition_s) == []


@pytest.mark.parametrize(("kind", "size", "seed"), [(k, n, s) for k in KINDS for n in (6, 8) for s in range(3)])
def test_a_solve_with_the_bound_returns_the_same_optimum(monkeypatch, kind, size, seed):
    pool = GEN.pool(size, seed, kind)
    monkeypatch.setattr(route_bound, "ENABLED", True)
    monkeypatch.setattr(route_bound, "ROUTES_FROM", 0)  # the bound on pools this small too
    monkeypatch.setattr(route_bound, "ROUTES_AFTER_SHARE", 0.0)  # from the search's first clock check
    options = SolveOptions(time_limit_s=30)
    exact = oracle(build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, options))
    reply = solve_valid(pool.subtasks, pool.map, pool.state, pool.now_s, options)
    assert isinstance(reply, Optimal) and reply.objective == exact.cost


@pytest.mark.parametrize(("size", "seed", "kind"), [(16, 0, "wide"), (20, 1, "wide"), (24, 1, "office")])
def test_the_bound_given_to_a_search_under_way_changes_no_optimum(size, seed, kind):
    from opportune.components.scheduler.search import ExactSearch

    pool = GEN.pool(size, seed, kind)
    p = build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions())
    f = derive(p)
    whole = search(p, f, 60.0)
    assert whole.complete and whole.objective is not None
    asked: list[Tuner] = []

    def make() -> Tuner:
        asked.append(Tuner(p, f, 2.0))
        return asked[-1]

    paused = ExactSearch(p, f, later=(0.0, make))  # given at its first look at the clock, mid-walk
    rounds = 0
    while not (part := paused.run(0.0, None)).complete:
        rounds += 1
        assert rounds < 10_000
    assert part.objective == whole.objective
    assert part.order is not None
    entries = entries_of(p, part.order)
    assert validate(pool.subtasks, pool.map, pool.state, pool.now_s, entries) == []
    if whole.nodes > 256:  # the walk looked at the clock: the bound came (how far it was tuned depends on time)
        assert len(asked) == 1 and asked[0].best is not None
        assert part.bound is not None and asked[0].best.root is not None and part.bound >= asked[0].best.root


@pytest.mark.parametrize("deflect", [0.0, 0.5, 0.9])
@pytest.mark.parametrize(("kind", "size", "seed"), [(k, n, s) for k in KINDS for n in (6, 8) for s in range(2)])
def test_the_deflected_steps_keep_every_table_below_the_optimum(monkeypatch, deflect, kind, size, seed):
    """Each step's table, whatever share of the last direction it adds, is a lower bound, and the
    best root the tuner keeps only rises."""
    monkeypatch.setattr(route_bound, "DEFLECT", deflect)
    p = _problem(kind, size, seed, "plain")
    f = derive(p)
    exact = oracle(p)
    if f.infeasible or exact.cost is None or not RouteBound.fits(p, f):
        pytest.skip("no table, or no schedule to bound")
    for upper in (exact.cost, None):
        tuner = Tuner(p, f, 5.0, steps=12)
        first = tuner.first()
        assert first.root is not None and first.root <= exact.cost
        roots = [first.root]
        while not tuner.done:
            tuner.step(upper)
            assert tuner.last.root is not None and tuner.last.root <= exact.cost, (tuner.last.lam, tuner.last.root)
            assert tuner.best is not None and tuner.best.root is not None
            roots.append(tuner.best.root)
        assert roots == sorted(roots)
