"""The feasibility search alone on one pool of the second generator, traced (CPU seconds):
each new best (time, window units + cool-down units), each refinement and shake, then the
best order at the end against the planted route.

    [COMP=/tmp/COPY/components] python trace.py NAME BUDGET [SEED]     # e.g. day-200-54 6 0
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
from opportune.components.scheduler.timing import earliest_times  # noqa: E402
from opportune.schemas.solve import SolveOptions  # noqa: E402

W = feasible._WINDOW
name, budget = sys.argv[1], float(sys.argv[2])
seed = int(sys.argv[3]) if len(sys.argv) > 3 else 0
kind, size, pseed = name.split("-")
pool = RouteGenerator().pool(int(size), int(pseed), kind)  # type: ignore[arg-type]
p = build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions(time_limit_s=budget))
facts = derive(p)
idx = {s.id: i for i, s in enumerate(p.subtasks)}
planted = [idx[k.subtask_id] for k in sorted(pool.known, key=lambda k: k.start_s)]
ppos = {k: r for r, k in enumerate(planted)}
print("planted order feasible by earliest_times:", earliest_times(p, planted) is not None)


def fmt(v: int) -> str:
    return f"{v // W}w+{v % W}c"


def describe(m, label):  # type: ignore[no-untyped-def]
    print(f"-- {label}: {fmt(m.raw[0])}, full={sum(m.full)} slack={m.slack} rank={m.cool_rank}")
    for r, k in enumerate(m.order):
        v = m.viol[r] // m.weight[k]
        if not v:
            continue
        s = p.subtasks[k]
        d = p.depends[k]
        what = []
        if m.ends[r] > m.hi[k]:
            what.append(f"end {m.ends[r]} > latest {m.hi[k]} by {m.ends[r] - m.hi[k]}")
        if d is not None and p.cooldown[k] is not None and m.end_of[k] - m.end_of[d] > p.cooldown[k]:
            what.append(f"cool-down {p.cooldown[k]} from {p.subtasks[d].id}@{m.pos[d]} (planted @{ppos[d]}):"
                        f" over by {m.end_of[k] - m.end_of[d] - p.cooldown[k]}")
        print(f"   place {r:3d} {s.id:7s} {s.type:13s} win [{p.wmin[k]},{p.wmax[k]}] planted @{ppos[k]:3d}: "
              + "; ".join(what) + f"  (v={fmt(v)})")


m = feasible.Mender(p, [planted])
m._adopt(list(planted))
describe(m, "planted order under the search's scoring")

M = feasible.Mender
t0 = [0.0]
orig_refine, orig_shake, orig_keep = M._refine, M._shake, M._keep
optima = [0]


def _refine(self, order):  # type: ignore[no-untyped-def]
    before = sum(self.full)
    out = orig_refine(self, order)
    print(f"  refine t={time.process_time() - t0[0]:.2f} n={self.refines} full {before}->{sum(self.full)} "
          f"slack={self.slack} best={fmt(self.best[0][0])}", flush=True)
    return out


def _shake(self, size):  # type: ignore[no-untyped-def]
    best = self.best[0][0]
    orig_shake(self, size)
    print(f"  shake #{self.shakes} t={time.process_time() - t0[0]:.2f} size={size} best={fmt(best)} "
          f"rank={'W' if self.cool_rank > 1 else 1} full={sum(self.full)}", flush=True)


def _keep(self):  # type: ignore[no-untyped-def]
    old = self.best[0]
    orig_keep(self)
    if self.best[0] < old and self.best[0][0] < old[0]:
        print(f"  best t={time.process_time() - t0[0]:.2f} {fmt(self.best[0][0])}", flush=True)


M._refine, M._shake, M._keep = _refine, _shake, _keep  # type: ignore[method-assign]
t0[0] = time.process_time()
m = feasible.Mender(p, heuristic.closest_orders(p, facts), seed=seed)
got = None
while got is None and time.process_time() - t0[0] < budget:
    got = m.run(time.process_time() + 1.0)
print("FOUND" if got else "none", f"{time.process_time() - t0[0]:.2f}", "shakes", m.shakes)
best = m.best[1]
m.weight = [1] * m.n
m._adopt(list(best))
describe(m, "best order at the end")
