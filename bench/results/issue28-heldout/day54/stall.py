"""day-200-54: the best order at the feasibility search's first shake (seed 0), saved as subtask
ids, described (each violated place, against the planted route), with what each step of the
search does from it.

    [COMP=/tmp/COPY/components] python stall.py OUT.json [SIDE_FROM SIDE_TO]
"""

import contextlib
import json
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
from opportune.components.scheduler.timing import earliest_times  # noqa: E402
from opportune.schemas.solve import SolveOptions  # noqa: E402

W = feasible._WINDOW
pool = RouteGenerator().pool(200, 54, "day")
p = build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions())
idx = {s.id: i for i, s in enumerate(p.subtasks)}
planted = [idx[k.subtask_id] for k in sorted(pool.known, key=lambda k: k.start_s)]
ppos = {k: r for r, k in enumerate(planted)}
et = earliest_times(p, planted)
assert et is not None
pend = dict(zip(planted, et[1], strict=True))


class Stop(Exception):
    pass


orig_shake = feasible.Mender._shake


def _shake(self, size):  # type: ignore[no-untyped-def]
    raise Stop


def finished(step):  # type: ignore[no-untyped-def]
    try:
        while True:
            next(step)
    except StopIteration as done:
        return done.value


feasible.Mender._shake = _shake  # type: ignore[method-assign]
m = feasible.Mender(p, heuristic.closest_orders(p, derive(p)))
t0 = time.process_time()
with contextlib.suppress(Stop):
    m.run(time.perf_counter() + 30)
print(f"first shake at {time.process_time() - t0:.2f} s; best {m.best[0][0] // W} w + {m.best[0][0] % W} c")
stalled = list(m.best[1])
with open(sys.argv[1], "w") as f:
    json.dump([p.subtasks[k].id for k in stalled], f)
feasible.Mender._shake = orig_shake  # type: ignore[method-assign]


def cell(m, r):  # type: ignore[no-untyped-def]
    k = m.order[r]
    s = p.subtasks[k]
    d = p.depends[k]
    dep = f" <{p.subtasks[d].id}@{m.pos[d]}" if d is not None else ""
    cd = f" cool {p.cooldown[k]}" if p.cooldown[k] is not None else ""
    v = m.viol[r]
    mark = f" ** {v // W}w+{v % W}c" if v else ""
    idle = m.idle_of[k] - (m.idle_of[m.order[r - 1]] if r else 0)
    return (f"{r:3d} {s.id:7s} {s.type[:12]:12s} {s.start_location}->{s.end_location} [{p.wmin[k]},{p.wmax[k]}]"
            f" e={m.ends[r]} wait={idle}{dep}{cd} planted @{ppos[k]} e={pend[k]}{mark}")


m2 = feasible.Mender(p, [stalled])
print("violations:", [(r, p.subtasks[m2.order[r]].id) for r in m2._violations(8)])
for r in range(p.n):
    if m2.viol[r]:
        print("  ", cell(m2, r))
if len(sys.argv) > 3:
    a, b = int(sys.argv[2]), int(sys.argv[3])
    print(f"-- places {a}-{b} of the stalled best")
    for r in range(a, b):
        print("  ", cell(m2, r))
    print(f"-- places {a}-{b} of the planted route (earliest times)")
    for r in range(a, b):
        k = planted[r]
        s = p.subtasks[k]
        print(f"   {r:3d} {s.id:7s} {s.type[:12]:12s} {s.start_location}->{s.end_location} [{p.wmin[k]},{p.wmax[k]}]"
              f" e={pend[k]} stalled @{m2.pos[k]}")
for name in ("_step", "_step_wide", "_step_far", "_step_insert", "_step_reorder", "_step_back"):
    if not hasattr(m2, name):
        continue
    m3 = feasible.Mender(p, [stalled])
    got = finished(getattr(m3, name)())
    print(f"{name:14s} moved={got} -> {m3.raw[0] // W} w + {m3.raw[0] % W} c, cost {m3.raw[1]} (from {m2.raw[1]})")
