"""day-200-54: hand-made moves from the stalled best (stall.py's JSON), scored by the search's
own timing (Mender._adopt: window units, cool-down units, cost), unweighted.

    [COMP=...] python probe.py STALLED.json
"""

import json
import os
import sys

if os.environ.get("COMP"):
    import opportune.components as c

    c.__path__.insert(0, os.environ["COMP"])
from opportune.components.bench.routes import RouteGenerator  # noqa: E402
from opportune.components.scheduler import feasible  # noqa: E402
from opportune.components.scheduler.problem import build_problem  # noqa: E402
from opportune.components.scheduler.timing import earliest_times  # noqa: E402
from opportune.schemas.solve import SolveOptions  # noqa: E402

W = feasible._WINDOW
pool = RouteGenerator().pool(200, 54, "day")
p = build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions())
ids = {s.id: i for i, s in enumerate(p.subtasks)}
with open(sys.argv[1]) as f:
    base = [ids[x] for x in json.load(f)]
m = feasible.Mender(p, [base])


def score(order):  # type: ignore[no-untyped-def]
    m._adopt(list(order))
    return m.raw


def fmt(raw):  # type: ignore[no-untyped-def]
    return f"{raw[0] // W}w+{raw[0] % W}c cost={raw[1]}"


def legal(order):  # type: ignore[no-untyped-def]
    pos = {k: r for r, k in enumerate(order)}
    return all(d is None or pos[d] < pos[k] for k, d in enumerate(p.depends))


def moved(order, x, q):  # type: ignore[no-untyped-def]
    o = [k for k in order if k != x]
    o.insert(q, x)
    return o


b = score(base)
print("stalled", fmt(b))
# every single shift of a subtask of places 0-30 to anywhere: the best, and all that lower the violation
best = []
for a in range(0, 31):
    x = base[a]
    for q in range(p.n):
        if q == a:
            continue
        o = moved(base, x, q)
        if not legal(o):
            continue
        s = score(o)
        best.append((s, p.subtasks[x].id, a, q))
best.sort()
print("best single shifts of places 0-30 (any place):")
for s, x, a, q in best[:8]:
    print(f"   {x} {a} -> {q}: {fmt(s)}{'  LOWER' if s < b else ''}")
# pairs: j43s0 earlier (as planted), with one loose subtask of places 0-12 put anywhere later
j43 = ids["j43s0"]
pairs = []
for q43 in range(0, 13):
    o1 = moved(base, j43, q43)
    pairs.append((score(o1), f"j43s0 -> {q43}"))
    for a in range(0, 13):
        x = o1[a]
        if x == j43:
            continue
        for q in range(18, p.n):
            o = moved(o1, x, q)
            if legal(o):
                pairs.append((score(o), f"j43s0 -> {q43}, {p.subtasks[x].id} {a} -> {q}"))
pairs.sort()
print("j43s0 earlier, alone or with one subtask of places 0-12 put after the stretch:")
for s, what in pairs[:8]:
    print(f"   {what}: {fmt(s)}{'  LOWER' if s < b else ''}")
print("earliest_times of the best pair:", "ok" if earliest_times(p, moved(base, j43, 1)) else "no")

# the loose subtasks of the stalled prefix (window [0, 2033]) taken out one after another, each
# put at its best place from 18 on (greedy), then j43s0 and j13s0 at their best places before 18
loose = [ids[x] for x in ("j65s0", "j68s0", "j58s0", "j21s0", "j17s0")]
cur = list(base)
print("greedy, as the planted prefix is:")
for x in [*loose, ids["j43s0"], ids["j13s0"]]:
    rng = range(0, 18) if p.subtasks[x].id in ("j43s0", "j13s0") else range(18, p.n)
    opts = []
    for q in rng:
        o = moved(cur, x, q)
        if legal(o):
            opts.append((score(o), q, o))
    s, q, cur = min(opts, key=lambda t: t[:2])
    print(f"   {p.subtasks[x].id} -> {q}: {fmt(s)}")
print("   earliest_times:", "ok" if earliest_times(p, cur) else "no")
# idle: the robot's waiting in the stalled best and in the planted route, by stretch of 25 places
planted = [ids[k.subtask_id] for k in sorted(pool.known, key=lambda k: k.start_s)]
for name, o in (("stalled", base), ("planted", planted)):
    m._adopt(list(o))
    idle = [m.idle_of[k] for k in o]
    print(f"{name}: waiting in all {idle[-1]}; by 25 places:",
          [idle[min(r + 24, p.n - 1)] - (idle[r - 1] if r else 0) for r in range(0, p.n, 25)])

# the planted stretch: j43s0 in the prefix in a loose subtask's place (that one put in a wait
# further on), and j112s0 back before j75s0
print("j43s0 in a loose subtask's place, that one later, then j112s0 before j75s0:")
for x in loose:
    a = base.index(x)
    o = [k for k in base if k not in (x, ids["j43s0"])]
    o.insert(a, ids["j43s0"])
    opts = [(score(moved(o, x, q)), q) for q in range(18, p.n) if legal(moved(o, x, q))]
    s1, q = min(opts)
    o1 = moved(o, x, q)
    o2 = [k for k in o1 if k != ids["j112s0"]]
    o2.insert(o2.index(ids["j75s0"]), ids["j112s0"])
    s2 = score(o2)
    print(f"   j43s0 -> {a} ({p.subtasks[x].id} -> {q}): {fmt(s1)}; and j112s0 before j75s0: {fmt(s2)}"
          f"{'  LOWER' if s2 < b else ''}; earliest_times {'ok' if earliest_times(p, o2) else 'no'}")
    if s2 < b:
        m._adopt(list(o2))
        print("      violated then:", [(r, p.subtasks[m.order[r]].id, f"{m.viol[r] // W}w+{m.viol[r] % W}c")
                                      for r in range(p.n) if m.viol[r]])
o = moved(base, ids["j112s0"], base.index(ids["j75s0"]))
print("   j112s0 before j75s0 alone:", fmt(score(o)))

# the search from that order (the windows mended, cool-downs left)
import time  # noqa: E402

x = ids["j65s0"]
o = [k for k in base if k not in (x, ids["j43s0"])]
o.insert(base.index(x), ids["j43s0"])
o = moved(o, x, 61)
o.remove(ids["j112s0"])
o.insert(o.index(ids["j75s0"]), ids["j112s0"])
t0 = time.process_time()
m2 = feasible.Mender(p, [o])
got = m2.run(time.perf_counter() + 10)
print(f"the search from it: {'FOUND' if got else 'none'} in {time.process_time() - t0:.2f} CPU s, {m2.shakes} shakes")
