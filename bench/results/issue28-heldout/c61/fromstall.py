"""chains-100-61: each step of the search once from the stalled order (stall.py), then the search.

    [COMP=/tmp/before-main/components] python fromstall.py STALLED.json
"""

import json
import os
import sys
import time

if os.environ.get("COMP"):
    import opportune.components as c

    c.__path__.insert(0, os.environ["COMP"])
time.perf_counter = time.process_time  # the load does not count
from opportune.components.bench.routes import RouteGenerator  # noqa: E402
from opportune.components.scheduler.feasible import _WINDOW as W  # noqa: E402
from opportune.components.scheduler.feasible import Mender  # noqa: E402
from opportune.components.scheduler.problem import build_problem  # noqa: E402
from opportune.schemas.solve import SolveOptions  # noqa: E402

pool = RouteGenerator().pool(100, 61, "chains")
p = build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions())
ids = {s.id: k for k, s in enumerate(p.subtasks)}
with open(sys.argv[1]) as f:
    order = [ids[x] for x in json.load(f)]
j9 = [ids[x] for x in ("j9s0", "j9s1", "j9s2")]


def finished(step):  # type: ignore[no-untyped-def]
    try:
        while True:
            next(step)
    except StopIteration as done:
        return done.value


m = Mender(p, [order])
print("score", m.raw[0] // W, "w +", m.raw[0] % W, "c; violations:", [p.subtasks[m.order[r]].id for r in m._violations(4)])
for name in ("_step", "_step_wide", "_step_far", "_step_insert", "_step_reorder"):
    m2 = Mender(p, [order])
    got = finished(getattr(m2, name)())
    print(f"{name:14s} moved={got} -> {m2.raw[0] // W} w + {m2.raw[0] % W} c; j9 at",
          [m2.pos[k] for k in j9], "j27s0 at", m2.pos[ids["j27s0"]])
t = time.process_time()
m3 = Mender(p, [order])
got = m3.run(time.perf_counter() + 10)
print("the search from it:", "FOUND" if got else "none", f"{time.process_time() - t:.2f} CPU s, {m3.shakes} shakes")
