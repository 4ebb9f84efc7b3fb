"""chains-100-61: the best order at the search's first shake (seed 0), saved as subtask ids.

    COMP=/tmp/before-main/components python stall.py OUT.json     # main's search: the stall
"""

import json
import os
import sys
import time

if os.environ.get("COMP"):
    import opportune.components as c

    c.__path__.insert(0, os.environ["COMP"])
import contextlib

from opportune.components.bench.routes import RouteGenerator  # noqa: E402
from opportune.components.scheduler import feasible, heuristic  # noqa: E402
from opportune.components.scheduler.preprocess import derive  # noqa: E402
from opportune.components.scheduler.problem import build_problem  # noqa: E402
from opportune.schemas.solve import SolveOptions  # noqa: E402

W = feasible._WINDOW
pool = RouteGenerator().pool(100, 61, "chains")
p = build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions())


class Stop(Exception):
    pass


def _shake(self, size):  # type: ignore[no-untyped-def]
    raise Stop


feasible.Mender._shake = _shake  # type: ignore[method-assign]
m = feasible.Mender(p, heuristic.closest_orders(p, derive(p)))
with contextlib.suppress(Stop):
    m.run(time.perf_counter() + 30)
print("best at the first shake:", m.best[0][0] // W, "w +", m.best[0][0] % W, "c")
with open(sys.argv[1], "w") as f:
    json.dump([p.subtasks[k].id for k in m.best[1]], f)
