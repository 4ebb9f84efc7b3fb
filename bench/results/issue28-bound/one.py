"""One solve of one pool with the route bound on or off, as the bench's Opportune runs it:

    python one.py on|off KIND SIZE SEED LIMIT

KIND: office or wide (the first generator), day or chains (the second).  Prints
one JSON line: the outcome, wall and CPU seconds, the objective and bound, and
how many violations the independent validator found.  interleave.sh runs it
per pool, off then on, so that both sides see the same load."""

import json
import sys
import time

from opportune.components.bench.generate import PoolGenerator
from opportune.components.bench.routes import RouteGenerator
from opportune.components.scheduler import plan, route_bound
from opportune.components.verify.validator import validate_reply
from opportune.schemas.solve import SolveOptions, entries_of

side, kind, n, seed, limit = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4]), float(sys.argv[5])
route_bound.ENABLED = side == "on"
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
    "side": side, "pool": f"{kind}-{n}-{seed}", "outcome": reply.solution_type, "wall_s": round(wall, 3),
    "cpu_s": round(cpu, 3), "objective": getattr(reply, "objective", None), "bound": getattr(reply, "bound", None),
    "violations": bad,
}))
