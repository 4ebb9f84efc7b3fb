"""The feasibility search alone at one seed of its shakes, with ``_step_exchange`` wrapped: how often
it is called, tried (once per stall) and taken, and the CPU seconds spent in it.

    COMP=/tmp/ss-v12/components python exchange_time.py SEED NAME...     # e.g. 0 day-200-26 day-200-54
"""

import os
import sys
import time

import opportune.components as c

c.__path__.insert(0, os.environ["COMP"])
time.perf_counter = time.process_time  # the load does not count
from opportune.components.bench.routes import RouteGenerator  # noqa: E402
from opportune.components.scheduler import detours, feasible, heuristic  # noqa: E402
from opportune.components.scheduler.preprocess import derive  # noqa: E402
from opportune.components.scheduler.problem import build_problem  # noqa: E402
from opportune.schemas.solve import SolveOptions  # noqa: E402

orig = detours.Detours._step_exchange
stats = {"calls": 0, "tried": 0, "took": 0, "t": 0.0}


def wrapped(self):  # type: ignore[no-untyped-def]
    stats["calls"] += 1
    before = self.exchanged
    t0 = time.process_time()
    g = orig(self)
    try:
        while True:
            next(g)
            stats["t"] += time.process_time() - t0
            yield
            t0 = time.process_time()
    except StopIteration as e:
        stats["t"] += time.process_time() - t0
        if self.exchanged != before:
            stats["tried"] += 1
        if e.value:
            stats["took"] += 1
        return e.value


detours.Detours._step_exchange = wrapped  # type: ignore[method-assign]
for name in sys.argv[2:]:
    kind, size, seed = name.split("-")
    pool = RouteGenerator().pool(int(size), int(seed), kind)  # type: ignore[arg-type]
    p = build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions(time_limit_s=5))
    facts = derive(p)
    for k in stats:
        stats[k] = 0
    t0 = time.process_time()
    m = feasible.Mender(p, heuristic.closest_orders(p, facts), seed=int(sys.argv[1]))
    got = None
    while got is None and time.process_time() - t0 < 5:
        got = m.run(time.process_time() + 1.0)
    print(name, f"{time.process_time() - t0:.2f}" if got else "none", m.shakes, stats, flush=True)
