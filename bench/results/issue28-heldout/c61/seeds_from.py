"""The feasibility search alone on one pool under several of its random seeds (the shakes'),
in CPU seconds: how much of its time to a schedule is the shakes' luck.

    COMP=/tmp/var-NAME/components python seeds_from.py BUDGET FIRST SEEDS NAME...   # random seeds FIRST.. of the search
"""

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

budget, first, seeds = float(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
for name in sys.argv[4:]:
    kind, size, seed = name.split("-")
    pool = RouteGenerator().pool(int(size), int(seed), kind)  # type: ignore[arg-type]
    p = build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions(time_limit_s=budget))
    facts = derive(p)
    times = []
    for rng in range(first, first + seeds):
        t0 = time.process_time()
        m = feasible.Mender(p, heuristic.closest_orders(p, facts), seed=rng)
        got = None
        while got is None and time.process_time() - t0 < budget:
            got = m.run(time.process_time() + 1.0)
        times.append(f"{time.process_time() - t0:.2f}" if got else "none")
    print(name, " ".join(times), flush=True)
