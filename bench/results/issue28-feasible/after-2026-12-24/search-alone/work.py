"""The feasibility search alone on second-generator pools: how many subtasks it times until a
schedule (in thousands; deterministic), or NONE past the cap (thousands, the first argument).

    .venv/bin/python work.py 3000 day-200-0 chains-100-5 ...
    MOD=path/to/feasible.py .venv/bin/python work.py 3000 ...   # another feasible.py"""

import importlib.util
import os
import statistics
import sys
import time

from opportune.components.bench.routes import RouteGenerator
from opportune.components.scheduler import feasible, heuristic
from opportune.components.scheduler.preprocess import derive
from opportune.components.scheduler.problem import build_problem
from opportune.components.scheduler.timing import earliest_times
from opportune.schemas.solve import SolveOptions

cap = float(sys.argv[1]) * 1000
if os.environ.get("MOD"):
    spec = importlib.util.spec_from_file_location("opportune.components.scheduler.feasible_var", os.environ["MOD"])
    assert spec is not None and spec.loader is not None
    feasible = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(feasible)
count = [0]
timed = feasible.Mender._one


class Stop(Exception):
    pass


def one(self, *args):  # type: ignore[no-untyped-def]
    count[0] += 1
    if count[0] > cap:
        raise Stop
    return timed(self, *args)


feasible.Mender._one = one  # type: ignore[method-assign]
out = []
for name in sys.argv[2:]:
    kind, size, seed = name.split("-")
    pool = RouteGenerator().pool(int(size), int(seed), kind)  # type: ignore[arg-type]
    p = build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions())
    count[0] = 0
    t0 = time.process_time()
    try:
        found = feasible.Mender(p, heuristic.closest_orders(p, derive(p))).run(time.perf_counter() + 1000)
    except Stop:
        found = None
    ok = found is not None and earliest_times(p, found) is not None
    out.append(count[0] / 1000 if ok else None)
    print(name, f"{count[0] / 1000:.0f}k" if ok else "NONE", f"{time.process_time() - t0:.2f}s", flush=True)
done = [x for x in out if x is not None]
print("found", len(done), "/", len(out), "median", f"{statistics.median(done):.0f}k" if done else None,
      "max", f"{max(done):.0f}k" if done else None, "over1000k", sum(x > 1000 for x in done),
      "sum(capped)", f"{sum(x if x is not None else cap / 1000 for x in out):.0f}k")  # fmt: skip
