"""chains-100-61: the planted route against the feasibility search's stall (CPU seconds).

    python diag.py BUDGET [SEED]     # the search alone, seed SEED of its shakes (0: the scheduler's)

Prints the planted order's score under the search's own scoring, then each refinement and
shake (time, best violation, cool-downs counted in full), then the best order at the end:
each violated place, what breaks there, and where the planted route has that subtask."""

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
budget = float(sys.argv[1])
seed = int(sys.argv[2]) if len(sys.argv) > 2 else 0
pool = RouteGenerator().pool(100, 61, "chains")
p = build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions(time_limit_s=budget))
facts = derive(p)
idx = {s.id: i for i, s in enumerate(p.subtasks)}
planted = [idx[k.subtask_id] for k in sorted(pool.known, key=lambda k: k.start_s)]
ppos = {k: r for r, k in enumerate(planted)}
print("planted order feasible by earliest_times:", earliest_times(p, planted) is not None)


def describe(m, label):  # type: ignore[no-untyped-def]
    print(f"-- {label}: raw={m.raw[0] // W} window units + {m.raw[0] % W} cool-down units, full={sum(m.full)}")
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
              + "; ".join(what) + f"  (v={v // W}w+{v % W}c)")


m = feasible.Mender(p, [planted])
m._adopt(list(planted))
describe(m, "planted order under the search's scoring")

M = feasible.Mender
t0 = [0.0]
orig_refine, orig_shake = M._refine, M._shake


def _refine(self, order):  # type: ignore[no-untyped-def]
    before = sum(self.full)
    out = orig_refine(self, order)
    print(f"  refine t={time.process_time() - t0[0]:.2f} n={self.refines} full {before}->{sum(self.full)} "
          f"slack={self.slack} best={self.best[0][0] // W}w+{self.best[0][0] % W}c", flush=True)
    return out


def _shake(self, size):  # type: ignore[no-untyped-def]
    best = self.best[0][0]
    orig_shake(self, size)
    print(f"  shake t={time.process_time() - t0[0]:.2f} best={best // W}w+{best % W}c rank={self.cool_rank} "
          f"full={sum(self.full)}", flush=True)


M._refine, M._shake = _refine, _shake  # type: ignore[method-assign]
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
same = sum(1 for a, b in zip(best, planted, strict=True) if a == b)
print("places equal to the planted order:", same, "of", len(best))

if os.environ.get("SIDE"):  # the stalled best and the planted route, place by place, with times
    lo_, hi_ = (int(x) for x in os.environ["SIDE"].split(","))
    stalled = list(m.order)
    et = earliest_times(p, planted)
    assert et is not None
    pe = et[1]
    print(f"{'r':>3} | {'stalled best':40s} | planted (earliest times)")
    for r in range(lo_, hi_):
        k, q = stalled[r], planted[r]

        def cell(k, e, v):  # type: ignore[no-untyped-def]
            s = p.subtasks[k]
            dep = f"<{p.subtasks[p.depends[k]].id}" if p.depends[k] is not None else ""
            cd = f" c{p.cooldown[k]}" if p.cooldown[k] is not None else ""
            return f"{s.id:6s}{s.type[:8]:8s} [{p.wmin[k]:3d},{p.wmax[k]:3d}] e={e:3d}{'*' if v else ' '}{dep}{cd}"

        print(f"{r:3d} | {cell(k, m.ends[r], m.viol[r]):40s} | {cell(q, pe[r], 0)}")

if os.environ.get("CHAIN"):  # where each chain named sits in the best order and the planted one
    for job in os.environ["CHAIN"].split(","):
        ks = [k for k in range(p.n) if p.subtasks[k].task_id == job]
        print(job, "best:", [(p.subtasks[k].id, m.pos[k], m.end_of[k]) for k in ks],
              "planted:", [(p.subtasks[k].id, ppos[k]) for k in ks])

if os.environ.get("PROBE"):  # hand-made moves from the stalled best, scored by the search's own timing
    ids = {s.id: i for i, s in enumerate(p.subtasks)}
    base = list(m.best[1])

    def score(order):  # type: ignore[no-untyped-def]
        m._adopt(list(order))
        v = m.raw[0]
        return f"{v // W}w+{v % W}c cost={m.raw[1]} earliest_times={'ok' if earliest_times(p, order) else 'no'}"

    def move(order, x, before):  # type: ignore[no-untyped-def]
        o = [k for k in order if k != ids[x]]
        o.insert(o.index(ids[before]), ids[x])
        return o

    def swap(order, x, y):  # type: ignore[no-untyped-def]
        o = list(order)
        a, b = o.index(ids[x]), o.index(ids[y])
        o[a], o[b] = o[b], o[a]
        return o

    def chain_before(order, xs, before):  # type: ignore[no-untyped-def]
        o = [k for k in order if p.subtasks[k].id not in xs]
        at = o.index(ids[before])
        return o[:at] + [ids[x] for x in xs] + o[at:]

    j9 = ["j9s0", "j9s1", "j9s2"]
    print("stalled best                                  ", score(base))
    print("swap j38s0/j31s1                              ", score(swap(base, "j38s0", "j31s1")))
    print("j9s1 before j31s0 (the last wait)              ", score(move(base, "j9s1", "j31s0")))
    print("j9s1 before j31s0 + swap                       ", score(swap(move(base, "j9s1", "j31s0"), "j38s0", "j31s1")))
    print("j9 chain before j27s0 (the planted wait)       ", score(chain_before(base, j9, "j27s0")))
    print("j9 chain before j27s0 + swap                   ", score(swap(chain_before(base, j9, "j27s0"), "j38s0", "j31s1")))
    print("j9s0,j9s1 before j27s0                         ", score(chain_before(base, j9[:2], "j27s0")))
    print("j9s0,j9s1 before j27s0 + swap                  ", score(swap(chain_before(base, j9[:2], "j27s0"), "j38s0", "j31s1")))
