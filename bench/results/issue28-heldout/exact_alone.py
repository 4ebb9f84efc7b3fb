"""The exact search alone on second-generator pools, in slices of 0.05 CPU s, as the scheduler
gives it (its root bound, the route bound given later): when it has its first order.

    python exact_alone.py SLICES NAME...

Each line: the pool, and the CPU seconds to its first order (to the end of the slice it came in),
or none in SLICES slices."""
import sys
import time

time.perf_counter = time.process_time  # the load does not count
from opportune.components.bench.routes import RouteGenerator  # noqa: E402
from opportune.components.scheduler import route_bound  # noqa: E402
from opportune.components.scheduler.preprocess import derive  # noqa: E402
from opportune.components.scheduler.problem import build_problem  # noqa: E402
from opportune.components.scheduler.search import ExactSearch  # noqa: E402
from opportune.components.scheduler.solve import _root_bound  # noqa: E402
from opportune.schemas.solve import SolveOptions  # noqa: E402

slices = int(sys.argv[1])
for name in sys.argv[2:]:
    kind, size, seed = name.split("-")
    pool = RouteGenerator().pool(int(size), int(seed), kind)  # type: ignore[arg-type]
    p = build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions(time_limit_s=2))
    facts = derive(p)
    deadline = time.process_time() + 10

    def left(deadline: float = deadline) -> float:
        return max(0.0, deadline - time.process_time())

    search = ExactSearch(p, facts, enough=_root_bound(p, facts), later=route_bound.later(p, facts, left))
    t0 = time.process_time()
    for _ in range(slices):
        if search.run(0.05, None).order is not None:
            print(name, "exact found at", round(time.process_time() - t0, 3), flush=True)
            break
    else:
        print(name, "exact none in", round(time.process_time() - t0, 2), flush=True)
