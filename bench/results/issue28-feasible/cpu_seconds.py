"""Solve second-generator pools (names like day-200-3) with the time limit in CPU seconds:

    .venv/bin/python bench/results/issue28-feasible/cpu_seconds.py LIMIT NAME...

`time.process_time` is put in the place of `time.perf_counter` for the whole run, so the
load of the machine does not count.  Each line: the pool, the outcome, when the first schedule
was found (CPU s), the CPU time, how many violations the independent validator found."""
import sys
import time

from opportune.components.bench.routes import RouteGenerator
from opportune.components.scheduler import plan
from opportune.components.verify.validator import validate_reply
from opportune.schemas.solve import SolveOptions, entries_of

limit = float(sys.argv[1])
names = sys.argv[2:]
time.perf_counter = time.process_time  # the load does not count
gen = RouteGenerator()
for name in names:
    kind, size, seed = name.split("-")
    pool = gen.pool(int(size), int(seed), kind)
    t0 = time.process_time()
    reply = plan(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions(time_limit_s=limit, search_share=0.3))
    el = time.process_time() - t0
    bad = len(validate_reply(pool.subtasks, pool.map, pool.state, pool.now_s, reply)) if entries_of(reply) else 0
    print(name, reply.solution_type, f"first={getattr(reply, 'first_schedule_s', None)}", f"cpu={el:.2f}", f"bad={bad}", reply.method, flush=True)
