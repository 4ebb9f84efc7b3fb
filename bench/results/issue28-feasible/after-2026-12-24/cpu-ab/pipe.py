"""The scheduler on second-generator pools (names like day-200-3), optionally with another
feasibility search (``MOD=path/to/feasible.py``) and with the limit in CPU seconds (``CPU=1``).

    CPU=1 .venv/bin/python pipe.py LIMIT NAME...

Each line: the pool, the outcome, when the first schedule was found, CPU and wall seconds,
and how many subtasks the feasibility search timed."""

import importlib.util
import os
import sys
import time

from opportune.components.bench.routes import RouteGenerator
from opportune.components.scheduler import heuristic, plan, solve
from opportune.schemas.solve import SolveOptions

if os.environ.get("MOD"):
    spec = importlib.util.spec_from_file_location("opportune.components.scheduler.feasible_var", os.environ["MOD"])
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    solve.feasible = mod  # type: ignore[assignment]
    heuristic.Mender = mod.Mender  # type: ignore[misc]
count = [0]
Mender = solve.feasible.Mender
timed = Mender._one


def one(self, *args):  # type: ignore[no-untyped-def]
    count[0] += 1
    return timed(self, *args)


Mender._one = one  # type: ignore[method-assign]
if os.environ.get("CPU"):
    time.perf_counter = time.process_time  # the load does not count
limit = float(sys.argv[1])
for name in sys.argv[2:]:
    kind, size, seed = name.split("-")
    pool = RouteGenerator().pool(int(size), int(seed), kind)  # type: ignore[arg-type]
    count[0] = 0
    t0, w0 = time.process_time(), time.time()
    options = SolveOptions(time_limit_s=limit, search_share=0.3)
    reply = plan(pool.subtasks, pool.map, pool.state, pool.now_s, options)
    cpu, wall = time.process_time() - t0, time.time() - w0
    first = getattr(reply, "first_schedule_s", None)
    print(name, reply.solution_type, "first", first, f"cpu {cpu:.2f} wall {wall:.2f} mender-work {count[0] // 1000}k")
