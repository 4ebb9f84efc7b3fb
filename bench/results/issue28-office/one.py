"""One solve of one pool, in this process, as the bench's Opportune runs it:

    python one.py KIND SIZE SEED LIMIT [cpu]

KIND: office or wide (the first generator), day or chains (the second).  With ``cpu``,
``time.process_time`` is put in the place of ``time.perf_counter`` for the whole run, so the
limit is in CPU seconds and the machine's load does not count.  Prints one JSON line: the
outcome, wall and CPU seconds, the objective, the method, when the first schedule was found
and how many violations the independent validator found.  Which scheduler runs is whichever
``opportune`` the interpreter imports (interleave.sh sets PYTHONPATH to a tree of links)."""

import json
import sys
import time

from opportune.components.bench.generate import PoolGenerator
from opportune.components.bench.routes import RouteGenerator
from opportune.components.scheduler import plan
from opportune.components.verify.validator import validate_reply
from opportune.schemas.solve import SolveOptions, entries_of

kind, n, seed, limit = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4])
if sys.argv[5:] == ["cpu"]:
    time.perf_counter = time.process_time  # the limit in CPU seconds: the load does not count
if kind in ("day", "chains"):
    pool = RouteGenerator().pool(n, seed, kind)  # type: ignore[arg-type]
else:
    pool = PoolGenerator().pool(n, seed, kind, feasible=True)  # type: ignore[arg-type]
options = SolveOptions(time_limit_s=limit, gap=0.0, search_share=0.3)  # as the bench's opportune
t, c = time.monotonic(), time.process_time()
reply = plan(pool.subtasks, pool.map, pool.state, pool.now_s, options)
wall, cpu = time.monotonic() - t, time.process_time() - c
bad = len(validate_reply(pool.subtasks, pool.map, pool.state, pool.now_s, reply)) if entries_of(reply) else 0
print(json.dumps({
    "pool": f"{kind}-{n}-{seed}", "outcome": reply.solution_type, "wall_s": round(wall, 3), "cpu_s": round(cpu, 3),
    "objective": getattr(reply, "objective", None), "method": reply.method,
    "first_schedule_s": getattr(reply, "first_schedule_s", None), "violations": bad,
}))
