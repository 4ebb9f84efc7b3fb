"""The exact search alone on one pool, as the scheduler gives it: the same start (the best
schedule a full solve found, kept in starts.json), the root's bound, and the route bound tuned
to its end at once (so the search sees one table throughout and its tree does not depend on
the clock).  CPU seconds (the clock the search reads is the process's).

    python alone.py [--profile] [--components DIR] BUDGET NAME...

NAME: gen:wide-30-3 (the first generator), day-30-0 / chains-50-1 (the second).  Each line:
the pool, complete or not, the nodes, the CPU seconds, nodes per CPU second, the objective.
--components DIR: run another tree's components/ (a copy of an older commit), for before/after."""

from __future__ import annotations

import json
import os
import sys
import time

args = sys.argv[1:]
profile = "--profile" in args
if profile:
    args.remove("--profile")
if "--components" in args:
    i = args.index("--components")
    import opportune.components as c

    c.__path__.insert(0, args[i + 1])
    del args[i:i + 2]
if not os.environ.get("WALL"):
    time.perf_counter = time.process_time  # the load does not count

from opportune.components.bench.generate import PoolGenerator  # noqa: E402
from opportune.components.bench.routes import RouteGenerator  # noqa: E402
from opportune.components.scheduler import plan, route_bound  # noqa: E402
from opportune.components.scheduler.preprocess import derive  # noqa: E402
from opportune.components.scheduler.problem import build_problem  # noqa: E402
from opportune.components.scheduler.search import ExactSearch, search  # noqa: E402
from opportune.components.scheduler.timing import earliest_times  # noqa: E402
from opportune.schemas.solve import SolveOptions, entries_of  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
STARTS = os.path.join(HERE, "starts.json")


def pool_of(name: str):  # type: ignore[no-untyped-def]
    if name.startswith("gen:"):
        kind, size, seed = name[4:].split("-")
        return PoolGenerator().pool(int(size), int(seed), kind, feasible=True)  # type: ignore[arg-type]
    kind, size, seed = name.split("-")
    return RouteGenerator().pool(int(size), int(seed), kind)  # type: ignore[arg-type]


def start_of(name: str, pool, p):  # type: ignore[no-untyped-def]
    """The best order a 10 s solve finds, by subtask id, computed once and kept."""
    known = {}
    if os.path.exists(STARTS):
        with open(STARTS) as f:
            known = json.load(f)
    if name not in known:
        reply = plan(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions(time_limit_s=10, search_share=0.3))
        known[name] = [e.subtask_id for e in entries_of(reply)]
        with open(STARTS, "w") as f:
            json.dump(known, f, indent=0)
    index = {s.id: k for k, s in enumerate(p.subtasks)}
    order = [index[i] for i in known[name]]
    times = earliest_times(p, order)
    assert times is not None
    return order, times[0], times[1]


def one(name: str, budget: float) -> str:
    pool = pool_of(name)
    p = build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions(search_share=0.3))
    f = derive(p)
    start = start_of(name, pool, p)
    floor = int(search(p, f, 0.0, None, use_entries=True, root_only=True).bound or 0)
    from opportune.components.scheduler.timing import cost

    rb = route_bound.tuned(p, f, cost(p, start[0], start[2]), 1e9) if p.n >= route_bound.ROUTES_FROM else None
    t = time.process_time()
    r = ExactSearch(p, f, enough=floor, routes=rb).run(budget, start)
    el = time.process_time() - t
    return f"{name} {'complete' if r.complete else 'stopped'} nodes={r.nodes} cpu={el:.2f} nps={r.nodes / max(el, 1e-9):.0f} obj={r.objective}"


if __name__ == "__main__":
    budget, names = float(args[0]), args[1:]
    for name in names:
        if profile:
            import cProfile
            import pstats

            prof = cProfile.Profile()
            prof.enable()
            line = one(name, budget)
            prof.disable()
            print(line, flush=True)
            pstats.Stats(prof).sort_stats("tottime").print_stats(12)
        else:
            print(one(name, budget), flush=True)
