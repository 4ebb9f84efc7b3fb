"""The scheduler with its route bound remembering each subtask's nearest others (ng-routes), against
without: one solve per pool, the solve's own time limit (wall clock, one process per core).

    python neighbours.py DEPTH LIMIT_S NAME...     # e.g. 3 100 wide-50-0 wide-50-1 (JSON lines)

DEPTH 0 is the scheduler as it is; otherwise every table the solve tunes is built with
``route_bound.nearest(p, f, DEPTH)`` (docs/model.md, "Neighbours remembered")."""

from __future__ import annotations

import json
import sys
import time
from typing import Any

from opportune.components.bench.generate import PoolGenerator
from opportune.components.scheduler import plan, route_bound
from opportune.schemas.solve import Scheduled, SolveOptions

depth, limit = int(sys.argv[1]), float(sys.argv[2])
if depth:
    plain = route_bound.Tuner

    class Remembering(plain):  # type: ignore[misc, valid-type]
        def __init__(self, p: Any, f: Any, budget_s: float, steps: int = 20, lam: Any = None, near: Any = None) -> None:
            super().__init__(p, f, budget_s, steps, lam, route_bound.nearest(p, f, depth))

    route_bound.Tuner = Remembering  # type: ignore[misc]  # what route_bound.later() makes
for name in sys.argv[3:]:
    kind, size, seed = name.split("-")
    pool = PoolGenerator().pool(int(size), int(seed), kind, feasible=True)  # type: ignore[arg-type]
    t0 = time.process_time()
    r = plan(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions(time_limit_s=limit))
    s = r if isinstance(r, Scheduled) else None
    print(json.dumps({"pool": name, "depth": depth, "type": r.solution_type, "objective": s and s.objective,
                      "bound": s and s.bound, "gap": s and s.gap and round(s.gap, 4),
                      "cpu_s": round(time.process_time() - t0, 1), "method": r.method}), flush=True)  # fmt: skip
