"""Every candidate the installed tree's feasibility search times, timed again by another tree's
``Mender._try`` (main's: one that times every candidate) on the same state: the answers must be
equal, call by call, or this stops with an AssertionError.

    MAIN=/tmp/main/components/scheduler/feasible.py python same.py BUDGET NAME..."""

import importlib.util
import os
import sys
import time
from pathlib import Path

time.perf_counter = time.process_time
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "issue28-speed"))
from ab import _pool  # noqa: E402

import opportune.components.scheduler.feasible as mine  # noqa: E402
from opportune.components.bench.routes import RouteGenerator  # noqa: E402
from opportune.components.scheduler import heuristic  # noqa: E402
from opportune.components.scheduler.preprocess import derive  # noqa: E402
from opportune.components.scheduler.problem import build_problem  # noqa: E402
from opportune.schemas.solve import SolveOptions  # noqa: E402

spec = importlib.util.spec_from_file_location("opportune.components.scheduler.feasible_main", os.environ["MAIN"])
assert spec is not None and spec.loader is not None
main = importlib.util.module_from_spec(spec)
spec.loader.exec_module(main)
theirs, ours = main.Mender._try, mine.Mender._timed_from
count = [0]


def both(self, cand, first, last, limit):  # type: ignore[no-untyped-def]
    a, b = ours(self, cand, first, last, limit), theirs(self, cand, first, last, limit)
    assert a == b, (a, b, first, last, limit)
    count[0] += 1
    return a


mine.Mender._timed_from = both  # type: ignore[method-assign]
for name in sys.argv[2:]:
    pool = _pool(RouteGenerator(), name)
    p = build_problem(pool.subtasks, pool.map, pool.state, pool.now_s, SolveOptions())
    m = mine.Mender(p, heuristic.closest_orders(p, derive(p)))
    t0, got = time.process_time(), None
    while got is None and time.process_time() - t0 < float(sys.argv[1]):
        got = m.run(time.process_time() + 0.5)
    print(name, "found" if got else "none", "candidates timed and compared:", count[0], flush=True)
    count[0] = 0
