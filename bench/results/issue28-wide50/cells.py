"""Each pool's route-bound table: its cells (states x subtasks x levels), whether it fits, and
one table's CPU seconds, to size ``route_bound.CELLS_PER_S``.

    python cells.py NAME...      # gen:wide-50-0, day-50-1, tsptw:dumas-n40w60.001, or "tsptw" for every kept instance
"""

from __future__ import annotations

import sys
import time

from opportune.components.bench import tsptw
from opportune.components.bench.generate import PoolGenerator
from opportune.components.bench.routes import RouteGenerator
from opportune.components.scheduler.preprocess import derive
from opportune.components.scheduler.problem import build_problem
from opportune.components.scheduler.route_bound import RouteBound
from opportune.schemas.solve import SolveOptions


def pool_of(name: str):  # type: ignore[no-untyped-def]
    if name.startswith("tsptw:"):
        return next(tsptw.convert(i).pool for i in tsptw.instances() if f"tsptw:{i.family}-{i.name}" == name)
    if name.startswith("gen:"):
        kind, size, seed = name[4:].split("-")
        return PoolGenerator().pool(int(size), int(seed), kind, feasible=True)  # type: ignore[arg-type]
    kind, size, seed = name.split("-")
    return RouteGenerator().pool(int(size), int(seed), kind)  # type: ignore[arg-type]


names = [m for a in sys.argv[1:] for m in ([f"tsptw:{i.family}-{i.name}" for i in tsptw.instances()] if a == "tsptw" else [a])]
for name in names:
    pool = pool_of(name)
    p = build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions(search_share=0.3))
    f = derive(p)
    cells = RouteBound.states(f) * p.n * p.n
    line = f"{name} n={p.n} cells={cells / 1e6:.1f}M"
    if RouteBound.fits(p, f):
        rb = RouteBound(p, f)
        t = time.process_time()
        rb.build(trace=True)
        el = time.process_time() - t
        line += f" table={el:.3f}s rate={cells / el / 1e6:.0f}M/s"
    else:
        line += " too large"
    print(line, flush=True)
