"""The feasibility search alone on second-generator pools, from the starts the scheduler gives it,
in CPU seconds (``time.process_time`` as the clock the search reads):

    COMP=/tmp/before-a6691b8/components python feasible_alone.py BUDGET NAME...   # another tree's components/

Each line: the pool, FOUND or none, the CPU seconds, a hash of the order found, how many shakes."""
import os
import sys
import time

if os.environ.get("COMP"):
    import opportune.components as c

    c.__path__.insert(0, os.environ["COMP"])
time.perf_counter = time.process_time  # the load does not count
from opportune.components.bench.routes import RouteGenerator  # noqa: E402
from opportune.components.scheduler import feasible, heuristic  # noqa: E402
from opportune.components.scheduler.preprocess import derive  # noqa: E402
from opportune.components.scheduler.problem import build_problem  # noqa: E402
from opportune.schemas.solve import SolveOptions  # noqa: E402

budget = float(sys.argv[1])
for name in sys.argv[2:]:
    kind, size, seed = name.split("-")
    pool = RouteGenerator().pool(int(size), int(seed), kind)  # type: ignore[arg-type]
    p = build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions(time_limit_s=budget))
    facts = derive(p)
    t0 = time.process_time()
    m = feasible.Mender(p, heuristic.closest_orders(p, facts))
    got = None
    while got is None and time.process_time() - t0 < budget:
        got = m.run(time.process_time() + 1.0)  # in slices, as the scheduler runs it
    found = f"FOUND {time.process_time() - t0:.2f} {hash(tuple(got)) % 10**6}" if got else f"none {time.process_time() - t0:.2f} -"
    print(name, found, m.shakes, flush=True)
