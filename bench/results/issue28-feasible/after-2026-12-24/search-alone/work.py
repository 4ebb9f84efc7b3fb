"""Mender alone: work (subtasks timed, in thousands) to a schedule, deterministic; None if not within the cap."""
import sys, time, statistics
from opportune.components.bench.routes import RouteGenerator
from opportune.components.scheduler.problem import build_problem
from opportune.components.scheduler.preprocess import derive
from opportune.components.scheduler import heuristic, feasible
from opportune.components.scheduler.timing import earliest_times
from opportune.schemas.solve import SolveOptions
cap = float(sys.argv[1]) * 1000; names = sys.argv[2:]
import os, importlib.util
if os.environ.get("MOD"):
    spec = importlib.util.spec_from_file_location("opportune.components.scheduler.feasible_var", os.environ["MOD"])
    feasible = importlib.util.module_from_spec(spec); spec.loader.exec_module(feasible)
count = [0]
orig = feasible.Mender._one
class Stop(Exception): pass
def one(self, *a):
    count[0] += 1
    if count[0] > cap: raise Stop
    return orig(self, *a)
feasible.Mender._one = one
out = []
for name in names:
    kind, size, seed = name.split("-")
    pool = RouteGenerator().pool(int(size), int(seed), kind)
    p = build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions())
    count[0] = 0
    t0 = time.process_time()
    try:
        m = feasible.Mender(p, heuristic.closest_orders(p, derive(p)))
        r = m.run(time.perf_counter() + 1000)
    except Stop:
        r = None
    ok = r is not None and earliest_times(p, r) is not None
    out.append(count[0] / 1000 if ok else None)
    print(name, f"{count[0]/1000:.0f}k" if ok else "NONE", f"{time.process_time()-t0:.2f}s", flush=True)
f = [x for x in out if x is not None]
print("found", len(f), "/", len(out), "median", f"{statistics.median(f):.0f}k" if f else None, "max", f"{max(f):.0f}k" if f else None, "over1000k", sum(x > 1000 for x in f), "sum(capped)", f"{sum(x if x is not None else cap/1000 for x in out):.0f}k")
